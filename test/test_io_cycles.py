"""The shipped standard speed cycles load with the figures of their README, and bad files fail
with FILE:LINE."""

import numpy as np
import pytest

from vehicle_longdyn.io.csvio import CsvError
from vehicle_longdyn.io.cycles import list_speed_cycles, load_speed_cycle, speed_cycle_path

# name: (samples, distance km, max speed km/h) from vehicle_longdyn/data/cycles/README.md
SHIPPED = {
    'wltc_class3b': (1801, 23.27, 131.3),
    'nedc': (1180, 11.01, 120.0),
    'udds': (1370, 11.99, 91.3),
    'hwfet': (766, 16.51, 96.4),
    'us06': (601, 12.89, 129.2),
}


def test_all_shipped_cycles_are_listed():
    assert set(SHIPPED) <= set(list_speed_cycles())


@pytest.mark.parametrize('name', sorted(SHIPPED))
def test_shipped_cycle_matches_its_readme(name):
    samples, distance_km, max_kmh = SHIPPED[name]
    time_s, speed = load_speed_cycle(name)
    assert time_s.dtype == np.float64 and speed.dtype == np.float64
    assert len(time_s) == samples
    assert time_s[0] == 0.0 and np.all(np.diff(time_s) == 1.0)
    distance = float(np.sum(0.5 * (speed[1:] + speed[:-1]) * np.diff(time_s))) / 1000.0
    assert abs(distance - distance_km) <= 0.01 + 0.002 * distance_km
    assert abs(np.max(speed) * 3.6 - max_kmh) <= 0.05
    same = load_speed_cycle(speed_cycle_path(name))
    assert np.array_equal(same[1], speed)


def test_user_file_and_errors(tmp_path):
    ok = tmp_path / 'mine.csv'
    ok.write_text('time_s,speed_m_per_s\n0,0\n0.5,1.25\n2,3\n')
    time_s, speed = load_speed_cycle(str(ok))
    assert time_s.tolist() == [0.0, 0.5, 2.0] and speed.tolist() == [0.0, 1.25, 3.0]
    kmh = tmp_path / 'kmh.csv'
    kmh.write_text('time_s,speed_m_per_s\n0,0\n1,50\n2,160\n')
    with pytest.raises(CsvError, match=r'kmh\.csv:4: speed_m_per_s = 160 is out of range'):
        load_speed_cycle(str(kmh))
    back = tmp_path / 'back.csv'
    back.write_text('time_s,speed_m_per_s\n0,0\n2,1\n1,1\n')
    with pytest.raises(CsvError, match=r'back\.csv:4: time_s = 1 s does not increase'):
        load_speed_cycle(str(back))
    cols = tmp_path / 'cols.csv'
    cols.write_text('t,v\n0,0\n')
    with pytest.raises(CsvError, match=r'cols\.csv:1: missing column'):
        load_speed_cycle(str(cols))
    with pytest.raises(CsvError, match=r"unknown speed cycle; did you mean 'wltc_class3b'\? "
                                       r'\(allowed .*wltc_class3b'):
        load_speed_cycle('wltc_class9')


def _by_hand(path):
    """The two columns of a cycle CSV read with the csv module."""
    import csv
    with open(path, newline='') as f:
        rows = list(csv.DictReader(f))
    return (np.array([float(r['time_s']) for r in rows]),
            np.array([float(r['speed_m_per_s']) for r in rows]))


@pytest.mark.parametrize('name', ['udds', 'hwfet'])
def test_a_shipped_cycle_read_again_is_the_file_and_the_caller_s_own(name):
    # a shipped cycle is parsed once per process: every load is the file's numbers, and each
    # caller gets arrays of its own (changing them changes no later load)
    t_ref, v_ref = _by_hand(speed_cycle_path(name))
    for _ in range(3):
        time_s, speed = load_speed_cycle(name)
        assert np.array_equal(time_s, t_ref) and np.array_equal(speed, v_ref)
        time_s[:] = -1.0
        speed *= 7.0


