"""``play`` into a running ``sim``: the installed executables, as a user starts them.

The sim owns time (``publish_clock: true``) and ``play`` follows it (``use_sim_time``), so the
sim must run exactly the cycle play reads from the pedal bag, up to *when* each input lands.

How it is checked (nothing here depends on how fast the machine is)
-------------------------------------------------------------------
``play`` publishes a sample on the ``/clock`` message that reaches its time, and the sim holds
the newest input of each topic from its next tick: a sample due at ``t_j`` takes effect at
the earliest in the tick that starts at or after ``t_j`` (what ``simulate`` does offline:
the first physics step at or after its time), and later when the ``/clock`` -> play -> sim
round trip takes longer than a paced tick (10 ms of wall time at real time; on a loaded
2-core machine it took 30 ms and more). So, per topic, the sample the sim held in tick ``n``
is a pointer ``p(n)`` into the cycle that never decreases and never points past the last
sample due by the tick's start. :func:`explain` searches, tick by tick, for pointers that
reproduce what the sim published, with the physics kernel stepping a copy of the state for
each candidate (the tick's 10 physics steps, the node's own function) and comparing speed,
distance, both wheel speeds and the three joint angles to round-off: every tick must be
explained, or the test fails at the first tick that is not. A sample with a wrong value, on
the wrong topic, out of order or taken before its time is not explained; a sample the sim
never held because a later one of its topic had arrived by the same tick (superseded, as the
node's newest-sample rule does) cannot be told from one that was dropped. How late each
sample landed is printed (a latency figure a loaded machine moves), never asserted.

The search's oracle is checked against the offline tools: the same tick-wise stepping with
every sample on its own tick equals :func:`~vehicle_longdyn.physics.model.simulate` (the
synthetic bag) and the installed ``replay`` (the shipped WLTC bag) to ``max|a| h`` (h one
physics step: a time read back from a bag, ns -> s, may sit a hair either side of the step
grid, which moves a sample by one step offline).

Start-up: the sim starts ticking before discovery has matched play's publishers and the probe's
subscriptions, so it starts slow (:data:`START_RTF`) and is sped up (the run-time parameter
``real_time_factor``) once play has started and the probe hears ``/odom``; play must have
started within the cycle's idle lead, where the sim's default inputs equal the cycle's. The
throttle timeout is off (``input_timeout_s: 0``): a stall longer than it would zero the
throttle, a sim feature tested elsewhere (test_node_sim_process), not play's feed.
"""

from __future__ import annotations

import itertools
import re
from typing import Dict, List, Sequence, Tuple

import numpy as np
from nav_msgs.msg import Odometry
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from sensor_msgs.msg import JointState

from conftest import START_TIMEOUT_S, config_path
from vehicle_longdyn.demo import shipped_pedal_bag
from vehicle_longdyn.io.bags import read_pedal_cycle, write_pedal_bag
from vehicle_longdyn.io.csvio import read_result_csv
from vehicle_longdyn.io.config import load_config, load_settings
from vehicle_longdyn.io.node_settings import SIM_SETTINGS
from vehicle_longdyn.nodes import compiled_tick as CT
from vehicle_longdyn.physics import state as ST
from vehicle_longdyn.physics.layout import STATE
from vehicle_longdyn.physics.model import simulate, Simulator
from vehicle_longdyn.physics.records import PedalCycle

SEDAN = config_path('sedan.yaml')
RATE_HZ = 100.0              # sedan.yaml rate_hz: the sim's publish (and /clock) period 10 ms
PHYSICS_RATE_HZ = 1000.0     # sedan.yaml physics_rate_hz
START_RTF = 0.5             # until everything is matched
REAL_TIME_FACTOR = 1.0         # real time, as a user plays a bag: a paced tick is 10 ms of wall
IDLE_LEAD_S = 3.0            # the synthetic cycle's; WLTC idles for 11 s
WLTC_S = 30.0
ROUND_OFF = 1e-9             # the same kernel on the same inputs: equal to round-off
NS_PER_S = 1_000_000_000
TICK_NS = int(NS_PER_S / RATE_HZ)
STEPS_PER_TICK = int(PHYSICS_RATE_HZ / RATE_HZ)
DEPTH = 10000
TOPICS = ('throttle', 'brake', 'gear', 'road_grade')   # the cycle's columns, the sim's inputs
MAX_HYPOTHESES = 2000        # schedules still consistent with the data (a few in practice)


