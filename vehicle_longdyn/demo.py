"""The demo a newcomer can watch: ``make demo``.

``python -m vehicle_longdyn.demo --out out/demo [--real-time-factor F] [--duration S] ...``

It starts the installed ``sim`` (``publish_clock: true`` at ``--real-time-factor``, so the sim
owns time) and ``play`` of the shipped WLTC class 3b pedal-cycle bag on ``use_sim_time``,
records the sim's outputs from an rclpy subscriber in this process to an MCAP rosbag2 (the
:class:`~vehicle_longdyn.io.bags.BagWriter`, log time = receive time on the sim clock, as
``ros2 bag record --use-sim-time`` does), shows a status line (sim time, speed against the
cycle's target, gear, engine speed) and at the end writes a PNG plot: speed against the cycle,
gear, engine speed and slip. It prints where the bag and the plot are.

Start-up: the sim starts ticking before discovery has matched ``play`` and the recorder, so it
starts at :data:`START_REAL_TIME_FACTOR` and is sped up (its run-time parameter
``real_time_factor``) once ``play`` has started and the recorder hears the sim.

Options: ``--out DIR`` (bag ``DIR/outputs``, plot ``DIR/demo.png``, child logs), ``--params``
(default the installed ``config/sedan.yaml``), ``--pedals`` (bag or CSV; default the shipped
WLTC pedal bag), ``--cycle`` (the target speed cycle, default ``wltc_class3b``),
``--real-time-factor`` (default 10: WLTC's 1800 s take about 3 minutes), ``--duration S`` (cut
the cycle), ``--rate-hz`` (the sim's output and ``/clock`` rate, default 20 Hz). Discovery is
limited to localhost unless ``ROS_AUTOMATIC_DISCOVERY_RANGE`` is set.

Exit status: 0 done, 1 a child failed or the run timed out, 2 a bad option or file, 130 on
Ctrl-C or SIGTERM (the bag and plot of what was recorded are still written). The child
processes are always stopped.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from typing import List, Optional

import numpy as np

from vehicle_longdyn.cli.common import OneLineParser, output_size_bytes, size_text
from vehicle_longdyn.interfaces import (M_PER_S_TO_KM_PER_H, NS_PER_S, OUTPUT_TOPICS,
                                        RAD_PER_S_TO_RPM)

PROG = 'demo'
PACKAGE = 'vehicle_longdyn'
DEFAULT_CYCLE = 'wltc_class3b'
DEFAULT_REAL_TIME_FACTOR = 10.0
# The sim's publish (and /clock) rate for the demo: 20 Hz keeps sim, play and the recorder in
# lockstep at 10x real time on a small machine; the physics stays at its physics_rate_hz, and
# the 10 Hz pedal samples fall on the 50 ms tick grid.
DEFAULT_RATE_HZ = 20.0
START_REAL_TIME_FACTOR = 0.5    # until play and the recorder are matched
START_TIMEOUT_S = 120.0         # first start of sim may compile the numba kernel
STOP_TIMEOUT_S = 10.0
STATUS_PERIOD_S = 0.5           # wall seconds between status lines (a terminal)
STATUS_PERIOD_PIPE_S = 10.0     # ... when stdout is not a terminal
# The sim's output topics (docs/interfaces.md#outputs), all recorded by the demo.
RECORDED_TOPICS = tuple(OUTPUT_TOPICS)


class DemoError(Exception):
    """A failure with a one-line message; ``status`` is the exit status."""

    def __init__(self, message: str, status: int = 1):
        super().__init__(message)
        self.status = status


def _usage_error(message: str) -> DemoError:
    return DemoError(message, 2)


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog=f'python -m {PACKAGE}.demo', error_type=_usage_error,
                      description='Drive the sim with the WLTC pedal cycle in sim time, record '
                                  'and plot it.')
    p.add_argument('--out', default='out/demo', help='output directory (default out/demo)')
    p.add_argument('--params', default=None, metavar='CONFIG',
                   help='vehicle params YAML (default: the installed config/sedan.yaml)')
    p.add_argument('--pedals', default=None, metavar='BAG_OR_CSV',
                   help='pedal cycle to play (default: the shipped WLTC class 3b pedal bag)')
    p.add_argument('--cycle', default=DEFAULT_CYCLE, metavar='NAME_OR_CSV',
                   help=f'target speed cycle for the status line and plot (default '
                        f'{DEFAULT_CYCLE})')
    p.add_argument('--real-time-factor', type=float, default=DEFAULT_REAL_TIME_FACTOR,
                   metavar='F', help='sim speed against wall time (default 10)')
    p.add_argument('--duration', type=float, default=None, metavar='S',
                   help='play only the first S seconds of the cycle (default: all)')
    p.add_argument('--rate-hz', type=float, default=DEFAULT_RATE_HZ, metavar='HZ',
                   help=f'sim output and /clock rate (default {DEFAULT_RATE_HZ:g}; a whole '
                        'divisor of physics_rate_hz)')
    return p


@dataclass(frozen=True)
class DemoPaths:
    out: str
    bag: str
    plot: str
    sim_log: str
    play_log: str


def installed_executable(name: str) -> str:
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        prefix = get_package_prefix(PACKAGE)
    except PackageNotFoundError:
        raise DemoError(f'package {PACKAGE} is not installed: colcon build and source '
                        'install/setup.bash (make demo does both)', 2) from None
    path = os.path.join(prefix, 'lib', PACKAGE, name)
    if not os.access(path, os.X_OK):
        raise DemoError(f'{path} is not installed: colcon build and source it', 2)
    return path


def installed_config(name: str) -> str:
    from ament_index_python.packages import get_package_share_directory
    return os.path.join(get_package_share_directory(PACKAGE), 'config', name)


def shipped_pedal_bag(cycle: str = DEFAULT_CYCLE) -> str:
    """The shipped pedal-cycle bag of ``cycle`` (package data, or the share directory)."""
    from ament_index_python.packages import get_package_share_directory
    import vehicle_longdyn
    roots = [os.path.join(os.path.dirname(vehicle_longdyn.__file__), 'data', 'pedal_cycles')]
    share = get_package_share_directory(PACKAGE)
    roots += [os.path.join(share, sub) for sub in ('pedal_cycles', 'cycles')]
    found: List[str] = []
    for root in roots:
        if not os.path.isdir(root):
            continue
        for name in sorted(os.listdir(root)):
            path = os.path.join(root, name)
            if name.startswith(cycle) and os.path.isfile(os.path.join(path, 'metadata.yaml')):
                found.append(path)
    if not found:
        raise DemoError(f'no shipped pedal-cycle bag for {cycle} in {", ".join(roots)}: give '
                        '--pedals BAG_OR_CSV', 2)
    sedan = [p for p in found if 'sedan' in os.path.basename(p)]
    return (sedan or found)[0]


class Recorder:
    """The demo's rclpy recorder: raw CDR of the sim outputs into an io ``TopicRecorder``."""

    def __init__(self, context, bag):
        from nav_msgs.msg import Odometry
        from rclpy.node import Node
        from rclpy.parameter import Parameter
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64, Int8

        from vehicle_longdyn.interfaces import RECORD_QOS, rclpy_qos
        from vehicle_longdyn.io.recorder import TopicRecorder

        self.node = Node('demo_recorder', context=context, parameter_overrides=[
            Parameter('use_sim_time', Parameter.Type.BOOL, True)])
        ros_types = {'current_gear': Int8, 'odom': Odometry, 'joint_states': JointState}
        self.topics = TopicRecorder(bag, {'/' + name: OUTPUT_TOPICS[name]
                                          for name in RECORDED_TOPICS})
        self.counts = self.topics.counts
        qos = rclpy_qos(RECORD_QOS)
        for name in RECORDED_TOPICS:
            self.node.create_subscription(ros_types.get(name, Float64), '/' + name,
                                          self._callback('/' + name), qos, raw=True)

    def _callback(self, topic: str):
        def on_message(data: bytes) -> None:
            # log time = receive time on the sim clock; none before the first /clock
            self.topics.record_raw(topic, self.node.get_clock().now().nanoseconds, data)
        return on_message

    @property
    def sim_time_s(self) -> float:
        return self.node.get_clock().now().nanoseconds / NS_PER_S

    def latest_float(self, name: str) -> float:
        value = self.topics.latest_float('/' + name)
        return math.nan if value is None else value

    def latest_gear(self) -> Optional[int]:
        return self.topics.latest_int8('/current_gear')


