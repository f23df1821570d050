"""CSV pedal cycles and results: exact round trips, and one-line errors with the file line."""

import os
import warnings

import numpy as np
import pytest

from vehicle_longdyn.io.config import load_config, resolve_config_path
from vehicle_longdyn.interfaces import ENERGY_CHANNELS, RESULT_CHANNELS
from vehicle_longdyn.io.csvio import (CsvError, read_pedal_csv, read_result_csv,
                                      write_pedal_csv, write_result_csv)
from vehicle_longdyn.physics.records import INPUT_COLUMNS, OUTPUT_COLUMNS, PedalCycle, SimResult

HEADER = 'time_s,throttle,brake,gear,road_grade\n'


def sedan():
    return load_config(resolve_config_path('sedan.yaml'))


def make_cycle(n=50, seed=3):
    rng = np.random.default_rng(seed)
    time = np.round(np.cumsum(rng.uniform(0.01, 0.5, n)), 9)
    return PedalCycle(time_s=time, throttle=rng.uniform(0, 1, n), brake=rng.uniform(0, 1, n),
                      gear=rng.integers(0, 6, n), road_grade=rng.uniform(-0.2, 0.2, n))


def make_result(n=40, seed=4):
    rng = np.random.default_rng(seed)
    cols = {name: rng.normal(size=n) for name in OUTPUT_COLUMNS}
    cols['time_s'] = np.arange(n) / 100.0          # k / rate, as the simulator's times
    cols['gear'] = rng.integers(0, 6, n)
    return SimResult(**cols)


def write(tmp_path, text, name='in.csv'):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_pedal_round_trip_is_exact(tmp_path):
    cycle = make_cycle()
    path = str(tmp_path / 'p.csv')
    write_pedal_csv(path, cycle)
    back = read_pedal_csv(path, config=sedan())
    for name in INPUT_COLUMNS:
        assert np.array_equal(getattr(back, name), getattr(cycle, name)), name
    assert back.gear.dtype == np.int64


def test_result_round_trip_is_exact(tmp_path):
    result = make_result()
    path = str(tmp_path / 'r.csv')
    write_result_csv(path, result)
    with open(path) as stream:
        assert stream.readline().strip() == ','.join(RESULT_CHANNELS)
    back = read_result_csv(path)
    for name in OUTPUT_COLUMNS:
        assert np.array_equal(getattr(back, name), getattr(result, name)), name


def test_energy_channels_round_trip_exactly_and_are_optional_on_read(tmp_path):
    base = make_result()
    rng = np.random.default_rng(9)
    energy = {name: rng.uniform(0.0, 3.0, len(base)) for name in ENERGY_CHANNELS}
    result = SimResult(**base.columns(), **energy)
    path = str(tmp_path / 'e.csv')
    write_result_csv(path, result)
    with open(path) as stream:
        assert stream.readline().strip() == ','.join(RESULT_CHANNELS + ENERGY_CHANNELS)
    back = read_result_csv(path)
    for name in ENERGY_CHANNELS:
        assert np.array_equal(back[name], energy[name]), name
    # a file with some of them (a battery car's two, in another order) reads just those
    lines = ['battery_soc,' + ','.join(RESULT_CHANNELS) + ',battery_power_w']
    lines += [f'0.5,{k / 10},1,2,3,0,5,1,{k},0,{1000 + k}' for k in range(3)]
    back = read_result_csv(write(tmp_path, '\n'.join(lines) + '\n', 'b.csv'))
    assert back.battery_soc.tolist() == [0.5] * 3
    assert back.battery_power_w.tolist() == [1000.0, 1001.0, 1002.0]
    assert back.fuel_g is None and back.fuel_rate_g_per_s is None
    bad = write(tmp_path, ','.join(RESULT_CHANNELS) + ',fuel_g\n0,1,2,3,0,5,1,0,0,oops\n',
                'bad.csv')
    with pytest.raises(CsvError, match=r"bad.csv:2: fuel_g = 'oops' is not a number"):
        read_result_csv(bad)


