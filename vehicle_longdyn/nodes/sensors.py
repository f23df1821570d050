"""The sim's sensed outputs on ROS: the sensor model (``io/sensors.py``) applied per tick.

Publishes, per tick, what the sensors report: ``speed``, ``wheel_speed``, ``tractive_force``,
``slip``, ``engine_speed`` (std_msgs/Float64), ``odom`` (nav_msgs/Odometry: pose x = the true
distance at the time the speed was true, twist x = the measured speed, twist covariance [0]
its variance), the stamped ``velocity`` (TwistStamped), ``accel`` (AccelStamped) and
``wrench`` (WrenchStamped, force x = tractive force), and the true values on
``~/ground_truth/<output>``. A stamp is the time the value was true; an output with latency
is published that many ticks later (nothing until then).

The stamped and ground-truth topics are published only while they have a subscriber (a
publish costs about as much as the physics of a tick; nobody sees the difference, since a
message without a subscriber goes nowhere).
"""

from __future__ import annotations

from geometry_msgs.msg import AccelStamped, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from std_msgs.msg import Float64

from vehicle_longdyn.interfaces import (BASE_FRAME, GROUND_TRUTH_PREFIX, NS_PER_S, ODOM_FRAME,
                                        SENSED_OUTPUTS)
from vehicle_longdyn.io.sensors import SensorModel
from vehicle_longdyn.nodes.common import OUTPUT_QOS

PLAIN = ('speed', 'wheel_speed', 'tractive_force', 'slip', 'engine_speed')   # Float64 topics


def _stamp(header, stamp_ns: int) -> None:
    header.stamp.sec, header.stamp.nanosec = divmod(stamp_ns, NS_PER_S)


class SensedOutputs:
    """Publishers and preallocated messages of the sensed outputs of one sim node."""

    def __init__(self, node, settings, rate_hz: float):
        self.model = SensorModel(settings, rate_hz)
        for name, asked, applied in self.model.rounded:
            node.get_logger().info(f'{name} = {asked:g} s is applied as {applied:g} s (whole '
                                   f'ticks of 1 / rate_hz)')
        self._plain = {name: (node.create_publisher(Float64, name, OUTPUT_QOS), Float64())
                       for name in PLAIN}
        self._truth = {name: (node.create_publisher(Float64, GROUND_TRUTH_PREFIX + name,
                                                    OUTPUT_QOS), Float64())
                       for name in SENSED_OUTPUTS}
        self._pub_odom = node.create_publisher(Odometry, 'odom', OUTPUT_QOS)
        self._pub_velocity = node.create_publisher(TwistStamped, 'velocity', OUTPUT_QOS)
        self._pub_accel = node.create_publisher(AccelStamped, 'accel', OUTPUT_QOS)
        self._pub_wrench = node.create_publisher(WrenchStamped, 'wrench', OUTPUT_QOS)
        self._odom = Odometry()
        self._odom.header.frame_id = ODOM_FRAME
        self._odom.child_frame_id = BASE_FRAME
        self._odom.pose.pose.orientation.w = 1.0
        self._odom.twist.covariance[0] = self.model.channels['speed'].variance
        self._velocity = TwistStamped()
        self._accel = AccelStamped()
        self._wrench = WrenchStamped()
        for msg in (self._velocity, self._accel, self._wrench):
            msg.header.frame_id = BASE_FRAME

    def reset(self) -> None:
        """Back to the start (the same noise again; queued samples dropped)."""
        self.model.reset()

    def publish(self, tick_ns: int, state) -> None:
        """Sample the true values of this tick (a ``SimState``); publish what is due."""
        true = {'speed': state.speed_m_per_s, 'wheel_speed': state.wheel_speed_rad_per_s,
                'acceleration': state.acceleration_m_per_s2,
                'tractive_force': state.tractive_force_n,
                'engine_speed': state.engine_speed_rad_per_s, 'slip': state.slip}
        for name, (pub, msg) in self._truth.items():
            if pub.get_subscription_count():
                msg.data = float(true[name])
                pub.publish(msg)
        due = self.model.sample(tick_ns, true, {'speed': float(state.distance_m)})
        # Messages are reused: publish() serialises synchronously.
        for name, (pub, msg) in self._plain.items():
            sample = due.get(name)
            if sample is not None:
                msg.data = sample.value
                pub.publish(msg)
        speed = due.get('speed')
        if speed is not None:
            odom = self._odom
            _stamp(odom.header, speed.stamp_ns)
            odom.pose.pose.position.x = speed.extra
            odom.twist.twist.linear.x = speed.value
            self._pub_odom.publish(odom)
            if self._pub_velocity.get_subscription_count():
                _stamp(self._velocity.header, speed.stamp_ns)
                self._velocity.twist.linear.x = speed.value
                self._pub_velocity.publish(self._velocity)
        accel = due.get('acceleration')
        if accel is not None and self._pub_accel.get_subscription_count():
            _stamp(self._accel.header, accel.stamp_ns)
            self._accel.accel.linear.x = accel.value
            self._pub_accel.publish(self._accel)
        force = due.get('tractive_force')
        if force is not None and self._pub_wrench.get_subscription_count():
            _stamp(self._wrench.header, force.stamp_ns)
            self._wrench.wrench.force.x = force.value
            self._pub_wrench.publish(self._wrench)
