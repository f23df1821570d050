"""The ``play`` node: schedule, options, and exact timing on a clock the test drives.

In-process tests run :class:`~vehicle_longdyn.nodes.play.PlayNode` on ``use_sim_time`` in the
harness's own Context and step ``/clock`` by hand, so "published once, when its time is reached"
is checked exactly: after every clock step the node has published precisely the samples due by
then (1), never one early, never one twice. Process tests run the installed executable.
"""

from __future__ import annotations

import signal

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64, Int8

from vehicle_longdyn.io.bags import write_pedal_bag
from vehicle_longdyn.io.csvio import write_pedal_csv
from vehicle_longdyn.nodes.play import (PEDAL_TOPICS, PlayError, PlayNode, PlayOptions,
                                        main, make_schedule, parse_options)
from vehicle_longdyn.physics.records import PedalCycle

NS_PER_S = 1_000_000_000
TIMES_S = (0.0, 0.05, 0.1, 0.23, 0.3, 0.5, 0.71, 1.0)


def small_cycle() -> PedalCycle:
    n = len(TIMES_S)
    return PedalCycle(time_s=TIMES_S, throttle=np.linspace(0.0, 0.7, n),
                      brake=np.linspace(0.4, 0.0, n), gear=[0, 1, 1, 1, 2, 2, 3, 3],
                      road_grade=np.linspace(-0.02, 0.05, n))


# -- schedule and options (pure) -----------------------------------------------------------
def test_schedule_is_equation_1():
    cycle = small_cycle()
    sched = make_schedule(cycle, rate=2.0, start_offset_s=0.1)
    assert sched.indices.tolist() == [2, 3, 4, 5, 6, 7]
    expected_s = (np.array(TIMES_S[2:]) - 0.1) / 2.0
    assert np.array_equal(sched.due_ns, np.rint(expected_s * NS_PER_S).astype(np.int64))
    # the loop period adds one (median) sample interval after the last sample
    gap = float(np.median(np.diff(TIMES_S)))
    assert sched.loop_period_ns == round((1.0 - 0.1 + gap) / 2.0 * NS_PER_S)


def test_schedule_start_offset_between_samples_sends_the_held_sample_first():
    sched = make_schedule(small_cycle(), start_offset_s=0.2, duration_s=0.35)
    # 0.2 falls in the hold of sample 2 (t = 0.1): it is due at once; 0.55 s ends after t=0.5
    assert sched.indices.tolist() == [2, 3, 4, 5]
    assert sched.due_ns.tolist() == [0, 30_000_000, 100_000_000, 300_000_000]


@pytest.mark.parametrize('kwargs, needle', [
    ({'rate': 0.0}, '--rate = 0.0'), ({'rate': float('nan')}, '--rate = nan'),
    ({'start_offset_s': -1.0}, '--start-offset = -1.0 s is out of range: allowed 0..1 s'),
    ({'start_offset_s': 1.5}, 'allowed 0..1 s'), ({'duration_s': 0.0}, '--duration = 0.0')])
def test_schedule_rejects_bad_options(kwargs, needle):
    with pytest.raises(PlayError, match=needle.replace('.', r'\.').replace('?', r'\?')):
        make_schedule(small_cycle(), **kwargs)


def test_options_parse_and_reject():
    opts = parse_options(['c.csv', '--rate', '3', '--topics', 'gear,throttle', '--loop',
                          '--at', '0'])
    assert opts == PlayOptions(path='c.csv', rate=3.0, loop=True, topics=('throttle', 'gear'),
                               at_s=0.0)
    for argv, needle in ((['c.csv', '--topics', 'throttle,steer'], 'allowed a comma-separated'),
                         (['c.csv', '--at', '-1'], '--at = -1.0 s'),
                         (['c.csv', '--rate', 'fast'], 'invalid float value'),
                         ([], 'required: BAG_OR_CSV')):
        with pytest.raises(PlayError, match=needle):
            parse_options(argv)


