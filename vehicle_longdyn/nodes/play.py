"""The ``play`` node: a pedal cycle (bag or CSV) into the sim's input topics, in ROS time.

``ros2 run vehicle_longdyn play BAG_OR_CSV [--rate R] [--start-offset S] [--duration D] [--loop]
[--topics throttle,brake,gear,road_grade] [--at T] [--wait-for-subscribers]
[--bag-namespace NS] [--ros-args ...]``

Each sample of the cycle is published once, on ``throttle``, ``brake``, ``road_grade``
(std_msgs/Float64) and ``gear`` (std_msgs/Int8) - relative names, so ``-r __ns:=/car1`` or
``-r throttle:=/x`` move them - when the node clock reaches its due time::

    due(sample i) = anchor + (time[i] - start_offset) / rate                     (1)

``anchor`` is the node clock when playback starts (or ``--at T``). The clock is the node's own,
so with ``-p use_sim_time:=true`` and a sim that owns ``/clock`` (``publish_clock: true``) the
cycle plays in sim time, in lockstep with the simulation at any real-time factor: the node
checks (1) on every ``/clock`` message (without ``use_sim_time``: on a timer of
:data:`CHECK_PERIOD_S`), so a sample is published on the ``/clock`` message that reaches its due
time, and the sim applies it from its next tick, as an offline run holds it from its time.
With ``use_sim_time`` playback waits for the first ``/clock``.

* ``--start-offset S``: start S seconds into the cycle; the inputs held at S are published at
  the start. ``--duration D``: play D seconds of the cycle (from S).
* ``--loop``: play again (forever) one sample interval after the last sample; a clock that jumps
  back (a looping bag upstream) restarts playback too.
* ``--at T``: anchor (1) at clock time T (s) instead of the clock at start, e.g. ``--at 0`` to
  play in the frame of a sim whose time starts at 0; samples already due are sent at once.
* ``--wait-for-subscribers``: start only once every played topic has a subscriber.
* ``--bag-namespace NS``: the namespace of the four topics inside the bag (default ``/``).

Exit status: 0 at the end of the cycle (after every reliable subscriber acknowledged the last
sample, bounded by :data:`ACK_TIMEOUT_S`) and on SIGINT/SIGTERM; 2 with one line on stderr
for a bad file or option.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from typing import List, Optional, Sequence

import numpy as np
import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64, Int8

from vehicle_longdyn.interfaces import CLOCK_TOPIC, INPUT_TOPICS, NS_PER_S
from vehicle_longdyn.io.suggest import did_you_mean
from vehicle_longdyn.nodes.common import CLOCK_SUB_QOS, INPUT_QOS, one_line, run_node
from vehicle_longdyn.nodes.parameter_services import start_parameter_services
from vehicle_longdyn.physics.records import PedalCycle

PROG = 'play'
PEDAL_TOPICS = tuple(INPUT_TOPICS)
CHECK_PERIOD_S = 0.002      # due-time check period on the node clock (s of clock time)
ACK_TIMEOUT_S = 2.0         # at the end: wait (wall) at most this long for acknowledgements
INT8_MAX = 127


class PlayError(ValueError):
    """A bad option or input file; the message is one line."""


@dataclass(frozen=True)
class Schedule:
    """What to publish when: sample ``indices[k]`` is due ``due_ns[k]`` after the anchor (1).

    ``loop_period_ns`` is the clock time from one pass's first sample to the next pass's.
    """

    indices: np.ndarray
    due_ns: np.ndarray
    loop_period_ns: int

    def __len__(self) -> int:
        return len(self.indices)


def make_schedule(cycle: PedalCycle, *, rate: float = 1.0, start_offset_s: float = 0.0,
                  duration_s: Optional[float] = None) -> Schedule:
    """The playback schedule (1) of ``cycle``.

    Parameters
    ----------
    cycle : the pedal cycle (times in s from its start).
    rate : playback speed factor, > 0 (2 plays twice as fast).
    start_offset_s : start this far into the cycle, 0..duration; the sample held at that time
        is due at 0.
    duration_s : play this many seconds of the cycle (from ``start_offset_s``), > 0; all when
        None.

    Raises
    ------
    PlayError
        An option is out of range.
    """
    if not (math.isfinite(rate) and rate > 0.0):
        raise PlayError(f'--rate = {rate!r} is out of range: allowed > 0 (a speed factor)')
    time_s = cycle.time_s
    end_s = float(time_s[-1])
    if not (math.isfinite(start_offset_s) and 0.0 <= start_offset_s <= end_s):
        raise PlayError(f'--start-offset = {start_offset_s!r} s is out of range: allowed '
                        f'0..{end_s:g} s (the cycle length)')
    if duration_s is not None and not (math.isfinite(duration_s) and duration_s > 0.0):
        raise PlayError(f'--duration = {duration_s!r} s is out of range: allowed > 0 s')
    first = max(int(np.searchsorted(time_s, start_offset_s, side='right')) - 1, 0)
    stop_s = end_s if duration_s is None else min(start_offset_s + duration_s, end_s)
    last = int(np.searchsorted(time_s, stop_s, side='right')) - 1
    indices = np.arange(first, max(last, first) + 1)
    offset_s = np.maximum(time_s[indices] - start_offset_s, 0.0)
    due_ns = np.rint(offset_s / rate * NS_PER_S).astype(np.int64)
    gaps = np.diff(time_s)
    interval_s = float(np.median(gaps)) if gaps.size else 1.0
    span_s = float(offset_s[-1]) + interval_s
    return Schedule(indices=indices, due_ns=due_ns,
                    loop_period_ns=int(round(span_s / rate * NS_PER_S)))


def parse_topics(text: str) -> List[str]:
    """``'throttle,brake'`` -> ``['throttle', 'brake']`` (each a pedal topic, no repeats)."""
    names = [name.strip() for name in text.replace(' ', ',').split(',') if name.strip()]
    bad = [name for name in names if name not in PEDAL_TOPICS]
    if bad or not names:
        hint = did_you_mean(bad[0], PEDAL_TOPICS) if bad else ''
        raise PlayError(f'--topics = {text!r} is invalid: allowed a comma-separated subset '
                        f'of {",".join(PEDAL_TOPICS)}{hint}')
    return [name for name in PEDAL_TOPICS if name in names]


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise PlayError(message)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog=PROG, description='Publish a pedal cycle (bag or CSV) into the sim '
                     'input topics at the times it was recorded, on the node clock.',
                     epilog='ROS arguments go after --ros-args. Parameters: use_sim_time '
                     '(bool, default false: follow /clock, e.g. the sim with publish_clock). '
                     'Publishes throttle, brake, road_grade (std_msgs/Float64) and gear '
                     '(std_msgs/Int8). Exit 0 at the end of the cycle or on Ctrl-C, 2 on a bad '
                     'flag or file. Reference: docs/tools/play.md')
    parser.add_argument('path', metavar='BAG_OR_CSV',
                        help='pedal-cycle bag directory or CSV (time_s,throttle,brake,gear,'
                             'road_grade)')
    parser.add_argument('--rate', type=float, default=1.0,
                        help='playback speed factor (default 1)')
    parser.add_argument('--start-offset', type=float, default=0.0, metavar='S',
                        help='start S seconds into the cycle (default 0)')
    parser.add_argument('--duration', type=float, default=None, metavar='D',
                        help='play only D seconds of the cycle (default: all)')
    parser.add_argument('--loop', action='store_true', help='play again at the end, forever')
    parser.add_argument('--topics', type=str, default=','.join(PEDAL_TOPICS),
                        help='comma-separated topics to play (default: all four)')
    parser.add_argument('--at', type=float, default=None, metavar='T',
                        help='clock time (s) of the first sample (default: the clock at start)')
    parser.add_argument('--wait-for-subscribers', action='store_true',
                        help='start once every played topic has a subscriber')
    parser.add_argument('--bag-namespace', default='/', metavar='NS',
                        help='namespace of the input topics inside the bag (default /)')
    return parser


@dataclass(frozen=True)
class PlayOptions:
    path: str
    rate: float = 1.0
    start_offset_s: float = 0.0
    duration_s: Optional[float] = None
    loop: bool = False
    topics: tuple = PEDAL_TOPICS
    at_s: Optional[float] = None
    wait_for_subscribers: bool = False
    bag_namespace: str = '/'


def parse_options(argv: Sequence[str]) -> PlayOptions:
    """Options from the command line without ROS arguments; :class:`PlayError` when bad."""
    ns = build_parser().parse_args(list(argv))
    if ns.at is not None and not (math.isfinite(ns.at) and ns.at >= 0.0):
        raise PlayError(f'--at = {ns.at!r} s is out of range: allowed >= 0 s (a clock time)')
    return PlayOptions(path=ns.path, rate=ns.rate, start_offset_s=ns.start_offset,
                       duration_s=ns.duration, loop=ns.loop,
                       topics=tuple(parse_topics(ns.topics)), at_s=ns.at,
                       wait_for_subscribers=ns.wait_for_subscribers,
                       bag_namespace=ns.bag_namespace)


def load_cycle(options: PlayOptions) -> PedalCycle:
    """Read the pedal cycle; every failure is a one-line :class:`PlayError`."""
    from vehicle_longdyn.cli.common import one_line_warnings
    from vehicle_longdyn.io.bags import read_pedal_cycle
    try:
        with one_line_warnings(PROG):       # a truncated bag: one warning line
            cycle = read_pedal_cycle(options.path, namespace=options.bag_namespace)
    except (ValueError, OSError) as exc:   # BagError, CsvError, InputError are ValueErrors
        text = one_line(exc)
        raise PlayError(text if options.path in text else f'{options.path}: {text}') from None
    big = np.flatnonzero(cycle.gear > INT8_MAX)
    if big.size:
        raise PlayError(f'{options.path}: gear = {cycle.gear[big[0]]} at t = '
                        f'{cycle.time_s[big[0]]:g} s is out of range: allowed 0..{INT8_MAX} '
                        '(std_msgs/Int8)')
    return cycle


class PlayNode(Node):
    """Publishes a pedal cycle on its due times (see the module docstring)."""

    def __init__(self, cycle: PedalCycle, options: PlayOptions, node_name: str = 'play',
                 **kwargs):
        services = kwargs.pop('start_parameter_services', True)
        super().__init__(node_name, start_parameter_services=False, **kwargs)
        if services:    # rclpy's, hardened: no request ends the node (parameter_services.py)
            start_parameter_services(self)
        self._cycle = cycle
        self._options = options
        self._schedule = make_schedule(cycle, rate=options.rate,
                                       start_offset_s=options.start_offset_s,
                                       duration_s=options.duration_s)
        self.done = Future()
        self.published = 0          # samples published (all passes)
        self.passes = 0             # completed passes
        self._anchor_ns: Optional[int] = None
        self._next = 0
        self._last_now_ns: Optional[int] = None
        self._latest_clock_ns = 0
        self._use_sim_time = bool(self.get_parameter('use_sim_time').value)

        self._columns = {
            'throttle': cycle.throttle.tolist(), 'brake': cycle.brake.tolist(),
            'gear': cycle.gear.tolist(), 'road_grade': cycle.road_grade.tolist()}
        self._pubs = {name: self.create_publisher(Int8 if name == 'gear' else Float64, name,
                                                  INPUT_QOS)
                      for name in options.topics}
        # Due-time checks: on every /clock message with use_sim_time (the clock only moves
        # then), else on a timer of the node clock.
        self._timer = None
        if self._use_sim_time:
            self.create_subscription(ClockMsg, CLOCK_TOPIC, self._on_clock, CLOCK_SUB_QOS)
        else:
            self._timer = self.create_timer(CHECK_PERIOD_S, self._check)
        sched = self._schedule
        self.get_logger().info(
            f'{options.path}: {len(sched)} samples, {sched.due_ns[-1] / NS_PER_S:g} s of clock '
            f'time at rate {options.rate:g} on {", ".join(self._pubs)}'
            + (', looping' if options.loop else '')
            + (' (use_sim_time: waiting for /clock)' if self._use_sim_time else ''))

    # ------------------------------------------------------------------ time
    def _on_clock(self, msg: ClockMsg) -> None:
        self._latest_clock_ns = msg.clock.sec * NS_PER_S + msg.clock.nanosec
        self._check()

    def _now_ns(self) -> int:
        # The /clock callback may run before the TimeSource's: take the newer of the two.
        return max(self.get_clock().now().nanoseconds, self._latest_clock_ns)

    def _ready_to_start(self, now_ns: int) -> bool:
        if self._use_sim_time and now_ns == 0:
            return False     # no /clock yet
        if self._options.wait_for_subscribers:
            return all(pub.get_subscription_count() > 0 for pub in self._pubs.values())
        return True

    def _start(self, now_ns: int) -> None:
        at_s = self._options.at_s
        self._anchor_ns = now_ns if at_s is None else int(round(at_s * NS_PER_S))
        self._next = 0
        self.get_logger().info(f'started at clock time {now_ns / NS_PER_S:.3f} s; the first '
                               f'sample is due at {self._anchor_ns / NS_PER_S:.3f} s')

    def _check(self) -> None:
        if self.done.done():
            return
        now_ns = self._now_ns()
        if self._anchor_ns is None:
            if not self._ready_to_start(now_ns):
                return
            self._start(now_ns)
        elif self._last_now_ns is not None and now_ns < self._last_now_ns:
            self.get_logger().info('the clock jumped back: restarting playback')
            self._anchor_ns, self._next = now_ns, 0
        self._last_now_ns = now_ns
        sched = self._schedule
        while True:
            while self._next < len(sched) and self._anchor_ns + sched.due_ns[self._next] <= now_ns:
                self._publish(int(sched.indices[self._next]))
                self._next += 1
            if self._next < len(sched):
                return
            self.passes += 1
            if not self._options.loop:
                self._finish()
                return
            self._anchor_ns += sched.loop_period_ns
            self._next = 0

    def _publish(self, index: int) -> None:
        for name, pub in self._pubs.items():
            value = self._columns[name][index]
            pub.publish(Int8(data=int(value)) if name == 'gear' else Float64(data=float(value)))
        self.published += 1

    def _finish(self) -> None:
        if self._timer is not None:
            self.destroy_timer(self._timer)
        timeout = Duration(seconds=ACK_TIMEOUT_S)
        for pub in self._pubs.values():
            pub.wait_for_all_acked(timeout)
        self.get_logger().info(f'end of the cycle: {self.published} samples published')
        self.done.set_result(True)


def main(args=None) -> int:
    """``ros2 run vehicle_longdyn play BAG_OR_CSV`` (0 at the end or on a signal, 2 on error)."""
    argv = sys.argv if args is None else args
    try:
        options = parse_options(rclpy.utilities.remove_ros_args(argv)[1:])
        cycle = load_cycle(options)
        make_schedule(cycle, rate=options.rate, start_offset_s=options.start_offset_s,
                      duration_s=options.duration_s)
    except PlayError as exc:
        print(f'{PROG}: {one_line(exc)}', file=sys.stderr)
        return 2
    return run_node(lambda: PlayNode(cycle, options), args=args, prog=PROG,
                    until=lambda node: node.done)


if __name__ == '__main__':
    raise SystemExit(main())