def test_reader_accepts_any_column_order_comments_blank_lines_and_float_gears(tmp_path):
    path = write(tmp_path, '# a comment\n\ngear,time_s,brake,throttle,road_grade,note\n'
                 '1.0,0,0,0.5,0.01,x\n\n2,1.5,0,1,0,y\n')
    cycle = read_pedal_csv(path)
    assert cycle.gear.tolist() == [1, 2]
    assert cycle.time_s.tolist() == [0.0, 1.5]
    assert cycle.throttle.tolist() == [0.5, 1.0]


# (file text, expected 1-based line, a fragment of the message)
BAD = [
    ('time_s,throttle,brake,road_grade\n0,0,0,0\n', 1, 'missing column(s) gear'),
    (HEADER + '0,0,0,1,0\n1,abc,0,1,0\n', 3, "throttle = 'abc' is not a number"),
    (HEADER + '0,0,0,1,0\n1,nan,0,1,0\n', 3, 'throttle'),
    (HEADER + '0,0,0,1,0\n1,0,inf,1,0\n', 3, 'not finite'),
    (HEADER + '0,0,0,1,0\n1,0,0,1,0\n1,0,0,1,0\n', 4, 'does not increase'),
    (HEADER + '0,0,0,1,0\n2,0,0,1,0\n1,0,0,1,0\n', 4, 'does not increase'),
    (HEADER + '0,0,0,1,0\n# note\n\n1,0,0,1.5,0\n', 5, 'not a whole number'),
    (HEADER + '0,0,0,1,0\n1,1.5,0,1,0\n', 3, 'out of range'),
    (HEADER + '0,0,0,1,0\n1,0,0,-1,0\n', 3, 'gear = -1'),
    (HEADER + '0,0,0,1,0\n1,0,0\n', 3, '3 fields, the header has 5'),
    (HEADER + '-1,0,0,1,0\n', 2, 'time_s must start'),
    (HEADER + '0,0,0,1,0\n1,0,0,1,\n', 3, "road_grade = '' is not a number"),
]


@pytest.mark.parametrize('text,line,fragment', BAD)
def test_malformed_input_names_file_and_line(tmp_path, text, line, fragment):
    path = write(tmp_path, text)
    with pytest.raises(CsvError) as info:
        read_pedal_csv(path)
    message = str(info.value)
    assert isinstance(info.value, ValueError)
    assert '\n' not in message
    assert message.startswith(f'{path}:{line}: '), message
    assert fragment in message
    assert info.value.line == line


def test_gear_that_does_not_exist_in_manual_mode(tmp_path):
    cfg = sedan()
    assert cfg.gearbox.mode == 'manual'
    n = cfg.n_gears
    path = write(tmp_path, HEADER + f'0,0,0,1,0\n1,0,0,{n},0\n2,0,0,{n + 1},0\n')
    read_pedal_csv(path)  # without a config any non-negative gear is fine
    with pytest.raises(CsvError) as info:
        read_pedal_csv(path, config=cfg)
    assert str(info.value) == (f'{path}:4: gear = {n + 1} does not exist: allowed 0..{n}')


def test_gear_beyond_the_box_is_drive_in_auto_mode(tmp_path):
    import dataclasses
    cfg = sedan()
    auto = dataclasses.replace(cfg, gearbox=dataclasses.replace(cfg.gearbox, mode='auto'))
    path = write(tmp_path, HEADER + '0,0,0,1,0\n1,0,0,9,0\n')
    assert read_pedal_csv(path, config=auto).gear.tolist() == [1, 9]


@pytest.mark.parametrize('text,fragment', [
    ('', 'is empty'),
    ('\n# only a comment\n', 'is empty'),
    (HEADER, 'no data rows'),
])
def test_empty_files(tmp_path, text, fragment):
    path = write(tmp_path, text)
    with pytest.raises(CsvError, match=fragment) as info:
        read_pedal_csv(path)
    assert info.value.line is None
    assert str(info.value).startswith(path)


def test_missing_binary_and_directory_inputs(tmp_path):
    with pytest.raises(CsvError, match='no such file'):
        read_pedal_csv(str(tmp_path / 'nope.csv'))
    binary = tmp_path / 'b.csv'
    binary.write_bytes(b'\x89MCAP0\r\n\x00\xff\xfe')
    with pytest.raises(CsvError, match='not a text CSV'):
        read_pedal_csv(str(binary))
    with pytest.raises(CsvError, match='is a directory'):
        read_pedal_csv(str(tmp_path))


