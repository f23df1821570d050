"""The ``cruise`` node: a speed controller that drives the sim from a speed command.

``ros2 run vehicle_longdyn cruise`` (in the sim's namespace: ``--ros-args -r __ns:=/car1``)

Subscribes ``cmd_speed`` (std_msgs/Float64, m/s) and, optionally, ``cmd_accel``
(std_msgs/Float64, m/s^2, the feedforward of a speed profile), and the sim's ``speed``,
``current_gear`` and (with ``grade_feedforward``) ``road_grade``; publishes the sim's inputs
``throttle``, ``brake`` (Float64) and ``gear`` (Int8) every control period
(``control_rate_hz`` on the node clock, so sim time with ``use_sim_time``) and its health on
``/diagnostics``. Every topic is relative, so the node shares the namespace of its sim.

The control law is the driver model's, :meth:`vehicle_longdyn.driver.controller.Driver.control`
(feedforward from road load and inertia, PI with anti-windup, the brake band, the gear
strategy): the node only feeds it the target of :class:`~vehicle_longdyn.driver.command.
SpeedCommand` (commands held, clamped to what the vehicle can do, and, without a command for
``cmd_timeout_s``, a ramp down to a stop at ``stop_decel_m_per_s2``).

The node needs no vehicle config: at start it reads every parameter of ``sim_node`` through
the sim's parameter services (``list_parameters`` + ``get_parameters``, what ``ros2 param
dump`` does) and builds the vehicle from them. Until then it publishes nothing; when the sim
does not answer within ``sim_timeout_s`` (wall time) it exits with status 1.
"""

from __future__ import annotations

from array import array
import math
import time
from typing import Any, Dict, Optional

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.task import Future
from std_msgs.msg import Float64, Int8

from vehicle_longdyn.analysis.grades import balance_points
from vehicle_longdyn.driver.command import CommandLimits, SpeedCommand
from vehicle_longdyn.driver.controller import Driver
from vehicle_longdyn.interfaces import NS_PER_S
from vehicle_longdyn.io.config import ConfigError, VEHICLE_PARAMETERS
from vehicle_longdyn.nodes.common import INPUT_QOS, one_line, OUTPUT_QOS, run_node, Throttle
from vehicle_longdyn.nodes.diagnostics import DiagnosticsPublisher, ERROR, HealthCounters, OK, WARN
from vehicle_longdyn.nodes.help import NodeHelp
from vehicle_longdyn.nodes.parameters import declare_parameters
from vehicle_longdyn.nodes.settings import (COASTDOWN_PARAMETERS, CRUISE_PARAMETERS,
                                            SIM_PARAMETERS)

WARN_PERIOD_S = 2.0         # throttled warnings: at most one per key and period
SUPERVISION_PERIOD_S = 0.1  # wall timer: the sim's parameter services
FEEDBACK_TIMEOUT_S = 1.0    # no speed from the sim for this long (node clock): throttle off


def vehicle_limits(driver: Driver) -> CommandLimits:
    """What the vehicle can do: top speed (balance points), full-load and full-brake accel."""
    config = driver.config
    top = max(limit.max_speed_m_per_s for limit in balance_points(config))
    accel = 0.0
    for gear in range(1, driver.n_gears + 1):
        kinematic = driver.w_max * driver.r / driver.ratios[gear - 1]
        for v in (0.0, 0.25 * kinematic, 0.5 * kinematic, 0.75 * kinematic):
            accel = max(accel, (driver.wot_force(gear, v) - driver.road_load(v))
                        / driver.m_eq(gear))
    decel = driver.brake_max_nm / driver.r / driver.m_neutral
    return CommandLimits(max_speed_m_per_s=top, max_accel_m_per_s2=accel,
                         max_decel_m_per_s2=decel)


