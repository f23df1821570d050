"""The installed ``sim`` executable, started as a user would, talked to by rclpy test nodes.

Each test has its own ROS_DOMAIN_ID (conftest), starts
``lib/vehicle_longdyn/sim --ros-args --params-file config/sedan.yaml --params-file <overrides>``
and waits in bounded loops. Numbers are compared with the physics core run offline on the
same inputs (the node is a thin adapter, so they agree to round-off).
"""

from __future__ import annotations

import math
import signal
import time

from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Int8
from std_srvs.srv import Trigger

from conftest import config_path, START_TIMEOUT_S
from vehicle_longdyn.io.config import config_from_flat, load_config, read_params_file
from vehicle_longdyn.io.node_settings import SIM_SETTINGS
from vehicle_longdyn.physics.model import Simulator

SEDAN = config_path('sedan.yaml')
DEPTH = 1000                 # test subscriptions keep everything: no drops while asserting
REL_TOL = 1e-9               # same code, same inputs: agreement to round-off


def close(a: float, b: float, rel: float = REL_TOL, abs_: float = 1e-9) -> bool:
    return abs(a - b) <= abs_ + rel * max(abs(a), abs(b))


def stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def merged_config(*files: str):
    """The vehicle config and the sim settings of params files read in order."""
    flat = {}
    for path in files:
        flat.update(read_params_file(path))
    return config_from_flat(flat), SIM_SETTINGS.from_flat(
        {k: v for k, v in flat.items() if k in SIM_SETTINGS.names})


class SimSession:
    """One started sim process and the probe's subscriptions/publishers/clients."""

    def __init__(self, ros, launch_exe, params, depth=DEPTH):
        self.ros = ros
        self.proc = launch_exe('sim', params_files=params)
        node = ros.node
        self.odom = ros.record(Odometry, '/odom', depth)
        self.joints = ros.record(JointState, '/joint_states', depth)
        self.speed = ros.record(Float64, '/speed', depth)
        self.wheel_speed = ros.record(Float64, '/wheel_speed', depth)
        self.force = ros.record(Float64, '/tractive_force', depth)
        self.slip = ros.record(Float64, '/slip', depth)
        self.engine = ros.record(Float64, '/engine_speed', depth)
        self.gear = ros.record(Int8, '/current_gear', depth)
        self.pub = {name: node.create_publisher(Float64, '/' + name, 10)
                    for name in ('throttle', 'brake', 'road_grade')}
        self.pub['gear'] = node.create_publisher(Int8, '/gear', 10)
        self.all = (self.odom, self.joints, self.speed, self.wheel_speed, self.force,
                    self.slip, self.engine, self.gear)

    def wait_streaming(self):
        ok = self.ros.spin_until(
            lambda: all(len(r.messages) >= 3 for r in self.all) or not self.proc.running(),
            START_TIMEOUT_S)
        assert ok and self.proc.running(), 'sim did not stream:\n' + self.proc.output()
        assert self.ros.spin_until(
            lambda: all(p.get_subscription_count() > 0 for p in self.pub.values()), 30.0)

    def send(self, topic, value):
        msg = Int8(data=int(value)) if topic == 'gear' else Float64(data=float(value))
        self.pub[topic].publish(msg)

    def wait_ticks(self, n):
        target = len(self.odom.messages) + n
        assert self.ros.spin_until(lambda: len(self.odom.messages) >= target, 120.0), \
            self.proc.output()

    def set_params(self, **values):
        client = self.ros.node.create_client(SetParameters, '/sim/set_parameters')
        params = []
        for name, value in values.items():
            name = name.replace('__', '.')
            pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(value))
            params.append(ParameterMsg(name=name, value=pv))
        return self.ros.call(client, SetParameters.Request(parameters=params)).results


def offline(cfg, n_ticks, steps_per_tick, inputs_at):
    """Physics core alone: the state after every tick, inputs as the node holds them."""
    sim = Simulator(cfg, physics_rate_hz=cfg.simulation.physics_rate_hz)
    rows = [sim.state]
    for k in range(1, n_ticks + 1):
        sim.advance(steps_per_tick, *inputs_at(k))
        rows.append(sim.state)
    return rows


