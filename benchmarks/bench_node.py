"""Benchmark of the installed ``sim`` node (issue 3 item 5). Prints figures, asserts nothing.

Each figure is measured over ``WINDOW_S`` (30 s) of wall time on the colcon-installed
executable, started with ``config/sedan.yaml`` in its own ROS domain (localhost discovery):

1. 1 kHz physics with 100 Hz publishing, and with 1 kHz publishing: achieved publish rate,
   inter-message gap p50/p99 (arrival at an rclpy subscriber), CPU of the sim process as a
   percentage of one core.
2. Latency from a throttle step (published) to the first changed ``tractive_force`` (received).
3. The highest real-time factor with ``publish_clock: true`` at 100 Hz publishing
   (``real_time_factor: 0``, as fast as possible), with only ``/clock`` subscribed, and again
   with ``/speed`` and ``/odom`` subscribed too (what a controller listens to); sim seconds
   per CPU second of the sim too, the figure a shared machine does not halve.

4. Figure 1 again with the plant a controller is tuned against (issue 11): every sensor model
   on (noise, bias, quantisation, latency; :data:`PLANT`) and the engine and brake actuator
   dynamics.
5. Figure 4 at 100 Hz with the ``cruise`` node holding 20 m/s (cmd_speed every 0.1 s): the
   sim's CPU and the cruise node's.
6. Figure 1 at 100 Hz under a flood on all four inputs (``--flood``, 10 kHz each by default,
   test/node_fuzz.py with four publisher processes; issue 14 item 4).

Run: ``source install/setup.bash; python benchmarks/bench_node.py [--window 30]``.
Goals (issue 3, and issue 11 with sensors and actuators on; issue 14 under the flood): rate
within 1 % of nominal, p99 gap < 1.5x nominal at 100 Hz, CPU < 15 % at 100 Hz, latency <= 2
publish periods, >= 200x real time with publish_clock at real_time_factor 0 (issue 13).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
import yaml

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(REPO, 'test'))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

from conftest import claim_domain_id, installed_executable, release_domain_id  # noqa: E402

SEDAN = os.path.join(REPO, 'config', 'sedan.yaml')
#: Sensors and actuator dynamics on (issue 11): every sensed output noisy, biased, quantised and
#: late, the engine and the brakes with a dead time and a lag.
PLANT = {'sensors.seed': 1,
         **{f'sensors.{name}.{kind}': value
            for name, scale in (('speed', 0.05), ('wheel_speed', 0.2), ('acceleration', 0.05),
                                ('tractive_force', 20.0), ('engine_speed', 1.0),
                                ('slip', 0.001))
            for kind, value in (('noise_std', scale), ('bias', scale), ('resolution', scale),
                                ('latency_s', 0.02))},
         'engine.torque_dead_time': 0.05, 'engine.torque_time_constant': 0.15,
         'brakes.dead_time': 0.03, 'brakes.time_constant': 0.08,
         'brakes.torque_rate_limit': 20000.0}
CLK_TCK = os.sysconf('SC_CLK_TCK')


def cpu_seconds(pid: int) -> float:
    with open(f'/proc/{pid}/stat') as stream:
        fields = stream.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK   # utime + stime


class Bench:
    def __init__(self, domain: int, workdir: str):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        self.rclpy = rclpy
        self.domain = domain
        self.workdir = workdir
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain,
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.node = Node('bench_probe', context=self.context)
        self.executor.add_node(self.node)
        self.count = 0
        self.clock_reliable = False

    def close(self):
        self.executor.remove_node(self.node)
        self.node.destroy_node()
        self.executor.shutdown(timeout_sec=5.0)
        self.rclpy.try_shutdown(context=self.context)

    def start_sim(self, **overrides):
        self.count += 1
        tree = {}
        for name, value in overrides.items():
            node = tree
            *groups, leaf = name.split('.')
            for group in groups:
                node = node.setdefault(group, {})
            node[leaf] = value
        path = os.path.join(self.workdir, f'bench_{self.count}.yaml')
        with open(path, 'w') as stream:
            yaml.safe_dump({'/**': {'ros__parameters': tree}}, stream)
        log = open(os.path.join(self.workdir, f'sim_{self.count}.log'), 'w')
        env = dict(os.environ, ROS_DOMAIN_ID=str(self.domain))
        return subprocess.Popen([installed_executable('sim'), '--ros-args', '--params-file',
                                 SEDAN, '--params-file', path], stdout=log,
                                stderr=subprocess.STDOUT, env=env)

    def stop(self, proc, subs=()):
        for sub in subs:
            self.node.destroy_subscription(sub)
        proc.send_signal(2)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()

    def spin_until(self, predicate, timeout_s):
        deadline = time.monotonic() + timeout_s
        while not predicate():
            if time.monotonic() > deadline:
                raise RuntimeError('timed out waiting for the sim (see its log in '
                                   f'{self.workdir})')
            self.executor.spin_once(timeout_sec=0.01)

    def spin_for(self, duration_s):
        deadline = time.monotonic() + duration_s
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.005)

    def start_cruise(self):
        self.count += 1
        log = open(os.path.join(self.workdir, f'cruise_{self.count}.log'), 'w')
        env = dict(os.environ, ROS_DOMAIN_ID=str(self.domain))
        return subprocess.Popen([installed_executable('cruise')], stdout=log,
                                stderr=subprocess.STDOUT, env=env)

    def start_flood(self, rate_hz, duration_s):
        log = open(os.path.join(self.workdir, 'flooder.log'), 'w')
        return subprocess.Popen([sys.executable, os.path.join(REPO, 'test', 'node_fuzz.py'),
                                 'flood', '--rate', repr(rate_hz), '--duration',
                                 repr(duration_s), '--processes', '4'],
                                stdout=subprocess.PIPE, stderr=log, text=True,
                                env=dict(os.environ, ROS_DOMAIN_ID=str(self.domain)))

    def rate(self, rate_hz, window_s, plant=False, cruise=False, flood_hz=0.0):
        """Figure 1 (and 4); ``cruise``: with the cruise node holding 20 m/s (its CPU too);
        ``flood_hz``: under a flood on all four inputs (test/node_fuzz.py, four processes)."""
        from std_msgs.msg import Float64
        overrides = dict(PLANT if plant else {})
        if flood_hz:
            overrides.update({'input_timeout_s': 0.0})
        proc = self.start_sim(rate_hz=rate_hz, physics_rate_hz=1000.0, **overrides)
        arrivals = []
        sub = self.node.create_subscription(
            Float64, '/speed', lambda m: arrivals.append(time.monotonic_ns()), 100)
        self.spin_until(lambda: len(arrivals) > 10, 120.0)
        helper = flooder = None
        if cruise:
            helper = self.start_cruise()
            cmd = self.node.create_publisher(Float64, '/cmd_speed', 10)
            throttles = []
            watch = self.node.create_subscription(Float64, '/throttle',
                                                  lambda m: throttles.append(m.data), 10)
            self.spin_until(lambda: len(throttles) > 5, 120.0)    # the cruise is driving
            timer = self.node.create_timer(0.1, lambda: cmd.publish(Float64(data=20.0)))
        if flood_hz:
            flooder = self.start_flood(flood_hz, window_s + 30.0)
            self.spin_for(8.0)                     # the flooders start (4 rclpy processes)
            if flooder.poll() is not None:
                raise RuntimeError(f'the flooder ended: {flooder.communicate()[0]}')
        self.spin_for(2.0)                                 # settle after start-up
        start_n, cpu0, t0 = len(arrivals), cpu_seconds(proc.pid), time.monotonic()
        helper_cpu0 = cpu_seconds(helper.pid) if helper else 0.0
        self.spin_for(window_s)
        end_n, cpu1, t1 = len(arrivals), cpu_seconds(proc.pid), time.monotonic()
        helper_cpu1 = cpu_seconds(helper.pid) if helper else 0.0
        flood = ''
        if flooder:
            flooder.send_signal(15)
            out, _ = flooder.communicate(timeout=60)
            sent = json.loads(out.strip().splitlines()[-1])
            flood = (f' [flood on all four inputs: {sent["rate_per_topic_hz"]:.0f} msg/s each '
                     f'(slowest input; goal 10 kHz), {sent["processes"]} publisher processes]')
        if helper:
            self.node.destroy_timer(timer)
            self.node.destroy_subscription(watch)
            self.node.destroy_publisher(cmd)
            self.stop(helper)
        self.stop(proc, [sub])
        window = np.asarray(arrivals[start_n:end_n], dtype=np.int64)
        gaps_ms = np.diff(window) / 1e6
        achieved = (end_n - start_n) / (t1 - t0)
        period_ms = 1000.0 / rate_hz
        print(f'  {rate_hz:6.0f} Hz publishing, 1 kHz physics: rate {achieved:8.2f} Hz '
              f'({100 * (achieved / rate_hz - 1):+.2f} % of nominal), gap p50 '
              f'{np.percentile(gaps_ms, 50):.3f} ms p99 {np.percentile(gaps_ms, 99):.3f} ms '
              f'({np.percentile(gaps_ms, 99) / period_ms:.2f}x nominal), max '
              f'{gaps_ms.max():.2f} ms, sim CPU {100 * (cpu1 - cpu0) / (t1 - t0):.1f} % '
              'of one core' + (' [sensors + actuator dynamics on]' if plant else '')
              + (f', cruise CPU {100 * (helper_cpu1 - helper_cpu0) / (t1 - t0):.1f} % of one '
                 'core [the cruise node holding 20 m/s]' if helper else '') + flood)

    def latency(self, window_s):
        from std_msgs.msg import Float64, Int8
        proc = self.start_sim(rate_hz=100.0, input_timeout_s=0.0, **{
            'initial.speed': 15.0, 'initial.gear': 3})
        forces = []
        sub = self.node.create_subscription(
            Float64, '/tractive_force',
            lambda m: forces.append((time.monotonic_ns(), m.data)), 100)
        throttle = self.node.create_publisher(Float64, '/throttle', 10)
        gear = self.node.create_publisher(Int8, '/gear', 10)
        self.spin_until(lambda: len(forces) > 10 and throttle.get_subscription_count() > 0,
                        120.0)
        gear.publish(Int8(data=3))
        latencies_ms = []
        level = 0.2
        throttle.publish(Float64(data=level))
        self.spin_for(1.0)
        t_end = time.monotonic() + window_s
        while time.monotonic() < t_end:
            level = 0.8 if level == 0.2 else 0.2
            before = forces[-1][1]
            n0 = len(forces)
            t_pub = time.monotonic_ns()
            throttle.publish(Float64(data=level))
            self.spin_until(lambda: any(abs(f - before) > 300.0 for _, f in forces[n0:]), 10.0)
            first = next(t for t, f in forces[n0:] if abs(f - before) > 300.0)
            latencies_ms.append((first - t_pub) / 1e6)
            self.spin_for(0.4)
            before = forces[-1][1]
        self.stop(proc, [sub])
        lat = np.asarray(latencies_ms)
        print(f'  throttle step -> first changed tractive_force ({len(lat)} steps, 100 Hz): '
              f'p50 {np.percentile(lat, 50):.2f} ms, p99 {np.percentile(lat, 99):.2f} ms, '
              f'max {lat.max():.2f} ms = {lat.max() / 10.0:.2f} publish periods')

    def real_time_factor(self, window_s, listen=()):
        """Figure 3: sim time per wall second at ``real_time_factor: 0``; ``listen``: output
        topics subscribed besides /clock (an output nobody subscribes to is not published)."""
        from nav_msgs.msg import Odometry
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import Float64
        proc = self.start_sim(rate_hz=100.0, publish_clock=True, real_time_factor=0.0)
        clocks = []
        # /clock as a node on use_sim_time subscribes it (rclpy's and rclcpp's TimeSource:
        # best effort, depth 1); --clock-reliable: reliable, depth 10
        qos = 10 if self.clock_reliable else QoSProfile(
            depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        subs = [self.node.create_subscription(
            Clock, '/clock', lambda m: clocks.append(m.clock.sec + m.clock.nanosec * 1e-9),
            qos)]
        received = {topic: [0] for topic in listen}
        for topic in listen:
            msg_type = Odometry if topic == 'odom' else Float64
            subs.append(self.node.create_subscription(
                msg_type, '/' + topic,
                lambda m, n=received[topic]: n.__setitem__(0, n[0] + 1), 10))
        self.spin_until(lambda: len(clocks) > 10 and all(n[0] for n in received.values()),
                        120.0)
        self.spin_for(2.0)
        s0, cpu0, t0 = clocks[-1], cpu_seconds(proc.pid), time.monotonic()
        self.spin_for(window_s)
        s1, cpu1, t1 = clocks[-1], cpu_seconds(proc.pid), time.monotonic()
        self.stop(proc, subs)
        cpu = cpu1 - cpu0
        print('  publish_clock, real_time_factor 0, 100 Hz publishing'
              + (f', /{" /".join(listen)} subscribed too' if listen else ', only /clock '
                 'subscribed') + (' (/clock reliable, depth 10)' if self.clock_reliable else
                                  ' (/clock best effort, depth 1, as use_sim_time does)')
              + f': {s1 - s0:.1f} s of sim time in {t1 - t0:.1f} s = '
              f'{(s1 - s0) / (t1 - t0):.1f}x real time (sim CPU {100 * cpu / (t1 - t0):.0f} % '
              f'of one core: {(s1 - s0) / max(cpu, 1e-9):.0f} s of sim time per CPU second, '
              f'{1e6 * cpu / ((s1 - s0) * 100.0):.1f} us per tick; load '
              f'{os.getloadavg()[0]:.1f})')


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--window', type=float, default=30.0, help='seconds per figure')
    parser.add_argument('--flood', type=float, default=10000.0,
                        help='figure 6: messages/s on each input (0: no flood figure)')
    parser.add_argument('--only', choices=('rate', 'latency', 'rtf', 'plant', 'cruise', 'flood'),
                        help='only these figures (1, 2, 3, 4, 5 or 6)')
    parser.add_argument('--clock-reliable', action='store_true',
                        help='figure 3: subscribe /clock reliable, depth 10 (default: as a '
                             'node on use_sim_time does, best effort, depth 1)')
    args = parser.parse_args(argv)
    domain = claim_domain_id()
    workdir = tempfile.mkdtemp(prefix='bench_node_')
    bench = Bench(domain, workdir)
    bench.clock_reliable = args.clock_reliable
    try:
        print(f'sim node benchmark ({args.window:g} s per figure, ROS_DOMAIN_ID {domain}, '
              f'{os.cpu_count()} CPUs)')
        w = args.window
        figures = [
            ('rate', lambda: bench.rate(100.0, w)), ('rate', lambda: bench.rate(1000.0, w)),
            ('latency', lambda: bench.latency(w)), ('rtf', lambda: bench.real_time_factor(w)),
            ('rtf', lambda: bench.real_time_factor(w, listen=('speed', 'odom'))),
            ('plant', lambda: bench.rate(100.0, w, plant=True)),
            ('plant', lambda: bench.rate(1000.0, w, plant=True)),
            ('cruise', lambda: bench.rate(100.0, w, plant=True, cruise=True))]
        if args.flood:
            figures.append(('flood', lambda: bench.rate(100.0, w, flood_hz=args.flood)))
        for name, figure in figures:
            if args.only in (None, name):
                figure()
    finally:
        bench.close()
        release_domain_id(domain)
    return 0


if __name__ == '__main__':
    sys.exit(main())
