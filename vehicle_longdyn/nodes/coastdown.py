"""The ``coastdown`` node: drives (or only watches) a coast-down test and records it to MCAP.

``ros2 run vehicle_longdyn coastdown --ros-args -p use_sim_time:=true -p runs:=4 -p output:=cd1``

Each run (SAE J2263 / UN GTR 15 practice, docs/model.md#test-practice):

1. *prepare*: the run's direction is +1, or -1 on every second run with
   ``alternate_direction``.  In simulation the direction flips what the track would flip: the
   node publishes ``road_grade = direction * grade`` and sets the sim's run-time parameter
   ``environment.wind_direction_deg`` to the sim's own value (+1) or that plus 180 deg (-1),
   through an rclpy parameter client on ``sim_node``; it waits for the sim to accept it.
2. *accelerate*: throttle ``throttle``, brake 0, a drive gear (``1`` for an automatic box,
   otherwise the scripted gear for the speed: ``shift_speeds``, or the sim's own upshift
   speeds from ``gearbox.ratios``/``final_drive``/``upshift_rpm``) until ``speed`` reaches
   ``start_speed + speed_margin``.
3. *coast*: gear 0 (neutral), throttle 0, brake 0; the run starts (marker ``start``)
   ``settle_time_s`` after the vehicle reports ``current_gear`` 0 (the shift and tyre
   transients are over) and ends at ``speed <= end_speed`` (marker ``end``).
4. *recover*: brake ``recover_brake`` in neutral down to ``recover_speed`` (the turn at the end
   of the track), then the next run.  After the last run the node restores the sim's wind
   direction, leaves the vehicle coasting in neutral and exits 0.

``watch_only: true`` commands nothing (no publisher is created, no parameter is set): a run
starts when ``current_gear`` goes to 0 at ``speed >= start_speed - speed_margin`` and ends at
``speed <= end_speed``; a gear engaged before that ends it as ``aborted`` (partial).

Topics (relative, so ``--ros-args -r __ns:=/car1`` or a remap moves them): subscribes
``speed``, ``wheel_speed``, ``tractive_force`` (std_msgs/Float64),
``current_gear`` (std_msgs/Int8), and the vehicle's inputs ``throttle``, ``brake``,
``road_grade`` (Float64) and ``gear`` (Int8), whoever publishes them; publishes (not in
watch-only) ``throttle``, ``brake``, ``gear``, ``road_grade`` at ``control_rate_hz``, and
``~/run_marker`` and ``~/metadata`` (std_msgs/String, JSON; transient-local, so a late
subscriber gets the last 100 markers and the latest metadata).

The bag (``output``, a rosbag2 directory with one MCAP file, written through the package's
recorder :class:`~vehicle_longdyn.io.recorder.TopicRecorder`) holds every message received,
under its absolute topic name, like ``ros2 bag record``, plus the node's own markers and
metadata (see "Time" for the stamps):

``<node>/run_marker`` (``/coastdown/run_marker`` without a namespace)
    one JSON object per event: ``{"run": 1, "event": "start" | "end" | "partial" |
    "aborted", "direction": 1 | -1, "time_ns": .., "speed_m_per_s": ..}``.
``<node>/metadata`` (``/coastdown/metadata``)
    the test's metadata, rewritten at every event; the last message wins (bags.py
    convention).  Keys: ``tool`` ("coastdown"), ``format_version`` (1), ``namespace``,
    ``topics`` (short name -> absolute topic), ``marker_topic``, ``time_base``
    ("log_time_ns"), ``mass_kg``, ``wheel_radius_m``, ``vehicle_source``, ``ambient``
    (``air_temperature_k``, ``air_pressure_pa``, ``air_density_kg_per_m3``,
    ``wind_speed_m_per_s``, ``wind_direction_deg`` - the +1 direction), ``grade``,
    ``start_speed_m_per_s``, ``end_speed_m_per_s``, ``alternate_direction``, ``watch_only``,
    ``runs_planned``, ``runs_completed``, ``complete``, ``ended_by`` (null while recording,
    then "done" | "interrupted" | "error: ..."), ``recording`` (``speed_samples``, ``gaps``,
    ``doubled_stamps``: a node that fell behind a too-fast sim; ``unstamped``: published
    before the first ``/clock`` sample; ``unknown_at_end``: published, at an interrupt, after
    the last ``/clock`` sample received, on a clock sample still queued), and ``runs``:
    a list of ``{"run", "direction", "start_ns", "end_ns", "start_s", "end_s", "partial",
    "status"}`` with times on the bag's log-time clock (``start_s = start_ns / 1e9``) and
    ``status`` "complete" | "partial" (interrupted) | "aborted" (watch-only: gear engaged).

Time
----
A message's log time is its *publication* time on the node's clock, not its arrival time: a
fast sim delivers its outputs in bursts, and arrival-time stamps (what a recorder usually
writes) then jitter by many ticks, which ruins a fit of v(t).  Without ``use_sim_time`` it is
the DDS source timestamp (system time).  With ``use_sim_time`` the node keeps a reliable
``/clock`` history of (source timestamp, sim time) (:class:`~vehicle_longdyn.io.recorder.
ClockStamper`) and gives each message the sim time that was current when it was published:
the sim publishes ``/clock`` and then that tick's outputs, so every output carries exactly its
tick's time (messages published before the first ``/clock`` sample the node received have no
known sim time and are not recorded). A message is held until a later ``/clock`` sample
arrives (one tick of delay; while a topic lags the others up to 0.5 s, 5 s for a sim output:
ClockStamper), so the bag is in publication order. The state machine's inputs (``speed``,
``current_gear``) go through a second stamper fed the same ``/clock`` samples without that
hold: it sees each one tick after its publication, at its own sim time, in publication order
of the two, and a marker it sets is written into the bag through the first stamper at the
publication time of the sample that triggered it (in time order with the held messages).
Publisher and node must share a system clock (one host, or synchronised hosts).

Ctrl-C or SIGTERM at any moment: the run in progress is marked partial (marker and metadata),
ending at its last speed sample received; what the stamper held is written, then the marker,
logged at the newest log time of the bag (its ``time_ns`` is the run's end, older when speed
lagged the other topics), so the bag stays in time order; the bag is closed (MCAP summary and
metadata.yaml written) and the node exits 0.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from typing import Any, Dict, Optional

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64, Int8, String

from vehicle_longdyn.coastdown.procedure import (CoastdownProcedure, Command, Finished,
                                                 Marker, Phase, SetWind, upshift_speeds,
                                                 wind_direction_for)
from vehicle_longdyn.interfaces import (CLOCK_TOPIC, COASTDOWN_RECORDED_TOPICS, FLOAT64,
                                        INPUT_TOPICS, INT8, METADATA_TOPIC, NS_PER_S,
                                        OUTPUT_TOPICS, RUN_MARKER_TOPIC, STRING)
from vehicle_longdyn.io.bags import BagError, BagWriter
from vehicle_longdyn.io.config import ConfigError
from vehicle_longdyn.io.recorder import ClockStamper, StampGrid, TopicRecorder
from vehicle_longdyn.nodes.common import (INPUT_QOS, interrupts_deferred, MARKER_QOS,
                                          METADATA_QOS, one_line, RECORD_QOS, run_node,
                                          Throttle)
from vehicle_longdyn.nodes.help import NodeHelp
from vehicle_longdyn.nodes.parameter_services import start_parameter_services
from vehicle_longdyn.nodes.parameters import declare_parameters
from vehicle_longdyn.nodes.settings import COASTDOWN_PARAMETERS, SIM_PARAMETERS

MSG_CLASSES = {FLOAT64: Float64, INT8: Int8}
DECISION_INPUTS = ('speed', 'current_gear')     # what the procedure reads

FORMAT_VERSION = 1
CLOCK_HISTORY = 20000           # /clock samples kept for stamping (minutes at 100 Hz)
WARN_PERIOD_S = 5.0             # throttled warnings: at most one per period
SUPERVISION_PERIOD_S = 0.1      # steady (wall) timer: waits for the sim's services, timeouts
SIM_VALUES_READ = ('vehicle.mass', 'vehicle.wheel_radius', 'gearbox.mode', 'gearbox.ratios',
                   'gearbox.final_drive', 'gearbox.upshift_rpm', 'powertrain.type',
                   'environment.air_temperature', 'environment.air_pressure',
                   'environment.air_density', 'environment.wind_speed',
                   'environment.wind_direction_deg')
WIND_PARAMETER = 'environment.wind_direction_deg'


# ---------------------------------------------------------------------------- the node
class CoastdownNode(Node):
    """Coast-down test driver and recorder (see the module docstring)."""

    def __init__(self, node_name: str = 'coastdown', **kwargs):
        services = kwargs.pop('start_parameter_services', True)
        super().__init__(node_name, start_parameter_services=False, **kwargs)
        if services:    # rclpy's, hardened: no request ends the node (parameter_services.py)
            start_parameter_services(self)
        (self.settings,) = declare_parameters(
            self, COASTDOWN_PARAMETERS, tolerate=SIM_PARAMETERS,
            parameter_overrides=kwargs.get('parameter_overrides'),
            cli_args=kwargs.get('cli_args'),
            use_global_arguments=kwargs.get('use_global_arguments', True))
        s = self.settings
        self.finished = Future()
        self.exit_status = 0
        self._ended_by: Optional[str] = None
        self._sim_values: Dict[str, Any] = {}
        # The test procedure itself: a pure state machine (coastdown/procedure.py).
        self.procedure = CoastdownProcedure(s.procedure_settings())
        self._last_ns = 0
        self._request: Optional[Future] = None
        self._request_what = ''
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._closing = False
        self._close_error: Optional[str] = None
        self._wall_start = time.monotonic()

        # The bag first, so an interrupt at any later point leaves a readable bag.
        self._bag_path = os.path.abspath(s.output or time.strftime('coastdown_%Y%m%d_%H%M%S'))
        self._bag = BagWriter(self._bag_path, fsync='background',   # a slow disk: no stall
                              notify=lambda text: self.get_logger().warning(text))
        try:
            self._bag.open()
        except BagError as exc:
            raise ConfigError(f'output = {s.output!r}: {exc}') from None

        self._marker_topic = self.resolve_topic_name(RUN_MARKER_TOPIC)
        self._metadata_topic = self.resolve_topic_name(METADATA_TOPIC)
        self._pub_marker = self.create_publisher(String, RUN_MARKER_TOPIC, MARKER_QOS)
        self._pub_metadata = self.create_publisher(String, METADATA_TOPIC, METADATA_QOS)

        # Stamps: the publication time on the node clock (module docstring, "Time").
        self._use_sim_time = bool(self.get_parameter('use_sim_time').value)
        # the bag's (the sim's outputs may hold the rest) and the procedure's (no hold)
        self._stamper = ClockStamper(CLOCK_HISTORY, hold_streams=OUTPUT_TOPICS)
        self._inputs = ClockStamper(CLOCK_HISTORY)
        self._decided_source: Optional[int] = None  # publication time of its newest sample
        self._speed_grid = StampGrid('speed_samples')
        self._grid = self._speed_grid.counts
        self._last_speed: Optional[float] = None     # the newest speed recorded, m/s
        self._grid_warn = Throttle(WARN_PERIOD_S)
        if self._use_sim_time:
            self.create_subscription(ClockMsg, CLOCK_TOPIC, self._on_clock, RECORD_QOS)
        self._topics: Dict[str, str] = {}
        recorded = {self._marker_topic: STRING}
        for name, msgtype in {**COASTDOWN_RECORDED_TOPICS, **INPUT_TOPICS}.items():
            sub = self.create_subscription(MSG_CLASSES[msgtype], name,
                                           self._recorder(name), RECORD_QOS)
            self._topics[name] = sub.topic_name
            recorded[sub.topic_name] = msgtype
        # every write goes through the package's recorder; a sim time of 0 is a time
        self._rec = TopicRecorder(self._bag, recorded, qos=None, earliest_ns=0)

        self._pubs = {}
        if not s.watch_only:
            for name, msgtype in INPUT_TOPICS.items():
                self._pubs[name] = self.create_publisher(MSG_CLASSES[msgtype], name, INPUT_QOS)
        self._param_client = None
        self._sim_name = ''
        if s.sim_node:
            self._sim_name = (s.sim_node if s.sim_node.startswith('/') else
                              self.resolve_topic_name(s.sim_node))
            self._param_client = AsyncParameterClient(self, self._sim_name)
        self._write_metadata()

        self.create_timer(SUPERVISION_PERIOD_S, self._supervise, clock=self._wall)
        if not s.watch_only:
            self.create_timer(1.0 / s.control_rate_hz, self._publish_command)
        if self._param_client is None:
            self._apply(self.procedure.ready(self._last_ns))
        self.get_logger().info(
            f'coastdown: {s.runs} run(s) {s.start_speed_m_per_s:g} -> '
            f'{s.end_speed_m_per_s:g} m/s, '
            + ('watch-only' if s.watch_only else 'driving')
            + (f', sim {self._sim_name}' if self._sim_name else ', no sim')
            + f'; recording to {self._bag_path}')

    # ------------------------------------------------------------------ recording
    def _recorder(self, name: str):
        def callback(msg, info) -> None:
            if not self._bag.is_open:
                return
            source_ns = int(info.get('source_timestamp', 0) or 0) if info else 0
            with interrupts_deferred():      # a message taken is recorded, then Ctrl-C
                if self._use_sim_time and source_ns > 0:
                    self._stamper.push(source_ns, (name, msg.data), stream=name)
                    if name in DECISION_INPUTS:
                        self._inputs.push(source_ns, (name, msg.data, source_ns))
                    self._flush()
                else:
                    # Wall time: the publication time itself (the node clock is system time).
                    self._handle(name, msg.data, source_ns or self.get_clock().now().nanoseconds)
        return callback

    def _on_clock(self, msg, info) -> None:
        """Sim time: remember which sim time was current at which publication (wall) time."""
        source_ns = int(info.get('source_timestamp', 0) or 0) if info else 0
        sim_ns = msg.clock.sec * NS_PER_S + msg.clock.nanosec
        with interrupts_deferred():          # the messages it releases are recorded
            if self._stamper.on_clock(source_ns, sim_ns):
                self._inputs.on_clock(source_ns, sim_ns)
                self._flush()

    def _flush(self, everything: bool = False) -> None:
        """The procedure's inputs published before the newest /clock sample, then the bag's
        messages it releases (all of them with ``everything``), each at its sim time."""
        for stamp_ns, (name, value, source_ns) in self._inputs.ready(everything):
            self._decide(name, value, stamp_ns, source_ns)
        unstamped = self._stamper.unstamped
        unknown = self._stamper.unknown_at_end
        for stamp_ns, (name, value) in self._stamper.ready(everything):
            if name is Marker:
                self._write_marker(value)
            else:
                self._record(name, value, stamp_ns)
        if unstamped == 0 < self._stamper.unstamped:
            # published while discovery was still matching /clock: no known sim time
            self.get_logger().info('messages published before the first /clock sample are '
                                   'not recorded (their sim time is unknown)')
        if self._stamper.unknown_at_end > unknown:
            # at the end: their /clock sample was still queued when the node stopped
            self.get_logger().info(f'{self._stamper.unknown_at_end - unknown} messages '
                                   'published after the last /clock sample received are not '
                                   'recorded (their sim time is unknown)')

    def _handle(self, name: str, value, stamp_ns: int) -> None:
        """Wall time: record one message at ``stamp_ns`` and feed the state machine."""
        self._last_ns = max(self._last_ns, int(stamp_ns))
        self._record(name, value, stamp_ns)
        self._decide(name, value, stamp_ns)

    def _record(self, name: str, value, stamp_ns: int) -> None:
        """Record one message at ``stamp_ns``."""
        stamp_ns = max(int(stamp_ns), 0)
        self._write(self._rec.record, self._topics[name], stamp_ns, value)
        if name == 'speed' and math.isfinite(value):    # NaN: kept, never used
            self._check_grid(stamp_ns)
            self._last_speed = float(value)

    def _decide(self, name: str, value, stamp_ns: int, source_ns: Optional[int] = None) -> None:
        """Feed the state machine one of its inputs (its publication time on sim time)."""
        if self._closing or (isinstance(value, float) and not math.isfinite(value)):
            return
        stamp_ns = max(int(stamp_ns), 0)
        if stamp_ns >= self._last_ns:
            self._last_ns, self._decided_source = stamp_ns, source_ns
        if name == 'speed':
            # its markers go into the bag at its publication time (it may be behind
            # current_gear's newest: at that one they came late, chunks out of time order)
            self._apply(self.procedure.on_speed(stamp_ns, float(value)), source_ns)
        elif name == 'current_gear':
            self.procedure.on_gear(int(value))

    def _check_grid(self, stamp_ns: int) -> None:
        """Count doubled stamps and gaps on ``speed`` (the node fell behind a fast sim)."""
        grid = self._grid
        if self._speed_grid.add(stamp_ns) and self._use_sim_time \
                and self._grid_warn.ready('grid'):
            self.get_logger().warning(
                f'speed samples lost or doubled ({grid["gaps"]} gaps, '
                f'{grid["doubled_stamps"]} doubled stamps so far): this node cannot keep up '
                'with the sim; lower its real_time_factor or rate_hz')

    def _marker(self, marker: Marker, source_ns: Optional[int] = None) -> None:
        """Publish a marker; into the bag now (at an interrupt: at the newest log time, or
        later), or (sim time) through the bag's stamper at the publication time of the sample
        that triggered it (``source_ns``; else the newest decided)."""
        record, speed = marker.run, marker.speed_m_per_s
        obj = {'run': record.run, 'event': marker.event, 'direction': record.direction,
               'time_ns': marker.time_ns,
               'speed_m_per_s': None if speed is None else round(speed, 6)}
        text = json.dumps(obj, sort_keys=True)
        if self._closing:
            # the interrupt's partial marker, after what was held is written: logged at the
            # newest log time (the run's last speed sample, its time_ns, may be older: speed
            # lagged the streams the stamper held for it)
            self._write_marker((max(marker.time_ns, self._bag.last_ns or 0), text))
        else:
            source = self._decided_source if source_ns is None else source_ns
            if source is None:
                self._write_marker((marker.time_ns, text))
            else:
                self._stamper.push(source, (Marker, (marker.time_ns, text)))
        self._publish_live(self._pub_marker, String(data=text))
        self.get_logger().info(f'run {record.run} ({"+" if record.direction > 0 else "-"}): '
                               f'{marker.event} at {marker.time_ns / NS_PER_S:.3f} s, speed '
                               f'{speed if speed is not None else float("nan"):.2f} m/s')

    def metadata(self) -> Dict[str, Any]:
        s = self.settings
        return {
            'tool': 'coastdown', 'format_version': FORMAT_VERSION,
            'namespace': self.get_namespace(), 'topics': dict(self._topics),
            'marker_topic': self._marker_topic, 'time_base': 'log_time_ns',
            **s.test_conditions(self._sim_values, bool(self._sim_name)),
            'sim_node': self._sim_name or None, 'grade': s.grade,
            'start_speed_m_per_s': s.start_speed_m_per_s,
            'end_speed_m_per_s': s.end_speed_m_per_s, 'alternate_direction': s.alternate_direction,
            'watch_only': s.watch_only, 'runs_planned': s.runs,
            'runs_completed': self.procedure.completed,
            'complete': self.procedure.completed >= s.runs,
            'ended_by': self._ended_by, 'runs': [r.as_dict() for r in self.procedure.runs],
            'recording': dict(self._grid, unstamped=self._stamper.unstamped,
                              unknown_at_end=self._stamper.unknown_at_end),
        }

    def _write_marker(self, marker) -> None:
        """A marker ``(time_ns, text)`` into the bag, then the metadata as it is now."""
        self._write(self._rec.record, self._marker_topic, *marker)
        self._write(self._rec.write_metadata, self.metadata(), self._metadata_topic)

    def _write_metadata(self, bag: bool = True) -> None:
        meta = self.metadata()
        if bag:   # before the first recorded message: stamped at the first recorded time
            self._write(self._rec.write_metadata, meta, self._metadata_topic)
        self._publish_live(self._pub_metadata, String(data=json.dumps(meta, sort_keys=True)))

    def _write(self, write, *args) -> None:
        """One bag write; a failure (a full disk, a file-size limit) ends the test (exit 1)."""
        if not self._bag.is_open:
            return
        try:
            write(*args)
        except BagError as exc:
            self._bag.abort()
            upto = self._bag.last_ns
            kept = 'nothing was recorded' if upto is None else (
                f'the bag up to log time {upto / NS_PER_S:.3f} s is kept: bag_repair '
                f'{self._bag_path} --output DIR (on a disk with room) rebuilds its index')
            if not self._closing:
                self._fail(f'recording stopped: {exc}; {kept}')
            else:
                self._close_error = f'{exc}; {kept}'

    def _publish_live(self, publisher, msg) -> None:
        """Publish unless a signal has shut the context down (then the bag is what counts)."""
        if not self.context.ok():
            return
        try:
            publisher.publish(msg)
        except Exception:
            if self.context.ok():
                raise

    # ------------------------------------------------------------------ the procedure
    def _apply(self, actions, source_ns: Optional[int] = None) -> None:
        """Carry out what the procedure asks for (publish, mark, turn the wind, finish);
        ``source_ns``: the publication time of the sample it decided on, if one."""
        for action in actions:
            if isinstance(action, Command):
                self._publish_command()
            elif isinstance(action, Marker):
                self._marker(action, source_ns)     # with the metadata into the bag
                self._write_metadata(bag=False)
            elif isinstance(action, SetWind):
                self._set_wind(action.direction)
            elif isinstance(action, Finished):
                self._on_finished(action)

    def _set_wind(self, direction: int) -> None:
        """Turn the sim's wind for the run (through its parameter service), then accelerate."""
        base = self._sim_values.get(WIND_PARAMETER)
        if self._param_client is not None and base is not None:
            target = wind_direction_for(base, direction)
            future = self._param_client.set_parameters(
                [Parameter(WIND_PARAMETER, Parameter.Type.DOUBLE, target)])
            self._await(future, f'set {WIND_PARAMETER} = {target:g} on {self._sim_name}',
                        self._on_wind_set)
        else:
            self._apply(self.procedure.wind_set(self._last_ns))

    def _on_wind_set(self, response) -> None:
        bad = [r.reason for r in response.results if not r.successful]
        if bad:
            self._fail(f'{self._sim_name} refused {WIND_PARAMETER}: {one_line(bad[0])}')
            return
        self._apply(self.procedure.wind_set(self._last_ns))

    def _on_finished(self, action: Finished) -> None:
        if action.failed:
            self.get_logger().error(action.ended_by.split(': ', 1)[-1])
            self.exit_status = 1
            self._done(action.ended_by)
            return
        base = self._sim_values.get(WIND_PARAMETER)
        if self._param_client is not None and base is not None and not self.settings.watch_only:
            future = self._param_client.set_parameters(
                [Parameter(WIND_PARAMETER, Parameter.Type.DOUBLE, float(base))])
            self._await(future, f'restore {WIND_PARAMETER} on {self._sim_name}',
                        lambda response: self._done('done'))
        else:
            self._done('done')

    def _done(self, ended_by: str) -> None:
        if self._ended_by is None:
            self._ended_by = ended_by
            self._write_metadata()
        self.close_bag()        # before the exit status is read: a bag that cannot be finished
        if not self.finished.done():
            self.finished.set_result(self.exit_status)

    def _fail(self, text: str) -> None:
        """A failure the node finds (the sim is gone or refuses): the test ends with 1."""
        self._apply(self.procedure.fail(text, self._last_ns))

    def interrupted(self) -> int:
        """Ctrl-C / SIGTERM: mark the run in progress partial, close the bag; the exit status.

        ROS may be down already.  0, or 1 when the bag could not be finished.
        """
        self._closing = True                # record what is held, decide nothing more
        if self._bag.is_open:
            self._flush(everything=True)
        # The run ends at its last speed sample (the marker's instant and speed): samples
        # still in transit (a node behind a fast sim) are not in the bag nor claimed by it.
        if self._speed_grid.last_ns is None:
            actions = self.procedure.interrupt(self._last_ns)
        else:
            actions = self.procedure.interrupt(self._speed_grid.last_ns, self._last_speed)
        for action in actions:
            if isinstance(action, Marker):
                self._marker(action)
        if self._ended_by is None:
            self._ended_by = 'interrupted'
        self._write_metadata()
        self.close_bag()
        return self.exit_status

    # ------------------------------------------------------------------ commands, services
    def _publish_command(self) -> None:
        if not self._pubs or self.procedure.phase is Phase.WAIT_SIM or not self.context.ok():
            return
        command = self.procedure.command
        self._pubs['road_grade'].publish(Float64(data=command.road_grade))
        self._pubs['gear'].publish(Int8(data=command.gear))
        self._pubs['brake'].publish(Float64(data=command.brake))
        self._pubs['throttle'].publish(Float64(data=command.throttle))

    def _await(self, future: Future, what: str, then) -> None:
        self._request = future
        self._request_what = what
        self._request_since = time.monotonic()
        self._request_then = then

    def _supervise(self) -> None:
        """Steady timer: the sim's services, pending requests and their timeouts."""
        s = self.settings
        if self.procedure.phase is Phase.DONE or self.finished.done():
            if self._request is None:
                return
        if self._request is not None:
            if self._request.done():
                future, self._request = self._request, None
                try:
                    response = future.result()
                except Exception as exc:  # noqa: BLE001 - a failed service call, one line
                    self._fail(f'{self._request_what} failed: {one_line(exc)}')
                    return
                self._request_then(response)
            elif time.monotonic() - self._request_since > s.sim_timeout_s:
                self._request = None
                self._fail(f'{self._request_what}: no answer within sim_timeout_s = '
                           f'{s.sim_timeout_s:g} s')
            return
        if self.procedure.phase is Phase.WAIT_SIM:
            if self._param_client.services_are_ready():
                future = self._param_client.get_parameters(list(SIM_VALUES_READ))
                self._await(future, f'read the parameters of {self._sim_name}',
                            self._on_sim_parameters)
            elif time.monotonic() - self._wall_start > s.sim_timeout_s:
                if s.watch_only:
                    self.get_logger().warning(
                        f'sim node {self._sim_name} not found within {s.sim_timeout_s:g} s: '
                        'recording without its parameters')
                    self._apply(self.procedure.ready(self._last_ns))
                else:
                    self._fail(f'sim node {self._sim_name} not found within sim_timeout_s = '
                               f'{s.sim_timeout_s:g} s: start it, or set sim_node:="" for a '
                               'vehicle that is not the sim')

    def close_bag(self) -> None:
        """Write the MCAP summary and metadata.yaml (idempotent; marks an open run partial).

        A bag that cannot be finished (a full disk, a read-only directory) is one error line
        naming ``bag_repair``, and exit status 1.
        """
        if self._bag.is_open:
            self._closing = True
            self._flush(everything=True)
            if self._ended_by is None:
                self.interrupted()          # marks the run partial, then closes (back here)
                return
            try:
                line = self._rec.close()
            except BagError as exc:
                self._close_error = (f'{exc}; the recording up to log time '
                                     f'{(self._bag.last_ns or 0) / NS_PER_S:.3f} s is on the '
                                     f'disk: bag_repair {self._bag_path} --output DIR rebuilds '
                                     'its index and metadata.yaml')
            else:
                self._say(f'bag {line}; {self.procedure.completed} complete run(s)')
        if self._close_error is not None:
            text, self._close_error = self._close_error, None
            self.exit_status = 1
            self._say(text, error=True)

    def _say(self, text: str, error: bool = False) -> None:
        """Log a line; after a signal /rosout is gone: on the console only."""
        if self.context.ok():
            (self.get_logger().error if error else self.get_logger().info)(text)
        elif error:
            print(f'coastdown: error: {text}', file=sys.stderr, flush=True)
        else:
            print(f'coastdown: {text}', flush=True)

    def destroy_node(self):
        self.close_bag()
        return super().destroy_node()

    def _on_sim_parameters(self, response) -> None:
        for name, value in zip(SIM_VALUES_READ, response.values):
            value = parameter_value_to_python(value) if value.type else None
            if value is not None:
                self._sim_values[name] = list(value) if isinstance(value, (list, tuple)) \
                    else value
        sim, s = self._sim_values, self.settings
        shifts = None
        if not s.shift_speeds_m_per_s and sim.get('gearbox.mode') == 'manual' and \
                sim.get('powertrain.type', 'ice') == 'ice' and sim.get('gearbox.ratios'):
            radius = s.wheel_radius_m or sim.get('vehicle.wheel_radius')
            shifts = upshift_speeds(sim['gearbox.ratios'], sim['gearbox.final_drive'],
                                    sim['gearbox.upshift_rpm'], radius)
            self.get_logger().info('scripted upshifts from the sim gearbox at '
                                   + ', '.join(f'{v:.2f}' for v in shifts) + ' m/s')
        self._write_metadata()
        self._apply(self.procedure.ready(self._last_ns, shift_speeds=shifts))


