"""The sim node's compiled tick (nodes/compiled_tick.py): the steps, the values, the bytes.

Oracles, independent of the module: the physics of a twin
:class:`~vehicle_longdyn.physics.model.Simulator` advanced through its public ``advance`` and
read through ``state`` (the same kernel, so equal to the bit), and rclpy's own deserializer
for the bytes of every message the sim publishes. No ROS graph is needed.
"""

from __future__ import annotations

import math

from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Int8

from conftest import config_path
from sim_messages import joints_template, odometry_template, STAMP
from vehicle_longdyn.io.config import load_config
from vehicle_longdyn.nodes import compiled_tick as CT
from vehicle_longdyn.nodes.raw_output import RawMessage
from vehicle_longdyn.physics import state as ST
from vehicle_longdyn.physics.model import Simulator


class Out:
    """What OutputFrame needs of a RawOutput: its message."""

    def __init__(self, template, fields):
        self.message = RawMessage(template, fields)


def _odometry():
    return odometry_template(0.25)


def _frame():
    outs = {
        'clock': (Out(Clock(), ('clock.sec', 'clock.nanosec')), ('sec', 'nanosec')),
        'speed': (Out(Float64(), ('data',)), ('speed',)),
        'slip': (Out(Float64(), ('data',)), ('slip',)),
        'soc': (Out(Float64(), ('data',)), ('battery_soc',)),
        'gear': (Out(Int8(), ('data',)), ('gear',)),
        'odom': (Out(_odometry(), STAMP + ('pose.pose.position.x', 'twist.twist.linear.x')),
                 ('sec', 'nanosec', 'distance', 'speed')),
        'joints': (Out(joints_template(), STAMP + ('position[0]', 'position[1]', 'position[2]',
                                                   'velocity[0]', 'velocity[1]', 'velocity[2]')),
                   ('sec', 'nanosec', 'front_wheel_angle', 'rear_wheel_angle', 'engine_angle',
                    'front_wheel_speed', 'rear_wheel_speed', 'engine_speed')),
        # a sensed field that Python patches itself (None): the frame leaves it alone
        'force': (Out(Float64(), ('data',)), (None,)),
    }
    return CT.OutputFrame(list(outs.values())), {k: v[0] for k, v in outs.items()}


def _read(outs, name, msg_type):
    return deserialize_message(outs[name].message.data, msg_type)


def _run(frame, sim, inputs, sec, nanosec):
    frame.inputs[:] = inputs
    frame.set_stamp(sec, nanosec)
    return frame.tick(*sim.kernel_arrays, sim.dt)


def test_every_message_holds_the_twins_state_after_each_tick():
    config = load_config(config_path('sedan.yaml'))
    node_side, twin = Simulator(config), Simulator(config)
    frame, outs = _frame()
    outs['force'].message.set(-7.25)
    # a launch, shifts, braking to a stop, a grade: (throttle, brake, gear, grade, ticks)
    phases = [(1.0, 0.0, 1, 0.0, 150), (0.6, 0.0, 2, 0.02, 150), (0.3, 0.0, 3, -0.05, 100),
              (0.0, 1.0, 3, 0.0, 300), (0.0, 0.0, 0, 0.0, 5)]
    k = 0
    for throttle, brake, gear, grade, ticks in phases:
        for _ in range(ticks):
            k += 1
            stamp_ns = 1_700_000_000_000_000_000 + k * 10_000_000
            sec, nanosec = divmod(stamp_ns, 1_000_000_000)
            assert _run(frame, node_side, (throttle, brake, gear, grade, 10), sec, nanosec)
            twin.advance(10, throttle, brake, gear, grade)
            st = twin.state
            clock = _read(outs, 'clock', Clock).clock
            assert (clock.sec, clock.nanosec) == (sec, nanosec)
            assert _read(outs, 'speed', Float64).data == st.speed_m_per_s
            assert _read(outs, 'slip', Float64).data == st.slip
            assert _read(outs, 'soc', Float64).data == st.battery_soc
            assert _read(outs, 'gear', Int8).data == st.gear
            odom = _read(outs, 'odom', Odometry)
            assert (odom.header.stamp.sec, odom.header.stamp.nanosec) == (sec, nanosec)
            assert odom.pose.pose.position.x == st.distance_m
            assert odom.twist.twist.linear.x == st.speed_m_per_s
            assert (odom.header.frame_id, odom.child_frame_id) == ('odom', 'base_link')
            assert odom.twist.covariance[0] == 0.25 and odom.pose.pose.orientation.w == 1.0
            joints = _read(outs, 'joints', JointState)
            assert list(joints.name) == ['front_wheel_joint', 'rear_wheel_joint',
                                         'engine_joint']
            assert list(joints.position) == [st.front_wheel_angle_rad, st.rear_wheel_angle_rad,
                                             st.engine_angle_rad]
            assert list(joints.velocity) == [st.front_wheel_speed_rad_per_s,
                                             st.rear_wheel_speed_rad_per_s,
                                             st.engine_speed_rad_per_s]
            assert _read(outs, 'force', Float64).data == -7.25     # not bound: untouched
    assert node_side.time_s == twin.time_s == pytest.approx(7.05, abs=1e-12)
    assert st.speed_m_per_s == 0.0 and st.distance_m > 10.0       # it drove, then stopped
    assert max(abs(a - b) for a, b in zip(node_side.energy().values(),
                                          twin.energy().values())) == 0.0