def test_a_changed_shipped_cycle_is_read_again(tmp_path, monkeypatch):
    from vehicle_longdyn.io import cycles
    monkeypatch.setattr(cycles, 'cycles_dir', lambda: str(tmp_path))
    path = tmp_path / 'mine.csv'
    path.write_text('time_s,speed_m_per_s\n0,0\n1,2\n')
    assert list(load_speed_cycle('mine')[1]) == [0.0, 2.0]
    path.write_text('time_s,speed_m_per_s\n0,0\n1,2\n2,5.5\n')
    assert list(load_speed_cycle('mine')[1]) == [0.0, 2.0, 5.5]
    path.write_text('time_s,speed_m_per_s\n0,0\n1,-2\n2,5.5\n')
    with pytest.raises(CsvError, match='speed_m_per_s = -2 is out of range'):
        load_speed_cycle('mine')


def test_a_cycle_added_or_removed_within_one_time_stamp_of_the_directory_is_seen(tmp_path,
                                                                                 monkeypatch):
    """The shipped names are listed again when the directory changed, also when a file system
    with coarse time stamps gives the second change the stamp of the first (simulated: the
    directory's modification time put back after each change); a listing of a directory
    changed within ``RACY_NS`` is not kept."""
    import os
    from vehicle_longdyn.io import cycles
    monkeypatch.setattr(cycles, 'cycles_dir', lambda: str(tmp_path))
    row = 'time_s,speed_m_per_s\n0,0\n1,2\n'
    (tmp_path / 'first.csv').write_text(row)
    stamp = os.stat(tmp_path).st_mtime_ns
    assert cycles.list_speed_cycles() == ['first']
    (tmp_path / 'second.csv').write_text(row)
    os.utime(tmp_path, ns=(stamp, stamp))              # the same stamp as the first change
    assert cycles.list_speed_cycles() == ['first', 'second']
    assert list(load_speed_cycle('second')[1]) == [0.0, 2.0]
    (tmp_path / 'first.csv').unlink()
    os.utime(tmp_path, ns=(stamp, stamp))
    assert cycles.list_speed_cycles() == ['second']
    with pytest.raises(CsvError, match='unknown speed cycle'):
        load_speed_cycle('first')
    # an old directory's listing is kept: one stat per call, no listing
    old = stamp - 2 * cycles.RACY_NS
    os.utime(tmp_path, ns=(old, old))
    assert cycles.list_speed_cycles() == ['second']
    monkeypatch.setattr(cycles.os, 'listdir', lambda _: pytest.fail('listed again'))
    assert cycles.list_speed_cycles() == ['second']


def test_a_cycle_rewritten_at_the_same_size_within_one_time_stamp_is_read_again(tmp_path,
                                                                                monkeypatch):
    """A shipped cycle file rewritten at the same size and given back its old modification
    time (a file system with coarse stamps) is parsed again: a file changed within
    ``RACY_NS`` is not kept; an old one is kept (parsed once)."""
    import os
    from vehicle_longdyn.io import cycles
    monkeypatch.setattr(cycles, 'cycles_dir', lambda: str(tmp_path))
    path = tmp_path / 'mine.csv'
    path.write_text('time_s,speed_m_per_s\n0,0\n1,2\n')
    stamp = os.stat(path).st_mtime_ns
    assert list(load_speed_cycle('mine')[1]) == [0.0, 2.0]
    path.write_text('time_s,speed_m_per_s\n0,0\n1,3\n')      # the same size
    os.utime(path, ns=(stamp, stamp))
    assert list(load_speed_cycle('mine')[1]) == [0.0, 3.0]
    old = stamp - 2 * cycles.RACY_NS
    os.utime(path, ns=(old, old))
    os.utime(tmp_path, ns=(old, old))
    assert list(load_speed_cycle('mine')[1]) == [0.0, 3.0]
    monkeypatch.setattr(cycles, '_parse_speed_cycle', lambda p: pytest.fail('parsed again'))
    assert list(load_speed_cycle('mine')[1]) == [0.0, 3.0]
