"""The package's vocabulary, defined once: topics, message types, QoS, frames, units, channels.

Everything a node, a tool, the demo or the bag and CSV I/O says to the outside world is named
here, and only here:

* **time and unit constants**: :data:`NS_PER_S`, :data:`RPM_TO_RAD_PER_S` /
  :data:`RAD_PER_S_TO_RPM`, :data:`M_PER_S_TO_KM_PER_H` / :data:`KM_PER_H_TO_M_PER_S`.  The model
  works in SI (m/s, rad/s); rpm and km/h appear only at the edges (configs, reports, plots).
* **message types** (ROS 2 type names, as rosbag2 writes them): :data:`FLOAT64`, :data:`INT8`,
  :data:`STRING`, :data:`ODOMETRY`, :data:`JOINT_STATE`, :data:`CLOCK`.
* **topics** (relative names, so a namespace or a remap moves them; ``/clock`` is absolute):
  :data:`INPUT_TOPICS` (the sim's four inputs), :data:`OUTPUT_TOPICS` (what the sim publishes,
  :data:`ENERGY_TOPICS` among them), :data:`RESULT_BAG_TOPICS` (a result bag: the outputs plus
  ``acceleration`` and ``fuel_used``),
  :data:`COASTDOWN_RECORDED_TOPICS`, the coast-down node's own ``~/run_marker`` and
  ``~/metadata``.
* **QoS** as plain data (:class:`QosSpec`); :func:`rclpy_qos` turns one into an
  ``rclpy.qos.QoSProfile`` (rclpy is imported only then, so this module stays importable by the
  physics layer and by tools that run without ROS).
* **frames and joints** of ``odom`` and ``joint_states``.
* **channel names** of results, CSV columns and sweep tables, in one grammar, lowercase
  ``<name>_<unit>`` (``slip``, ``gear`` and the ratios carry no unit): :data:`RESULT_CHANNELS`,
  :data:`INPUT_CHANNELS`, the later energy channels, and :data:`DEPRECATED_CHANNELS`, the
  names used before (accepted on read with a one-line deprecation warning).

This module imports nothing from the package: every layer may import it.
"""

from __future__ import annotations

import math
from typing import Dict, NamedTuple

__all__ = [
    'NS_PER_S', 'RPM_TO_RAD_PER_S', 'RAD_PER_S_TO_RPM', 'M_PER_S_TO_KM_PER_H',
    'KM_PER_H_TO_M_PER_S',
    'FLOAT64', 'INT8', 'STRING', 'ODOMETRY', 'JOINT_STATE', 'CLOCK', 'DIAGNOSTIC_ARRAY',
    'TWIST_STAMPED', 'ACCEL_STAMPED', 'WRENCH_STAMPED', 'STAMPED_OUTPUT_TOPICS',
    'GROUND_TRUTH_TOPICS', 'GROUND_TRUTH_PREFIX', 'SENSED_OUTPUTS',
    'INPUT_TOPICS', 'ENERGY_TOPICS', 'OUTPUT_TOPICS', 'RESULT_BAG_TOPICS',
    'COASTDOWN_RECORDED_TOPICS',
    'CLOCK_TOPIC', 'RUN_MARKER_TOPIC', 'METADATA_TOPIC', 'METADATA_TOPIC_SUFFIX', 'RESET_SERVICE',
    'STEP_SERVICE', 'STEP_TOPIC', 'DIAGNOSTICS_TOPIC',
    'ODOM_FRAME', 'BASE_FRAME', 'JOINT_NAMES',
    'QosSpec', 'INPUT_QOS', 'OUTPUT_QOS', 'CLOCK_QOS', 'CLOCK_SUB_QOS', 'RECORD_QOS',
    'MARKER_QOS', 'METADATA_QOS', 'rclpy_qos',
    'TIME_S', 'SPEED_M_PER_S', 'WHEEL_SPEED_RAD_PER_S', 'TRACTIVE_FORCE_N', 'SLIP',
    'ENGINE_SPEED_RAD_PER_S', 'GEAR', 'DISTANCE_M', 'ACCELERATION_M_PER_S2', 'THROTTLE', 'BRAKE',
    'ROAD_GRADE', 'FUEL_RATE_G_PER_S', 'FUEL_G', 'BATTERY_POWER_W', 'BATTERY_SOC',
    'INPUT_CHANNELS', 'RESULT_CHANNELS', 'ENERGY_CHANNELS', 'DEPRECATED_CHANNELS',
    'channel_for',
]

# -- time and units ------------------------------------------------------------------------
NS_PER_S = 1_000_000_000                    # int: log times and stamps are int nanoseconds
RPM_TO_RAD_PER_S = 2.0 * math.pi / 60.0     # rad/s in one rpm
RAD_PER_S_TO_RPM = 60.0 / (2.0 * math.pi)   # rpm in one rad/s
M_PER_S_TO_KM_PER_H = 3.6                   # km/h in one m/s (exact)
KM_PER_H_TO_M_PER_S = 1.0 / 3.6             # m/s in one km/h

