"""The ``sim`` node: the physics core on ROS 2 at a fixed rate.

``ros2 run vehicle_longdyn sim --ros-args --params-file config/sedan.yaml``

A thin adapter: the four inputs hold the latest valid value (taken by the tick itself, so a
flood cannot delay it: nodes/inputs.py), and every publish tick (``rate_hz``) advances
:class:`~vehicle_longdyn.physics.model.Simulator` by exactly
``physics_rate_hz / rate_hz`` fixed steps and publishes every output with one stamp.

Time
----
* Default: paced by the node clock (``use_sim_time`` follows ``/clock``). Tick ``k`` belongs to
  clock time ``t_anchor + k / rate_hz``; when the timer runs late, the missing ticks are run
  (and published) in order, so no step is skipped or doubled. At most
  :data:`MAX_CATCHUP_TICKS` ticks are run per callback; a backlog beyond
  :data:`MAX_BACKLOG_S` (the machine cannot keep up, or the clock jumped) re-anchors the tick
  grid with a throttled warning. A clock that jumps back (a bag looping) re-anchors too.
* ``publish_clock: true``: the node owns time. Sim time starts at 0 and advances by exactly
  one physics step per step; ``/clock`` is published every tick before the outputs, and a
  steady (wall) timer paces it to ``real_time_factor`` (0 = as fast as possible).
* ``lockstep: true`` (with publish_clock): no timer; one tick per call of ``~/step``
  (std_srvs/Trigger, answered after the tick's outputs are published) or per message on
  ``step`` (std_msgs/Empty). A controller publishes its inputs, then steps: the inputs that
  have arrived are the tick's inputs, so a slow controller sees the same plant as a fast one.

The tick arithmetic is :class:`~vehicle_longdyn.nodes.tick_clock.TickClock`.

Every output of a tick carries the tick's time, which is the physics time in the clock's
frame (``header.stamp`` of ``odom``/``joint_states``; ``/clock`` itself with publish_clock).
"""

from __future__ import annotations

import math
import time
from typing import Optional

from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Empty, Float64, Int8
from std_srvs.srv import Trigger

from vehicle_longdyn.interfaces import (CLOCK_TOPIC, JOINT_NAMES, NS_PER_S, RESET_SERVICE,
                                        STEP_SERVICE, STEP_TOPIC)
from vehicle_longdyn.io.config import ConfigError
from vehicle_longdyn.nodes import compiled_tick as CT
from vehicle_longdyn.nodes.common import CLOCK_QOS, INPUT_QOS, SIM_OUTPUT_QOS, run_node, Throttle
from vehicle_longdyn.nodes.diagnostics import DiagnosticsPublisher, ERROR, HealthCounters, OK, WARN
from vehicle_longdyn.nodes.help import NodeHelp
from vehicle_longdyn.nodes.inputs import PolledInputs
from vehicle_longdyn.nodes.parameter_services import start_parameter_services
from vehicle_longdyn.nodes.parameters import (declare_parameters, runtime_parameter_names,
                                              with_changes)
from vehicle_longdyn.nodes.raw_output import RawOutput
from vehicle_longdyn.nodes.sensors import SensedOutputs
from vehicle_longdyn.nodes.settings import sim_parameter_specs, SIM_PARAMETERS
from vehicle_longdyn.nodes.tick_clock import Due, TickClock
from vehicle_longdyn.physics.fuel import FUELS
from vehicle_longdyn.physics.layout import compiled_by
from vehicle_longdyn.physics.params import ParameterError
from vehicle_longdyn.physics.model import Simulator
from vehicle_longdyn.physics.records import MAX_ABS_GRADE

WARN_PERIOD_S = 2.0             # throttled warnings: at most one per key and period
STOPPED_WARN_PERIOD_S = 10.0    # a stopped clock: one warning per this many seconds (wall)
MIN_WALL_PERIOD_S = 0.0005      # publish_clock pacing timer period floor (catch-up does the rest)
ENERGY_OUTPUTS = ('fuel_rate', 'battery_power', 'battery_soc')   # topic = the tick's value name
JOINT_FIELDS = ('header.stamp.sec', 'header.stamp.nanosec', 'position[0]', 'position[1]',
                'position[2]', 'velocity[0]', 'velocity[1]', 'velocity[2]')