def stamp_ns(msg) -> int:
    return msg.header.stamp.sec * NS_PER_S + msg.header.stamp.nanosec


def drive_cycle() -> PedalCycle:
    """18 s at 10 Hz: idle lead (3 s), launch in 1st, shift to 2nd, part throttle, brake."""
    time_s = np.round(np.arange(0.0, 18.0 + 1e-9, 0.1), 1)
    assert IDLE_LEAD_S == 3.0
    gear = np.where(time_s < 3.0, 0, np.where(time_s < 7.0, 1, 2))
    throttle = np.select([time_s < 3.2, time_s < 7.0, time_s < 7.5, time_s < 12.0],
                         [0.0, 0.6, 0.0, 0.35], 0.0)
    brake = np.where((time_s >= 12.5) & (time_s < 16.0), 0.4, 0.0)
    grade = np.where(time_s >= 9.0, 0.03, 0.0)
    return PedalCycle(time_s=time_s, throttle=throttle, brake=brake, gear=gear,
                      road_grade=grade)


def observed(odom: Sequence[Odometry], joints: Sequence[JointState]) -> Dict[int, np.ndarray]:
    """Per tick index: speed, distance, front/rear wheel speed, the three joint angles."""
    by_tick = {}
    for msg in joints:
        by_tick[int(round(stamp_ns(msg) / TICK_NS))] = [msg.velocity[0], msg.velocity[1],
                                                        *msg.position]
    out = {}
    for msg in odom:
        n = int(round(stamp_ns(msg) / TICK_NS))
        if n in by_tick:
            out[n] = np.array([msg.twist.twist.linear.x, msg.pose.pose.position.x]
                              + list(by_tick[n]))
    return out


def state_values(s: np.ndarray) -> np.ndarray:
    """What :func:`observed` reads, from the kernel state (physics/state.py)."""
    return np.array([s[ST.V], s[ST.X], s[ST.WF], s[ST.WR], s[ST.ANG_F], s[ST.ANG_R],
                     s[ST.ANG_E]])


def play_into_sim(ros, launch_exe, params_file, bag, end_s, play_args=()):
    """Run play (sim time) into sim (owning /clock) to ``end_s``: per tick what the sim said."""
    odom = ros.record(Odometry, '/odom', DEPTH)
    joints = ros.record(JointState, '/joint_states', DEPTH)
    # play first: on use_sim_time it waits for /clock (and, here, for the sim's subscriptions);
    # --at 0 puts the cycle in the sim's time frame, which starts at 0.
    play = launch_exe('play', args=[str(bag), '--at', '0', '--wait-for-subscribers',
                                    *play_args],
                      ros_args=['-p', 'use_sim_time:=true'])
    overrides = params_file({'publish_clock': True, 'real_time_factor': START_RTF,
                             'input_timeout_s': 0.0})
    sim = launch_exe('sim', params_files=[SEDAN, overrides])
    started = re.compile(r'started at clock time ([0-9.]+) s')
    assert ros.spin_until(lambda: (odom.messages and started.search(play.output()))
                          or not sim.running() or not play.running(), START_TIMEOUT_S), \
        'sim or play did not start:\n' + sim.output() + play.output()
    start_s = float(started.search(play.output()).group(1))
    assert start_s < IDLE_LEAD_S, f'play started at {start_s} s, after the idle lead'
    client = ros.node.create_client(SetParameters, '/sim/set_parameters')
    rtf = ParameterMsg(name='real_time_factor', value=ParameterValue(
        type=ParameterType.PARAMETER_DOUBLE, double_value=REAL_TIME_FACTOR))
    assert ros.call(client, SetParameters.Request(parameters=[rtf])).results[0].successful

    end_ns = int(round(end_s * NS_PER_S))
    done = ros.spin_until(
        lambda: (odom.messages and joints.messages and stamp_ns(odom.last) >= end_ns
                 and stamp_ns(joints.last) >= end_ns) or not sim.running(),
        START_TIMEOUT_S + end_s / REAL_TIME_FACTOR * 4)
    assert done and sim.running(), 'sim did not reach the end:\n' + sim.output()
    assert play.wait(30.0) == 0, 'play did not exit 0 at the end:\n' + play.output()
    assert 'end of the cycle' in play.output()

    seen = observed(odom.messages, joints.messages)
    end_tick = int(round(end_s * RATE_HZ))
    index = np.array(sorted(n for n in seen if n <= end_tick))
    assert np.all(np.diff(index) == 1), 'ticks missing or repeated on /odom or /joint_states'
    # Coverage: the whole driven part (the sim may start before the probe hears it).
    assert index[0] / RATE_HZ < IDLE_LEAD_S and index[-1] == end_tick
    return {n: seen[n] for n in index}


