"""Bags: write -> read round trips checked by rosbags *and* the independent ``mcap`` reader,
the zero-order hold of independently sampled pedal topics, metadata, and broken bags."""

import json
import os
import shutil
import warnings

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest

from vehicle_longdyn.io import bags
from vehicle_longdyn.io.bags import schemas
from vehicle_longdyn.interfaces import (channel_for, ENERGY_CHANNELS, FLOAT64, INPUT_TOPICS,
                                        INT8, JOINT_NAMES, JOINT_STATE, ODOMETRY,
                                        RESULT_BAG_TOPICS, STRING)
from vehicle_longdyn.io.bags import BagError, BagWriter
from vehicle_longdyn.io.config import load_config, resolve_config_path
from vehicle_longdyn.physics.records import INPUT_COLUMNS, OUTPUT_COLUMNS, PedalCycle, SimResult


def make_cycle(n=300, seed=5):
    rng = np.random.default_rng(seed)
    time = np.round(np.cumsum(rng.uniform(0.001, 0.2, n)) - 0.001, 6)
    return PedalCycle(time_s=time, throttle=rng.uniform(0, 1, n), brake=rng.uniform(0, 1, n),
                      gear=rng.integers(0, 6, n), road_grade=rng.uniform(-0.3, 0.3, n))


def make_result(n=500, seed=6, energy=True):
    rng = np.random.default_rng(seed)
    cols = {name: rng.normal(size=n) for name in OUTPUT_COLUMNS}
    cols['time_s'] = np.round(np.arange(n) * 0.01, 9)
    cols['gear'] = rng.integers(0, 6, n)
    cols['front_wheel_speed_rad_per_s'] = rng.normal(size=n)
    cols['rear_wheel_speed_rad_per_s'] = rng.normal(size=n)
    if energy:
        cols.update((name, rng.uniform(0.0, 2.0, n)) for name in ENERGY_CHANNELS)
    return SimResult(**cols)


def mcap_file(bag_dir):
    files = [f for f in os.listdir(bag_dir) if f.endswith('.mcap')]
    assert len(files) == 1
    return os.path.join(bag_dir, files[0])