def _joint_states() -> JointState:
    msg = JointState()
    msg.name = list(JOINT_NAMES)
    msg.position = [0.0] * len(JOINT_NAMES)
    msg.velocity = [0.0] * len(JOINT_NAMES)
    return msg


class SimNode(Node):
    """Vehicle longitudinal dynamics simulator node (see the module docstring)."""

    def __init__(self, node_name: str = 'sim', **kwargs):
        services = kwargs.pop('start_parameter_services', True)
        super().__init__(node_name, start_parameter_services=False, **kwargs)
        if services:    # rclpy's, hardened: no request ends the node (parameter_services.py)
            start_parameter_services(self)
        # Parameters first: a bad params file raises ConfigError before anything starts.
        self._config, self._settings, self._sensor_settings = declare_parameters(
            self, SIM_PARAMETERS, parameter_overrides=kwargs.get('parameter_overrides'),
            cli_args=kwargs.get('cli_args'),
            use_global_arguments=kwargs.get('use_global_arguments', True))
        physics_rate_hz = self._config.simulation.physics_rate_hz
        try:
            self._settings.check_rates(physics_rate_hz)
        except ParameterError as exc:
            raise ConfigError(str(exc)) from None
        node_cfg = self._settings
        self._steps_per_tick = int(round(physics_rate_hz / node_cfg.rate_hz))
        self._tick_period_s = 1.0 / node_cfg.rate_hz
        self._runtime_names = runtime_parameter_names(SIM_PARAMETERS)
        self._spec_names = frozenset().union(*(s.names for s in SIM_PARAMETERS))
        self._warn = Throttle(WARN_PERIOD_S)
        self._stopped_warn = Throttle(STOPPED_WARN_PERIOD_S)
        self._stopped_s = 0.0
        self._health = HealthCounters()
        self._behind = 0
        self._report_ticks, self._report_time_s = 0, 0.0

        self._sim = Simulator(self._config, physics_rate_hz=physics_rate_hz)
        self._reset_inputs()
        self.warm_up_s = self._warm_up(physics_rate_hz)

        # Tick bookkeeping (which ticks are due, their times): nodes/tick_clock.py.
        self._clock_ticks = TickClock(node_cfg.rate_hz, own_time=node_cfg.publish_clock,
                                      real_time_factor=node_cfg.real_time_factor)
        self._tick_ns = 0
        self._last_throttle_ns: Optional[int] = None
        self._throttle_fresh = False

        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)

        # The four inputs are taken by the tick itself, not by the executor (nodes/inputs.py):
        # a flood on them wakes nobody and cannot delay a tick.
        self._inputs = PolledInputs(self, ((Float64, 'throttle', self._on_throttle),
                                           (Float64, 'brake', self._on_brake),
                                           (Int8, 'gear', self._on_gear),
                                           (Float64, 'road_grade', self._on_road_grade)),
                                    INPUT_QOS)

        # speed, wheel_speed, tractive_force, slip, engine_speed, odom, the stamped outputs and
        # ~/ground_truth/*, through the sensor model (nodes/sensors.py)
        self._outputs = SensedOutputs(self, self._sensor_settings, node_cfg.rate_hz)
        # Preserialized messages, published raw (nodes/raw_output.py).
        self._pub_gear = RawOutput(self, Int8, 'current_gear', SIM_OUTPUT_QOS)
        self._pub_joints = RawOutput(self, JointState, 'joint_states', SIM_OUTPUT_QOS,
                                     _joint_states(), JOINT_FIELDS)
        self._pub_energy = [RawOutput(self, Float64, topic, SIM_OUTPUT_QOS)
                            for topic in ENERGY_OUTPUTS]
        self._pub_clock = (RawOutput(self, ClockMsg, CLOCK_TOPIC, CLOCK_QOS,
                                     fields=('clock.sec', 'clock.nanosec'))
                           if node_cfg.publish_clock else None)
        # Every message in one buffer, filled by the compiled tick (nodes/compiled_tick.py), in
        # publication order: /clock first, then the outputs of its tick.
        bindings = ([(self._pub_clock, ('sec', 'nanosec'))] if self._pub_clock else []) \
            + self._outputs.bindings() \
            + [(out, (name,)) for out, name in zip(self._pub_energy, ENERGY_OUTPUTS)] \
            + [(self._pub_gear, ('gear',)),
               (self._pub_joints, ('sec', 'nanosec', 'front_wheel_angle', 'rear_wheel_angle',
                                   'engine_angle', 'front_wheel_speed', 'rear_wheel_speed',
                                   'engine_speed'))]
        self._frame = CT.OutputFrame(bindings)
        self._value_index = self._frame.index()
        self._direct = self._pub_energy + [self._pub_gear, self._pub_joints]
        self._all_outputs = [out for out, _ in bindings]
        self._context_ok = self.context.handle.ok      # rclpy's ok() takes a lock per call
        self.create_service(Trigger, RESET_SERVICE, self._on_reset)
        self._diagnostics = DiagnosticsPublisher(self, self._health_report)

        for output in self._all_outputs:   # subscribers matched while the kernel warmed up
            output.refresh()
        self._wall_clock = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = None
        if node_cfg.lockstep:
            # Every tick first takes the inputs that have arrived: those a controller sent
            # before its step are the tick's inputs.
            self.create_subscription(Empty, STEP_TOPIC, self._on_step_message, INPUT_QOS)
            self.create_service(Trigger, STEP_SERVICE, self._on_step_service)
        elif node_cfg.publish_clock:
            self._start_wall_pacing(node_cfg.real_time_factor)
        else:
            if node_cfg.real_time_factor != 1.0:
                self.get_logger().warning(
                    f'real_time_factor = {node_cfg.real_time_factor:g} is ignored without '
                    'publish_clock: true (the node follows its clock)')
            self._timer = self.create_timer(self._tick_period_s, self._on_clock_timer)
        self.get_logger().info(
            f'sim: {self._config.powertrain_type}, {self._config.n_gears} gears, '
            f'{physics_rate_hz:g} Hz physics, {node_cfg.rate_hz:g} Hz outputs, '
            + ('publishing /clock in lockstep (one tick per ~/step call or step message)'
               if node_cfg.lockstep else 'publishing /clock at real_time_factor '
               f'{node_cfg.real_time_factor:g}' if node_cfg.publish_clock
               else 'paced by the node clock'))

    def _warm_up(self, physics_rate_hz: float) -> float:
        """Compile (or load from the cache) the kernel before any timer runs; return seconds.

        With the ahead-of-time compiled entries installed (physics/precompiled.py: the tick
        is one), nothing is compiled: numba is not even imported.

        A throwaway simulator runs one tick, so the first tick on the clock is on time and
        the node's own simulator is untouched.
        """
        start = time.perf_counter()
        warm = Simulator(self._config, physics_rate_hz=physics_rate_hz)
        frame = CT.OutputFrame([])
        frame.inputs[:] = (0.5, 0.0, min(1, self._config.n_gears), 0.0, self._steps_per_tick)
        frame.tick(*warm.kernel_arrays, warm.dt)
        _ = warm.state
        warm.energy()
        elapsed = time.perf_counter() - start
        how = ('the ahead-of-time compiled kernel, numba not imported'
               if compiled_by() == 'ahead-of-time' else
               'compiled or loaded from the numba cache before the timers start')
        self.get_logger().info(f'warm-up: the physics kernel is ready after {elapsed:.2f} s '
                               f'({how})')
        return elapsed

    # ------------------------------------------------------------------ inputs
    def _reset_inputs(self) -> None:
        self._throttle = 0.0
        self._brake = 0.0
        self._gear = int(self._config.initial.gear)
        self._road_grade = 0.0

    def _warn_throttled(self, key: str, text: str) -> None:
        self._health.count(_health_kind(key))
        self._health.warn(key, text)
        if self._warn.ready(key):
            more = self._warn.take_suppressed(key)
            suffix = f' ({more} more since the last warning)' if more else ''
            self.get_logger().warning(text + suffix)

    def _finite_or_warn(self, topic: str, value: float) -> bool:
        if math.isfinite(value):
            return True
        self._warn_throttled(f'{topic}.nonfinite',
                             f'{topic} = {value!r} dropped: not a finite number '
                             '(the last valid value is held)')
        return False

    def _clamped(self, topic: str, value: float, lo: float, hi: float) -> float:
        if lo <= value <= hi:
            return value
        clamped = min(max(value, lo), hi)
        side = 'low' if value < lo else 'high'
        self._warn_throttled(f'{topic}.{side}',
                             f'{topic} = {value:g} is out of range {lo:g}..{hi:g}: '
                             f'clamped to {clamped:g}')
        return clamped

    def _on_throttle(self, msg: Float64) -> None:
        self._health.count('inputs_received')
        if self._finite_or_warn('throttle', msg.data):
            self._throttle = self._clamped('throttle', msg.data, 0.0, 1.0)
            self._throttle_fresh = True

    def _on_brake(self, msg: Float64) -> None:
        self._health.count('inputs_received')
        if self._finite_or_warn('brake', msg.data):
            self._brake = self._clamped('brake', msg.data, 0.0, 1.0)

    def _on_road_grade(self, msg: Float64) -> None:
        self._health.count('inputs_received')
        if self._finite_or_warn('road_grade', msg.data):
            self._road_grade = self._clamped('road_grade', msg.data, -MAX_ABS_GRADE,
                                             MAX_ABS_GRADE)

    def _on_gear(self, msg: Int8) -> None:
        self._health.count('inputs_received')
        gear = int(msg.data)
        n_gears = self._config.n_gears
        auto = self._config.gearbox.mode == 'auto'
        if gear < 0 or (not auto and gear > n_gears):
            allowed = '0 (neutral) or any positive value (drive)' if auto \
                else f'0 (neutral) or 1..{n_gears}'
            self._warn_throttled(f'gear.{gear}',
                                 f'gear = {gear} refused: allowed {allowed}; keeping gear '
                                 f'{self._gear}')
            return
        self._gear = gear

    # ------------------------------------------------------------------ time
    @property
    def _ticks(self) -> int:
        """Ticks run since the start (tick 0 is the initial state)."""
        return self._clock_ticks.ticks

    def _start_wall_pacing(self, real_time_factor: float) -> None:
        """publish_clock: (re)start the steady timer that paces sim time to wall time."""
        if self._timer is not None:
            self.destroy_timer(self._timer)
        period = self._clock_ticks.start_pacing(real_time_factor,
                                                self._wall_clock.now().nanoseconds)
        if period > 0.0:
            period = max(period, MIN_WALL_PERIOD_S)
        self._timer = self.create_timer(period, self._on_wall_timer, clock=self._wall_clock)

    def _on_wall_timer(self) -> None:
        # The sim owns time: one tick per callback, so the executor delivers the inputs that
        # nodes on use_sim_time send in reply to each /clock before the next tick. A backlog
        # is caught up by the next callbacks (the timer fires again at once when late).
        self._run(self._clock_ticks.on_wall(self._wall_clock.now().nanoseconds))

    def _on_step_message(self, msg: Empty) -> None:
        self._catch_subscribers()
        self._run(Due(1))

    def _on_step_service(self, request, response):
        """Lockstep: run one tick (its outputs are published before the answer)."""
        self._catch_subscribers()
        self._run(Due(1))
        response.success = True
        response.message = (f'tick {self._ticks}: t = '
                            f'{self._tick_ns / NS_PER_S:.6f} s')
        return response

    def _on_clock_timer(self) -> None:
        due = self._clock_ticks.on_clock(self.get_clock().now().nanoseconds)
        if due.jumped:
            self.get_logger().info('the clock jumped back: re-anchoring the tick grid')
            self._last_throttle_ns = None
        if due.initial:
            self._tick_ns = self._clock_ticks.time_of_tick_ns(0)
            self._publish()   # tick 0: the initial state
        self._run(due)

    def _run(self, due: Due) -> None:
        """Run the due ticks in order (the clock bounded and re-anchored them)."""
        if due.warning is not None:
            self._warn_throttled(*due.warning)
        self._behind = due.behind
        deadline = None
        if due.budget_s > 0.0:
            self._catch_subscribers()
            deadline = time.perf_counter() + due.budget_s
        for _ in range(due.ticks):
            self._tick()
            if deadline is not None and time.perf_counter() >= deadline:
                break

    def _catch_subscribers(self) -> None:
        """Ask the middleware whether an on-demand output nobody listened to has a subscriber.

        The matched events that keep the counts arrive through the executor, which may run a
        step request or a burst first: before a lockstep tick (a controller's subscriptions
        matched just before its first step get that tick) and before a real_time_factor 0
        burst (5 ms), the counts of the unlistened outputs are read directly (~1 us each).
        """
        for output in self._all_outputs:
            if not output.listened:
                output.refresh()

    # ------------------------------------------------------------------ stepping
    def _tick(self) -> None:
        self._inputs.take()
        previous_tick_ns = self._tick_ns
        self._tick_ns = self._clock_ticks.advance()
        if self._throttle_fresh:
            self._throttle_fresh = False
            self._last_throttle_ns = previous_tick_ns
        timeout_s = self._settings.input_timeout_s
        if timeout_s > 0.0 and self._throttle > 0.0:
            if self._last_throttle_ns is None or self._last_throttle_ns > self._tick_ns:
                self._last_throttle_ns = previous_tick_ns
            if (self._tick_ns - self._last_throttle_ns) / NS_PER_S > timeout_s:
                self.get_logger().warning(
                    f'no throttle input for {timeout_s:g} s (input_timeout_s): throttle set '
                    'to 0, the vehicle coasts until the next throttle message')
                self._health.count('input_timeouts')
                self._health.warn('input_timeout', f'no throttle input for {timeout_s:g} s')
                self._throttle = 0.0
        self._publish(self._steps_per_tick)

    def _publish(self, n_steps: int = 0) -> None:
        """Advance ``n_steps`` physics steps with the held inputs (checked when they arrived)
        and publish the tick (stamped ``_tick_ns``): one compiled call fills every message."""
        frame = self._frame
        inputs = frame.inputs
        inputs[CT.THROTTLE] = self._throttle
        inputs[CT.BRAKE] = self._brake
        inputs[CT.GEAR] = self._gear
        inputs[CT.GRADE] = self._road_grade
        inputs[CT.STEPS] = n_steps
        sec, nsec = divmod(self._tick_ns, NS_PER_S)
        frame.set_stamp(sec, nsec)
        p, tab, s = self._sim.kernel_arrays
        finite = frame.tick(p, tab, s, self._sim.dt)
        if not self._context_ok():
            return   # a signal is shutting the node down
        if not finite:
            self._warn_throttled('nan', 'the physics produced a non-finite value: outputs of '
                                 'this tick not published (call ~/reset)')
            return
        if self._pub_clock is not None:
            self._pub_clock.send()
        self._outputs.publish(self._tick_ns, frame.values, self._value_index)
        for output in self._direct:
            output.send()

    # ------------------------------------------------------------------ diagnostics
    def _health_report(self, elapsed_s: float):
        """The sim's DiagnosticStatus: (level, message, values); docs/interfaces.md."""
        self._inputs.take()       # inputs_received counts what has arrived, ticks or not
        for output in self._all_outputs:
            output.refresh()      # on-demand subscriber counts, in case an event was lost
        st = self._settings
        ticks, sim_s = self._ticks, self._sim.time_s
        rate = (ticks - self._report_ticks) / elapsed_s
        rtf = (sim_s - self._report_time_s) / elapsed_s
        self._report_ticks, self._report_time_s = ticks, sim_s
        window = self._health.take_window()
        stopped = ticks == 0 or rate == 0.0
        if st.lockstep:
            expected = None
        elif st.publish_clock:
            expected = st.rate_hz * st.real_time_factor if st.real_time_factor > 0 else None
        else:
            use_sim_time = bool(self.get_parameter('use_sim_time').value)
            expected = None if use_sim_time else st.rate_hz
        problems = []
        if window.get('physics_nonfinite'):
            level = ERROR
            problems.append('the physics produced a non-finite value (call ~/reset)')
        else:
            level = OK
        self._watch_stopped_clock(stopped and not st.lockstep, elapsed_s)
        if stopped and not st.lockstep:
            problems.append('the clock is stopped: no tick in the last period')
        elif expected is not None and rate < 0.9 * expected:
            problems.append(f'{rate:.1f} ticks/s, below {expected:g}')
        for key, what in (('input_timeouts', 'input timeout'), ('inputs_clamped', 'clamped'),
                          ('inputs_refused', 'refused'), ('inputs_dropped', 'dropped'),
                          ('ticks_late', 'late ticks')):
            if window.get(key):
                problems.append(f'{window[key]} {what}')
        if problems and level == OK:
            level = WARN
        message = '; '.join(problems) if problems else (
            'waiting for steps' if st.lockstep and stopped else 'running')
        total = self._health.total
        values = {
            'rate_hz': st.rate_hz, 'achieved_rate_hz': rate, 'real_time_factor': rtf,
            'real_time_factor_target': st.real_time_factor if st.publish_clock else 1.0,
            'ticks': ticks, 'ticks_behind': self._behind, 'clock_stopped': stopped,
            'clock_stopped_s': self._stopped_s, 'lockstep': st.lockstep, 'sim_time_s': sim_s,
            'inputs_received': total.get('inputs_received', 0),
            'input_timeouts': total.get('input_timeouts', 0),
            'inputs_clamped': total.get('inputs_clamped', 0),
            'inputs_refused': total.get('inputs_refused', 0),
            'inputs_dropped': total.get('inputs_dropped', 0),
            'warnings': ' | '.join(self._health.active_warnings()),
        }
        values.update(energy_values(self._config, self._sim.state))
        return level, message, values

    def _watch_stopped_clock(self, stopped: bool, elapsed_s: float) -> None:
        """A clock with no tick for a report period: a throttled warning; its resumption: info."""
        if not stopped:
            if self._stopped_s > 0.0:
                self.get_logger().info(f'the clock runs again after {self._stopped_s:.1f} s '
                                       f'without a tick (tick {self._ticks})')
                self._stopped_warn = Throttle(STOPPED_WARN_PERIOD_S)   # a new stop: say it
            self._stopped_s = 0.0
            return
        self._stopped_s += elapsed_s
        use_sim_time = bool(self.get_parameter('use_sim_time').value)
        text = (f'no tick for {self._stopped_s:.0f} s: the clock is stopped'
                + (' (use_sim_time: true, and /clock is not advancing: is its publisher '
                   'running or paused?)' if use_sim_time else ''))
        self._health.warn('clock_stopped', text)
        if self._stopped_warn.ready('clock_stopped'):
            self.get_logger().warning(text)

    # ------------------------------------------------------------------ services, parameters
    @property
    def _values(self):
        """The values of :data:`SIM_PARAMETERS`, in its order."""
        return self._config, self._settings, self._sensor_settings

    def _on_reset(self, request, response):
        self._inputs.take()       # what was sent before the reset is cleared with it
        self._sim.reset()
        self._outputs.reset()
        self._reset_inputs()
        self._last_throttle_ns = None
        self._throttle_fresh = False
        response.success = True
        response.message = (f'vehicle reset to its initial state (speed '
                            f'{self._config.initial.speed_m_per_s:g} m/s, gear '
                            f'{self._config.initial.gear}); inputs cleared')
        self.get_logger().info(response.message)
        return response

    def _refuse_restart_only(self, parameters) -> Optional[SetParametersResult]:
        """Our own reason for the read-only (restart-only) parameters of the specs.

        rclpy refuses a read-only parameter before any callback runs, with a generic reason;
        this says what to do instead.
        """
        spec_names = getattr(self, '_spec_names', frozenset())   # set after Node.__init__
        for param in parameters:
            if param.name in spec_names and param.name not in self._runtime_names:
                return SetParametersResult(
                    successful=False,
                    reason=f'{param.name} is read-only while the node runs (a change needs a '
                           'restart): set it in the params file and restart the node; run-time '
                           'parameters are environment.*, road.friction_scale and '
                           'real_time_factor')
        return None

    def set_parameters(self, parameter_list):
        results = []
        for param in parameter_list:
            refused = self._refuse_restart_only([param])
            results.append(refused or super().set_parameters([param])[0])
        return results

    def set_parameters_atomically(self, parameter_list):
        return self._refuse_restart_only(parameter_list) \
            or super().set_parameters_atomically(parameter_list)

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        for param in parameters:
            if param.name == 'use_sim_time':
                if self._pub_clock is not None and param.value:
                    return SetParametersResult(
                        successful=False,
                        reason='use_sim_time cannot be true with publish_clock: true '
                               '(this node owns /clock)')
                continue
            if param.name not in self._runtime_names:
                return SetParametersResult(
                    successful=False,
                    reason=f'{param.name} cannot change at run time: set it in the params '
                           'file and restart the node (run-time: environment.*, '
                           'road.friction_scale, real_time_factor)')
        try:
            with_changes(SIM_PARAMETERS, self._values, parameters)
        except ConfigError as exc:
            return SetParametersResult(successful=False,
                                       reason=f'{exc}; the old value is kept')
        return SetParametersResult(successful=True)

    def _on_parameters_set(self, parameters) -> None:
        new, settings, sensors = with_changes(SIM_PARAMETERS, self._values, parameters)
        old_rtf = self._settings.real_time_factor
        self._config, self._settings, self._sensor_settings = new, settings, sensors
        self._sim.update_runtime(new)
        if settings.real_time_factor != old_rtf and not settings.lockstep:
            if self._pub_clock is not None:
                self._start_wall_pacing(settings.real_time_factor)
            else:
                self.get_logger().warning('real_time_factor only paces the node with '
                                          'publish_clock: true; it is ignored now')
        names = ', '.join(f'{p.name} = {p.value!r}' for p in parameters)
        self.get_logger().info(f'parameters changed: {names}')