class Feed:
    """The cycle as the sim can hold it: per topic the values with the sim's default in
    front (pointer 0: before play's first message), each pointer's due time, and the end
    of the run of equal values it is in (pointers within a run are the same input)."""

    def __init__(self, cycle: PedalCycle, defaults: Dict[str, float]):
        self.due_ns = np.concatenate([[np.iinfo(np.int64).min],
                                      np.rint(np.asarray(cycle.time_s) * NS_PER_S)
                                      .astype(np.int64)])
        self.values = {}
        self.run_end = {}
        for topic in TOPICS:
            values = np.concatenate([[defaults[topic]],
                                     np.asarray(getattr(cycle, topic), dtype=float)])
            self.values[topic] = values
            end = np.empty(len(values), dtype=np.int64)
            end[-1] = len(values) - 1
            for k in range(len(values) - 2, -1, -1):
                end[k] = end[k + 1] if values[k] == values[k + 1] else k
            self.run_end[topic] = end

    def last_due(self, start_ns: int) -> int:
        """The last pointer due by ``start_ns`` (a tick that starts then may hold it)."""
        return int(np.searchsorted(self.due_ns, start_ns, side='right')) - 1

    def choices(self, topic: str, pointer: int, last: int) -> List[int]:
        """The pointers a tick may hold after ``pointer``: its own run or a later one due."""
        end = self.run_end[topic]
        out = [min(int(end[pointer]), last)]
        k = int(end[pointer]) + 1
        while k <= last:
            out.append(min(int(end[k]), last))
            k = int(end[k]) + 1
        return out


def accounting_slots() -> np.ndarray:
    """The state slots that only book energy and fuel (written by the step, never read by
    the dynamics): two schedules that differ only there have the same future outputs."""
    return np.array([i for i, name in enumerate(STATE.names)
                     if name.startswith(('energy.', 'fuel.'))], dtype=np.int64)


def explain(config, feed: Feed, seen: Dict[int, np.ndarray], n_ticks: int,
            on_time: bool = False) -> Tuple[List[Tuple[int, ...]], np.ndarray]:
    """Tick by tick, the pointers (one per topic) that reproduce ``seen`` (every schedule
    still consistent is kept; see the module docstring). Returns, of the consistent
    schedules, the one whose samples landed earliest (the largest sum of pointers over the
    ticks), as its pointers per tick 1..n_ticks, and the values it gives at ticks 0..n.

    Two schedules in the same state (but for the booked energy and fuel) holding the same
    pointers have the same future: only the earlier one is kept. ``on_time``: every sample
    on its own tick, nothing compared (the oracle of the offline check).
    """
    sim = Simulator(config, physics_rate_hz=PHYSICS_RATE_HZ)
    p, tab, s0 = sim.kernel_arrays
    dynamic = np.setdiff1d(np.arange(len(s0)), accounting_slots())
    frame = CT.OutputFrame([])          # the node's tick: the physics steps of one tick
    work = s0.copy()                    # one array stepped (the frame binds it once)
    start = (s0.copy(), (0,) * len(TOPICS), 0, (), (state_values(s0),))
    hypotheses = {(s0[dynamic].tobytes(), start[1]): start}
    for n in range(1, n_ticks + 1):
        last = feed.last_due((n - 1) * TICK_NS)
        target = seen.get(n)
        grown = {}
        closest = (np.inf, None)
        for s, pointers, score, path, values in hypotheses.values():
            options = [feed.choices(t, k, last) for t, k in zip(TOPICS, pointers)]
            if on_time:
                options = [[o[-1]] for o in options]
            for choice in itertools.product(*options):
                work[:] = s
                frame.inputs[:] = (*(feed.values[t][k] for t, k in zip(TOPICS, choice)),
                                   STEPS_PER_TICK)
                frame.tick(p, tab, work, sim.dt)
                now = state_values(work)
                if target is not None and not on_time:
                    miss = float(np.max(np.abs(now - target)))
                    if miss > ROUND_OFF:
                        if miss < closest[0]:
                            closest = (miss, choice)
                        continue
                key = (work[dynamic].tobytes(), choice)
                total = score + sum(choice)
                if key not in grown or grown[key][2] < total:
                    grown[key] = (work.copy(), choice, total, path + (choice,),
                                  values + (now,))
        assert grown, (f'tick {n} (t = {n / RATE_HZ:.2f} s): no held inputs explain what the '
                       f'sim published {target} (closest: {closest[0]:.3g} off, pointers '
                       f'{closest[1]}, last due {last})')
        assert len(grown) <= MAX_HYPOTHESES, f'tick {n}: {len(grown)} schedules fit'
        hypotheses = grown
    best = max(hypotheses.values(), key=lambda h: h[2])
    return list(best[3]), np.array(best[4])