HELP = NodeHelp.of_node(
    'coastdown', COASTDOWN_PARAMETERS,
    summary='Drives (or, with watch_only, only watches) a coast-down test: per run it '
            'accelerates to start_speed + speed_margin, selects neutral and records until '
            'end_speed, then brakes to recover_speed; everything goes to an MCAP bag (output) '
            'with run markers and the test metadata. Needs a sim node (sim_node) or a vehicle '
            'publishing speed, wheel_speed, tractive_force, current_gear. Exit 0 when done or '
            'on Ctrl-C (a valid bag, the partial run marked), 1 when the test fails, 2 on bad '
            'parameters.')
#: The node's parameters as (name, default, metadata) triples (for --help and the docs).
settings_specs = HELP.parameters


def main(args=None) -> int:
    """Run ``ros2 run vehicle_longdyn coastdown``; return the exit status.

    0 when the runs are done or on Ctrl-C/SIGTERM, 1 when the test fails (start speed not
    reached, sim gone), 2 on bad parameters.
    """
    return run_node(CoastdownNode, args=args, prog='coastdown', node_help=HELP,
                    until=lambda node: node.finished, whole_callbacks=True,
                    exit_status=lambda node: node.exit_status,
                    on_interrupt=lambda node: node.interrupted())


if __name__ == '__main__':
    raise SystemExit(main())