def test_zero_steps_publishes_the_state_as_it_is():
    config = load_config(config_path('sedan.yaml'))
    sim = Simulator(config)
    frame, outs = _frame()
    assert _run(frame, sim, (1.0, 0.0, 1, 0.0, 0), 0, 0)
    assert sim.time_s == 0.0
    assert _read(outs, 'speed', Float64).data == sim.state.speed_m_per_s


def test_extreme_stamps_and_gears_are_written_exactly():
    config = load_config(config_path('sedan.yaml'))
    sim = Simulator(config)
    frame, outs = _frame()
    for sec, nanosec in ((0, 0), (2 ** 31 - 1, 999_999_999), (1, 1), (-2 ** 31, 5)):
        assert _run(frame, sim, (0.0, 0.0, 0, 0.0, 0), sec, nanosec)
        clock = _read(outs, 'clock', Clock).clock
        assert (clock.sec, clock.nanosec) == (sec, nanosec)
        joints = _read(outs, 'joints', JointState)
        assert (joints.header.stamp.sec, joints.header.stamp.nanosec) == (sec, nanosec)
    s = sim.kernel_arrays[2]
    for gear in (1, 5):
        s[ST.GEAR], s[ST.CLUTCH] = gear, ST.CLUTCH_LOCKED
        assert _run(frame, sim, (0.0, 0.0, gear, 0.0, 0), 3, 4)
        assert _read(outs, 'gear', Int8).data == gear
    s[ST.CLUTCH] = ST.CLUTCH_OPEN
    assert _run(frame, sim, (0.0, 0.0, 0, 0.0, 0), 3, 4)
    assert _read(outs, 'gear', Int8).data == 0


@pytest.mark.parametrize('slot, value', [(ST.V, math.nan), (ST.ANG_E, math.inf),
                                         (ST.WR, -math.inf)])
def test_a_non_finite_value_publishes_nothing(slot, value):
    config = load_config(config_path('sedan.yaml'))
    sim = Simulator(config)
    frame, outs = _frame()
    assert _run(frame, sim, (0.2, 0.0, 1, 0.0, 10), 1, 2)
    before = bytes(frame.buffer)
    sim.kernel_arrays[2][slot] = value
    assert not _run(frame, sim, (0.2, 0.0, 1, 0.0, 0), 3, 4)
    assert bytes(frame.buffer) == before            # the last good tick's bytes stay


def test_python_patches_share_the_frames_buffer():
    frame, outs = _frame()
    outs['force'].message.set(12.5)
    assert _read(outs, 'force', Float64).data == 12.5
    start = bytes(frame.buffer).find(np.float64(12.5).tobytes())
    assert start >= 0                                 # the patch landed in the frame


def test_bad_bindings_are_one_clear_line():
    with pytest.raises(ValueError, match=r"^unknown value 'speed_kmh': one of"):
        CT.OutputFrame([(Out(Float64(), ('data',)), ('speed_kmh',))])
    with pytest.raises(ValueError, match=r"^2 values bound to the 1 fields \('data',\)$"):
        CT.OutputFrame([(Out(Float64(), ('data',)), ('speed', 'slip'))])
    with pytest.raises(ValueError, match=r"^gear is an integer; the field is 'd'$"):
        CT.OutputFrame([(Out(Float64(), ('data',)), ('gear',))])
    with pytest.raises(ValueError, match=r"^speed is a double; the field is 'b'$"):
        CT.OutputFrame([(Out(Int8(), ('data',)), ('speed',))])
