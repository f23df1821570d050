"""Faults around the installed ``sim`` (issue 14 item 5): its clock and its input publishers.

* **/clock** (``use_sim_time: true``, the probe publishes /clock): it runs, stops (a throttled
  warning and ``clock_stopped`` on /diagnostics), resumes (an info line), jumps back (the tick
  grid is re-anchored at the first reading after the jump, an info line) and far forward (the
  backlog is dropped, a warning). Every
  output stamp is the one the documented tick grid gives, and every state equals the physics
  core run offline one tick per output: no physics step is skipped or doubled by any fault.
* **an input publisher dies** (a child process publishing the throttle is SIGKILLed): the sim
  goes on ticking, says once that the throttle timed out (``input_timeout_s``) and coasts.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Log
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64

from conftest import config_path, START_TIMEOUT_S
from test_node_sim_fuzz import close, merged_flat, sim_report_values, stamp_ns
from vehicle_longdyn.io.config import config_from_flat
from vehicle_longdyn.physics.model import Simulator

SEDAN = config_path('sedan.yaml')
MS = 1_000_000


def log_lines(rosout, level=None, since=0):
    return [m.msg for m in rosout.messages[since:] if m.name.endswith('sim')
            and (level is None or m.level == level)]


def test_clock_stop_resume_and_jumps_skip_no_physics_step(ros, launch_exe, params_file):
    params = params_file({'use_sim_time': True, 'input_timeout_s': 0.0, 'initial.speed': 20.0,
                          'initial.gear': 0})
    sim = launch_exe('sim', params_files=[SEDAN, params])
    odom = ros.record(Odometry, '/odom', 1000)
    diag = ros.record(DiagnosticArray, '/diagnostics', 100)
    rosout = ros.record(Log, '/rosout', 1000)
    clock = ros.publisher(ClockMsg, '/clock')
    assert ros.spin_until(lambda: clock.get_subscription_count() > 0 or not sim.running(),
                          START_TIMEOUT_S), sim.output()
    assert ros.spin_until(lambda: 'warm-up' in sim.output(), START_TIMEOUT_S), sim.output()
    expected = []

    def publish(t_ms, new_ticks):
        """Publish clock time t_ms (again every 50 ms: /clock is best effort) until the sim
        has published ``new_ticks`` more ticks; with 0, publish it a few times."""
        msg = ClockMsg()
        msg.clock.sec, msg.clock.nanosec = divmod(t_ms * MS, 1_000_000_000)
        target = len(odom.messages) + new_ticks
        deadline = time.monotonic() + 60.0
        for _ in range(3 if new_ticks == 0 else 1200):
            clock.publish(msg)
            if ros.spin_until(lambda: len(odom.messages) >= target and new_ticks, 0.05):
                break
            assert time.monotonic() < deadline, (t_ms, sim.output())
        assert len(odom.messages) == target, (t_ms, len(odom.messages), target)

    def run(first_ms, last_ms):
        for t in range(first_ms, last_ms + 1, 10):
            publish(t, 1)
            expected.append(t)

    publish(1000, 1)                    # the first reading anchors: tick 0, the initial state
    expected.append(1000)
    run(1010, 1200)
    # Stopped: no /clock for a while. A warning (throttled) and /diagnostics say so.
    stop_at = len(rosout.messages)
    t_stop = time.monotonic()
    assert ros.spin_until(lambda: any('the clock is stopped' in t for t in log_lines(
        rosout, Log.WARN, stop_at)), 60.0), sim.output()
    assert ros.spin_until(lambda: (sim_report_values(diag) or {}).get('clock_stopped')
                          == 'true', 30.0)
    stopped_report = sim_report_values(diag)
    assert float(stopped_report['clock_stopped_s']) > 0.0
    assert 'the clock is stopped' in stopped_report['warnings']
    ros.spin_for(1.5)
    stopped_for_s = time.monotonic() - t_stop
    n_warnings = sum('the clock is stopped' in t for t in log_lines(rosout, Log.WARN, stop_at))
    assert 1 <= n_warnings <= 1 + int(stopped_for_s / 10.0), n_warnings   # throttled
    resume_at = len(rosout.messages)
    run(1210, 1300)
    assert ros.spin_until(lambda: any('the clock runs again after' in t for t in log_lines(
        rosout, Log.INFO, resume_at)), 30.0), sim.output()
    # Back (a bag looping): re-anchored, no tick for the jump itself.
    back_at = len(rosout.messages)
    # The first readings after the jump re-anchor the grid (the sim's timer on the node
    # clock fires on one of them), so ticks go on from the next reading.
    publish(500, 0)
    publish(510, 0)
    assert ros.spin_until(lambda: any('the clock jumped back' in t for t in log_lines(
        rosout, Log.INFO, back_at)), 30.0), sim.output()
    run(520, 600)
    # Far forward: the backlog is dropped with a warning, one tick at the new time.
    ahead_at = len(rosout.messages)
    publish(60000, 1)
    expected.append(60000)
    run(60010, 60100)
    assert ros.spin_until(lambda: any('behind its clock' in t for t in log_lines(
        rosout, Log.WARN, ahead_at)), 30.0), sim.output()
    ros.spin_for(0.3)
    assert sim.running()
    assert sim.interrupt() == 0 and 'Traceback' not in sim.output()

    assert [stamp_ns(m) // MS for m in odom.messages] == expected
    cfg = config_from_flat(merged_flat(SEDAN, params))
    twin = Simulator(cfg, physics_rate_hz=cfg.simulation.physics_rate_hz)
    steps = round(cfg.simulation.physics_rate_hz / 100.0)
    for k, msg in enumerate(odom.messages):
        if k:
            twin.advance(steps, 0.0, 0.0, 0, 0.0)
        assert close(msg.twist.twist.linear.x, twin.state.speed_m_per_s), k
        assert close(msg.pose.pose.position.x, twin.state.distance_m), k


PUBLISHER = """
import sys, time
import rclpy
from std_msgs.msg import Float64, Int8
rclpy.init()
node = rclpy.create_node('pedal_driver')
throttle = node.create_publisher(Float64, '/throttle', 10)
gear = node.create_publisher(Int8, '/gear', 10)
print('publishing', flush=True)
while True:
    throttle.publish(Float64(data=0.6))
    gear.publish(Int8(data=2))
    time.sleep(0.02)