def _die_with_parent() -> None:
    """Linux: the child gets SIGTERM if the demo itself is killed (SIGKILL, a crash)."""
    try:
        import ctypes
        ctypes.CDLL('libc.so.6', use_errno=True).prctl(1, signal.SIGTERM)   # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class Child:
    """A started executable whose output goes to a log file (stopped by :meth:`stop`)."""

    def __init__(self, name: str, cmd: List[str], log_path: str):
        self.name = name
        self.log_path = log_path
        env = dict(os.environ, PYTHONUNBUFFERED='1', RCUTILS_COLORIZED_OUTPUT='0')
        with open(log_path, 'w') as log:
            self.proc = subprocess.Popen(
                cmd, stdout=log, stderr=subprocess.STDOUT, env=env,
                preexec_fn=_die_with_parent if sys.platform.startswith('linux') else None)

    def running(self) -> bool:
        return self.proc.poll() is None

    def output(self) -> str:
        with open(self.log_path, encoding='utf-8', errors='replace') as stream:
            return stream.read()

    def tail(self, lines: int = 5) -> str:
        return ' | '.join(self.output().strip().splitlines()[-lines:])

    def stop(self) -> Optional[int]:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=STOP_TIMEOUT_S)
        return self.proc.returncode


def _prepare(args) -> tuple:
    from vehicle_longdyn.io.bags import read_pedal_cycle
    from vehicle_longdyn.io.config import load_config
    from vehicle_longdyn.io.cycles import load_speed_cycle

    rtf = args.real_time_factor
    if not (math.isfinite(rtf) and rtf > 0.0):
        raise DemoError(f'--real-time-factor = {rtf!r} is out of range: allowed > 0', 2)
    params = args.params or installed_config('sedan.yaml')
    pedals = args.pedals or shipped_pedal_bag()
    try:
        config = load_config(params)
        cycle = read_pedal_cycle(pedals, config=config)
        target = load_speed_cycle(args.cycle)
    except (ValueError, OSError) as exc:
        raise DemoError(' '.join(str(exc).split()), 2) from None
    physics_hz = config.simulation.physics_rate_hz
    ratio = physics_hz / args.rate_hz if args.rate_hz > 0 else math.nan
    if not (math.isfinite(ratio) and ratio >= 1.0 and abs(ratio - round(ratio)) < 1e-9):
        raise DemoError(f'--rate-hz = {args.rate_hz!r} is out of range: allowed a whole '
                        f'divisor of physics_rate_hz ({physics_hz:g} Hz)', 2)
    end_s = cycle.duration_s
    if args.duration is not None:
        if not (math.isfinite(args.duration) and args.duration > 0.0):
            raise DemoError(f'--duration = {args.duration!r} s is out of range: allowed > 0 s',
                            2)
        end_s = min(end_s, args.duration)
    out = os.path.abspath(args.out)
    try:
        os.makedirs(out, exist_ok=True)
    except OSError as exc:
        raise DemoError(f'--out {args.out}: cannot create it: {exc.strerror}', 2) from None
    paths = DemoPaths(out=out, bag=os.path.join(out, 'outputs'),
                      plot=os.path.join(out, 'demo.png'),
                      sim_log=os.path.join(out, 'sim.log'), play_log=os.path.join(out, 'play.log'))
    return params, pedals, config, target, end_s, paths