def read_with_mcap(bag_dir):
    """The independent reader: {topic: (schema name, [log_time], [decoded])} and counts."""
    out = {}
    with open(mcap_file(bag_dir), 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        counts = {summary.channels[cid].topic: n
                  for cid, n in summary.statistics.channel_message_counts.items()}
        assert reader.get_header().profile == 'ros2'
        for schema, channel, message, decoded in reader.iter_decoded_messages(
                log_time_order=False):
            entry = out.setdefault(channel.topic, (schema.name, [], []))
            assert entry[0] == schema.name
            assert channel.message_encoding == 'cdr'
            entry[1].append(message.log_time)
            entry[2].append(decoded)
    return out, counts


def assert_monotonic(times):
    assert np.all(np.diff(np.asarray(times, dtype=np.int64)) >= 0)


# -- round trips ---------------------------------------------------------------------------------
def test_pedal_bag_round_trip_rosbags_and_mcap(tmp_path):
    cycle = make_cycle()
    path = str(tmp_path / 'pedal')
    counts = bags.write_pedal_bag(path, cycle, start_ns=1_700_000_000 * 10**9)
    assert counts == {'/' + k: len(cycle.time_s) for k in INPUT_TOPICS}
    assert os.path.isfile(os.path.join(path, 'metadata.yaml'))

    back = bags.read_pedal_bag(path, start_ns=1_700_000_000 * 10**9)
    for name in INPUT_COLUMNS:
        assert np.array_equal(getattr(back, name), getattr(cycle, name)), name
    shifted = bags.read_pedal_bag(path)  # time from the first message
    assert shifted.time_s[0] == 0.0
    assert np.allclose(shifted.time_s, cycle.time_s - cycle.time_s[0], rtol=0, atol=1e-9)

    decoded, stats = read_with_mcap(path)
    assert set(decoded) == {'/throttle', '/brake', '/gear', '/road_grade'}
    for key, msgtype in INPUT_TOPICS.items():
        schema, times, msgs = decoded['/' + key]
        assert schema == msgtype
        assert stats['/' + key] == len(msgs) == len(cycle.time_s)
        assert_monotonic(times)
        expected_ns = 1_700_000_000 * 10**9 + np.rint(cycle.time_s * 1e9).astype(np.int64)
        assert np.array_equal(np.asarray(times), expected_ns)
        values = np.array([m.data for m in msgs])
        assert np.array_equal(values, getattr(cycle, key)), key


def test_result_bag_energy_topics(tmp_path):
    """Without energy channels no energy topic is written; without fuel_used (as in a live
    recording of the sim) the reader integrates the fuel rate."""
    plain = make_result(n=50, energy=False)
    counts = bags.write_result_bag(str(tmp_path / 'plain'), plain)
    assert set(counts) == {'/' + k for k in RESULT_BAG_TOPICS} - {
        '/fuel_rate', '/fuel_used', '/battery_power', '/battery_soc'}
    back = bags.read_result_bag(str(tmp_path / 'plain'))
    assert all(back[name] is None for name in ENERGY_CHANNELS)
    # a recording: a fuel rate ramp 1 + 2 t g/s over 0..0.49 s; its integral t + t^2 is
    # what the trapezoids give exactly on a linear rate
    n = 50
    t = np.round(np.arange(n) * 0.01, 9)
    live = SimResult(**make_result(n=n, energy=False).columns(),
                     fuel_rate_g_per_s=1.0 + 2.0 * t)
    path = str(tmp_path / 'live')
    counts = bags.write_result_bag(path, live)
    assert '/fuel_rate' in counts and '/fuel_used' not in counts
    back = bags.read_result_bag(path)
    assert np.allclose(back.fuel_rate_g_per_s, 1.0 + 2.0 * t, rtol=0, atol=1e-15)
    assert np.allclose(back.fuel_g, t + t ** 2, rtol=0, atol=1e-13)
    assert back.battery_soc is None and back.battery_power_w is None


def test_result_bag_round_trip_rosbags_and_mcap(tmp_path):
    result = make_result()
    path = str(tmp_path / 'out')
    counts = bags.write_result_bag(path, result, metadata={'params': 'sedan.yaml'})
    n = len(result)
    assert counts == {**{'/' + k: n for k in RESULT_BAG_TOPICS}, '/replay/metadata': 1}

    back = bags.read_result_bag(path)
    for name in OUTPUT_COLUMNS:
        if name == 'time_s':
            assert np.max(np.abs(back.time_s - result.time_s)) <= 0.5e-9
        else:
            assert np.array_equal(getattr(back, name), getattr(result, name)), name
    assert np.array_equal(back.front_wheel_speed_rad_per_s, result.front_wheel_speed_rad_per_s)
    assert np.array_equal(back.rear_wheel_speed_rad_per_s, result.rear_wheel_speed_rad_per_s)
    for name in ENERGY_CHANNELS:
        assert np.array_equal(back[name], result[name]), name

    generic = bags.read_bag(path)
    assert set(generic) == {'/' + k for k in RESULT_BAG_TOPICS} | {'/replay/metadata'}
    for topic, series in generic.items():
        assert_monotonic(series.times_ns)
    assert generic['/current_gear'].values.dtype == np.int64
    assert bags.bag_topics(path)['/odom'] == ODOMETRY

    decoded, stats = read_with_mcap(path)
    for key, msgtype in RESULT_BAG_TOPICS.items():
        schema, times, msgs = decoded['/' + key]
        assert schema == msgtype
        assert stats['/' + key] == len(msgs) == n
        assert_monotonic(times)
        assert np.array_equal(times, generic['/' + key].times_ns)
    for key in ('speed', 'wheel_speed', 'tractive_force', 'slip', 'engine_speed',
                'acceleration'):
        values = np.array([m.data for m in decoded['/' + key][2]])
        assert np.array_equal(values, getattr(result, channel_for(key))), key
    gears = [m.data for m in decoded['/current_gear'][2]]
    assert gears == result.gear.tolist()
    _, odom_times, odoms = decoded['/odom']
    for t_ns, msg, dist, speed in zip(odom_times, odoms, result.distance_m, result.speed_m_per_s):
        assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == t_ns
        assert msg.header.frame_id == 'odom' and msg.child_frame_id == 'base_link'
        assert msg.pose.pose.position.x == dist and msg.twist.twist.linear.x == speed
        assert msg.pose.pose.orientation.w == 1.0
    _, js_times, states = decoded['/joint_states']
    assert all(list(m.name) == list(JOINT_NAMES) for m in states)
    assert [m.velocity[0] for m in states] == result.front_wheel_speed_rad_per_s.tolist()
    assert [m.velocity[2] for m in states] == result.engine_speed_rad_per_s.tolist()
    assert all(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec == t
               for m, t in zip(states, js_times))
    # positions are the trapezoidal integral of the speeds
    dt = np.diff(result.time_s)
    w_front = result.front_wheel_speed_rad_per_s
    front = np.concatenate([[0], np.cumsum(0.5 * (w_front[1:] + w_front[:-1]) * dt)])
    assert np.allclose([m.position[0] for m in states], front, rtol=0, atol=1e-12)
    meta = json.loads(decoded['/replay/metadata'][2][0].data)
    assert meta == {'params': 'sedan.yaml'}


def test_hand_serialisation_matches_the_typestore(tmp_path):
    store = bags.typestore()
    T = store.types
    for value in (0.0, -1.5, 1e300, float('nan')):
        raw = schemas.serialize(tmp_path, '/x', FLOAT64, value)
        assert raw == bytes(store.serialize_cdr(T[FLOAT64](data=value), FLOAT64))
    for value in (-128, 0, 5, 127):
        raw = schemas.serialize(tmp_path, '/x', INT8, value)
        assert raw == bytes(store.serialize_cdr(T[INT8](data=value), INT8))
    # the Odometry/JointState templates give the bytes of a message built the normal way
    result = make_result(n=3)
    path = str(tmp_path / 'out')
    bags.write_result_bag(path, result, start_ns=12 * 10**9 + 345)
    from rosbags.rosbag2 import Reader
    with Reader(path) as reader:
        for conn, t_ns, data in reader.messages():
            if conn.msgtype in (ODOMETRY, JOINT_STATE):
                msg = store.deserialize_cdr(data, conn.msgtype)
                assert bytes(store.serialize_cdr(msg, conn.msgtype)) == bytes(data)
                stamp = msg.header.stamp
                assert stamp.sec * 10**9 + stamp.nanosec == t_ns


def test_writer_bags_read_the_same_with_rosbags_and_mcap_with_crcs(tmp_path):
    """The MCAP writer of the package: rosbags and the mcap reader (CRCs validated) agree."""
    from mcap.reader import make_reader as mcap_reader
    from rosbags.rosbag2 import Reader
    rng = np.random.default_rng(8)
    topics = [('/a', FLOAT64), ('/b', INT8), ('/c', STRING)]
    samples = []
    for k in range(16000):  # > 2 MiB: several chunks
        samples.append((k * 1000 + 7, [
            ('/a', schemas.serialize(tmp_path, '/a', FLOAT64, float(rng.normal()))),
            ('/b', schemas.serialize(tmp_path, '/b', INT8, int(rng.integers(-128, 128)))),
            ('/c', schemas.serialize(tmp_path, '/c', STRING, 'x' * int(rng.integers(0, 80))))]))
    path = str(tmp_path / 'fast')
    with BagWriter(path) as bag:
        for topic, msgtype in topics:
            bag.add_topic(topic, msgtype)
        for t_ns, items in samples:
            bag.write_raw_sample(t_ns, items)
    assert os.path.getsize(mcap_file(path)) > 2**21
    expected = {topic: [(t, data) for t, items in samples for name, data in items
                        if name == topic] for topic, _ in topics}
    with Reader(path) as reader:
        got = {}
        for conn, t_ns, data in reader.messages():
            got.setdefault(conn.topic, []).append((t_ns, bytes(data)))
    assert got == expected
    with open(mcap_file(path), 'rb') as stream:
        reader = mcap_reader(stream, validate_crcs=True)
        summary = reader.get_summary()
        assert len(summary.chunk_indexes) > 1
        got = {}
        for _, channel, message in reader.iter_messages(log_time_order=False):
            got.setdefault(channel.topic, []).append((message.log_time, message.data))
    assert got == expected
    data = open(mcap_file(path), 'rb').read()
    from vehicle_longdyn.io.bags import index
    scan = index.scan(data)
    assert scan.complete and all(c.crc != 0 and not c.damage for c in scan.chunks)
    assert scan.data_crc == index.crc32(data[:scan.data_end]) != 0
    decoded, counts = read_with_mcap(path)
    assert counts == {'/a': 16000, '/b': 16000, '/c': 16000}


def test_independent_pedal_topics_are_held_on_the_union_of_times(tmp_path):
    path = str(tmp_path / 'live')
    s = 10**9
    t0 = 50 * s
    with BagWriter(path) as bag:
        bag.write('/car/throttle', t0 + 0, 0.2)
        bag.write('/car/gear', t0 + s // 2, 1, INT8)
        bag.write('/car/throttle', t0 + s, 0.6)
        bag.write('/car/brake', t0 + 2 * s, 0.3)
        bag.write('/car/road_grade', t0 + 2 * s, 0.05)
        bag.write('/car/throttle', t0 + 3 * s, 0.0)
        bag.write('/car/gear', t0 + 3 * s, 2, INT8)
        bag.write('/other', t0 - s, 'ignored')
    cycle = bags.read_pedal_bag(path, namespace='car')
    assert cycle.time_s.tolist() == [0.0, 0.5, 1.0, 2.0, 3.0]
    assert cycle.throttle.tolist() == [0.2, 0.2, 0.6, 0.6, 0.0]
    assert cycle.gear.tolist() == [0, 1, 1, 1, 2]          # 0 before the first gear message
    assert cycle.brake.tolist() == [0.0, 0.0, 0.0, 0.3, 0.3]
    assert cycle.road_grade.tolist() == [0.0, 0.0, 0.0, 0.05, 0.05]
    held = bags.read_pedal_bag(path, namespace='/car/', defaults={'gear': 3})
    assert held.gear.tolist() == [3, 1, 1, 1, 2]
    with pytest.raises(BagError, match='missing /throttle'):
        bags.read_pedal_bag(path)  # wrong namespace: says what it looked for and what is there


def test_missing_pedal_topic_needs_a_default(tmp_path):
    path = str(tmp_path / 'nograde')
    with BagWriter(path) as bag:
        bag.add_topic('/road_grade', FLOAT64)  # discovered by the recorder, never published
        for k in range(3):
            bag.write('/throttle', k * 10**8, 0.5)
            bag.write('/brake', k * 10**8, 0.0)
            bag.write('/gear', k * 10**8, 1, INT8)
    with pytest.raises(BagError, match='missing /road_grade'):
        bags.read_pedal_bag(path)
    cycle = bags.read_pedal_bag(path, defaults={'road_grade': 0.02})
    assert cycle.road_grade.tolist() == [0.02] * 3
    assert cycle.time_s.tolist() == [0.0, 0.1, 0.2]
    info = bags.bag_info(path)
    assert info.topics == {'/road_grade': (FLOAT64, 0), '/throttle': (FLOAT64, 3),
                           '/brake': (FLOAT64, 3), '/gear': (INT8, 3)}
    assert info.message_count == 9 and info.start_ns == 0 and info.duration_ns == 2 * 10**8


def test_manual_gear_is_checked_against_the_config(tmp_path):
    cfg = load_config(resolve_config_path('sedan.yaml'))
    n = len(cfg.gearbox.ratios)
    cycle = PedalCycle(time_s=[0.0, 1.0], throttle=[0, 0], brake=[0, 0], gear=[1, n + 1],
                       road_grade=[0, 0])
    path = str(tmp_path / 'g')
    bags.write_pedal_bag(path, cycle)
    assert bags.read_pedal_bag(path).gear.tolist() == [1, n + 1]
    with pytest.raises(BagError, match=rf'gear = {n + 1} .*does not exist.*t = 1\.000 s'):
        bags.read_pedal_bag(path, config=cfg)


def test_generic_writer_incremental_metadata_and_ctrl_c(tmp_path):
    path = str(tmp_path / 'coast')
    bag = BagWriter(path).open()
    meta = {'mass_kg': 1400.0, 'wheel_radius_m': 0.31, 'runs': [{'direction': 1}]}
    bag.write_metadata(meta, '/coastdown/metadata')
    with pytest.raises(KeyboardInterrupt):
        with bag:
            for k in range(100):
                bag.write('/coastdown/speed', 10**9 + k * 10**7, 30.0 - 0.01 * k)
                bag.write('/coastdown/current_gear', 10**9 + k * 10**7, 0, INT8)
                bag.write('/coastdown/note', 10**9 + k * 10**7, f'k={k}')
                if k == 49:
                    raise KeyboardInterrupt
    assert not bag.is_open
    data = bags.read_bag(path)
    assert len(data['/coastdown/speed'].times_ns) == 50
    assert data['/coastdown/speed'].values[-1] == pytest.approx(30.0 - 0.49, abs=1e-12)
    assert data['/coastdown/current_gear'].values.tolist() == [0] * 50
    assert data['/coastdown/note'].values[:2] == ['k=0', 'k=1']
    assert bags.bag_topics(path)['/coastdown/note'] == STRING
    assert bags.read_metadata(path, '/coastdown/metadata') == meta
    with open(os.path.join(path, 'metadata.yaml')) as stream:
        assert 'vehicle_longdyn.metadata:/coastdown/metadata' in stream.read()
    decoded, _ = read_with_mcap(path)
    assert json.loads(decoded['/coastdown/metadata'][2][0].data) == meta


def test_last_metadata_message_wins(tmp_path):
    path = str(tmp_path / 'm')
    with BagWriter(path) as bag:
        bag.write_metadata({'partial': False}, '/coastdown/metadata', 0)
        bag.write_metadata({'partial': True}, '/coastdown/metadata', 5)
    assert bags.read_metadata(path, '/coastdown/metadata') == {'partial': True}


def test_writer_refuses_bad_values_and_existing_paths(tmp_path):
    path = str(tmp_path / 'w')
    with BagWriter(path) as bag:
        with pytest.raises(BagError, match='out of range: allowed -128..127'):
            bag.write('/g', 0, 300, INT8)
        with pytest.raises(BagError, match='must be absolute'):
            bag.write('speed', 0, 1.0)
        with pytest.raises(BagError, match='is std_msgs/msg/Float64'):
            bag.write('/s', 0, 1.0)
            bag.write('/s', 1, 'text')
        with pytest.raises(BagError, match='must end in /metadata'):
            bag.write_metadata({}, '/coastdown/info')
    with pytest.raises(BagError, match='exists already'):
        BagWriter(path).open()
    with BagWriter(path, overwrite=True) as bag:  # an existing bag may be replaced
        bag.write('/s', 0, 2.0)
    assert bags.read_bag(path)['/s'].values.tolist() == [2.0]
    (tmp_path / 'notabag').mkdir()
    (tmp_path / 'notabag' / 'thesis.tex').write_text('precious')
    with pytest.raises(BagError, match='not a bag directory'):
        BagWriter(str(tmp_path / 'notabag'), overwrite=True).open()
    assert (tmp_path / 'notabag' / 'thesis.tex').exists()


# -- broken bags ---------------------------------------------------------------------------------
@pytest.fixture
def good_bag(tmp_path):
    path = str(tmp_path / 'good')
    bags.write_pedal_bag(path, make_cycle(n=3000))
    return path


def one_line_error(call, *args, **kwargs):
    with pytest.raises(BagError) as info:
        call(*args, **kwargs)
    message = str(info.value)
    assert '\n' not in message and 'Traceback' not in message
    return message


def one_warning(call, *args, **kwargs):
    """The result of ``call`` and its one BagWarning line (which must name bag_repair)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        result = call(*args, **kwargs)
    lines = [str(w.message) for w in caught if issubclass(w.category, bags.BagWarning)]
    assert len(lines) == 1, lines
    assert '\n' not in lines[0] and 'bag_repair' in lines[0]
    return result, lines[0]


def test_truncated_bag_is_read_as_far_as_it_is_complete(good_bag):
    mcap = mcap_file(good_bag)
    with open(mcap, 'r+b') as stream:
        stream.truncate(os.path.getsize(mcap) // 2)
    full = make_cycle(n=3000)
    cycle, line = one_warning(bags.read_pedal_bag, good_bag, start_ns=0)
    assert line.startswith(good_bag + ': ') and 'not closed cleanly' in line
    n = len(cycle.time_s)
    assert 1000 < n < 3000
    for name in INPUT_COLUMNS:
        assert np.array_equal(getattr(cycle, name), getattr(full, name)[:n]), name
    data, _ = one_warning(bags.read_bag, good_bag)
    assert {len(s.times_ns) for s in data.values()} == {n}
    info, _ = one_warning(bags.bag_info, good_bag)
    assert info.message_count == 4 * n


def test_truncated_result_bag(tmp_path):
    result = make_result(n=4000)
    path = str(tmp_path / 'res')
    bags.write_result_bag(path, result)
    mcap = mcap_file(path)
    with open(mcap, 'r+b') as stream:
        stream.truncate(os.path.getsize(mcap) * 2 // 3)
    back, _ = one_warning(bags.read_result_bag, path)
    n = len(back)
    assert 1000 < n < 4000
    for name in OUTPUT_COLUMNS:
        assert np.array_equal(getattr(back, name), getattr(result, name)[:n]), name


def test_writer_killed_before_close_loses_less_than_a_chunk_span(tmp_path):
    path = str(tmp_path / 'killed')
    bag = BagWriter(path).open()
    for k in range(300):                       # 3 s at 100 Hz
        bag.write('/speed', k * 10**7, float(k))
    bag.abort()                                # as SIGKILL: no summary, no metadata.yaml
    assert not os.path.exists(os.path.join(path, 'metadata.yaml'))
    for where in (path, mcap_file(path)):      # the bag, and the bare MCAP
        data, line = one_warning(bags.read_bag, where)
        times = data['/speed'].times_ns
        assert times.tolist() == [k * 10**7 for k in range(len(times))]
        lost_s = (299 * 10**7 - times[-1]) / 1e9
        assert 0 <= lost_s <= bags.CHUNK_SPAN_S <= 0.5     # the goal: at most 1 s
        assert data['/speed'].values.tolist() == [float(k) for k in range(len(times))]


def test_missing_storage_file_and_foreign_files(tmp_path, good_bag):
    os.remove(mcap_file(good_bag))
    assert 'missing' in one_line_error(bags.read_bag, good_bag)
    assert 'no such bag' in one_line_error(bags.read_pedal_bag, str(tmp_path / 'nope'))
    csv_file = tmp_path / 'cycle.csv'
    csv_file.write_text('time_s,throttle,brake,gear,road_grade\n0,0,0,1,0\n')
    assert 'is a CSV file, not a rosbag2 directory' in one_line_error(bags.read_bag,
                                                                      str(csv_file))
    renamed = tmp_path / 'cycle_bag'
    shutil.copy(csv_file, renamed)
    assert 'is a file, not a rosbag2 directory' in one_line_error(bags.read_pedal_bag,
                                                                  str(renamed))
    empty = tmp_path / 'empty'
    empty.mkdir()
    assert 'no metadata.yaml' in one_line_error(bags.read_bag, str(empty))
    yaml_junk = tmp_path / 'junk'
    yaml_junk.mkdir()
    (yaml_junk / 'metadata.yaml').write_text('a: [1, 2\n')
    assert 'not valid YAML' in one_line_error(bags.read_bag, str(yaml_junk))
    other = tmp_path / 'other'
    other.mkdir()
    (other / 'metadata.yaml').write_text('name: not a bag\n')
    assert 'not rosbag2 metadata' in one_line_error(bags.read_bag, str(other))


def test_mcap_replaced_by_foreign_bytes(tmp_path, good_bag):
    mcap = mcap_file(good_bag)
    with open(mcap, 'wb') as stream:
        stream.write(b'time_s,throttle,brake,gear,road_grade\n' * 20)
    assert 'not MCAP' in one_line_error(bags.read_pedal_bag, good_bag)
    with open(mcap, 'wb'):
        pass
    assert 'empty' in one_line_error(bags.read_pedal_bag, good_bag)


@pytest.mark.parametrize('seed', range(6))
def test_corrupted_bytes_never_give_a_traceback(good_bag, seed):
    rng = np.random.default_rng(seed)
    mcap = mcap_file(good_bag)
    data = bytearray(open(mcap, 'rb').read())
    start = int(rng.integers(64, len(data) - 128))
    data[start:start + 64] = rng.integers(0, 256, 64, dtype=np.uint8).tobytes()
    with open(mcap, 'wb') as stream:
        stream.write(bytes(data))
    try:
        cycle = bags.read_pedal_bag(good_bag)
    except BagError as exc:
        assert str(exc).startswith(good_bag) and '\n' not in str(exc)
    else:  # only bytes the reader does not use (the summary): the very same cycle
        full = make_cycle(n=3000)
        for name in INPUT_COLUMNS:
            assert np.array_equal(getattr(cycle, name), getattr(full, name)), name


def test_wrong_message_types_and_topics(tmp_path, good_bag):
    path = str(tmp_path / 'wrong')
    with BagWriter(path) as bag:
        bag.write('/throttle', 0, 1, INT8)
        bag.write('/brake', 0, 0.0)
        bag.write('/gear', 0, 1, INT8)
        bag.write('/road_grade', 0, 0.0)
    message = one_line_error(bags.read_pedal_bag, path)
    assert 'topic /throttle has type std_msgs/msg/Int8, expected std_msgs/msg/Float64' in message
    assert 'no topic /speed' in one_line_error(bags.read_bag, good_bag, ['/speed'])
    assert 'not a simulator output bag' in one_line_error(bags.read_result_bag, good_bag)


def test_empty_bag_is_an_error_not_an_empty_result(tmp_path):
    path = str(tmp_path / 'empty_bag')
    with BagWriter(path) as bag:
        bag.add_topic('/throttle', FLOAT64)
    assert 'no messages' in one_line_error(bags.read_bag, path)
    assert 'no messages' in one_line_error(bags.read_bag, path, ['/throttle'])


def test_metadata_count_mismatch_is_reported(tmp_path, good_bag):
    meta = os.path.join(good_bag, 'metadata.yaml')
    text = open(meta).read().replace('message_count: 3000', 'message_count: 3100', 1)
    open(meta, 'w').write(text)
    assert 'metadata lists 3100 messages' in one_line_error(bags.read_pedal_bag, good_bag)


def test_is_bag_path(tmp_path):
    assert bags.is_bag_path(str(tmp_path))
    assert bags.is_bag_path('out/run1')
    assert bags.is_bag_path('out/run1.mcap')
    assert not bags.is_bag_path('in.csv') and not bags.is_bag_path('IN.CSV')
    assert bags.topic_name('speed') == '/speed'
    assert bags.topic_name('speed', '/car1/') == '/car1/speed'
    assert bags.topic_name('/abs', 'car1') == '/abs'


def test_time_quantisation_is_exact_for_nanosecond_decimal_times(tmp_path):
    time = np.array([0.0, 0.1, 0.3, 1.000000001, 1800.123456789])
    cycle = PedalCycle(time_s=time, throttle=[0] * 5, brake=[0] * 5, gear=[1] * 5,
                       road_grade=[0] * 5)
    path = str(tmp_path / 'q')
    bags.write_pedal_bag(path, cycle)
    assert bags.read_pedal_bag(path).time_s.tolist() == time.tolist()


# -- the fast read paths agree with rosbags ------------------------------------------------------
def _mixed_bag(path):
    rng = np.random.default_rng(9)
    with BagWriter(path) as bag:
        for k in range(40000):  # several chunks
            t_ns = 10**9 + k * 10**6
            bag.write('/a', t_ns, float(rng.normal()))
            if k % 3 == 0:
                bag.write('/b', t_ns, int(rng.integers(-5, 5)), INT8)
            if k % 7 == 0:
                bag.write('/c', t_ns + 1, 'y' * int(rng.integers(0, 30)))


def test_chunk_readers_agree_with_rosbags_messages(tmp_path):
    from rosbags.rosbag2 import Reader
    from vehicle_longdyn.io.bags import index
    path = str(tmp_path / 'mixed')
    _mixed_bag(path)
    expected = {}
    with Reader(path) as reader:
        for conn, t_ns, data in reader.messages():
            if conn.topic in ('/b', '/c'):
                expected.setdefault(conn.topic, ([], []))
                expected[conn.topic][0].append(t_ns)
                expected[conn.topic][1].append(bytes(data))
    got = bags.read_bag(path, ['/b', '/c'], raw=['/b', '/c'])
    buf = open(mcap_file(path), 'rb').read()
    scan = index.scan(buf)
    assert len(scan.chunks) > 1 and all(c.indexes for c in scan.chunks)
    cids = {topic: cid for cid, (topic, *_) in scan.channels.items()}
    scanned = {cids['/b']: ([], []), cids['/c']: ([], [])}
    for chunk in scan.chunks:           # the record walk, without the message indexes
        index.chunk_messages(buf, index.Chunk(0, 0, 0, 0, '', 0, 0, 0, 0),
                             index.chunk_records(buf, chunk), scanned)
    for topic, (times, datas) in expected.items():
        assert got[topic].times_ns.tolist() == times
        assert [bytes(d) for d in got[topic].values] == datas
        assert scanned[cids[topic]][0] == times and scanned[cids[topic]][1] == datas


def test_raw_odometry_and_joint_state_decoding_with_varying_layouts(monkeypatch):
    store = bags.typestore()
    T = store.types

    def header(frame):
        return T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](sec=1, nanosec=2),
                                        frame_id=frame)

    def odom(x, frame, child):
        zeros = np.zeros(36)
        return T[ODOMETRY](
            header=header(frame), child_frame_id=child,
            pose=T['geometry_msgs/msg/PoseWithCovariance'](pose=T['geometry_msgs/msg/Pose'](
                position=T['geometry_msgs/msg/Point'](x=x, y=-1.0, z=2.0),
                orientation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)),
                covariance=zeros),
            twist=T['geometry_msgs/msg/TwistWithCovariance'](twist=T['geometry_msgs/msg/Twist'](
                linear=T['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0),
                angular=T['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0)), covariance=zeros))

    def joints(names, vel, frame=''):
        return T[JOINT_STATE](header=header(frame), name=list(names),
                              position=np.arange(len(names), dtype=float),
                              velocity=np.asarray(vel, dtype=float), effort=np.zeros(0))

    def ser(msg):
        return bytes(store.serialize_cdr(msg, msg.__msgtype__))

    same = [ser(odom(0.5 * k, 'odom', 'base_link')) for k in range(5)]
    names = list(JOINT_NAMES)
    uniform = [ser(joints(names, [k, -k, 10 * k])) for k in range(4)]
    with monkeypatch.context() as patch:  # one layout: the vectorised path, no typestore
        patch.setattr(schemas, 'typestore', None)
        assert schemas.odom_x(same).tolist() == [0.0, 0.5, 1.0, 1.5, 2.0]
        front, rear = schemas.joint_velocities(uniform, JOINT_NAMES[:2])
    assert front.tolist() == [0, 1, 2, 3] and rear.tolist() == [0, -1, -2, -3]
    mixed = [ser(odom(1.0, 'o', 'b')), ser(odom(2.0, 'odom_long', 'base_link_x')),
             ser(odom(3.0, 'map', 'xy'))]
    assert schemas.odom_x(mixed).tolist() == [1.0, 2.0, 3.0]

    swapped = [ser(joints(names, [1, 2, 3])),
               ser(joints([names[1], names[0], names[2]], [20, 10, 30]))]  # same length
    front, rear = schemas.joint_velocities(swapped, JOINT_NAMES[:2])
    assert front.tolist() == [1, 10] and rear.tolist() == [2, 20]
    assert schemas.joint_velocities([ser(joints(['a', 'b'], [1, 2]))], JOINT_NAMES[:2]) is None


@pytest.mark.parametrize('compression', ['ZSTD', 'LZ4', 'NONE'])
def test_foreign_bag_written_by_the_mcap_library(tmp_path, compression):
    """Compressed chunks, schemas outside chunks, CRCs by the mcap writer: read the same."""
    from mcap.writer import CompressionType, Writer
    path = str(tmp_path / 'foreign.mcap')
    encoding, text, _ = schemas.message_definition(FLOAT64)
    with open(path, 'wb') as stream:
        writer = Writer(stream, compression=getattr(CompressionType, compression),
                        chunk_size=4096)
        writer.start('ros2', 'test')
        sid = writer.register_schema(FLOAT64, encoding, text.encode())
        cid = writer.register_channel('/a', 'cdr', sid)
        for k in range(3000):
            writer.add_message(cid, k * 10**7, schemas.serialize(path, '/a', FLOAT64, k / 8),
                               k * 10**7)
        writer.finish()
    series = bags.read_bag(path)['/a']
    assert series.values.tolist() == [k / 8 for k in range(3000)]
    assert series.times_ns.tolist() == [k * 10**7 for k in range(3000)]
