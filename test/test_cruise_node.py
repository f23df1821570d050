"""The ``cruise`` node drives the installed sim: a speed step, a grade step, no command.

Both nodes run as a user starts them (the installed executables): the sim owns time
(``publish_clock`` at a real-time factor), the cruise node follows it with ``use_sim_time``
and learns the vehicle from the sim's parameter services (it is given no vehicle config).
An rclpy test node plays the planner: it publishes ``cmd_speed`` every 0.1 s of sim time and
the sim's ``road_grade``, and records the true speed (``/sim/ground_truth/speed``, timed by
the last ``/clock`` received: within a few ticks). The sim has actuator lag on
(:data:`ACTUATORS`: 50 ms dead time and a 0.2 s lag on the engine torque, 50 ms and 0.1 s on
the brakes, a brake torque rate limit) and a noisy speed sensor (:data:`SENSORS`: 0.05 m/s
white noise, 0.01 m/s resolution, 20 ms latency), which is what the cruise node sees.

Oracles: the goals of the issue (settling within +-0.2 m/s in at most 15 s of sim time,
overshoot under 0.5 m/s, the speed held through a 5 % grade step), and for the stop a hand
calculation (the ramp at ``stop_decel_m_per_s2`` from the speed at the timeout).
"""

from __future__ import annotations

import os
import re

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64, Int8

from conftest import config_path, REPO, START_TIMEOUT_S

TARGET_M_PER_S = 20.0
BAND_M_PER_S = 0.2
STEP_AT_S = 1.0              # cmd_speed 0 before, 20 after
GRADE_AT_S = 21.0            # road_grade 0 -> 0.05
END_S = 36.0
REAL_TIME_FACTOR = 1.0     # the cruise node answers within its control period under load
COMMAND_PERIOD_S = 0.1
# What a controller is tuned against (issue 11): actuator lag on in the sim.
ACTUATORS = {'engine.torque_dead_time': 0.05, 'engine.torque_time_constant': 0.2,
             'brakes.dead_time': 0.05, 'brakes.time_constant': 0.1,
             'brakes.torque_rate_limit': 20000.0}
# ... and a noisy, quantised, late speed sensor: what the cruise node feeds back.
SENSORS = {'sensors.speed.noise_std': 0.05, 'sensors.speed.resolution': 0.01,
           'sensors.speed.latency_s': 0.02, 'sensors.seed': 11}


class Planner:
    """The test's planner: commands on sim time, the true speed recorded with its stamp."""

    def __init__(self, ros, namespace=''):
        self.ros = ros
        self.ns = namespace
        self.clock = ros.record(ClockMsg, '/clock', 10)
        self.truth = []
        ros.node.create_subscription(Float64, f'{namespace}/sim/ground_truth/speed',
                                     lambda m: self.truth.append((self.now_s(), m.data)), 1000)
        self.throttle = ros.record(Float64, f'{namespace}/throttle', 1000)
        self.gear = ros.record(Int8, f'{namespace}/current_gear', 1000)
        self.cmd = ros.publisher(Float64, f'{namespace}/cmd_speed', 10)
        self.grade = ros.publisher(Float64, f'{namespace}/road_grade', 10)
        self._last_cmd_s = -1.0

    def now_s(self):
        last = self.clock.last
        return None if last is None else last.clock.sec + last.clock.nanosec * 1e-9

    def samples(self):
        """(time, true speed) of every recorded tick, in order."""
        return [(t, v) for t, v in self.truth if t is not None]

    def drive(self, until_s, command, grade=None, timeout_s=240.0, stop_commands_at_s=None):
        """Spin until sim time ``until_s``, publishing ``command(t)`` every 0.1 s of sim time."""
        def step():
            t = self.now_s()
            if t is None:
                return False
            if t - self._last_cmd_s >= COMMAND_PERIOD_S and (
                    stop_commands_at_s is None or t < stop_commands_at_s):
                self.cmd.publish(Float64(data=command(t)))
                if grade is not None:
                    self.grade.publish(Float64(data=grade(t)))
                self._last_cmd_s = t
            return t >= until_s
        assert self.ros.spin_until(step, timeout_s), f'sim time stuck at {self.now_s()}'


def start_pair(launch_exe, params_file, ros, overrides=(), cruise_args=()):
    sim_params = params_file({'publish_clock': True, 'real_time_factor': REAL_TIME_FACTOR,
                              **ACTUATORS, **SENSORS, **dict(overrides)})
    sim = launch_exe('sim', params_files=[config_path('sedan.yaml'), sim_params])
    # the sim's first start after a fresh build compiles the kernel (up to START_TIMEOUT_S)
    cruise = launch_exe('cruise', ros_args=['-p', 'use_sim_time:=true', '-p',
                                            f'sim_timeout_s:={START_TIMEOUT_S:.1f}',
                                            *cruise_args])
    planner = Planner(ros)
    # first the sim (a first start compiles the kernel), then the cruise node's first command
    for ready in (lambda: planner.clock.messages, lambda: planner.throttle.messages):
        assert ros.spin_until(lambda: ready() or not sim.running() or not cruise.running(),
                              START_TIMEOUT_S), sim.output() + cruise.output()
    assert sim.running() and cruise.running(), sim.output() + cruise.output()
    return sim, cruise, planner


