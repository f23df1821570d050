"""The coastdown node on sim time: its procedure never waits for the bag's cross-stream hold.

The node's callbacks are fed directly (no executor, no sim): the soak's timing (rate_hz 50 at
real_time_factor 8: a tick every 2.5 ms of wall time, 20 ms of sim time; ``/clock`` first,
then the tick's ``speed``, ``wheel_speed``, ``tractive_force``, ``current_gear``) with a
scripted speed trace. The oracle is the trace itself: the first tick at or past each
threshold (start_speed + speed_margin, end_speed, recover_speed) and the settle time, counted
by hand from the script, not by the procedure.
"""

from __future__ import annotations

import json

from builtin_interfaces.msg import Time
from mcap.reader import make_reader
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64, Int8

from bag_checks import check_bag, mcap_path
from vehicle_longdyn.io.bags import read_metadata
from vehicle_longdyn.nodes.coastdown import CoastdownNode

WALL_TICK = 2_500_000
SIM_TICK = 20_000_000
T0 = 1_765_000_000 * 10**9
TICKS = 4400                    # 11 s of wall time, 88 s of sim time
GEAR_SILENT = range(301, 4301)  # current_gear stopped 10 s (the bag's hold: its 5 s cap)
WHEEL_STALL = range(2500, 3420)  # wheel_speed 920 ticks (2.3 s) behind, then its backlog


def speed_centi(k):
    """The scripted speed of tick k in cm/s (exact): up, coast, up, coast, up, coast."""
    if k <= 230:
        return 1000 + 5 * k
    if k <= 1000:
        return 2150 - (k - 230)
    if k <= 1150:
        return 1380 + 5 * (k - 1000)
    if k <= 3340:
        return 2130 - (k - 1150) // 3
    if k <= 3500:
        return 1400 + 5 * (k - 3340)
    return 2200 - (k - 3500) // 3


def gear_of(k):
    return 1 if k < 225 or k > 4300 else 0


