"""``play`` into a running ``sim``: the installed executables, as a user starts them.

The sim owns time (``publish_clock: true``) and ``play`` follows it (``use_sim_time``), so the
speed trace the sim publishes must be the offline :func:`~vehicle_longdyn.physics.model.simulate`
of the same pedal bag, up to *when* each input lands.

Tolerance
---------
Every sample of the test cycle is due on the sim's tick grid (10 Hz samples, 100 Hz ticks).
``play`` publishes a sample on the ``/clock`` message that reaches its time, and the sim holds
the newest input of each topic for its next tick - the same zero-order hold as ``simulate``. So
the only difference is a delay ``d`` of whole ticks when the ``/clock`` -> play -> sim round trip
takes longer than one paced tick (1 / (rate_hz * real_time_factor) of wall time). The test runs
at real time (10 ms per tick), as a user plays a bag. A delay of
the inputs delays the response: ``v_sim(t) = v_off(t - d)`` (a time-invariant system started from
rest in an idle lead), hence

    |v_sim(t) - v_off(t)| <= max|a| * (d + h)                                            (T1)

with ``h`` one physics step (1 ms): offline, a sample takes effect at the first physics step at
or after its time, and a time read back from a bag (ns -> s) may sit a hair either side of the
step grid. The test allows ``d`` = :data:`DELAY_TICKS` publish periods and checks (T1) at every
published tick; it prints the share of ticks that agree within ``max|a| * h`` (the inputs landed
on their own tick: a tick late would be ten times that), a latency figure that a loaded machine
moves and so is not asserted.

Start-up: the sim starts ticking before discovery has matched play's publishers and the probe's
subscription, so it starts slow (:data:`START_RTF`) and is sped up (the run-time parameter
``real_time_factor``) once play has started and the probe hears ``/odom``; play must have started
within the cycle's idle lead, where the sim's default inputs equal the cycle's.
"""

from __future__ import annotations

import re

import numpy as np
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters

from conftest import START_TIMEOUT_S, config_path
from vehicle_longdyn.demo import shipped_pedal_bag
from vehicle_longdyn.io.bags import write_pedal_bag
from vehicle_longdyn.io.csvio import read_result_csv
from vehicle_longdyn.io.config import load_config, load_settings
from vehicle_longdyn.io.node_settings import SIM_SETTINGS
from vehicle_longdyn.physics.model import simulate
from vehicle_longdyn.physics.records import PedalCycle

SEDAN = config_path('sedan.yaml')
RATE_HZ = 100.0              # sedan.yaml rate_hz: the sim's publish (and /clock) period 10 ms
PHYSICS_RATE_HZ = 1000.0     # sedan.yaml physics_rate_hz
START_RTF = 0.5             # until everything is matched
REAL_TIME_FACTOR = 1.0         # real time, as a user plays a bag: a paced tick is 10 ms of wall
IDLE_LEAD_S = 3.0            # the synthetic cycle's; WLTC idles for 11 s
WLTC_S = 30.0
DELAY_TICKS = 3              # allowed input delay d in (T1), in publish periods
ROUND_OFF_M_PER_S = 1e-9
NS_PER_S = 1_000_000_000
DEPTH = 10000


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