def test_write_into_missing_directory_is_an_error(tmp_path):
    with pytest.raises(CsvError, match='does not exist'):
        write_result_csv(str(tmp_path / 'no' / 'r.csv'), make_result())
    assert not os.path.exists(tmp_path / 'no')


def test_times_are_written_as_exact_decimals(tmp_path):
    result = make_result(n=3)
    noisy = SimResult(**{**result.columns(), 'time_s': np.array([0.0, 0.1 + 0.2, 1999 * 0.01])})
    assert noisy.time_s[2] == 19.990000000000002          # the float noise of k * dt
    path = str(tmp_path / 'r.csv')
    write_result_csv(path, noisy)
    with open(path) as stream:
        times = [line.split(',')[0] for line in stream.read().splitlines()[1:]]
    assert times == ['0.0', '0.3', '19.99']
    assert read_result_csv(path).time_s.tolist() == [0.0, 0.3, 19.99]
    cycle = PedalCycle(time_s=[0.0, 1e-9, 2.5, 123456.000000001], throttle=[0] * 4,
                       brake=[0] * 4, gear=[1] * 4, road_grade=[0] * 4)
    write_pedal_csv(path, cycle)
    with open(path) as stream:
        assert [line.split(',')[0] for line in stream.read().splitlines()[1:]] == \
            ['0.0', '0.000000001', '2.5', '123456.000000001']
    assert read_pedal_csv(path).time_s.tolist() == [0.0, 1e-9, 2.5, 123456.000000001]


def _old_header_file(tmp_path, columns, data, name):
    header = ','.join(columns)
    rows = '\n'.join(','.join(str(v) for v in row) for row in zip(*data))
    return write(tmp_path, f'{header}\n{rows}\n', name)


def test_old_column_names_are_read_with_one_deprecation_line(tmp_path):
    result = make_result(n=5)
    old = ['time', 'speed', 'wheel_speed', 'tractive_force', 'slip', 'engine_speed', 'gear',
           'distance', 'acceleration']
    path = _old_header_file(tmp_path, old, [[repr(float(v)) if name != 'gear' else int(v)
                                             for v in getattr(result, name)]
                                            for name in OUTPUT_COLUMNS], 'old_result.csv')
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        back = read_result_csv(path)
    assert len(caught) == 1
    line = str(caught[0].message)
    assert '\n' not in line and line.startswith(path)
    assert 'time -> time_s' in line and 'engine_speed -> engine_speed_rad_per_s' in line
    assert 'deprecated' in line
    for name in OUTPUT_COLUMNS:
        assert np.array_equal(getattr(back, name), getattr(result, name)), name
    pedal = write(tmp_path, 'time,throttle,brake,gear,road_grade\n0,0.5,0,1,0\n2.5,0,1,0,0\n')
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        cycle = read_pedal_csv(pedal)
    assert len(caught) == 1 and 'time -> time_s' in str(caught[0].message)
    assert cycle.time_s.tolist() == [0.0, 2.5] and cycle.gear.tolist() == [1, 0]


def test_new_names_read_without_a_warning_and_both_names_are_refused(tmp_path):
    path = write(tmp_path, HEADER + '0,0,0,1,0\n')
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        read_pedal_csv(path)
    both = write(tmp_path, 'time,time_s,throttle,brake,gear,road_grade\n0,0,0,0,1,0\n', 'b.csv')
    with pytest.raises(CsvError, match="'time' and 'time_s' are the same channel") as info:
        read_pedal_csv(both)
    assert info.value.line == 1


def test_sample_pedals_csv_ships_and_reads():
    from vehicle_longdyn.io.cycles import sample_pedals_path
    path = sample_pedals_path()
    with open(path) as stream:
        assert stream.readline().strip() == HEADER.strip()
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        cycle = read_pedal_csv(path, config=sedan())
    assert cycle.duration_s >= 30.0 and cycle.throttle.max() > 0 and cycle.brake.max() > 0
    assert set(cycle.gear.tolist()) > {0, 1}
