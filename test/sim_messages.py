"""Templates of the messages the sim publishes, built through the message API.

Shared by the tests of the preserialized outputs (``test_raw_output.py``) and of the
compiled tick (``test_compiled_tick.py``): the frames, joint names and a covariance as the
node sets them, so that a patched message can be compared with its template.
"""

from __future__ import annotations

from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

STAMP = ('header.stamp.sec', 'header.stamp.nanosec')


def odometry_template(speed_variance: float) -> Odometry:
    msg = Odometry()
    msg.header.frame_id = 'odom'
    msg.child_frame_id = 'base_link'
    msg.pose.pose.orientation.w = 1.0
    msg.twist.covariance[0] = speed_variance
    return msg


def joints_template() -> JointState:
    msg = JointState()
    msg.name = ['front_wheel_joint', 'rear_wheel_joint', 'engine_joint']
    msg.position = [0.0] * 3
    msg.velocity = [0.0] * 3
    return msg