def _set_real_time_factor(node, executor, value: float, timeout_s: float = 30.0) -> None:
    from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    client = node.create_client(SetParameters, '/sim/set_parameters')
    deadline = time.monotonic() + timeout_s
    while not client.service_is_ready():
        if time.monotonic() > deadline:
            raise DemoError('the sim parameter service did not come up')
        executor.spin_once(timeout_sec=0.05)
    request = SetParameters.Request(parameters=[ParameterMsg(
        name='real_time_factor', value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                      double_value=float(value)))])
    future = client.call_async(request)
    while not future.done():
        if time.monotonic() > deadline:
            raise DemoError('the sim did not answer the real_time_factor change')
        executor.spin_once(timeout_sec=0.05)
    result = future.result().results[0]
    if not result.successful:
        raise DemoError(f'the sim refused real_time_factor = {value:g}: {result.reason}', 2)
    node.destroy_client(client)


def _status(recorder, target, end_s: float) -> str:
    t = recorder.sim_time_s
    speed = recorder.latest_float('speed') * M_PER_S_TO_KM_PER_H
    want = float(np.interp(t, target[0], target[1])) * M_PER_S_TO_KM_PER_H
    gear = recorder.latest_gear()
    rpm = recorder.latest_float('engine_speed') * RAD_PER_S_TO_RPM
    return (f't = {t:7.1f} / {end_s:.0f} s   speed {speed:6.1f} km/h (target {want:6.1f})   '
            f'gear {gear if gear is not None else "-"}   engine {rpm:5.0f} rpm')