HELP = NodeHelp(
    prog='sim', reference='docs/tools/sim.md', parameters=sim_parameter_specs,
    summary='The simulator node: the vehicle physics at a fixed rate. Subscribes throttle, '
            'brake, road_grade (std_msgs/Float64) and gear (std_msgs/Int8); publishes speed, '
            'wheel_speed, tractive_force, slip, engine_speed, fuel_rate, battery_power, '
            'battery_soc (Float64), current_gear (Int8), '
            'odom, joint_states, the stamped velocity, accel, wrench, the true values on '
            '~/ground_truth/* (with the sensors.* models on the others), /diagnostics (1 Hz) '
            'and, with publish_clock, /clock; '
            'services ~/reset and, with lockstep, ~/step (or a message on step). Ctrl-C '
            'stops it (exit 0); a bad params file is one line and exit 2.')


def energy_values(config, state) -> dict:
    """The cumulative energy keys of the sim's /diagnostics: fuel burnt since the start (g
    and L of the config's fuel) and the battery's state of charge."""
    fuel_g = float(state.fuel_g)
    litres = fuel_g / (1000.0 * FUELS[config.engine.fuel_type].density_kg_per_l)
    return {'fuel_g': fuel_g, 'fuel_l': litres, 'battery_soc': float(state.battery_soc)}


def _health_kind(key: str) -> str:
    """The diagnostics counter of a warning key (``throttle.high``, ``gear.9``, ...)."""
    if key == 'nan':
        return 'physics_nonfinite'
    if key in ('backlog', 'catchup'):
        return 'ticks_late'
    if key.endswith('.nonfinite'):
        return 'inputs_dropped'
    if key.endswith(('.low', '.high')):
        return 'inputs_clamped'
    if key.startswith('gear.'):
        return 'inputs_refused'
    return 'warnings'


def main(args=None) -> int:
    """``ros2 run vehicle_longdyn sim`` (exit 0 on SIGINT/SIGTERM, 2 on a bad params file)."""
    return run_node(SimNode, args=args, prog='sim', node_help=HELP)


if __name__ == '__main__':
    raise SystemExit(main())