class CruiseNode(Node):
    """Speed controller node (see the module docstring)."""

    def __init__(self, node_name: str = 'cruise', **kwargs):
        super().__init__(node_name, **kwargs)
        (self.settings,) = declare_parameters(
            self, CRUISE_PARAMETERS, tolerate=SIM_PARAMETERS + COASTDOWN_PARAMETERS,
            parameter_overrides=kwargs.get('parameter_overrides'),
            cli_args=kwargs.get('cli_args'),
            use_global_arguments=kwargs.get('use_global_arguments', True))
        s = self.settings
        self.failed = Future()
        self.exit_status = 0
        self.driver: Optional[Driver] = None
        self.command: Optional[SpeedCommand] = None
        self._state = None
        self._warn = Throttle(WARN_PERIOD_S)
        self._health = HealthCounters()
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._wall_start = time.monotonic()
        self._request: Optional[Future] = None
        self._request_since = 0.0
        self._pending_commands = []      # commands that arrive before the vehicle is known

        self._speed: Optional[float] = None
        self._speed_ns: Optional[int] = None
        self._engaged = 0
        self._grade = 0.0
        self._last_t: Optional[float] = None
        self._out = (0.0, 0.0, 0)
        self._target = math.nan
        self._commanded = False
        self._ticks = 0
        self._report_ticks, self._report_ns = 0, None

        self._sim_name = (s.sim_node if s.sim_node.startswith('/') else
                          self.resolve_topic_name(s.sim_node))
        self._params = AsyncParameterClient(self, self._sim_name)

        self.create_subscription(Float64, 'cmd_speed', self._on_cmd_speed, INPUT_QOS)
        self.create_subscription(Float64, 'cmd_accel', self._on_cmd_accel, INPUT_QOS)
        self.create_subscription(Float64, 'speed', self._on_speed, OUTPUT_QOS)
        self.create_subscription(Int8, 'current_gear', self._on_gear, OUTPUT_QOS)
        if s.grade_feedforward:
            self.create_subscription(Float64, 'road_grade', self._on_grade, INPUT_QOS)
        self._pub_throttle = self.create_publisher(Float64, 'throttle', INPUT_QOS)
        self._pub_brake = self.create_publisher(Float64, 'brake', INPUT_QOS)
        self._pub_gear = self.create_publisher(Int8, 'gear', INPUT_QOS)
        self._diagnostics = DiagnosticsPublisher(self, self._health_report)
        self._supervisor = self.create_timer(SUPERVISION_PERIOD_S, self._supervise,
                                             clock=self._wall)
        self._control_timer = None
        self.get_logger().info(f'cruise: waiting for the parameters of {self._sim_name} '
                               f'(up to {s.sim_timeout_s:g} s)')

    # ------------------------------------------------------------------ learning the vehicle
    def _supervise(self) -> None:
        """Wall timer: list, then read, the sim's parameters; give up after sim_timeout_s."""
        s = self.settings
        if self.driver is not None or self.failed.done():
            self.destroy_timer(self._supervisor)
            return
        if self._request is not None:
            if not self._request.done():
                if time.monotonic() - self._request_since > s.sim_timeout_s:
                    self._fail(f'{self._sim_name} did not answer within sim_timeout_s = '
                               f'{s.sim_timeout_s:g} s')
                return
            future, self._request = self._request, None
            try:
                response = future.result()
            except Exception as exc:  # noqa: BLE001 - a failed service call, one line
                self._fail(f'reading the parameters of {self._sim_name} failed: '
                           f'{one_line(exc)}')
                return
            if hasattr(response, 'result'):          # ListParameters: now read them
                names = [n for n in response.result.names if n in VEHICLE_PARAMETERS.names]
                self._names = names
                self._ask(self._params.get_parameters(names))
            else:
                self._learn({name: parameter_value_to_python(value)
                             for name, value in zip(self._names, response.values)
                             if value.type})
            return
        if self._params.services_are_ready():
            self._ask(self._params.list_parameters())
        elif time.monotonic() - self._wall_start > s.sim_timeout_s:
            self._fail(f'sim node {self._sim_name} not found within sim_timeout_s = '
                       f'{s.sim_timeout_s:g} s: start it first (or set sim_node)')

    def _ask(self, future: Future) -> None:
        self._request = future
        self._request_since = time.monotonic()

    def _learn(self, values: Dict[str, Any]) -> None:
        flat = {name: list(v) if isinstance(v, (list, tuple, array)) else v
                for name, v in values.items()}
        if not flat:
            self._fail(f'{self._sim_name} has no vehicle parameters: is it a vehicle_longdyn '
                       'sim?')
            return
        try:
            config = VEHICLE_PARAMETERS.from_flat(flat)
        except ConfigError as exc:
            self._fail(f'the vehicle of {self._sim_name} is invalid: {one_line(exc)}')
            return
        s = self.settings
        self.driver = Driver(config, s.driver_params())
        limits = vehicle_limits(self.driver)
        self.command = SpeedCommand(limits, s.cmd_timeout_s,
                                    accel_limit_m_per_s2=s.accel_limit_m_per_s2,
                                    decel_limit_m_per_s2=s.decel_limit_m_per_s2,
                                    stop_decel_m_per_s2=s.stop_decel_m_per_s2,
                                    lead_m_per_s=s.target_lead_m_per_s)
        self._state = self.driver.initial_state(int(config.initial.gear))
        self._engaged = int(config.initial.gear)
        for kind, value, t in self._pending_commands:
            self._take(kind, value, t)
        self._pending_commands.clear()
        self._control_timer = self.create_timer(1.0 / s.control_rate_hz, self._control)
        self.get_logger().info(
            f'cruise: vehicle of {self._sim_name}: {config.powertrain_type}, '
            f'{config.n_gears} gear(s) {config.gearbox.mode}, {self.driver.mass:g} kg; '
            f'top speed {limits.max_speed_m_per_s:.2f} m/s, accel up to '
            f'{limits.max_accel_m_per_s2:.2f} m/s^2, braking up to '
            f'{limits.max_decel_m_per_s2:.2f} m/s^2; control at {s.control_rate_hz:g} Hz')

    def _fail(self, text: str) -> None:
        self.get_logger().error(text)
        self._health.warn('failed', text)
        self.exit_status = 1
        if not self.failed.done():
            self.failed.set_result(1)

    # ------------------------------------------------------------------ inputs
    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds / NS_PER_S

    def _warn_throttled(self, key: str, text: str) -> None:
        kind = key.rpartition('.')[2]
        self._health.count({'nonfinite': 'cmds_dropped', 'low': 'cmds_clamped',
                            'high': 'cmds_clamped'}.get(kind, 'warnings'))
        self._health.warn(key, text)
        if self._warn.ready(key):
            more = self._warn.take_suppressed(key)
            suffix = f' ({more} more since the last warning)' if more else ''
            self.get_logger().warning(text + suffix)

    def _take(self, kind: str, value: float, t: float) -> None:
        setter = self.command.set_speed if kind == 'speed' else self.command.set_accel
        warning = setter(value, t)
        if warning is not None:
            self._warn_throttled(*warning)

    def _on_cmd(self, kind: str, value: float) -> None:
        if self.command is None:
            self._pending_commands.append((kind, value, self._now_s()))
            del self._pending_commands[:-2]
        else:
            self._take(kind, value, self._now_s())

    def _on_cmd_speed(self, msg: Float64) -> None:
        self._on_cmd('speed', msg.data)

    def _on_cmd_accel(self, msg: Float64) -> None:
        self._on_cmd('accel', msg.data)

    def _on_speed(self, msg: Float64) -> None:
        if math.isfinite(msg.data):
            self._speed = msg.data
            self._speed_ns = self.get_clock().now().nanoseconds

    def _on_gear(self, msg: Int8) -> None:
        self._engaged = int(msg.data)

    def _on_grade(self, msg: Float64) -> None:
        if math.isfinite(msg.data):
            self._grade = msg.data

    # ------------------------------------------------------------------ control
    def _control(self) -> None:
        """One control period: the driver model's control law on the latest measurements."""
        if not self.context.ok() or self.driver is None:
            return
        now_ns = self.get_clock().now().nanoseconds
        t = now_ns / NS_PER_S
        if self._last_t is not None and t < self._last_t:
            self.get_logger().info('the clock jumped back: the controller starts over')
            self._state = self.driver.initial_state(self._engaged)
            self.command.restart()
            self._speed_ns = None
        self._last_t = t
        if self._speed_ns is None or (now_ns - self._speed_ns) / NS_PER_S > FEEDBACK_TIMEOUT_S:
            if self._speed_ns is not None:
                self._health.count('feedback_timeouts')
                self._warn_throttled('feedback', f'no speed from the sim for '
                                                 f'{FEEDBACK_TIMEOUT_S:g} s: throttle released')
                self._pub_throttle.publish(Float64(data=0.0))
            return
        self._ticks += 1
        v = self._speed
        ref, refs, self._commanded = self.command.target(t, v)
        self._target = ref(t)
        grade_force = 0.0
        if self.settings.grade_feedforward:
            d = self.driver
            grade_force = d.mass * d.config.environment.gravity_m_per_s2 \
                * math.sin(math.atan(self._grade))
        throttle, brake, gear = self.driver.control(self._state, t, v, self._engaged, ref, refs,
                                                    grade_force)
        self._out = (throttle, brake, gear)
        self._pub_gear.publish(Int8(data=int(gear)))
        self._pub_brake.publish(Float64(data=float(brake)))
        self._pub_throttle.publish(Float64(data=float(throttle)))

    # ------------------------------------------------------------------ diagnostics
    def _health_report(self, elapsed_s: float):
        """The cruise node's DiagnosticStatus: (level, message, values); docs/interfaces.md."""
        s = self.settings
        now_ns = self.get_clock().now().nanoseconds
        rate = (self._ticks - self._report_ticks) / elapsed_s
        rtf = 0.0 if self._report_ns is None else \
            (now_ns - self._report_ns) / NS_PER_S / elapsed_s
        self._report_ticks, self._report_ns = self._ticks, now_ns
        window = self._health.take_window()
        total = self._health.total
        problems = []
        level = OK
        if self.failed.done():
            level = ERROR
            problems.append(self._health.warnings.get('failed', (0, 'failed'))[1])
        elif self.driver is None:
            problems.append(f'waiting for the parameters of {self._sim_name}')
        elif self._speed_ns is None:
            problems.append('waiting for speed from the sim')
        elif rate == 0.0:
            problems.append('the clock is stopped: no control period in the last period')
        elif rate < 0.9 * s.control_rate_hz * max(rtf, 1e-9) and rtf > 0.0:
            problems.append(f'{rate:.1f} control periods/s, below '
                            f'{s.control_rate_hz * rtf:.3g}')
        command = self.command
        timed_out = command is not None and command.timeouts and not self._commanded \
            and command.speed_time_s is not None
        if timed_out:
            problems.append(f'no cmd_speed for {s.cmd_timeout_s:g} s: braking to a stop')
        for key, what in (('cmds_clamped', 'commands clamped'),
                          ('cmds_dropped', 'commands dropped'),
                          ('feedback_timeouts', 'speed feedback timeouts')):
            if window.get(key):
                problems.append(f'{window[key]} {what}')
        if problems and level == OK:
            level = WARN
        if problems:
            message = '; '.join(problems)
        elif self._commanded:
            message = 'tracking cmd_speed'
        else:
            message = 'no command: braking to a stop and holding'
        throttle, brake, gear = self._out
        values = {
            'sim_node': self._sim_name, 'vehicle_known': self.driver is not None,
            'control_rate_hz': s.control_rate_hz, 'achieved_rate_hz': rate,
            'real_time_factor': rtf, 'clock_stopped': self.driver is not None and rate == 0.0,
            'commanded': self._commanded,
            'cmd_speed_m_per_s': (command.speed_m_per_s if command is not None
                                  and command.speed_m_per_s is not None else math.nan),
            'target_speed_m_per_s': self._target,
            'speed_m_per_s': self._speed if self._speed is not None else math.nan,
            'speed_error_m_per_s': (self._target - self._speed if self._speed is not None
                                    else math.nan),
            'throttle': throttle, 'brake': brake, 'gear': gear,
            'cmd_timeouts': command.timeouts if command is not None else 0,
            'cmds_clamped': total.get('cmds_clamped', 0),
            'cmds_dropped': total.get('cmds_dropped', 0),
            'feedback_timeouts': total.get('feedback_timeouts', 0),
            'warnings': ' | '.join(self._health.active_warnings()),
        }
        return level, message, values


HELP = NodeHelp.of_node(
    'cruise', CRUISE_PARAMETERS,
    summary='A speed controller for the sim: subscribes cmd_speed (std_msgs/Float64, m/s) and, '
            'optionally, cmd_accel (m/s^2), and the speed and current_gear of the sim; '
            'publishes throttle, brake (Float64) and gear (Int8) at control_rate_hz with the '
            'control law of the driver model, and /diagnostics (1 Hz). It reads the vehicle '
            'from the parameters of the sim (sim_node) and needs no config of its own. Without '
            'a command for cmd_timeout_s it releases the throttle and brakes to a stop. Ctrl-C '
            'stops it (exit 0); exit 1 when the sim is not found, 2 on bad parameters.')
#: The node's parameters as (name, default, metadata) triples (for --help and the docs).
settings_specs = HELP.parameters


def main(args=None) -> int:
    """``ros2 run vehicle_longdyn cruise`` (0 on Ctrl-C, 1 without a sim, 2 on bad parameters)."""
    return run_node(CruiseNode, args=args, prog='cruise', until=lambda node: node.failed,
                    exit_status=lambda node: node.exit_status, node_help=HELP)


if __name__ == '__main__':
    raise SystemExit(main())
