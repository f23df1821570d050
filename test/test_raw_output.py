"""Preserialized outputs (nodes/raw_output.py): the patched bytes are the message.

The oracle is rclpy's own serializer and deserializer: a :class:`RawMessage` patched with
values must deserialize to the message built with those values through the message API, for
every message type and field the sim publishes, with the constant fields (frames, joint
names, covariance) as in the template. No ROS graph is needed.
"""

from __future__ import annotations

import math
import random
import struct

from geometry_msgs.msg import AccelStamped, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
import pytest
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Int8, String

from sim_messages import joints_template, odometry_template, STAMP
from vehicle_longdyn.nodes.raw_output import RawMessage

EXTREME = (0.0, -0.0, 1e308, -1e308, 5e-324, -5e-324, 2.2250738585072014e-308, 1.0, -123.456)


def _odometry():
    return odometry_template(0.0625)


def _stamped(msg_type):
    msg = msg_type()
    msg.header.frame_id = 'base_link'
    return msg


CASES = [
    (Float64, Float64, ('data',)),
    (Int8, Int8, ('data',)),
    (Clock, Clock, ('clock.sec', 'clock.nanosec')),
    (Odometry, _odometry, STAMP + ('pose.pose.position.x', 'twist.twist.linear.x')),
    (JointState, joints_template, STAMP + ('position[0]', 'position[1]', 'position[2]',
                                           'velocity[0]', 'velocity[1]', 'velocity[2]')),
    (TwistStamped, lambda: _stamped(TwistStamped), STAMP + ('twist.linear.x',)),
    (AccelStamped, lambda: _stamped(AccelStamped), STAMP + ('accel.linear.x',)),
    (WrenchStamped, lambda: _stamped(WrenchStamped), STAMP + ('wrench.force.x',)),
]


def _holder(msg, path):
    """(the object holding the field of ``path``, its name, its index or None)."""
    *parents, leaf = path.split('.')
    obj = msg
    for part in parents:
        obj = getattr(obj, part)
    if leaf.endswith(']'):
        name, index = leaf[:-1].split('[')
        return obj, name, int(index)
    return obj, leaf, None


def _assign(msg, path, value):
    """The message API way (the oracle's side), written independently of the module."""
    obj, name, index = _holder(msg, path)
    if index is None:
        setattr(obj, name, value)
    else:
        getattr(obj, name)[index] = value


def _read(msg, path):
    obj, name, index = _holder(msg, path)
    return getattr(obj, name) if index is None else getattr(obj, name)[index]


def _random_value(rng, path, msg_type):
    if path.endswith('.sec'):
        return rng.choice((0, 1, 2 ** 31 - 1, -2 ** 31, rng.randrange(-2 ** 31, 2 ** 31)))
    if path.endswith('nanosec'):
        return rng.choice((0, 999_999_999, rng.randrange(1_000_000_000)))
    if msg_type is Int8:
        return rng.choice((-128, 127, 0, rng.randrange(-128, 128)))
    return rng.choice(EXTREME + (rng.uniform(-1e6, 1e6), rng.gauss(0.0, 1.0)))


@pytest.mark.parametrize('msg_type, make, fields', CASES, ids=[c[0].__name__ for c in CASES])
def test_patched_bytes_deserialize_to_the_message_with_those_values(msg_type, make, fields):
    raw = RawMessage(make(), fields)
    rng = random.Random(msg_type.__name__)
    for _ in range(200):              # one buffer, patched again and again
        values = [_random_value(rng, path, msg_type) for path in fields]
        raw.set(*values)
        want = make()
        for path, value in zip(fields, values):
            _assign(want, path, value)
        got = deserialize_message(raw.data, msg_type)
        assert got == want, (values, got, want)
        for path, value in zip(fields, values):        # -0.0 keeps its sign
            if isinstance(value, float):
                assert math.copysign(1.0, _read(got, path)) == math.copysign(1.0, value)


def test_constant_fields_stay_as_in_the_template():
    raw = RawMessage(_odometry(), STAMP + ('twist.twist.linear.x',))
    raw.set(5, 6, 7.5)
    got = deserialize_message(raw.data, Odometry)
    assert (got.header.frame_id, got.child_frame_id) == ('odom', 'base_link')
    assert got.twist.covariance[0] == 0.0625 and got.pose.pose.orientation.w == 1.0
    assert got.twist.twist.linear.x == 7.5 and got.header.stamp.sec == 5
    joints = RawMessage(joints_template(), ('velocity[2]',))
    joints.set(3.25)
    got = deserialize_message(joints.data, JointState)
    assert list(got.name) == ['front_wheel_joint', 'rear_wheel_joint', 'engine_joint']
    assert list(got.velocity) == [0.0, 0.0, 3.25]


def test_only_numeric_fields_of_the_message_can_be_patched():
    with pytest.raises(ValueError, match="'header.frame_id' is a string"):
        RawMessage(_odometry(), ('header.frame_id',))
    with pytest.raises(ValueError, match="no field 'pose.pose.position.w'"):
        RawMessage(_odometry(), ('pose.pose.position.w',))
    with pytest.raises(ValueError, match="'data' is a string"):
        RawMessage(String(), ('data',))
    with pytest.raises(ValueError, match='not an array'):
        RawMessage(Float64(), ('data[0]',))


def test_a_value_out_of_the_field_type_is_refused_not_wrapped():
    raw = RawMessage(Int8(), ('data',))
    with pytest.raises(struct.error):
        raw.set(128)
    raw.set(-1)
    assert deserialize_message(raw.data, Int8).data == -1