# -- message types -------------------------------------------------------------------------
FLOAT64 = 'std_msgs/msg/Float64'
INT8 = 'std_msgs/msg/Int8'
STRING = 'std_msgs/msg/String'
ODOMETRY = 'nav_msgs/msg/Odometry'
JOINT_STATE = 'sensor_msgs/msg/JointState'
CLOCK = 'rosgraph_msgs/msg/Clock'
DIAGNOSTIC_ARRAY = 'diagnostic_msgs/msg/DiagnosticArray'
TWIST_STAMPED = 'geometry_msgs/msg/TwistStamped'
ACCEL_STAMPED = 'geometry_msgs/msg/AccelStamped'
WRENCH_STAMPED = 'geometry_msgs/msg/WrenchStamped'

# -- topics --------------------------------------------------------------------------------
#: The sim's inputs (and a pedal-cycle bag's topics), in the order of a pedal CSV.
INPUT_TOPICS: Dict[str, str] = {'throttle': FLOAT64, 'brake': FLOAT64, 'gear': INT8,
                                'road_grade': FLOAT64}
#: The sim's energy outputs: ``fuel_rate`` (g/s), ``battery_power`` (W at the battery
#: terminals, positive discharging), ``battery_soc`` (0..1); 0 where the powertrain has no
#: such source (no fuel on an electric car, no traction battery on an engine car).
ENERGY_TOPICS: Dict[str, str] = {'fuel_rate': FLOAT64, 'battery_power': FLOAT64,
                                 'battery_soc': FLOAT64}
#: What the sim publishes at ``rate_hz`` (``/clock`` aside).
OUTPUT_TOPICS: Dict[str, str] = {
    'speed': FLOAT64, 'wheel_speed': FLOAT64, 'tractive_force': FLOAT64, 'slip': FLOAT64,
    'engine_speed': FLOAT64, 'current_gear': INT8, 'odom': ODOMETRY, 'joint_states': JOINT_STATE,
    **ENERGY_TOPICS,
}
#: A result bag: the sim's outputs plus ``acceleration`` (m/s^2) and ``fuel_used`` (g burnt
#: since the start, what the sim reports in /diagnostics), so CSV -> bag -> CSV is exact.
RESULT_BAG_TOPICS: Dict[str, str] = {**OUTPUT_TOPICS, 'acceleration': FLOAT64,
                                     'fuel_used': FLOAT64}
#: Stamped outputs of the sim (frame ``base_link``; the stamp is when the value was true, see
#: ``io/sensors.py``): ``velocity`` twist.linear.x = speed (m/s), ``accel`` accel.linear.x =
#: acceleration (m/s^2), ``wrench`` force.x = tractive force (N).
STAMPED_OUTPUT_TOPICS: Dict[str, str] = {'velocity': TWIST_STAMPED, 'accel': ACCEL_STAMPED,
                                         'wrench': WRENCH_STAMPED}
#: The true values of the sensed outputs (Float64, SI), published every tick without sensor
#: model, under the sim's private namespace: ``~/ground_truth/<output>``.
#: The outputs with a sensor model (``sensors.<output>.*``) and their units, in seed order
#: (append only: the position seeds the output's noise).
SENSED_OUTPUTS: Dict[str, str] = {
    'speed': 'm/s', 'wheel_speed': 'rad/s', 'acceleration': 'm/s^2', 'tractive_force': 'N',
    'engine_speed': 'rad/s', 'slip': '',
}
GROUND_TRUTH_PREFIX = '~/ground_truth/'
GROUND_TRUTH_TOPICS: Dict[str, str] = {GROUND_TRUTH_PREFIX + name: FLOAT64
                                       for name in SENSED_OUTPUTS}
#: The sim outputs the coast-down node records (besides its inputs and its own topics).
COASTDOWN_RECORDED_TOPICS: Dict[str, str] = {
    name: OUTPUT_TOPICS[name] for name in ('speed', 'wheel_speed', 'tractive_force',
                                           'current_gear')}
CLOCK_TOPIC = '/clock'
RUN_MARKER_TOPIC = '~/run_marker'           # the coast-down node's run markers (JSON String)
METADATA_TOPIC = '~/metadata'               # a tool's bag metadata (JSON String)
METADATA_TOPIC_SUFFIX = 'metadata'          # the last name of every metadata topic
RESET_SERVICE = '~/reset'                   # std_srvs/srv/Trigger on the sim
STEP_SERVICE = '~/step'                     # std_srvs/srv/Trigger: one lockstep tick
STEP_TOPIC = 'step'                         # std_msgs/msg/Empty: one lockstep tick per message
DIAGNOSTICS_TOPIC = '/diagnostics'          # diagnostic_msgs/DiagnosticArray, absolute (ROS)

# -- frames and joints ---------------------------------------------------------------------
ODOM_FRAME = 'odom'
BASE_FRAME = 'base_link'
JOINT_NAMES = ('front_wheel_joint', 'rear_wheel_joint', 'engine_joint')


