"""The sim's sensed outputs on ROS: the sensor model (``io/sensors.py``) applied per tick.

Publishes, per tick, what the sensors report: ``speed``, ``wheel_speed``, ``tractive_force``,
``slip``, ``engine_speed`` (std_msgs/Float64), ``odom`` (nav_msgs/Odometry: pose x = the true
distance at the time the speed was true, twist x = the measured speed, twist covariance [0]
its variance), the stamped ``velocity`` (TwistStamped), ``accel`` (AccelStamped) and
``wrench`` (WrenchStamped, force x = tractive force), and the true values on
``~/ground_truth/<output>``. A stamp is the time the value was true; an output with latency
is published that many ticks later (nothing until then).

Every message is kept preserialized and published raw (nodes/raw_output.py); the values
of a tick are copied into them by the node's compiled tick (nodes/compiled_tick.py), except
the measurements of a sensor model that is on (patched here). The stamped and ground-truth
topics are published only while they have a subscriber (nobody sees the difference, since a
message without a subscriber goes nowhere).
"""

from __future__ import annotations

from geometry_msgs.msg import AccelStamped, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from std_msgs.msg import Float64

from vehicle_longdyn.interfaces import (BASE_FRAME, GROUND_TRUTH_PREFIX, NS_PER_S, ODOM_FRAME,
                                        SENSED_OUTPUTS)
from vehicle_longdyn.io.sensors import SensorModel
from vehicle_longdyn.nodes.common import SIM_OUTPUT_QOS
from vehicle_longdyn.nodes.raw_output import RawOutput

PLAIN = ('speed', 'wheel_speed', 'tractive_force', 'slip', 'engine_speed')   # Float64 topics


STAMP = ('header.stamp.sec', 'header.stamp.nanosec')


class SensedOutputs:
    """Publishers and preserialized messages of the sensed outputs of one sim node."""

    def __init__(self, node, settings, rate_hz: float):
        self.model = SensorModel(settings, rate_hz)
        for name, asked, applied in self.model.rounded:
            node.get_logger().info(f'{name} = {asked:g} s is applied as {applied:g} s (whole '
                                   f'ticks of 1 / rate_hz)')
        self._plain = {name: RawOutput(node, Float64, name, SIM_OUTPUT_QOS) for name in PLAIN}
        self._truth = {name: RawOutput(node, Float64, GROUND_TRUTH_PREFIX + name, SIM_OUTPUT_QOS,
                                       on_demand=True)
                       for name in SENSED_OUTPUTS}
        odom = Odometry()
        odom.header.frame_id = ODOM_FRAME
        odom.child_frame_id = BASE_FRAME
        odom.pose.pose.orientation.w = 1.0
        odom.twist.covariance[0] = self.model.channels['speed'].variance
        self._odom = RawOutput(node, Odometry, 'odom', SIM_OUTPUT_QOS, odom,
                               STAMP + ('pose.pose.position.x', 'twist.twist.linear.x'))
        self._velocity, self._accel, self._wrench = (
            RawOutput(node, msg_type, topic, SIM_OUTPUT_QOS, _in_base_frame(msg_type()),
                      STAMP + (field,), on_demand=True)
            for msg_type, topic, field in ((TwistStamped, 'velocity', 'twist.linear.x'),
                                           (AccelStamped, 'accel', 'accel.linear.x'),
                                           (WrenchStamped, 'wrench', 'wrench.force.x')))

    def reset(self) -> None:
        """Back to the start (the same noise again; queued samples dropped)."""
        self.model.reset()

    def bindings(self):
        """``(output, value names)`` of every output for the node's
        :class:`~vehicle_longdyn.nodes.compiled_tick.OutputFrame`, in publication order: the
        true values always; the sensed ones too when every sensor is ideal (the measurement is
        then the true value of the tick), else None (:meth:`publish` patches them)."""
        ideal = self.model.ideal
        plain = [(out, (name if ideal else None,)) for name, out in self._plain.items()]
        stamp = ('sec', 'nanosec') if ideal else (None, None)
        sensed = [(self._odom, stamp + (('distance', 'speed') if ideal else (None, None))),
                  (self._velocity, stamp + ('speed' if ideal else None,)),
                  (self._accel, stamp + ('acceleration' if ideal else None,)),
                  (self._wrench, stamp + ('tractive_force' if ideal else None,))]
        return [(out, (name,)) for name, out in self._truth.items()] + plain + sensed

    def publish(self, tick_ns: int, values, index) -> None:
        """Publish the tick whose true values are ``values`` (positions ``index`` by name),
        already in the messages where :meth:`bindings` bound them; the sensor model samples
        them (every tick, listened or not, so the noise never depends on who listens)."""
        for out in self._truth.values():
            out.send()                     # on demand: only while someone listens
        if self.model.ideal:
            for out in self._plain.values():
                out.send()
            for out in (self._odom, self._velocity, self._accel, self._wrench):
                out.send()
            return
        true = {name: float(values[index[name]]) for name in SENSED_OUTPUTS}
        due = self.model.sample(tick_ns, true, {'speed': float(values[index['distance']])})
        for name, out in self._plain.items():
            sample = due.get(name)
            if sample is not None:
                out.publish(sample.value)
        speed = due.get('speed')
        if speed is not None:
            sec, nsec = divmod(speed.stamp_ns, NS_PER_S)
            self._odom.publish(sec, nsec, speed.extra, speed.value)
            self._velocity.publish(sec, nsec, speed.value)
        for out, name in ((self._accel, 'acceleration'), (self._wrench, 'tractive_force')):
            sample = due.get(name)
            if sample is not None:
                out.publish(*divmod(sample.stamp_ns, NS_PER_S), sample.value)


def _in_base_frame(msg):
    msg.header.frame_id = BASE_FRAME
    return msg