def check_feed(cycle: PedalCycle, seen: Dict[int, np.ndarray], offline_speed,
               offline_accel, label: str) -> None:
    """Every tick explained by play's samples in order, none early (:func:`explain`); the
    oracle against the offline tool; the lateness printed."""
    config = load_config(SEDAN)
    defaults = {'throttle': 0.0, 'brake': 0.0, 'gear': float(config.initial.gear),
                'road_grade': 0.0}
    feed = Feed(cycle, defaults)
    n_ticks = max(seen)
    # the oracle: every sample on its own tick is the offline run, to max|a| h
    _, ideal = explain(config, feed, seen, n_ticks, on_time=True)
    max_accel = float(np.max(np.abs(offline_accel[:n_ticks + 1])))
    bound = max_accel / PHYSICS_RATE_HZ + ROUND_OFF
    gap = float(np.max(np.abs(ideal[:, 0] - offline_speed[:n_ticks + 1])))
    assert np.max(ideal[:, 0]) > 8.0, 'the test cycle must actually drive'
    assert gap <= bound, f'the tick-wise oracle is {gap:.3g} m/s off the offline run'

    path, _ = explain(config, feed, seen, n_ticks)
    # how late each sample that changed an input landed, in ticks
    late = []
    for t, topic in enumerate(TOPICS):
        held = np.array([0] + [pointers[t] for pointers in path])
        values = feed.values[topic]
        for k in range(1, len(values)):
            if values[k] == values[k - 1] or feed.due_ns[k] > (n_ticks - 1) * TICK_NS:
                continue
            first = np.flatnonzero(held >= k)
            due_tick = int(np.ceil(feed.due_ns[k] / TICK_NS)) + 1
            late.append(int(first[0]) - due_tick if first.size else n_ticks + 1 - due_tick)
    late = np.array(late)
    assert late.size >= 9 and np.all(late >= 0)
    print(f'{label}: play->sim: all {n_ticks} ticks explained by the samples play published, '
          f'in order, none early (speed, distance, wheel speeds, joint angles to '
          f'{ROUND_OFF:g}); {late.size} input changes: {np.mean(late == 0):.1%} on their own '
          f'tick, {np.mean(late <= 3):.1%} within 3 ticks, latest {late.max()} ticks late '
          f'(median {np.median(late):g}); the on-time oracle vs the offline run: max |dv| '
          f'{gap:.3g} m/s (bound max|a| h = {bound:.3g})')


def stepped(config, feed: Feed, landing_tick: Dict[str, np.ndarray],
            n_ticks: int) -> Dict[int, np.ndarray]:
    """What a sim publishes when each sample lands at ``landing_tick[topic][k]``: the
    kernel stepped tick by tick with the newest landed sample of each topic (a stand-in for
    the sim node, to try :func:`explain` without ROS)."""
    sim = Simulator(config, physics_rate_hz=PHYSICS_RATE_HZ)
    p, tab, s = sim.kernel_arrays
    frame = CT.OutputFrame([])
    out = {}
    for n in range(1, n_ticks + 1):
        held = [int(np.flatnonzero(landing_tick[t] <= n)[-1]) for t in TOPICS]
        frame.inputs[:] = (*(feed.values[t][k] for t, k in zip(TOPICS, held)),
                           STEPS_PER_TICK)
        frame.tick(p, tab, s, sim.dt)
        out[n] = state_values(s)
    return out


