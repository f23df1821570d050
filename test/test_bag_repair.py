"""Crash-safe bags: a killed recording is readable and repairable, and a flipped bit is refused.

Checked with the package's reader and the independent ``mcap`` reader (CRCs validated).
"""

from __future__ import annotations

import os
import warnings

from mcap.reader import make_reader
import numpy as np
import pytest
import yaml

from vehicle_longdyn.cli import bag_repair
from vehicle_longdyn.interfaces import INT8
from vehicle_longdyn.io import bags
from vehicle_longdyn.io.bags import index
from vehicle_longdyn.physics.records import INPUT_COLUMNS, PedalCycle

META = {'mass_kg': 1400.0, 'runs': [{'direction': 1}]}


def mcap_file(bag_dir):
    files = [f for f in os.listdir(bag_dir) if f.endswith('.mcap')]
    assert len(files) == 1
    return os.path.join(bag_dir, files[0])


def killed_recording(path, seconds=5.0, rate_hz=50.0, start_ns=1_700_000_000 * 10**9,
                     fsync='chunk'):
    """A recorder writing speed and gear at ``rate_hz``, killed (no close) after ``seconds``."""
    bag = bags.BagWriter(path, fsync=fsync).open()
    bag.write_metadata(META, '/coastdown/metadata')
    n = int(seconds * rate_hz)
    times = [start_ns + int(round(k * 1e9 / rate_hz)) for k in range(n)]
    for k, t_ns in enumerate(times):
        bag.write('/coastdown/speed', t_ns, 30.0 - 0.01 * k)
        bag.write('/coastdown/current_gear', t_ns, k % 3, INT8)
    bag.abort()
    return times


def read_quietly(path):
    with warnings.catch_warnings():
        warnings.simplefilter('error')          # a complete bag reads without a word
        return bags.read_bag(path)


def independent_counts(path):
    with open(mcap_file(path), 'rb') as stream:
        reader = make_reader(stream, validate_crcs=True)
        summary = reader.get_summary()
        counts = {}
        for _, channel, message in reader.iter_messages(log_time_order=False):
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    stats = {summary.channels[cid].topic: n
             for cid, n in summary.statistics.channel_message_counts.items()}
    return counts, stats


@pytest.mark.parametrize('fsync', ['chunk', 'background'])
def test_repair_in_place_keeps_every_complete_message(tmp_path, capsys, fsync):
    path = str(tmp_path / 'killed')
    times = killed_recording(path, fsync=fsync)
    with pytest.warns(bags.BagWarning, match='bag_repair'):
        before = bags.read_bag(path)
    kept = len(before['/coastdown/speed'].times_ns)
    lost_s = (times[-1] - before['/coastdown/speed'].times_ns[-1]) / 1e9
    assert 0 <= lost_s <= bags.CHUNK_SPAN_S <= 1.0
    assert bag_repair.main([path]) == 0
    out = capsys.readouterr().out
    assert f'{path}: repaired: {2 * kept + 1} messages kept' in out
    assert f'/coastdown/speed: {kept}' in out
    after = read_quietly(path)
    for topic, series in before.items():
        assert after[topic].times_ns.tolist() == series.times_ns.tolist()
        assert np.array_equal(np.asarray(after[topic].values, dtype=object),
                              np.asarray(series.values, dtype=object))
    assert bags.read_metadata(path, '/coastdown/metadata') == META
    info = yaml.safe_load(open(os.path.join(path, 'metadata.yaml')))['rosbag2_bagfile_information']
    assert info['ros_distro'] == 'jazzy' and info['message_count'] == 2 * kept + 1
    assert info['starting_time']['nanoseconds_since_epoch'] == times[0]
    assert 'vehicle_longdyn.metadata:/coastdown/metadata' in info['custom_data']
    counts, stats = independent_counts(path)
    assert counts == stats == {'/coastdown/metadata': 1, '/coastdown/speed': kept,
                               '/coastdown/current_gear': kept}
    assert sorted(os.listdir(tmp_path)) == ['killed']          # no temporary left behind


def test_repair_into_output_leaves_the_original(tmp_path, capsys):
    path, out = str(tmp_path / 'killed'), str(tmp_path / 'fixed')
    killed_recording(path, seconds=2.0)
    assert bag_repair.main([path, '--output', out]) == 0
    assert not os.path.exists(os.path.join(path, 'metadata.yaml'))
    read_quietly(out)
    capsys.readouterr()
    assert bag_repair.main([path, '--output', out]) == 2            # exists: refused
    err = capsys.readouterr().err.strip()
    assert err.startswith('bag_repair: error: ') and 'exists already' in err and '\n' not in err
    assert bag_repair.main([str(tmp_path / 'nope')]) == 2
    assert bag_repair.main([path, '--output', str(tmp_path / 'no' / 'x')]) == 2