def test_main_bad_file_is_one_line_and_exit_2(tmp_path, capsys):
    bad = tmp_path / 'bad.csv'
    bad.write_text('time_s,throttle,brake,gear,road_grade\n0,0.5,0,1,0\n1,1.5,0,1,0\n')
    for argv in (['play', str(tmp_path / 'missing.csv')], ['play', str(bad)],
                 ['play', str(tmp_path)], ['play', str(bad), '--rate', '-2']):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith('play: ') and err.count('\n') == 1, err
    assert main(['play', str(bad)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and 'throttle' in err and '1.5' in err, err


# -- in-process, on a clock the test drives --------------------------------------------------
class Heard:
    """Values received per topic, each with the /clock the test had published at the time."""

    def __init__(self):
        self.clock_ns = 0
        self.values = {name: [] for name in PEDAL_TOPICS}

    def callback(self, name):
        def record(msg):
            self.values[name].append((msg.data, self.clock_ns))
        return record


def start_play(ros, cycle, namespace='', **options):
    heard = Heard()
    ns = '/' + namespace if namespace else ''
    for name in PEDAL_TOPICS:
        ros.node.create_subscription(Int8 if name == 'gear' else Float64, f'{ns}/{name}',
                                     heard.callback(name), 1000)
    node = PlayNode(cycle, PlayOptions(path='cycle', **options), context=ros.context,
                    namespace=namespace or None,
                    parameter_overrides=[Parameter('use_sim_time', Parameter.Type.BOOL, True)])
    ros.add_node(node)
    clock_pub = ros.node.create_publisher(ClockMsg, '/clock', 10)
    assert ros.spin_until(lambda: clock_pub.get_subscription_count() > 0 and all(
        pub.get_subscription_count() > 0 for pub in node._pubs.values()), 30.0)
    return node, heard, clock_pub


def step_clock(ros, node, heard, clock_pub, clock_ns):
    heard.clock_ns = clock_ns
    msg = ClockMsg()
    msg.clock.sec, msg.clock.nanosec = divmod(clock_ns, NS_PER_S)
    clock_pub.publish(msg)
    assert ros.spin_until(lambda: node._last_now_ns == clock_ns or node.done.done(), 30.0)


def due_count(sched, anchor_ns, clock_ns):
    return int(np.count_nonzero(anchor_ns + sched.due_ns <= clock_ns))


@pytest.mark.parametrize('rate, start_offset_s', [(1.0, 0.0), (2.5, 0.2)])
def test_each_sample_once_when_its_time_is_reached(ros, rate, start_offset_s):
    cycle = small_cycle()
    node, heard, clock_pub = start_play(ros, cycle, rate=rate, start_offset_s=start_offset_s)
    sched = make_schedule(cycle, rate=rate, start_offset_s=start_offset_s)
    anchor_ns = 7 * NS_PER_S + 3_000_000          # playback starts at the first /clock
    for clock_ns in range(anchor_ns, anchor_ns + 1_200_000_000, 10_000_000):
        step_clock(ros, node, heard, clock_pub, clock_ns)
        due = due_count(sched, anchor_ns, clock_ns)
        assert ros.spin_until(lambda: all(len(v) >= due for v in heard.values.values()), 10.0)
        assert all(len(v) == due for v in heard.values.values()), (clock_ns, due)
        if node.done.done():
            break
    assert node.done.done() and node.published == len(sched)
    for name in PEDAL_TOPICS:
        expected = getattr(cycle, name)[sched.indices]
        got = np.array([value for value, _ in heard.values[name]])
        assert np.array_equal(got, expected), name
        # heard on the first clock step at or after the due time, never before
        clocks = np.array([c for _, c in heard.values[name]])
        assert np.all(clocks >= anchor_ns + sched.due_ns)
        assert np.all(clocks < anchor_ns + sched.due_ns + 10_000_000)


def test_topic_subset_namespace_loop_and_at(ros):
    cycle = small_cycle()
    node, heard, clock_pub = start_play(ros, cycle, namespace='car1', topics=('gear', 'brake'),
                                        loop=True, at_s=2.0)
    assert sorted(node._pubs) == ['brake', 'gear']
    assert {pub.topic_name for pub in node._pubs.values()} == {'/car1/gear', '/car1/brake'}
    sched = make_schedule(cycle)
    anchor_ns = 2 * NS_PER_S
    # starting at 2.4 s: the samples due by 2.4 s (since --at 2) come at once, then on time
    for clock_ns in range(2_400_000_000, 2_400_000_000 + 2 * sched.loop_period_ns, 20_000_000):
        step_clock(ros, node, heard, clock_pub, clock_ns)
        passes, within = divmod(clock_ns - anchor_ns, sched.loop_period_ns)
        due = passes * len(sched) + due_count(sched, 0, within)
        assert ros.spin_until(lambda: len(heard.values['gear']) >= due, 10.0)
        assert len(heard.values['gear']) == len(heard.values['brake']) == due
    assert heard.values['throttle'] == [] and heard.values['road_grade'] == []
    assert not node.done.done() and node.passes >= 2
    gears = [int(v) for v, _ in heard.values['gear']]
    assert gears[:2 * len(sched)] == cycle.gear.tolist() * 2


# -- the installed executable ----------------------------------------------------------------
def test_installed_play_exits_0_at_the_end(ros, launch_exe, tmp_path):
    path = tmp_path / 'cycle.csv'
    write_pedal_csv(str(path), small_cycle())
    gear = ros.record(Int8, '/gear', 100)
    proc = launch_exe('play', args=[str(path), '--rate', '4', '--topics', 'gear',
                                    '--wait-for-subscribers'])
    assert proc.wait(60.0) == 0, proc.output()
    assert 'end of the cycle: 8 samples published' in proc.output()
    assert ros.spin_until(lambda: len(gear.messages) == len(TIMES_S), 10.0)
    assert [m.data for m in gear.messages] == small_cycle().gear.tolist()


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_installed_play_looping_stops_cleanly_on_signal(ros, launch_exe, tmp_path, sig):
    bag = tmp_path / 'pedals'
    write_pedal_bag(bag, small_cycle())
    throttle = ros.record(Float64, '/throttle', 100)
    proc = launch_exe('play', args=[str(bag), '--loop', '--rate', '5'])
    assert ros.spin_until(lambda: len(throttle.messages) > 2 * len(TIMES_S)
                          or not proc.running(), 60.0), proc.output()
    assert proc.running(), proc.output()
    assert proc.interrupt(sig) == 0, proc.output()
    assert 'Traceback' not in proc.output()


def test_installed_play_bad_file_exit_2(launch_exe, tmp_path):
    (tmp_path / 'notabag').mkdir()
    (tmp_path / 'notabag' / 'x.txt').write_text('hello')
    proc = launch_exe('play', args=[str(tmp_path / 'notabag')])
    assert proc.wait(60.0) == 2
    lines = proc.output().strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('play: ') and 'notabag' in lines[0], lines