def match_offset(values, reference, rel=REL_TOL):
    """Return the offset o with values[i] == reference[o + i] for every i, or None."""
    n = len(values)
    for o in range(len(reference) - n + 1):
        if all(close(v, reference[o + i], rel) for i, v in enumerate(values)):
            return o
    return None


def test_throttle_step_matches_offline_physics(ros, launch_exe, params_file):
    """publish_clock gives exact tick indices: stamp = k / rate_hz."""
    overrides = params_file({'publish_clock': True, 'real_time_factor': 2.0,
                             'input_timeout_s': 0.0, 'initial.gear': 1})
    session = SimSession(ros, launch_exe, [SEDAN, overrides])
    session.wait_streaming()
    session.wait_ticks(20)
    session.send('throttle', 0.6)
    session.wait_ticks(250)
    session.proc.interrupt()

    cfg, settings = merged_config(SEDAN, overrides)
    period_ns = round(1e9 / settings.rate_hz)
    steps = round(cfg.simulation.physics_rate_hz / settings.rate_hz)
    odom = {stamp_ns(m) // period_ns: m for m in session.odom.messages}
    assert all(stamp_ns(m) % period_ns == 0 for m in session.odom.messages)
    ticks = sorted(odom)
    assert ticks == list(range(ticks[0], ticks[-1] + 1)), 'odom ticks are not contiguous'
    n = ticks[-1]
    rest = offline(cfg, n, steps, lambda k: (0.0, 0.0, 1, 0.0))
    k_step = next(k for k in ticks
                  if not close(odom[k].twist.twist.linear.x, rest[k].speed_m_per_s)
                  or not close(odom[k].pose.pose.position.x, rest[k].distance_m))
    assert k_step > ticks[0], 'the step must come after the first received tick'
    ref = offline(cfg, n, steps, lambda k: (0.6 if k >= k_step else 0.0, 0.0, 1, 0.0))
    assert ref[n].speed_m_per_s > 2.0, 'the throttle step accelerates the car'
    for k in ticks:
        assert close(odom[k].twist.twist.linear.x, ref[k].speed_m_per_s), k
        assert close(odom[k].pose.pose.position.x, ref[k].distance_m), k
    for m in session.joints.messages:
        k = stamp_ns(m) // period_ns
        assert list(m.name) == ['front_wheel_joint', 'rear_wheel_joint', 'engine_joint']
        assert close(m.velocity[0], ref[k].front_wheel_speed_rad_per_s)
        assert close(m.velocity[1], ref[k].rear_wheel_speed_rad_per_s)
        assert close(m.velocity[2], ref[k].engine_speed_rad_per_s)
        assert close(m.position[0], ref[k].front_wheel_angle_rad)
    # The unstamped scalars: every stream is one contiguous run of the offline trajectory.
    for rec, field in ((session.speed, 'speed_m_per_s'),
                       (session.wheel_speed, 'wheel_speed_rad_per_s'),
                       (session.force, 'tractive_force_n'), (session.slip, 'slip'),
                       (session.engine, 'engine_speed_rad_per_s')):
        values = [m.data for m in rec.messages]
        reference = [getattr(s, field) for s in ref]
        assert match_offset(values, reference) is not None, field
        assert len(set(np.round(values, 6))) > 100, f'{field} must vary after the step'
    assert all(m.data == 1 for m in session.gear.messages)


def test_gear_changes_show_on_current_gear_and_engine_speed(ros, launch_exe, params_file):
    overrides = params_file({'input_timeout_s': 0.0})
    cfg, _ = merged_config(SEDAN, overrides)
    session = SimSession(ros, launch_exe, [SEDAN, overrides])
    session.wait_streaming()
    session.send('gear', 1)
    session.send('throttle', 1.0)
    assert ros.spin_until(lambda: session.engine.last.data > 4500 * math.pi / 30, 60.0)
    first = [(j.velocity[0], j.velocity[2]) for j in session.joints.messages[-5:]]
    session.gear.clear()
    session.send('gear', 2)
    assert ros.spin_until(lambda: any(m.data == 2 for m in session.gear.messages), 30.0)
    session.wait_ticks(30)
    gears = [m.data for m in session.gear.messages]
    assert 0 in gears[:gears.index(2)], 'torque interruption (neutral) during the shift'
    second = [(j.velocity[0], j.velocity[2]) for j in session.joints.messages[-5:]]
    # Clutch engaged: engine speed = n_g n_f wheel speed (3.47), in each gear.
    for (wheel, engine), gear in ((first[-1], 1), (second[-1], 2)):
        assert close(engine / wheel, cfg.overall_ratio(gear), rel=1e-6)
    assert second[-1][1] < first[-1][1], 'the upshift drops the engine speed'


def test_uphill_grade_slows_the_vehicle(ros, launch_exe, params_file):
    """Coasting in neutral: the grade adds g sin(theta) m / m_eq of deceleration (3.34)."""
    overrides = params_file({'initial.speed': 20.0, 'input_timeout_s': 0.0})
    cfg, _ = merged_config(SEDAN, overrides)
    session = SimSession(ros, launch_exe, [SEDAN, overrides])
    session.wait_streaming()

    def decel_over(n_ticks):
        session.wait_ticks(2)
        a = session.odom.messages[-1]
        session.wait_ticks(n_ticks)
        b = session.odom.messages[-1]
        dt = (stamp_ns(b) - stamp_ns(a)) * 1e-9
        return (a.twist.twist.linear.x - b.twist.twist.linear.x) / dt

    mass = cfg.vehicle.mass_kg
    r = cfg.vehicle.wheel_radius_m
    m_eq = mass + (cfg.wheels.front_axle_inertia_kg_m2 + cfg.wheels.rear_axle_inertia_kg_m2
                   + cfg.gearbox.output_inertia_kg_m2 * cfg.gearbox.final_drive ** 2) / r ** 2
    extra = cfg.environment.gravity_m_per_s2 * math.sin(math.atan(0.1)) * mass / m_eq

    def last_decel():
        a, b = session.odom.messages[-2:]
        return (a.twist.twist.linear.x - b.twist.twist.linear.x) \
            / ((stamp_ns(b) - stamp_ns(a)) * 1e-9)

    flat = decel_over(30)
    session.send('road_grade', 0.1)
    # The grade arrives at some tick (message latency); measure from then on.
    assert ros.spin_until(lambda: last_decel() > flat + 0.5 * extra, 60.0)
    uphill = decel_over(30)
    assert uphill > flat
    assert close(uphill - flat, extra, rel=0.05)


def test_reset_restores_the_initial_state(ros, launch_exe, params_file):
    overrides = params_file({'input_timeout_s': 0.0, 'initial.gear': 1})
    session = SimSession(ros, launch_exe, [SEDAN, overrides])
    session.wait_streaming()
    session.send('throttle', 1.0)
    assert ros.spin_until(lambda: session.odom.last.twist.twist.linear.x > 3.0, 60.0)
    client = ros.node.create_client(Trigger, '/sim/reset')
    # the samples before the call (the call spins: one published after the reset may arrive
    # before it returns, so the count is taken first)
    n0 = len(session.odom.messages)
    assert session.odom.messages[n0 - 1].pose.pose.position.x > 1.0
    response = ros.call(client, Trigger.Request())
    assert response.success, response.message
    # Samples already in flight may still arrive; then the distance restarts from 0.
    assert ros.spin_until(lambda: any(m.pose.pose.position.x < 0.05
                                      for m in session.odom.messages[n0:]), 30.0)
    session.wait_ticks(20)
    # Inputs were cleared with the reset: throttle 0, the car stays at rest in gear 1.
    assert session.odom.last.twist.twist.linear.x == 0.0
    assert session.gear.last.data == 1


def test_nan_and_out_of_range_inputs(ros, launch_exe, params_file):
    """Drop NaN, clamp 1.7 to 1, refuse gear 9: exactly the core run with throttle 1."""
    overrides = params_file({'publish_clock': True, 'real_time_factor': 2.0,
                             'input_timeout_s': 0.0, 'initial.gear': 1})
    session = SimSession(ros, launch_exe, [SEDAN, overrides])
    session.wait_streaming()
    session.send('throttle', float('nan'))
    session.send('road_grade', float('inf'))
    session.send('gear', 9)
    session.send('brake', -3.0)
    session.wait_ticks(20)
    session.send('throttle', 1.7)
    session.send('gear', -1)
    session.wait_ticks(150)
    session.proc.interrupt()
    log = session.proc.output()
    assert 'throttle = nan dropped' in log
    assert 'road_grade = inf dropped' in log
    assert 'gear = 9 refused' in log and 'gear = -1 refused' in log
    assert 'throttle = 1.7 is out of range 0..1: clamped to 1' in log
    assert 'brake = -3 is out of range 0..1: clamped to 0' in log

    cfg, settings = merged_config(SEDAN, overrides)
    period_ns = round(1e9 / settings.rate_hz)
    steps = round(cfg.simulation.physics_rate_hz / settings.rate_hz)
    odom = {stamp_ns(m) // period_ns: m for m in session.odom.messages}
    n = max(odom)
    rest = offline(cfg, n, steps, lambda k: (0.0, 0.0, 1, 0.0))
    k_step = next(k for k in sorted(odom) if not close(odom[k].twist.twist.linear.x,
                                                       rest[k].speed_m_per_s))
    ref = offline(cfg, n, steps, lambda k: (1.0 if k >= k_step else 0.0, 0.0, 1, 0.0))
    for k, m in odom.items():
        assert close(m.twist.twist.linear.x, ref[k].speed_m_per_s), k
    for rec in session.all[2:7]:
        assert all(math.isfinite(m.data) for m in rec.messages)
    assert all(m.data == 1 for m in session.gear.messages)


def test_runtime_parameters_accepted_and_rejected(ros, launch_exe, params_file):
    overrides = params_file({'initial.speed': 30.0, 'input_timeout_s': 0.0})
    session = SimSession(ros, launch_exe, [SEDAN, overrides])
    session.wait_streaming()

    def decel(n_ticks=20):
        a = session.odom.last
        session.wait_ticks(n_ticks)
        b = session.odom.last
        return (a.twist.twist.linear.x - b.twist.twist.linear.x) \
            / ((stamp_ns(b) - stamp_ns(a)) * 1e-9)

    still_air = decel()
    accepted = session.set_params(environment__wind_speed=20.0,
                                  environment__wind_direction_deg=180.0)
    assert [r.successful for r in accepted] == [True, True]
    # The sim applies a change before it answers, and a tick never runs before its stamp
    # (the node clock: system time here, as the probe's): every tick stamped at or after the
    # answer ran with the head wind. Odometry published before the change may still sit in
    # the subscription's queue however long (CI at load saw ~12 ticks of it): the window opens
    # on the first tick stamped after the answer, whatever the queue held.
    answered_ns = ros.node.get_clock().now().nanoseconds
    assert ros.spin_until(lambda: stamp_ns(session.odom.last) >= answered_ns, 60.0), \
        session.proc.output()
    head_wind = decel()
    # By hand: 0.5 rho CdA ((30 + 20)^2 - 30^2) / m = 0.5 * 1.225 * 0.66 * 1600 / 1400 = 0.46 m/s^2
    # more (less a little for the wheels' inertia and the speed lost since); 0.3 is the floor.
    assert head_wind > still_air + 0.3, 'a 20 m/s head wind raises the aero drag'

    for name, value, words in (
            ('vehicle.mass', 2000.0, 'vehicle.mass is read-only while the node runs'),
            ('environment.gravity', 0.0, 'environment.gravity = 0.0 is invalid: allowed > 0'),
            ('road.friction_scale', 5.0, 'road.friction_scale'),
            ('environment.air_temperature', 20.0, 'environment.air_temperature')):
        result = session.set_params(**{name.replace('.', '__'): value})[0]
        assert not result.successful, name
        assert words in result.reason, result.reason
    assert [r.successful for r in session.set_params(road__friction_scale=0.7,
                                                     real_time_factor=2.0)] == [True, True]

    client = ros.node.create_client(GetParameters, '/sim/get_parameters')
    got = ros.call(client, GetParameters.Request(
        names=['environment.wind_speed', 'vehicle.mass', 'road.friction_scale']))
    assert [v.double_value for v in got.values] == [20.0, 1400.0, 0.7]


def test_publish_clock_drives_a_follower_on_sim_time(ros, launch_exe, params_file):
    from rclpy.parameter import Parameter
    overrides = params_file({'publish_clock': True, 'real_time_factor': 2.0})
    proc = launch_exe('sim', params_files=[SEDAN, overrides])
    follower = ros.make_node('follower', parameter_overrides=[
        Parameter('use_sim_time', Parameter.Type.BOOL, True)])
    clock = ros.record(ClockMsg, '/clock', DEPTH, node=follower)
    odom = ros.record(Odometry, '/odom', DEPTH, node=follower)
    fired = []
    follower.create_timer(0.1, lambda: fired.append(follower.get_clock().now().nanoseconds))
    assert ros.spin_until(lambda: len(fired) >= 12 or not proc.running(), START_TIMEOUT_S), \
        proc.output()
    stamps = [m.clock.sec * 10 ** 9 + m.clock.nanosec for m in clock.messages]
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)
    assert all(s % 10_000_000 == 0 for s in stamps), 'sim time advances in whole ticks'
    # The follower's clock is the sim's: it only reads published tick times, and its 10 Hz
    # timer fires once per 100 ms of sim time: never twice in one period, mostly once in
    # each. use_sim_time subscribes to /clock best effort, depth 1, so a reader that the machine
    # starves misses samples and with them a whole period now and then: a period missed is
    # the reader's load, not the sim's time, and is not counted against the sim.
    fired = [t for t in fired if t > 0]
    assert all(t % 10_000_000 == 0 for t in fired), fired
    assert all(b - a > 0 for a, b in zip(fired, fired[1:])), fired
    assert np.median(np.diff(fired)) == 100_000_000, fired
    # (+ 2: the first fire and a callback that reads its clock a tick after the period's start)
    assert len(fired) <= (fired[-1] - fired[0]) / 100_000_000 + 2, fired
    # Outputs carry the tick time of /clock (the /clock writer keeps only the newest sample,
    # so a busy reader may miss some of them; the outputs are on the same grid).
    assert odom.messages and all(stamp_ns(m) % 10_000_000 == 0 for m in odom.messages)


def test_input_timeout_coasts_and_logs_once(ros, launch_exe, params_file):
    overrides = params_file({'publish_clock': True, 'real_time_factor': 4.0,
                             'input_timeout_s': 0.5, 'initial.gear': 1})
    session = SimSession(ros, launch_exe, [SEDAN, overrides])
    session.wait_streaming()
    session.send('throttle', 0.8)
    assert ros.spin_until(lambda: session.force.last.data > 1000.0, 60.0)
    assert ros.spin_until(lambda: session.force.last.data < 0.0, 60.0), 'coasting'
    session.wait_ticks(100)
    session.proc.interrupt()
    assert session.proc.output().count('no throttle input for 0.5 s') == 1


@pytest.mark.parametrize('rate_hz', [100.0, 1000.0])
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_signal_exits_zero(ros, launch_exe, params_file, sig, rate_hz):
    """Also at 1 kHz, where the signal nearly always lands inside a tick."""
    session = SimSession(ros, launch_exe, [SEDAN, params_file({'rate_hz': rate_hz})])
    session.wait_streaming()
    assert session.proc.interrupt(sig) == 0, session.proc.output()
    assert 'Traceback' not in session.proc.output()


@pytest.mark.parametrize('first', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_signals_while_stopping_are_ignored(ros, launch_exe, first):
    """Ctrl-C under ``ros2 launch`` gives the node two SIGINTs (the terminal's to the process
    group, then launch's): the second lands while the node stops. A signal is sent every 2 ms
    from the first one until the process is gone, SIGINT and SIGTERM alternating, so later
    ones land in every phase of the stop (spin teardown, node destruction, rclpy's shutdown,
    interpreter exit): exit 0, no traceback, whenever they land (a count, not a timing)."""
    session = SimSession(ros, launch_exe, [SEDAN])
    session.wait_streaming()
    proc = session.proc.proc
    later = (signal.SIGINT, signal.SIGTERM)
    sent = 0
    deadline = time.monotonic() + 60.0
    while proc.poll() is None and time.monotonic() < deadline:
        proc.send_signal(first if sent == 0 else later[sent % 2])
        sent += 1
        time.sleep(0.002)
    session.proc.kill()          # only if it outlived the deadline
    out = session.proc.output()
    print(f'{first.name} then {sent - 1} more signals while the sim stopped; exit '
          f'{proc.returncode}')
    assert proc.returncode == 0, out
    assert sent >= 2, 'the sim exited before a second signal: nothing tested'
    assert 'Traceback' not in out and 'KeyboardInterrupt' not in out, out


@pytest.mark.parametrize('content, words', [
    ({'vehicle.mass': -5.0}, 'vehicle.mass = -5.0 is invalid: allowed >= 1'),
    ({'vehicle.mas': 1400.0}, "unknown parameter 'vehicle.mas'"),
    ({'rate_hz': 300.0}, 'rate_hz = 300.0 is invalid: allowed a whole divisor'),
    ({'gearbox.mode': 'cvt'}, 'gearbox.mode'),
    ('/**:\n  ros__parameters:\n    vehicle: {mass: [1, \n', 'not valid YAML'),
])
def test_bad_params_file_exits_2_with_one_line(launch_exe, params_file, content, words):
    path = params_file({}, raw=content) if isinstance(content, str) else params_file(content)
    proc = launch_exe('sim', params_files=[SEDAN, path])
    assert proc.wait(START_TIMEOUT_S) == 2
    out = proc.output().strip()
    assert 'Traceback' not in out
    lines = out.splitlines()
    assert len(lines) == 1 and lines[0].startswith('sim: ') and words in lines[0], out


@pytest.mark.parametrize('ros_args, words', [
    (['-p', 'rate_hz'], "'-p rate_hz'"),
    (['-p', 'rate_hz:=[1,2'], "'-p rate_hz:=[1,2'"),
    (['-p', ':=3'], "'-p :=3'"),
])
def test_malformed_ros_argument_exits_2_with_one_line(launch_exe, ros_args, words):
    # rcl logs its own "Failed to parse global arguments" line first: kept back, the reason is
    # in ours (without rcl's source file locations)
    proc = launch_exe('sim', ros_args=ros_args)
    assert proc.wait(START_TIMEOUT_S) == 2
    lines = proc.output().strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith('sim: invalid command line or params file: ') and \
        words in lines[0] and '.c:' not in lines[0], lines


def test_missing_params_file_exits_2(launch_exe, tmp_path):
    proc = launch_exe('sim', params_files=[str(tmp_path / 'nope.yaml')])
    assert proc.wait(START_TIMEOUT_S) == 2
    out = proc.output().strip()
    assert 'Traceback' not in out and len(out.splitlines()) == 1, out


@pytest.mark.parametrize('name', ['sedan.yaml', 'ev.yaml', 'diesel_van.yaml'])
def test_shipped_configs_start(ros, launch_exe, name):
    load_config(config_path(name))
    session = SimSession(ros, launch_exe, [config_path(name)], depth=10)
    session.wait_streaming()
    assert session.proc.interrupt() == 0