def step_figures(samples, step_at_s, end_s, target=TARGET_M_PER_S, band=BAND_M_PER_S):
    """(settling time after the step, overshoot) of the samples in [step_at_s, end_s)."""
    window = [(t, v) for t, v in samples if step_at_s <= t < end_s]
    outside = [t for t, v in window if abs(v - target) > band]
    settle = (outside[-1] - step_at_s) if outside else 0.0
    overshoot = max(v for _, v in window) - target
    return settle, overshoot


def test_speed_step_settles_and_holds_through_a_grade_step(ros, launch_exe, params_file):
    sim, cruise, planner = start_pair(launch_exe, params_file, ros)
    t0 = planner.now_s()          # sim time when both nodes run; the script starts here
    step_at, grade_at, end = t0 + STEP_AT_S, t0 + GRADE_AT_S, t0 + END_S
    planner.drive(end, lambda t: TARGET_M_PER_S if t >= step_at else 0.0,
                  grade=lambda t: 0.05 if t >= grade_at else 0.0)
    samples = planner.samples()
    assert max(v for t, v in samples if t0 <= t < step_at) < 0.05, 'held at rest before the step'
    settle, overshoot = step_figures(samples, step_at, grade_at)
    grade = [(t, v) for t, v in samples if grade_at <= t < end]
    dip = TARGET_M_PER_S - min(v for _, v in grade)
    recovered = [t for t, v in grade if abs(v - TARGET_M_PER_S) > BAND_M_PER_S]
    back_s = (recovered[-1] - grade_at) if recovered else 0.0
    final = [v for t, v in grade if t >= end - 5.0]
    gears = sorted({m.data for m in planner.gear.messages})
    print(f'cruise 0 -> {TARGET_M_PER_S:g} m/s: settled within +-{BAND_M_PER_S:g} m/s after '
          f'{settle:.2f} s (goal <= 15 s), overshoot {overshoot:.3f} m/s (goal < 0.5); '
          f'5 % grade step: largest dip {dip:.3f} m/s, back within the band after '
          f'{back_s:.2f} s, last 5 s within {max(abs(v - TARGET_M_PER_S) for v in final):.3f} '
          f'm/s; gears {gears}')
    assert sim.running() and cruise.running(), sim.output() + cruise.output()
    assert max(gears) >= 3, 'the step goes through the gear shifts'
    assert settle <= 15.0
    assert overshoot < 0.5
    assert dip <= BAND_M_PER_S, 'the grade step is held within the band'
    assert all(abs(v - TARGET_M_PER_S) <= BAND_M_PER_S for v in final)
    assert 'vehicle of /sim' in cruise.output(), cruise.output()


def diagnostics_of(messages, name):
    return [(status, {kv.key: kv.value for kv in status.values})
            for m in messages for status in m.status if status.name == name]


def test_no_command_brakes_to_a_stop_and_says_so(ros, launch_exe, params_file):
    """cmd_timeout_s without a command: throttle released, the ramp down at stop_decel."""
    sim, cruise, planner = start_pair(launch_exe, params_file, ros)
    diag = ros.record(DiagnosticArray, '/diagnostics', 100)
    brake = ros.record(Float64, '/brake', 1000)
    t0 = planner.now_s()
    last_cmd = t0 + 8.0
    planner.drive(last_cmd + 9.0, lambda t: 10.0,
                  stop_commands_at_s=last_cmd)
    samples = planner.samples()
    v_last = [v for t, v in samples if t <= last_cmd][-1]
    timeout_at = planner._last_cmd_s + 1.0          # cmd_timeout_s (default 1 s)
    # hand calculation: the target falls from the speed at the timeout at 2 m/s^2
    # (stop_decel_m_per_s2), so the vehicle is at rest v / 2 s later (plus the lead of the
    # ramp, 1 m/s at 2 m/s^2, and a control period or two)
    stop_by = timeout_at + v_last / 2.0 + 0.5 + 0.5
    during = [(t, v) for t, v in samples if timeout_at + 1.0 <= t <= timeout_at + 3.0]
    decel = (during[0][1] - during[-1][1]) / (during[-1][0] - during[0][0])
    at_rest = [t for t, v in samples if t > timeout_at and v < 0.05]
    print(f'no command: {v_last:.2f} m/s at the last command, decelerating at {decel:.2f} '
          f'm/s^2 (stop_decel 2), at rest {at_rest[0] - timeout_at:.2f} s after the timeout '
          f'(hand calculation {v_last / 2.0:.2f} s + lead)')
    assert 9.5 < v_last < 10.5, 'tracking 10 m/s before the commands stop'
    assert abs(decel - 2.0) < 0.3
    assert at_rest and at_rest[0] <= stop_by
    assert brake.last.data > 0.0, 'held with the brake at rest'
    assert planner.throttle.last.data == 0.0
    reports = diagnostics_of(diag.messages, '/cruise')
    assert reports, 'the cruise node reports on /diagnostics'
    status, values = reports[-1]
    assert status.level == DiagnosticStatus.WARN, status.message
    assert 'no cmd_speed for 1 s: braking to a stop' in status.message
    assert values['cmd_timeouts'] == '1' and values['commanded'] == 'false'
    assert set(values) == documented_cruise_keys()
    assert values['sim_node'] == '/sim' and values['vehicle_known'] == 'true'


def documented_cruise_keys():
    text = open(os.path.join(REPO, 'docs/interfaces.md')).read()
    section = text[text.index('### Cruise diagnostics'):]
    section = section[:section.index('\n## ')]
    return set(re.findall(r'^\| `(\w+)` \|', section, re.M))