def run(args) -> int:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from vehicle_longdyn.io.bags import BagWriter

    params, pedals, config, target, end_s, paths = _prepare(args)
    sim_exe, play_exe = installed_executable('sim'), installed_executable('play')
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    rtf = args.real_time_factor
    print(f'{PROG}: {os.path.basename(pedals.rstrip(os.sep))} on {os.path.basename(params)}, '
          f'{end_s:g} s of sim time at {rtf:g}x real time '
          f'(ROS_DOMAIN_ID={os.environ.get("ROS_DOMAIN_ID", "0")})', flush=True)

    previous_sigterm = signal.signal(signal.SIGTERM, _on_sigterm)   # stop like on Ctrl-C
    context = Context()
    rclpy.init(context=context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    executor = SingleThreadedExecutor(context=context)
    bag = BagWriter(paths.bag, overwrite=True, fsync='background').open()
    children: List[Child] = []
    status = 0
    interactive = sys.stdout.isatty()
    try:
        recorder = Recorder(context, bag)
        executor.add_node(recorder.node)
        children.append(Child('play', [play_exe, pedals, '--at', '0', '--duration', repr(end_s),
                                       '--wait-for-subscribers', '--ros-args', '-p',
                                       'use_sim_time:=true'], paths.play_log))
        children.append(Child('sim', [sim_exe, '--ros-args', '--params-file', params,
                                      '-p', 'publish_clock:=true',
                                      '-p', f'rate_hz:={float(args.rate_hz)!r}',
                                      '-p', f'real_time_factor:={START_REAL_TIME_FACTOR!r}'],
                              paths.sim_log))
        play, sim = children
        started = re.compile(r'started at clock time')
        deadline = time.monotonic() + START_TIMEOUT_S
        while not (recorder.counts.get('/speed') and started.search(play.output())):
            for child in children:
                if not child.running():
                    raise DemoError(f'{child.name} exited with status {child.proc.returncode} '
                                    f'at start: {child.tail()}')
            if time.monotonic() > deadline:
                raise DemoError(f'sim and play did not start within {START_TIMEOUT_S:g} s '
                                f'(logs: {paths.sim_log}, {paths.play_log})')
            executor.spin_once(timeout_sec=0.05)
        _set_real_time_factor(recorder.node, executor, rtf)

        period_s = STATUS_PERIOD_S if interactive else STATUS_PERIOD_PIPE_S
        next_status = time.monotonic()
        deadline = time.monotonic() + 60.0 + 3.0 * end_s / rtf
        ended = re.compile(r'end of the cycle')
        while recorder.sim_time_s < end_s or (play.running()
                                              and not ended.search(play.output())):
            if not sim.running():
                raise DemoError(f'sim exited with status {sim.proc.returncode}: {sim.tail()}')
            if not play.running() and play.proc.returncode != 0:
                raise DemoError(f'play exited with status {play.proc.returncode}: '
                                f'{play.tail()}')
            if time.monotonic() > deadline:
                raise DemoError(f'the run did not finish in time (sim time '
                                f'{recorder.sim_time_s:.1f} s of {end_s:g} s): the machine '
                                'is too slow for this --real-time-factor')
            executor.spin_once(timeout_sec=0.02)
            if time.monotonic() >= next_status:
                next_status += period_s
                line = _status(recorder, target, end_s)
                print(('\r' + line) if interactive else line, end='' if interactive else '\n',
                      flush=True)
        print(('\r' if interactive else '') + _status(recorder, target, end_s), flush=True)
    except KeyboardInterrupt:
        print(f'\n{PROG}: interrupted; writing what was recorded', flush=True)
        status = 130
    finally:
        for child in reversed(children):
            child.stop()
        try:
            bag.close()
        finally:
            executor.shutdown(timeout_sec=5.0)
            rclpy.try_shutdown(context=context)
            signal.signal(signal.SIGTERM, previous_sigterm)
    return _report(paths, target, end_s, status)


def _report(paths: DemoPaths, target, end_s: float, status: int) -> int:
    from vehicle_longdyn.io.bags import BagError, bag_topics, read_result_bag
    from vehicle_longdyn.io.plots_demo import plot_demo
    from vehicle_longdyn.physics.records import SimResult
    try:
        with np.errstate(divide='ignore', invalid='ignore'):   # acceleration: not plotted
            result = read_result_bag(paths.bag)
    except BagError as exc:
        raise DemoError(f'nothing usable was recorded: {exc}') from None
    keep = result.time_s <= end_s + 1e-9      # the sim ran on a little after the cycle ended
    result = SimResult(**{name: values[keep] for name, values in result.columns().items()})
    want = np.interp(result.time_s, target[0], target[1])
    rms_km_per_h = float(np.sqrt(np.mean((result.speed_m_per_s - want) ** 2))) \
        * M_PER_S_TO_KM_PER_H
    title = (f'vehicle_longdyn demo: sim + play, {result.time_s[-1]:.0f} s of sim time '
             f'(RMS speed error {rms_km_per_h:.2f} km/h)')
    plot_demo(paths.plot, result, target[0], target[1], title=title)
    topics = bag_topics(paths.bag)
    max_km_per_h = np.max(np.abs(result.speed_m_per_s - want)) * M_PER_S_TO_KM_PER_H
    print(f'{PROG}: {len(result)} samples to t = {result.time_s[-1]:.1f} s; speed vs target: '
          f'RMS {rms_km_per_h:.2f} km/h, max {max_km_per_h:.2f} km/h')
    print(f'{PROG}: bag  {paths.bag}  ({size_text(output_size_bytes(paths.bag))}, '
          f'{len(topics)} topics: {", ".join(sorted(topics))})')
    print(f'{PROG}: plot {paths.plot}')
    print(f'{PROG}: logs {paths.sim_log}, {paths.play_log}')
    lag = _sim_lag_warnings(paths.sim_log)
    if lag:
        print(f'{PROG}: warning: the sim fell behind its real-time factor {lag} times (see '
              f'{paths.sim_log}); inputs may have landed late. Try a lower --real-time-factor '
              'or --rate-hz on a busy machine.')
    return status


def _sim_lag_warnings(log_path: str) -> int:
    """How many catch-up or backlog warnings the sim logged (it could not keep its pace)."""
    try:
        with open(log_path, encoding='utf-8', errors='replace') as stream:
            text = stream.read()
    except OSError:
        return 0
    return len(re.findall(r'ticks due at once|behind its clock', text))


def _on_sigterm(signum, frame):
    raise KeyboardInterrupt


def main(argv=None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return run(args)
    except DemoError as exc:
        print(f'\n{PROG}: {exc}' if exc.status == 1 else f'{PROG}: {exc}', file=sys.stderr)
        return exc.status


if __name__ == '__main__':
    raise SystemExit(main())
