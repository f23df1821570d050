"""The SimNode class in-process: parameters, descriptors, time bookkeeping, bad input.

Each test builds the node in its own rclpy Context (conftest ``ros``) with parameter
overrides, spins it in the test's executor and talks to it over topics and services.
"""

from __future__ import annotations

import math
import os
import py_compile
import time

from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
import pytest
from rcl_interfaces.msg import ParameterType as PT
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64, Int8
from std_srvs.srv import Trigger

from conftest import config_path, REPO
from vehicle_longdyn.io.config import ConfigError, read_params_file
from vehicle_longdyn.nodes.parameters import (check_params_files, parameter_table_markdown,
                                              params_files_in, runtime_parameter_names)
from vehicle_longdyn.nodes.settings import SIM_PARAMETERS
from vehicle_longdyn.nodes.sim import SimNode
from vehicle_longdyn.nodes.tick_clock import Due

PERIOD_NS = 10_000_000       # 100 Hz outputs


def sedan_overrides(**changes):
    flat = read_params_file(config_path('sedan.yaml'))
    flat.update({k.replace('__', '.'): v for k, v in changes.items()})
    params = []
    for name, value in flat.items():
        if isinstance(value, list):
            params.append(Parameter(name, Parameter.Type.DOUBLE_ARRAY, [float(v) for v in value]))
        else:
            params.append(Parameter(name, value=value))
    return params


def make_sim(ros, **changes):
    node = SimNode(context=ros.context, parameter_overrides=sedan_overrides(**changes))
    return ros.add_node(node)