# -- QoS -----------------------------------------------------------------------------------
class QosSpec(NamedTuple):
    """A QoS profile as plain data; :func:`rclpy_qos` builds the rclpy object.

    ``reliability`` is ``'reliable'`` or ``'best_effort'``; ``durability`` ``'volatile'`` or
    ``'transient_local'``; the history is always keep-last ``depth``.
    """

    depth: int
    reliability: str = 'reliable'
    durability: str = 'volatile'

    @property
    def transient_local(self) -> bool:
        return self.durability == 'transient_local'


#: Driver inputs: reliable, keep the last few (matches ``ros2 topic pub`` and rclpy defaults).
INPUT_QOS = QosSpec(10)
#: Outputs as subscribed (and as a bag records their profile): reliable, keep the last 10 (a
#: default subscriber and ``ros2 topic echo`` both match).
OUTPUT_QOS = QosSpec(10)
#: The sim's outputs and ``/clock`` as published: reliable (it serves best-effort and reliable
#: subscribers of any depth alike) with a writer history deep enough that a reliable recorder
#: stalled for a few seconds (a loaded machine: the coast-down node) is re-sent every sample it
#: missed. With keep-last 10 (outputs) and 1 (``/clock``) a 2 s stall of the coast-down node at
#: ``real_time_factor`` 8 lost 16 s of samples and doubled stamps (only the newest were left to
#: re-send); at 1000, as deep as :data:`RECORD_QOS`, it loses none.
SIM_OUTPUT_QOS = QosSpec(1000)
CLOCK_QOS = SIM_OUTPUT_QOS
#: ``/clock`` as subscribed: best effort matches every clock publisher.
CLOCK_SUB_QOS = QosSpec(1, 'best_effort')
#: Recording: reliable and deep enough that a burst from a fast sim is queued, not dropped.
RECORD_QOS = QosSpec(1000)
#: Run markers: latched, so a monitor started late still gets the test's history.
MARKER_QOS = QosSpec(100, durability='transient_local')
#: Metadata: latched, the newest only.
METADATA_QOS = QosSpec(1, durability='transient_local')


def rclpy_qos(spec: QosSpec):
    """The ``rclpy.qos.QoSProfile`` of ``spec`` (imports rclpy; call it from node code)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=spec.depth,
                      reliability=ReliabilityPolicy[spec.reliability.upper()],
                      durability=DurabilityPolicy[spec.durability.upper()])


# -- channels (results, CSV columns, sweep tables): <name>_<unit> --------------------------
TIME_S = 'time_s'
SPEED_M_PER_S = 'speed_m_per_s'
WHEEL_SPEED_RAD_PER_S = 'wheel_speed_rad_per_s'
TRACTIVE_FORCE_N = 'tractive_force_n'
SLIP = 'slip'                               # ratio, -1..1
ENGINE_SPEED_RAD_PER_S = 'engine_speed_rad_per_s'
GEAR = 'gear'                               # 0 neutral, 1..N
DISTANCE_M = 'distance_m'
ACCELERATION_M_PER_S2 = 'acceleration_m_per_s2'
THROTTLE = 'throttle'                       # pedal 0..1
BRAKE = 'brake'                             # pedal 0..1
ROAD_GRADE = 'road_grade'                   # rise/run, positive uphill
FUEL_RATE_G_PER_S = 'fuel_rate_g_per_s'
FUEL_G = 'fuel_g'                           # cumulative
BATTERY_POWER_W = 'battery_power_w'         # positive when discharging
BATTERY_SOC = 'battery_soc'                 # state of charge 0..1

#: A pedal cycle (input CSV header ``time_s,throttle,brake,gear,road_grade``).
INPUT_CHANNELS = (TIME_S, THROTTLE, BRAKE, GEAR, ROAD_GRADE)
#: A simulation result (output CSV header, in this order).
RESULT_CHANNELS = (TIME_S, SPEED_M_PER_S, WHEEL_SPEED_RAD_PER_S, TRACTIVE_FORCE_N, SLIP,
                   ENGINE_SPEED_RAD_PER_S, GEAR, DISTANCE_M, ACCELERATION_M_PER_S2)
#: The energy channels the fuel and battery components add to a result.
ENERGY_CHANNELS = (FUEL_RATE_G_PER_S, FUEL_G, BATTERY_POWER_W, BATTERY_SOC)
#: Names used before the ``<name>_<unit>`` grammar -> their channel (accepted on read, warned).
DEPRECATED_CHANNELS: Dict[str, str] = {
    'time': TIME_S, 'speed': SPEED_M_PER_S, 'wheel_speed': WHEEL_SPEED_RAD_PER_S,
    'tractive_force': TRACTIVE_FORCE_N, 'engine_speed': ENGINE_SPEED_RAD_PER_S,
    'distance': DISTANCE_M, 'acceleration': ACCELERATION_M_PER_S2,
}


def channel_for(name: str) -> str:
    """The channel name for ``name``: itself, or the new name of a deprecated one."""
    return DEPRECATED_CHANNELS.get(name, name)