def play_into_sim(ros, launch_exe, params_file, bag, end_s, play_args=()):
    """Run play (sim time) into sim (owning /clock) to ``end_s``: (tick indices, speeds)."""
    odom = ros.record(Odometry, '/odom', DEPTH)
    # play first: on use_sim_time it waits for /clock (and, here, for the sim's subscriptions);
    # --at 0 puts the cycle in the sim's time frame, which starts at 0.
    play = launch_exe('play', args=[str(bag), '--at', '0', '--wait-for-subscribers',
                                    *play_args],
                      ros_args=['-p', 'use_sim_time:=true'])
    overrides = params_file({'publish_clock': True, 'real_time_factor': START_RTF})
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
        lambda: (odom.messages and stamp_ns(odom.last) >= end_ns) or not sim.running(),
        START_TIMEOUT_S + end_s / REAL_TIME_FACTOR * 4)
    assert done and sim.running(), 'sim did not reach the end:\n' + sim.output()
    assert play.wait(30.0) == 0, 'play did not exit 0 at the end:\n' + play.output()
    assert 'end of the cycle' in play.output()

    ticks = np.array([stamp_ns(m) for m in odom.messages])
    speed = np.array([m.twist.twist.linear.x for m in odom.messages])
    index = np.rint(ticks / (NS_PER_S / RATE_HZ)).astype(int)
    keep = index <= int(round(end_s * RATE_HZ))
    index, speed = index[keep], speed[keep]
    assert np.all(np.diff(index) == 1), 'ticks missing or repeated on /odom'
    # Coverage: the whole driven part (the sim may start before the probe hears it).
    assert index[0] / RATE_HZ < IDLE_LEAD_S and index[-1] == int(round(end_s * RATE_HZ))
    return index, speed


def check_t1(index, speed, offline_speed, offline_accel, label):
    """(T1) at every tick, and most ticks to round-off."""
    expected = offline_speed[index]
    error = np.abs(speed - expected)
    max_accel = float(np.max(np.abs(offline_accel[:index[-1] + 1])))
    step_s = 1.0 / PHYSICS_RATE_HZ
    on_time = max_accel * step_s + ROUND_OFF_M_PER_S
    bound = max_accel * (DELAY_TICKS / RATE_HZ + step_s) + ROUND_OFF_M_PER_S     # (T1)
    worst = int(np.argmax(error))
    print(f'{label}: play->sim vs offline: max |dv| = {error.max():.3g} m/s at t = '
          f'{index[worst] / RATE_HZ:.2f} s, bound (T1) {bound:.3g} m/s '
          f'(max|a| = {max_accel:.2f} m/s^2, d = {DELAY_TICKS} ticks); '
          f'{np.mean(error <= on_time):.1%} of ticks within max|a| h = {on_time:.2g} m/s')
    assert np.max(expected) > 8.0, 'the test cycle must actually drive'
    # How many inputs landed on their own tick is printed, not asserted: it is a latency
    # figure (42 % at 2x and 38 % at 1x on loaded 2-core machines, above 50 % on a quiet
    # one); bit-identity whatever the delay is what lockstep gives (test_node_sim_lockstep).
    assert error.max() <= bound, (f'max |dv| {error.max():.4g} m/s > {bound:.4g} m/s at '
                                  f't = {index[worst] / RATE_HZ:.2f} s')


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
    index, speed = play_into_sim(ros, launch_exe, params_file, bag, cycle.duration_s)
    check_t1(index, speed, offline.speed_m_per_s, offline.acceleration_m_per_s2, 'synthetic')


def test_play_of_shipped_wltc_bag_reproduces_replay(ros, launch_exe, params_file, tmp_path):
    """The shipped WLTC pedal bag (first WLTC_S s) against the installed ``replay`` tool."""
    bag = shipped_pedal_bag('wltc_class3b')
    out_csv = tmp_path / 'replay.csv'
    replay = launch_exe('replay', args=['--params', SEDAN, '--inputs', bag, '--output',
                                        str(out_csv), '--output-rate', f'{RATE_HZ:g}'])
    assert replay.wait(START_TIMEOUT_S) == 0, replay.output()
    offline = read_result_csv(str(out_csv))
    assert np.allclose(offline.time_s[:10], np.arange(10) / RATE_HZ)
    index, speed = play_into_sim(ros, launch_exe, params_file, bag, WLTC_S,
                                 play_args=['--duration', f'{WLTC_S:g}'])
    check_t1(index, speed, offline.speed_m_per_s, offline.acceleration_m_per_s2, 'WLTC')