def stamp_ns(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def test_every_spec_is_declared_with_type_unit_range_and_read_only(ros):
    sim = make_sim(ros, vehicle__mass=1400)      # an int in a file becomes a DOUBLE
    runtime = runtime_parameter_names(SIM_PARAMETERS)
    assert runtime == {'environment.air_density', 'environment.air_pressure',
                       'environment.air_temperature', 'environment.wind_speed',
                       'environment.wind_direction_deg', 'environment.gravity',
                       'road.friction_scale', 'real_time_factor'}
    specs = [spec for parameter_set in SIM_PARAMETERS for spec in parameter_set.specs()]
    assert {'rate_hz', 'physics_rate_hz', 'publish_clock', 'vehicle.mass'} <= \
        {name for name, _, _ in specs}
    for name, default, meta in specs:
        assert sim.has_parameter(name), name
        d = sim.describe_parameter(name)
        expected = {bool: PT.PARAMETER_BOOL, int: PT.PARAMETER_INTEGER,
                    float: PT.PARAMETER_DOUBLE, str: PT.PARAMETER_STRING,
                    tuple: PT.PARAMETER_DOUBLE_ARRAY}[type(default)]
        assert d.type == expected, name
        assert d.read_only == (name not in runtime), name
        assert meta['desc'] in d.description
        if meta['unit']:
            assert f"[{meta['unit']}]" in d.description, name
        assert d.additional_constraints.startswith('allowed: ')
        scalar_range = (meta['lo'] is not None and meta['hi'] is not None
                        and isinstance(default, (int, float)) and not isinstance(default, bool))
        if scalar_range:
            rng = d.integer_range if isinstance(default, int) else d.floating_point_range
            assert (rng[0].from_value, rng[0].to_value) == (meta['lo'], meta['hi']), name
    assert sim.get_parameter('vehicle.mass').value == 1400.0
    assert sim.get_parameter('vehicle.mass').type_ == Parameter.Type.DOUBLE
    assert sim.get_parameter('gearbox.ratios').value == [3.45, 1.94, 1.29, 0.97, 0.78]


@pytest.mark.parametrize('changes, words', [
    ({'vehicle__mass': 0.0}, 'vehicle.mass = 0.0 is invalid: allowed >= 1 and <= 1e+06 kg'),
    ({'typo__name': 1.0}, "unknown parameter 'typo.name'"),
    ({'initial__gear': 7}, 'initial.gear = 7 is invalid: allowed >= 0 and <= 5'),
    ({'rate_hz': 300.0}, 'rate_hz = 300.0 is invalid: allowed a whole divisor of '
                         'physics_rate_hz (1000) Hz'),
    ({'rate_hzz': 100.0}, "unknown parameter 'rate_hzz'; did you mean 'rate_hz'?"),
])
def test_bad_overrides_raise_one_line_config_error(ros, changes, words):
    with pytest.raises(ConfigError) as info:
        SimNode(context=ros.context, parameter_overrides=sedan_overrides(**changes))
    assert words in str(info.value) and '\n' not in str(info.value)


def test_wrong_type_override_names_the_parameter(ros):
    params = [p for p in sedan_overrides() if p.name != 'gearbox.ratios']
    params.append(Parameter('gearbox.ratios', Parameter.Type.STRING_ARRAY, ['3', 'x']))
    with pytest.raises(ConfigError, match='gearbox.ratios .* expected a list of numbers'):
        SimNode(context=ros.context, parameter_overrides=params)


def test_runtime_parameter_changes(ros):
    sim = make_sim(ros)
    ok = sim.set_parameters([Parameter('environment.wind_speed', value=12.5),
                             Parameter('road.friction_scale', value=0.3)])
    assert all(r.successful for r in ok)
    assert sim._config.environment.wind_speed_m_per_s == 12.5
    assert sim._sim.config.road.friction_scale == 0.3
    bad = sim.set_parameters([Parameter('environment.air_pressure', value=5.0)])[0]
    assert not bad.successful
    assert bad.reason.startswith('Parameter environment.air_pressure out of range') \
        or 'environment.air_pressure = 5.0 is invalid' in bad.reason
    open_bound = sim.set_parameters([Parameter('environment.gravity', value=0.0)])[0]
    assert not open_bound.successful
    assert open_bound.reason == ('environment.gravity = 0.0 is invalid: allowed > 0 and '
                                 '<= 30 m/s^2; the old value is kept')
    read_only = sim.set_parameters([Parameter('gearbox.final_drive', value=3.0)])[0]
    assert not read_only.successful
    assert read_only.reason.startswith('gearbox.final_drive is read-only while the node runs')
    assert 'restart the node' in read_only.reason
    assert sim.get_parameter('gearbox.final_drive').value == 4.1
    wrong_type = sim.set_parameters([Parameter('environment.wind_speed', value='fast')])[0]
    assert not wrong_type.successful
    assert sim._config.environment.wind_speed_m_per_s == 12.5


def test_clock_jitter_never_skips_or_doubles_a_tick(ros):
    """use_sim_time with an irregular external /clock: every tick runs once, in order."""
    sim = make_sim(ros, use_sim_time=True, input_timeout_s=0.0)
    odom = ros.record(Odometry, '/odom', 1000)
    clock_pub = ros.publisher(ClockMsg, '/clock')
    assert ros.spin_until(lambda: clock_pub.get_subscription_count() > 0, 30.0)
    t0_ms = 1000
    # Jittery clock: late by up to 1.6 periods, sometimes early, sometimes standing still.
    offsets_ms = [0, 10, 20, 47, 50, 50, 61, 88, 89, 130, 131, 140, 175, 200, 236, 240]
    for off in offsets_ms:
        msg = ClockMsg()
        msg.clock.sec, msg.clock.nanosec = divmod((t0_ms + off) * 1_000_000, 1_000_000_000)
        clock_pub.publish(msg)
        expected_ticks = round(off / 10) + 1     # tick 0 (the initial state) included
        assert ros.spin_until(lambda: len(odom.messages) >= expected_ticks, 30.0), off
    ros.spin_for(0.2)
    stamps = [stamp_ns(m) for m in odom.messages]
    assert stamps == [t0_ms * 1_000_000 + k * PERIOD_NS for k in range(len(stamps))]
    assert len(stamps) == round(offsets_ms[-1] / 10) + 1
    assert sim._sim.time_s == pytest.approx((len(stamps) - 1) * 0.01, abs=1e-12)


def test_catch_up_is_bounded_per_callback_and_completes(ros):
    """0.7 s late: 50 ticks now, the rest on the next callbacks; every tick exactly once."""
    from vehicle_longdyn.nodes.tick_clock import MAX_CATCHUP_TICKS
    sim = make_sim(ros, use_sim_time=True)
    odom = ros.record(Odometry, '/odom', 1000)
    clock_pub = ros.publisher(ClockMsg, '/clock')
    assert ros.spin_until(lambda: clock_pub.get_subscription_count() > 0, 30.0)
    counts = []
    # each reading: wait (bounded) until its callback has run (the ticks it is owed at least),
    # then a while for any more; a loaded machine can only delay the callback, never add ticks
    for t_ms, owed in ((1000, 0), (1700, MAX_CATCHUP_TICKS), (1710, 71), (1720, 72)):
        msg = ClockMsg()
        msg.clock.sec, msg.clock.nanosec = divmod(t_ms * 1_000_000, 1_000_000_000)
        clock_pub.publish(msg)
        assert ros.spin_until(lambda: sim.get_clock().now().nanoseconds == t_ms * 1_000_000
                              and sim._ticks >= owed and odom.messages, 30.0), t_ms
        ros.spin_for(0.1)
        counts.append(sim._ticks)
    assert counts == [0, MAX_CATCHUP_TICKS, 71, 72]
    ros.spin_until(lambda: len(odom.messages) == 73, 30.0)
    stamps = [stamp_ns(m) for m in odom.messages]
    assert stamps == [1_000_000_000 + k * PERIOD_NS for k in range(73)]


def test_clock_far_ahead_reanchors_without_skipping_physics(ros):
    sim = make_sim(ros, use_sim_time=True)
    odom = ros.record(Odometry, '/odom', 1000)
    clock_pub = ros.publisher(ClockMsg, '/clock')
    assert ros.spin_until(lambda: clock_pub.get_subscription_count() > 0, 30.0)
    for n, t_ms in enumerate((1000, 1010, 9000, 9010), start=1):
        msg = ClockMsg()
        msg.clock.sec, msg.clock.nanosec = divmod(t_ms * 1_000_000, 1_000_000_000)
        clock_pub.publish(msg)
        # its tick published before the next reading (a fixed wait assumed it ran by then)
        assert ros.spin_until(lambda: sim.get_clock().now().nanoseconds == t_ms * 1_000_000
                              and len(odom.messages) >= n, 30.0), t_ms
        ros.spin_for(0.1)
    stamps = [stamp_ns(m) // 1_000_000 for m in odom.messages]
    assert stamps == [1000, 1010, 9000, 9010]
    assert sim._ticks == 3 and sim._sim.time_s == pytest.approx(0.03, abs=1e-12)


def test_publish_clock_fast_mode_inputs_and_reset(ros):
    """real_time_factor 0: as fast as possible, inputs still read between ticks."""
    sim = make_sim(ros, publish_clock=True, real_time_factor=0.0, input_timeout_s=0.0,
                   initial__gear=1)
    clock = ros.record(ClockMsg, '/clock', 10)
    speed = ros.record(Float64, '/speed', 10)
    gear = ros.record(Int8, '/current_gear', 10)
    throttle = ros.publisher(Float64, '/throttle')
    bad_gear = ros.publisher(Int8, '/gear')
    assert ros.spin_until(lambda: len(clock.messages) > 0, 30.0)
    ros.publish_until_matched(throttle, Float64(data=math.nan))
    ros.publish_until_matched(bad_gear, Int8(data=12))
    # a burst runs tick_clock.FAST_BURST_S of wall time (seconds of sim time): wait for the outputs
    # of the ticks after the bad inputs to arrive too
    assert ros.spin_until(lambda: sim._sim.time_s > 1.0 and speed.last is not None
                          and gear.last is not None, 60.0)
    assert speed.last.data == 0.0 and gear.last.data == 1
    throttle.publish(Float64(data=1.0))
    assert ros.spin_until(lambda: speed.last.data > 5.0, 60.0)
    assert sim._sim.time_s > 1.0
    client = ros.node.create_client(Trigger, '/sim/reset')
    assert ros.call(client, Trigger.Request()).success
    assert ros.spin_until(lambda: speed.last.data == 0.0, 30.0)
    # /clock keeps running forward through a reset.
    before = clock.last.clock.sec * 10 ** 9 + clock.last.clock.nanosec
    ros.spin_until(lambda: clock.last.clock.sec * 10 ** 9 + clock.last.clock.nanosec > before,
                   30.0)


def test_params_file_pre_check(tmp_path):
    argv = ['sim', '--ros-args', '--params-file', 'a.yaml', '-p', 'x:=1',
            '--params-file', 'b.yaml']
    assert params_files_in(argv) == ['a.yaml', 'b.yaml']
    check_params_files(['sim', '--ros-args', '--params-file', config_path('sedan.yaml')])
    with pytest.raises(ConfigError, match='no such params file'):
        check_params_files(['sim', '--ros-args', '--params-file', str(tmp_path / 'x.yaml')])


def test_launch_file_byte_compiles_and_is_installed(tmp_path):
    path = os.path.join(REPO, 'launch', 'sim.launch.py')
    py_compile.compile(path, cfile=str(tmp_path / 'sim.launch.pyc'), doraise=True)
    source = open(path).read()
    assert "executable='sim'" in source and 'params_file' in source
    from ament_index_python.packages import get_package_share_directory
    share = get_package_share_directory('vehicle_longdyn')
    assert os.path.isfile(os.path.join(share, 'launch', 'sim.launch.py'))
    assert os.path.isfile(os.path.join(share, 'config', 'sedan.yaml'))
    setup = open(os.path.join(REPO, 'setup.py')).read()
    assert "'sim = vehicle_longdyn.nodes.sim:main'" in setup
    assert "share('launch', '*.launch.py')" in setup


def test_parameter_reference_is_generated_from_the_specs():
    text = open(os.path.join(REPO, 'docs/interfaces.md')).read()
    assert parameter_table_markdown(SIM_PARAMETERS) in text


def test_an_output_is_published_from_the_tick_after_its_subscriber_matched(ros):
    """On-demand outputs go only to subscribers (nodes/raw_output.py); one that subscribes late
    gets every tick from the first one after its match, with that tick's stamp."""
    sim = make_sim(ros, publish_clock=True, lockstep=True)
    joints = sim._outputs._velocity       # on demand
    ros.spin_for(0.3)
    assert not joints.listened
    sim._run(Due(3))                      # ticks 1-3: nobody listens to velocity
    got = ros.record(TwistStamped, '/velocity', 100)
    assert ros.spin_until(lambda: joints.listened, 30.0)
    sim._run(Due(2))                      # ticks 4 and 5
    assert ros.spin_until(lambda: len(got.messages) >= 2, 30.0)
    ros.spin_for(0.2)
    assert [stamp_ns(m) for m in got.messages] == [4 * PERIOD_NS, 5 * PERIOD_NS]
    ros.node.destroy_subscription(next(s for s in ros.node.subscriptions
                                       if s.topic_name == '/velocity'))
    assert ros.spin_until(lambda: not joints.listened, 30.0)
    sim._run(Due(1))
    assert sim._ticks == 6 and len(got.messages) == 2


def test_a_fast_burst_ends_at_its_wall_budget_and_runs_every_tick_once(ros):
    sim = make_sim(ros, publish_clock=True, lockstep=True)
    clock = ros.record(ClockMsg, '/clock', 10)
    assert ros.spin_until(lambda: sim._pub_clock.publisher.get_subscription_count() > 0, 30.0)
    sim._run(Due(10 ** 9, budget_s=0.002))      # a billion ticks asked, 2 ms of wall allowed
    ticks = sim._ticks
    assert 1 <= ticks < 10 ** 9
    sim._run(Due(3))                            # no budget: exactly the ticks asked
    assert sim._ticks == ticks + 3

    def stamp(m):
        return m.clock.sec * 10 ** 9 + m.clock.nanosec
    # /clock keeps the newest only (depth 1): what arrives is in order, the last is the last
    assert ros.spin_until(lambda: clock.last is not None
                          and stamp(clock.last) == (ticks + 3) * PERIOD_NS, 30.0)
    stamps = [stamp(m) for m in clock.messages]
    assert stamps == sorted(set(stamps)) and all(t % PERIOD_NS == 0 for t in stamps)
    assert sim._sim.time_s == pytest.approx((ticks + 3) * 0.01, abs=1e-9)


def test_a_lockstep_tick_reaches_a_subscriber_whose_match_event_is_still_queued(ros):
    """A controller subscribes, then steps at once: the middleware has matched it, the matched
    event is still waiting for the executor, and the step's tick must reach it all the same."""
    sim = make_sim(ros, publish_clock=True, lockstep=True)
    ros.spin_for(0.3)
    got = ros.record(TwistStamped, '/velocity', 100)
    publisher = sim._outputs._velocity.publisher
    deadline = time.monotonic() + 30.0
    while publisher.get_subscription_count() == 0:        # matched, no executor spun
        assert time.monotonic() < deadline
        time.sleep(0.01)
    assert not sim._outputs._velocity.listened              # the event is not processed yet
    sim._on_step_message(None)
    assert ros.spin_until(lambda: len(got.messages) >= 1, 30.0)
    assert stamp_ns(got.messages[0]) == PERIOD_NS