def test_repair_of_a_file_cut_inside_a_chunk_reports_the_tail(tmp_path, capsys):
    path = str(tmp_path / 'cut')
    killed_recording(path, seconds=20.0)
    size = os.path.getsize(mcap_file(path))
    with open(mcap_file(path), 'r+b') as stream:
        stream.truncate(size * 2 // 3)
    with pytest.warns(bags.BagWarning, match='bag_repair'):
        before = bags.read_bag(path)
    assert bag_repair.main([path]) == 0
    out = capsys.readouterr().out
    tail = int(out.split('(')[-1].split(' in the unfinished tail')[0])
    assert 0 < tail < size // 3
    after = read_quietly(path)
    assert {t: len(s.times_ns) for t, s in after.items()} == \
        {t: len(s.times_ns) for t, s in before.items()}
    counts, stats = independent_counts(path)
    assert counts == stats == {t: len(s.times_ns) for t, s in before.items()}


def _cycle(n=3000):
    rng = np.random.default_rng(11)
    return PedalCycle(time_s=np.arange(n) / 10.0, throttle=rng.uniform(0, 1, n),
                      brake=rng.uniform(0, 1, n), gear=rng.integers(0, 6, n),
                      road_grade=rng.uniform(-0.2, 0.2, n))


def test_a_flipped_bit_is_refused_naming_the_chunk_and_repair_drops_it(tmp_path, capsys):
    path = str(tmp_path / 'pedals')
    cycle = _cycle()
    bags.write_pedal_bag(path, cycle)
    data = bytearray(open(mcap_file(path), 'rb').read())
    scan = index.scan(bytes(data))
    assert len(scan.chunks) > 10 and all(c.crc for c in scan.chunks)
    chunk = scan.chunks[4]
    data[chunk.records_at + chunk.records_size // 2] ^= 0x10
    open(mcap_file(path), 'wb').write(bytes(data))
    for reader in (bags.read_pedal_bag, bags.read_bag):
        with pytest.raises(bags.BagError) as info:
            reader(path)
        message = str(info.value)
        assert '\n' not in message and message.startswith(path)
        assert 'chunk 4 ' in message and 'CRC mismatch' in message
        assert f'{chunk.start_ns / 1e9:.3f}..{chunk.end_ns / 1e9:.3f} s' in message
    assert bag_repair.main([path]) == 0
    out = capsys.readouterr().out
    assert f'dropped a chunk (CRC mismatch): log time {chunk.start_ns / 1e9:.3f}..' in out
    back = bags.read_pedal_bag(path, start_ns=0)
    keep = (cycle.time_s < chunk.start_ns / 1e9) | (cycle.time_s > chunk.end_ns / 1e9)
    assert keep.sum() == len(back.time_s) < len(cycle.time_s)
    for name in INPUT_COLUMNS:
        assert np.array_equal(getattr(back, name), getattr(cycle, name)[keep]), name


@pytest.mark.parametrize('seed', range(3))
def test_random_bit_flips_are_refused_or_harmless_never_silent(tmp_path, seed):
    """Of many copies with 1-5 bits flipped in the data region, none reads different values."""
    rng = np.random.default_rng(seed)
    path = str(tmp_path / 'orig')
    cycle = _cycle(n=1500)
    bags.write_pedal_bag(path, cycle)
    original = open(mcap_file(path), 'rb').read()
    data_end = index.scan(original).data_end
    refused = harmless = 0
    for trial in range(20):
        data = bytearray(original)
        for _ in range(int(rng.integers(1, 6))):
            pos = int(rng.integers(8, data_end))
            data[pos] ^= 1 << int(rng.integers(0, 8))
        open(mcap_file(path), 'wb').write(bytes(data))
        try:
            with warnings.catch_warnings():
                warnings.simplefilter('ignore', bags.BagWarning)
                back = bags.read_pedal_bag(path, start_ns=0)
        except bags.BagError as exc:
            assert '\n' not in str(exc) and str(exc).startswith(path)
            refused += 1
            continue
        for name in INPUT_COLUMNS:      # read: then the very same numbers
            assert np.array_equal(getattr(back, name), getattr(cycle, name)), (trial, name)
        harmless += 1
    assert refused + harmless == 20 and refused >= 15