def test_the_procedure_sees_each_speed_sample_within_a_tick_while_the_bag_holds(ros, tmp_path):
    """The reviewer's reproducer of 7ead29e: wheel_speed stalled 920 ticks while speed flows,
    and current_gear stopped 10 s (an every-tick stream: the bag holds the rest up to 5 s).
    The procedure saw the samples the bag's stamper released, 2.3-5 s of wall time late (at
    RTF 8, 18-40 s of sim time open loop). Now it gets each speed sample at the next clock
    sample (within one tick) at its own sim time, its decisions and markers are at the
    trace's ticks, and the bag (markers included, written through the bag's stamper) is in
    time order."""
    bag = tmp_path / 'bag'
    node = CoastdownNode(context=ros.context, parameter_overrides=[
        Parameter('output', value=str(bag)), Parameter('sim_node', value=''),
        Parameter('use_sim_time', value=True), Parameter('runs', value=3),
        Parameter('start_speed', value=20.0), Parameter('end_speed', value=15.0),
        Parameter('speed_margin', value=1.0), Parameter('recover_speed', value=14.0),
        Parameter('settle_time_s', value=1.0)])
    now = [0]
    seen = {}                                   # speed tick -> the tick it reached the procedure
    on_speed = node.procedure.on_speed

    def watch(now_ns, value):
        seen[now_ns // SIM_TICK] = now[0]
        assert round(value * 100) == speed_centi(now_ns // SIM_TICK)   # its own sim time
        return on_speed(now_ns, value)

    node.procedure.on_speed = watch
    feed = {name: node._recorder(name) for name in
            ('speed', 'wheel_speed', 'tractive_force', 'current_gear')}
    backlog = []

    def publish(name, k, source):
        value = gear_of(k) if name == 'current_gear' else speed_centi(k) / 100
        msg = (Int8 if name == 'current_gear' else Float64)(data=value)
        if name == 'wheel_speed' and k in WHEEL_STALL:
            backlog.append((msg, source))
        elif not (name == 'current_gear' and k in GEAR_SILENT):
            feed[name](msg, {'source_timestamp': source})

    try:
        for k in range(1, TICKS + 1):
            now[0] = k
            source = T0 + k * WALL_TICK
            sim = k * SIM_TICK
            node._on_clock(Clock(clock=Time(sec=sim // 10**9, nanosec=sim % 10**9)),
                           {'source_timestamp': source})
            if k == WHEEL_STALL.stop:            # the repair: the stalled queue arrives
                for msg, pub in backlog:
                    feed['wheel_speed'](msg, {'source_timestamp': pub})
            for i, name in enumerate(feed):
                publish(name, k, source + 1 + i)
        assert node.interrupted() == 0            # Ctrl-C at the end: run 3 partial
    finally:
        node.destroy_node()

    assert all(seen.get(k) == k + 1 for k in range(1, TICKS)), \
        max((seen.get(k, TICKS + 1) - k, k) for k in range(1, TICKS))
    # the trace's ticks: start_speed + speed_margin 21 m/s at 220 (neutral); current_gear 0
    # from 225, seen after speed 225, so neutral from speed 226 and the start 1 s (50 ticks)
    # later; end_speed 15 at 880; recover_speed 14 at 980 (run 2); 21 at 1144 (current_gear
    # silent, its last value 0: neutral from 1145, start at 1195); 15 at 3040; 14 at 3340
    # (run 3); 21 at 3480, start at 3531; the interrupt at the last sample, 4400
    expected = [('start', 1, 276), ('end', 1, 880), ('start', 2, 1195), ('end', 2, 3040),
                ('start', 3, 3531), ('partial', 3, TICKS)]
    meta = read_metadata(bag, '/coastdown/metadata')
    assert [(r['run'], r['start_ns'], r['end_ns'], r['status']) for r in meta['runs']] == [
        (1, 276 * SIM_TICK, 880 * SIM_TICK, 'complete'),
        (2, 1195 * SIM_TICK, 3040 * SIM_TICK, 'complete'),
        (3, 3531 * SIM_TICK, TICKS * SIM_TICK, 'partial')]
    counts = check_bag(str(bag), max_gap_s=SIM_TICK / 1e9)     # chunks and topics in order
    assert counts['/speed'] == counts['/wheel_speed'] == counts['/tractive_force'] == TICKS
    assert counts['/current_gear'] == TICKS - len(GEAR_SILENT)
    # the whole file in log-time order, each marker right after the speed sample it is at
    order = []
    with open(mcap_path(str(bag)), 'rb') as stream:
        for _, channel, message in make_reader(stream).iter_messages(log_time_order=False):
            order.append((channel.topic, message.log_time, message.data))
    times = [t for _, t, _ in order]
    assert times == sorted(times)
    markers = []
    for i, (topic, t, data) in enumerate(order):
        if topic == '/coastdown/run_marker':
            n = int.from_bytes(data[4:8], 'little')
            obj = json.loads(data[8:8 + n - 1].decode())
            assert obj['time_ns'] == t
            assert ('/speed', t) in [(top, tt) for top, tt, _ in order[i - 5:i]]
            markers.append((obj['event'], obj['run'], t // SIM_TICK))
    assert markers == expected


def coastdown_on_sim_time(ros, bag, **params):
    """The node on sim time without a sim (it drives at once), its callbacks fed by hand."""
    return CoastdownNode(context=ros.context, parameter_overrides=[
        Parameter('output', value=str(bag)), Parameter('sim_node', value=''),
        Parameter('use_sim_time', value=True), Parameter('runs', value=2),
        Parameter('start_speed', value=20.0), Parameter('end_speed', value=15.0),
        *[Parameter(name, value=value) for name, value in params.items()]])


def feed_ticks(node, ticks, first_sim_ns, names, commands=True):
    """``/clock`` and the outputs ``names`` of ``ticks`` (the soak's timing) at sim times from
    ``first_sim_ns``, and the node's own four commands every second tick (as its
    subscriptions take them); returns the sim time of the last tick."""
    feed = {name: node._recorder(name) for name in
            (*names, *(('throttle', 'brake', 'gear', 'road_grade') if commands else ()))}
    sim = first_sim_ns
    for k in ticks:
        source = T0 + k * WALL_TICK
        sim = first_sim_ns + k * SIM_TICK
        node._on_clock(Clock(clock=Time(sec=sim // 10**9, nanosec=sim % 10**9)),
                       {'source_timestamp': source})
        for i, name in enumerate(names):
            msg = Int8(data=1) if name == 'current_gear' else Float64(data=10.0 + k / 100)
            feed[name](msg, {'source_timestamp': source + 1 + i})
        if commands and k % 2 == 0:
            command = node.procedure.command
            for i, (name, msg) in enumerate(
                    (('throttle', Float64(data=command.throttle)),
                     ('brake', Float64(data=command.brake)), ('gear', Int8(data=command.gear)),
                     ('road_grade', Float64(data=command.road_grade)))):
                feed[name](msg, {'source_timestamp': source + 100 + i})
    return sim


def markers_of(bag):
    with open(mcap_path(str(bag)), 'rb') as stream:
        return [(message.log_time, json.loads(message.data[8:-1].decode()))
                for _, channel, message in make_reader(stream).iter_messages()
                if channel.topic == '/coastdown/run_marker']


def test_an_interrupt_while_speed_stalls_leaves_the_bag_in_time_order(ros, tmp_path):
    """Ctrl-C while speed lags the other topics (the CI failure of session 11, trial cd2 of
    test_signals_at_random_moments_leave_a_valid_bag: "chunks out of time order"). The bag's
    stamper holds the others for speed (an every-tick stream), so up to the interrupt all is
    in publication order; the interrupt writes what is held (up to the newest clock sample,
    tick 300 here) and then the run's partial marker at its last speed sample (tick 199, 2 s
    of sim time before), which opened a chunk starting before the one before it. Measured in
    the soak under load (real_time_factor 24): speed's newest sample up to 1.46 s of sim time
    behind the newest clock sample (a reliable repair: 2.3 s, session 11's trial 38). The
    marker is now logged at the bag's newest log time (the interrupt); its time_ns and the
    run's end_ns are still the last speed sample."""
    bag = tmp_path / 'bag'
    node = coastdown_on_sim_time(ros, bag)
    sim0 = 100 * 10**9
    try:
        feed_ticks(node, range(1, 200), sim0,
                   ('speed', 'wheel_speed', 'tractive_force', 'current_gear'))
        assert node.procedure.command.throttle > 0           # accelerating for run 1
        last = feed_ticks(node, range(200, 301), sim0,
                          ('wheel_speed', 'tractive_force', 'current_gear'))
        assert node.interrupted() == 0
    finally:
        node.destroy_node()
    check_bag(str(bag), max_gap_s=SIM_TICK / 1e9)
    end = sim0 + 199 * SIM_TICK                             # speed's last sample
    (marker,) = markers_of(bag)
    assert marker == (last, {'run': 1, 'event': 'partial', 'direction': 1, 'time_ns': end,
                             'speed_m_per_s': 11.99})
    meta = read_metadata(bag, '/coastdown/metadata')
    assert [(r['start_ns'], r['end_ns'], r['status']) for r in meta['runs']] == \
        [(None, end, 'partial')]


SPEED_STALL = range(250, 400)   # speed 150 ticks (3 s of sim time) behind, then its backlog


def test_a_start_decided_on_a_late_speed_sample_is_logged_in_time_order(ros, tmp_path):
    """speed behind current_gear (on time) while the run's start is decided (the second
    cause of "chunks out of time order" in the soak, trial 15 of session 12: a start marker
    logged 1.7 s of sim time after the bag had passed it). The start's marker went through
    the bag's stamper at the publication time of the newest sample decided, current_gear's,
    not of the speed sample it is at: it was released late, at its own older log time. The
    oracle is the trace of the first test: the start 50 ticks after neutral, at 276 (inside
    the stall), and a partial marker at the interrupt, the last speed sample (500)."""
    bag = tmp_path / 'bag'
    node = coastdown_on_sim_time(ros, bag, runs=1, speed_margin=1.0, settle_time_s=1.0)
    feed = {name: node._recorder(name) for name in
            ('speed', 'wheel_speed', 'tractive_force', 'current_gear')}
    backlog = []
    try:
        for k in range(1, 501):
            source = T0 + k * WALL_TICK
            sim = k * SIM_TICK
            node._on_clock(Clock(clock=Time(sec=sim // 10**9, nanosec=sim % 10**9)),
                           {'source_timestamp': source})
            if k == SPEED_STALL.stop:               # the stalled queue arrives
                for msg, pub in backlog:
                    feed['speed'](msg, {'source_timestamp': pub})
            for i, name in enumerate(feed):
                value = gear_of(k) if name == 'current_gear' else speed_centi(k) / 100
                msg = (Int8 if name == 'current_gear' else Float64)(data=value)
                if name == 'speed' and k in SPEED_STALL:
                    backlog.append((msg, source + 1 + i))
                else:
                    feed[name](msg, {'source_timestamp': source + 1 + i})
        assert node.interrupted() == 0
    finally:
        node.destroy_node()
    check_bag(str(bag), max_gap_s=SIM_TICK / 1e9)
    assert [(t // SIM_TICK, m['event'], m['time_ns'] // SIM_TICK) for t, m in markers_of(bag)] \
        == [(276, 'start', 276), (500, 'partial', 500)]
    meta = read_metadata(bag, '/coastdown/metadata')
    assert [(r['start_ns'], r['end_ns'], r['status']) for r in meta['runs']] == \
        [(276 * SIM_TICK, 500 * SIM_TICK, 'partial')]