def due_ticks(feed: Feed) -> np.ndarray:
    """The first tick each pointer may be held in (its tick starts at or after its time)."""
    ticks = np.ceil(feed.due_ns[1:] / TICK_NS).astype(np.int64) + 1
    return np.concatenate([[0], ticks])


def test_explain_finds_late_inputs_and_refuses_a_wrong_feed():
    """The search itself, without ROS: samples landing 0-15 ticks late (each topic its own
    lags) are explained; a sample with another value, or one taken a tick before its time, is
    not (the first tick it shows on is named)."""
    config = load_config(SEDAN)
    cycle = drive_cycle()
    defaults = {'throttle': 0.0, 'brake': 0.0, 'gear': float(config.initial.gear),
                'road_grade': 0.0}
    feed = Feed(cycle, defaults)
    n_ticks = int(round(cycle.duration_s * RATE_HZ))
    rng = np.random.default_rng(11)
    landing = {t: due_ticks(feed) + np.concatenate([[0], rng.integers(0, 16, len(cycle.time_s))])
               for t in TOPICS}
    seen = stepped(config, feed, landing, n_ticks)
    path, values = explain(config, feed, seen, n_ticks)
    assert len(path) == n_ticks and np.max(values[:, 0]) > 8.0
    assert all(np.array_equal(values[n], seen[n]) for n in seen)

    wrong = Feed(cycle, defaults)                        # the sim got 0.61 instead of 0.6
    changed = np.flatnonzero(np.isclose(np.asarray(cycle.time_s), 5.0))[0] + 1
    wrong.values['throttle'][changed] = 0.61
    with pytest.raises(AssertionError, match='no held inputs explain'):
        explain(config, feed, stepped(config, wrong, landing, n_ticks), n_ticks)

    early = {t: landing[t].copy() for t in TOPICS}       # the brake taken before its time
    k = np.flatnonzero(np.diff(feed.values['brake']) != 0)[0] + 1
    early['brake'][k] = due_ticks(feed)[k] - 1
    with pytest.raises(AssertionError, match='no held inputs explain'):
        explain(config, feed, stepped(config, feed, early, n_ticks), n_ticks)


def test_play_into_sim_reproduces_simulate(ros, launch_exe, params_file, tmp_path):
    """A synthetic bag (launch, shift, part throttle, grade, brake) against simulate()."""
    cycle = drive_cycle()
    bag = tmp_path / 'pedals'
    write_pedal_bag(bag, cycle)
    cfg = load_config(SEDAN)
    assert load_settings(SIM_SETTINGS, SEDAN).rate_hz == RATE_HZ
    assert cfg.simulation.physics_rate_hz == PHYSICS_RATE_HZ
    offline = simulate(cfg, cycle, physics_rate_hz=cfg.simulation.physics_rate_hz,
                       output_rate_hz=RATE_HZ)
    seen = play_into_sim(ros, launch_exe, params_file, bag, cycle.duration_s)
    check_feed(read_pedal_cycle(str(bag)), seen, offline.speed_m_per_s,
               offline.acceleration_m_per_s2, 'synthetic')


def test_play_of_shipped_wltc_bag_reproduces_replay(ros, launch_exe, params_file, tmp_path):
    """The shipped WLTC pedal bag (first WLTC_S s) against the installed ``replay`` tool."""
    bag = shipped_pedal_bag('wltc_class3b')
    out_csv = tmp_path / 'replay.csv'
    replay = launch_exe('replay', args=['--params', SEDAN, '--inputs', bag, '--output',
                                        str(out_csv), '--output-rate', f'{RATE_HZ:g}'])
    assert replay.wait(START_TIMEOUT_S) == 0, replay.output()
    offline = read_result_csv(str(out_csv))
    assert np.allclose(offline.time_s[:10], np.arange(10) / RATE_HZ)
    seen = play_into_sim(ros, launch_exe, params_file, bag, WLTC_S,
                         play_args=['--duration', f'{WLTC_S:g}'])
    check_feed(read_pedal_cycle(bag), seen, offline.speed_m_per_s,
               offline.acceleration_m_per_s2, 'WLTC')