"""


def test_input_publisher_killed_mid_run_times_out_once_and_coasts(ros, launch_exe, params_file,
                                                                  tmp_path):
    params = params_file({'input_timeout_s': 0.5, 'initial.speed': 8.0, 'initial.gear': 2})
    sim = launch_exe('sim', params_files=[SEDAN, params])
    force = ros.record(Float64, '/tractive_force', 1000)
    odom = ros.record(Odometry, '/odom', 1000)
    diag = ros.record(DiagnosticArray, '/diagnostics', 100)
    rosout = ros.record(Log, '/rosout', 1000)
    assert ros.spin_until(lambda: len(odom.messages) > 5 or not sim.running(),
                          START_TIMEOUT_S), sim.output()
    with open(tmp_path / 'driver.log', 'w') as log:
        driver = subprocess.Popen([sys.executable, '-c', PUBLISHER], stdout=log,
                                  stderr=subprocess.STDOUT, env=dict(os.environ))
    try:
        assert ros.spin_until(lambda: force.last is not None and force.last.data > 500.0,
                              START_TIMEOUT_S), 'the driver never reached the sim'
        killed_at = len(rosout.messages)
        driver.send_signal(signal.SIGKILL)
        driver.wait(30)
    finally:
        if driver.poll() is None:
            driver.kill()
            driver.wait()
    assert ros.spin_until(lambda: any('no throttle input for 0.5 s' in t for t in log_lines(
        rosout, Log.WARN, killed_at)), 60.0), sim.output()
    n = len(odom.messages)
    assert ros.spin_until(lambda: len(odom.messages) >= n + 100, 60.0), 'the sim stopped'
    assert force.last.data <= 0.0, 'coasting in gear: no drive force after the timeout'
    assert ros.spin_until(lambda: (sim_report_values(diag) or {}).get('input_timeouts') == '1',
                          30.0), sim_report_values(diag)
    warnings = [t for t in log_lines(rosout, Log.WARN, killed_at) if 'no throttle input' in t]
    assert len(warnings) == 1, warnings
    assert all(math.isfinite(m.twist.twist.linear.x) for m in odom.messages)
    assert sim.interrupt() == 0 and 'Traceback' not in sim.output()
