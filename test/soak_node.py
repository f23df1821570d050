"""Soak of the installed ``sim`` node with a recorder attached (issue 14 item 6; ``make soak``).

``python test/soak_node.py [--duration 3600] [--warm-up 600] [--segment 300]``

The sim runs with ``publish_clock: true`` and ``real_time_factor: 0`` (as fast as it can) on
``config/sedan.yaml`` in its own ROS domain (localhost discovery); this process drives it with
random pedals (throttle, brake, gear, grade: a new random command every 50 ms of wall time) and
a recorder process (``--role recorder``, the package's
:class:`~vehicle_longdyn.io.recorder.TopicRecorder` into a
:class:`~vehicle_longdyn.io.bags.BagWriter`) records ``/odom`` and ``/diagnostics`` at their
header stamps (sim time) into bag segments of ``--segment`` seconds of wall time.  Every closed
segment is checked with the independent ``mcap`` reader (test/bag_checks.py: CRCs, one
timeline, counts agree with the statistics and metadata.yaml) and deleted (the disk stays
bounded).

Once a minute it samples, from ``/proc``, the RSS and CPU time of the sim and of the recorder,
and the sim's tick count (its ``/diagnostics``).  It prints one line per minute and at the end
the figures against the issue's goals:

* RSS growth of the sim after the warm-up (the RSS at the end of ``--warm-up`` against every
  later sample): goal < 5 MB;
* the output rate (ticks per second of wall time) and the sim's CPU per minute: steady (their
  spread and the last quarter against the first quarter after the warm-up; printed);
* the sim's CPU time per 1000 ticks (what a tick costs, independent of how much CPU the shared
  machine leaves it): steady;
* the recorder: messages recorded, ticks it missed (a subscriber that cannot keep up with a
  sim at full speed loses the oldest samples of its queue; counted from the stamps), segments
  checked;
* warnings in the sim's and the recorder's logs: none expected.

Exit status 1 when a figure misses its goal that the machine's load cannot explain (RSS growth,
a crash, an unexpected warning, a segment that fails its check, the cost per tick doubling),
0 otherwise.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import re
import shutil
import signal
import struct
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, HERE)
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_STATIC_PEERS', None)

from conftest import (claim_domain_id, Launcher, release_domain_id, RosHarness,  # noqa: E402
                      warm_installed_kernel)

SEDAN = os.path.join(REPO, 'config', 'sedan.yaml')
CLK_TCK = os.sysconf('SC_CLK_TCK')
PAGE = os.sysconf('SC_PAGE_SIZE')
RATE_HZ = 100.0
TICK_NS = int(round(1e9 / RATE_HZ))
PEDAL_PERIOD_S = 0.05
SAMPLE_PERIOD_S = 60.0
RSS_GOAL_MB = 5.0
WARNING = re.compile(r'\[(WARN|ERROR|FATAL)\]|Traceback')
_STAMP = struct.Struct('<iI')          # CDR: 4-byte encapsulation, header.stamp sec, nanosec


def proc_stats(pid: int):
    """(RSS in bytes, CPU seconds) of a process from /proc."""
    with open(f'/proc/{pid}/stat') as stream:
        fields = stream.read().rsplit(')', 1)[1].split()
    cpu = (int(fields[11]) + int(fields[12])) / CLK_TCK
    with open(f'/proc/{pid}/statm') as stream:
        rss = int(stream.read().split()[1]) * PAGE
    return rss, cpu


def stamp_ns(data: bytes) -> int:
    sec, nsec = _STAMP.unpack_from(data, 4)
    return sec * 1_000_000_000 + nsec


# ---------------------------------------------------------------------------- the recorder
def run_recorder(out_dir: str, segment_s: float) -> int:
    """``--role recorder``: record /odom and /diagnostics into bag segments until SIGINT."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from rclpy.signals import SignalHandlerOptions

    from vehicle_longdyn.interfaces import DIAGNOSTICS_TOPIC, ODOMETRY, rclpy_qos, RECORD_QOS
    from vehicle_longdyn.io.bags import BagWriter
    from vehicle_longdyn.io.recorder import TopicRecorder

    topics = {'/odom': ODOMETRY, DIAGNOSTICS_TOPIC: 'diagnostic_msgs/msg/DiagnosticArray'}
    # SIGINT ends the loop here, not in rclpy: rclpy's handler shuts the context down at any
    # moment, and a spin_once that starts right after it raises RCLError (a traceback and exit
    # status 1 at the end of a clean soak).
    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(True))
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('soak_recorder')
    state = {'recorder': None, 'segment': 0, 'last_odom': None, 'missed': 0, 'since': 0.0,
             'max_gap': 0, 'publishers': set(), 'foreign': 0}
    log = open(os.path.join(out_dir, 'segments.jsonl'), 'a', buffering=1)

    def open_segment():
        state['segment'] += 1
        path = os.path.join(out_dir, f'segment_{state["segment"]:03d}')
        state['recorder'] = TopicRecorder(BagWriter(path, fsync='background').open(), topics)
        state['missed'] = state['max_gap'] = 0
        state['since'] = time.monotonic()

    def close_segment():
        rec = state['recorder']
        if rec is None:
            return
        state['recorder'] = None
        rec.close()
        log.write(json.dumps({'path': str(rec.bag.path), 'counts': rec.counts,
                              'missed_ticks': state['missed'],
                              'max_gap_ns': state['max_gap'],
                              'foreign_dropped': state['foreign']}) + '\n')
        state['foreign'] = 0

    def on_odom(data: bytes, info) -> None:
        # One sim in this domain: a second /odom publisher (another test that picked the same
        # ROS_DOMAIN_ID by another rule) is counted and kept out of the bag.
        # Told apart by tick index - publication sequence number, a constant for one sim.
        t = stamp_ns(data)
        offset = t // TICK_NS - int(info['publication_sequence_number'])
        publishers = state['publishers']
        if not publishers:
            publishers.add(offset)
        elif offset not in publishers:
            state['foreign'] += 1
            return
        last = state['last_odom']
        if last is not None and t > last + TICK_NS:
            state['missed'] += (t - last) // TICK_NS - 1
            state['max_gap'] = max(state['max_gap'], t - last)
        state['last_odom'] = t
        state['recorder'].record_raw('/odom', t, data)

    def on_diagnostics(data: bytes) -> None:
        if state['last_odom']:
            state['recorder'].record_raw(DIAGNOSTICS_TOPIC, state['last_odom'], data)

    open_segment()
    qos = rclpy_qos(RECORD_QOS)
    node.create_subscription(Odometry, '/odom', on_odom, qos, raw=True)
    node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, on_diagnostics, qos, raw=True)
    try:
        while not stop:
            rclpy.spin_once(node, timeout_sec=0.1)
            if time.monotonic() - state['since'] >= segment_s:
                close_segment()
                open_segment()
    finally:
        close_segment()
        log.close()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def check_segment(seg) -> str:
    """Check a closed segment with the independent mcap reader; '' if it holds, else why.

    The timeline may have no gap longer than the longest run of ticks the recorder itself saw
    missing (its queue overflowed), nor than 5 s of sim time otherwise.
    """
    from bag_checks import check_bag
    path, counts = seg['path'], seg['counts']
    try:
        got = check_bag(path, max_gap_s=max(5.0, seg['max_gap_ns'] / 1e9))
    except AssertionError as exc:
        return f'{path}: {exc}'
    want = {t: n for t, n in counts.items() if n}
    if got != want:
        return f'{path}: the bag holds {got}, the recorder wrote {want}'
    return ''


# ---------------------------------------------------------------------------- the harness
class Driver:
    """The random pedals and the sim's tick count (its ``/diagnostics``), on a test node of
    conftest's :class:`RosHarness`."""

    def __init__(self, ros):
        from diagnostic_msgs.msg import DiagnosticArray
        from std_msgs.msg import Float64, Int8
        self.ros = ros
        self.ticks = None
        self.Float64, self.Int8 = Float64, Int8
        self.pubs = {name: ros.node.create_publisher(Float64, '/' + name, 10)
                     for name in ('throttle', 'brake', 'road_grade')}
        self.pubs['gear'] = ros.node.create_publisher(Int8, '/gear', 10)
        ros.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 10)

    def _on_diag(self, msg) -> None:
        for status in msg.status:
            if status.name == '/sim':
                values = {kv.key: kv.value for kv in status.values}
                self.ticks = int(values['ticks'])

    def pedals(self, rng: random.Random) -> None:
        F = self.Float64
        self.pubs['throttle'].publish(F(data=rng.random()))
        self.pubs['brake'].publish(F(data=rng.random() if rng.random() < 0.2 else 0.0))
        self.pubs['road_grade'].publish(F(data=rng.uniform(-0.1, 0.1)))
        self.pubs['gear'].publish(self.Int8(data=rng.randint(0, 5)))


def warnings_in(path: str):
    with open(path, encoding='utf-8', errors='replace') as stream:
        return [line.rstrip() for line in stream if WARNING.search(line)]


def spread(values):
    """(min, median, max) of a list."""
    ordered = sorted(values)
    return ordered[0], ordered[len(ordered) // 2], ordered[-1]


def quarter_ratio(values) -> float:
    """Mean of the last quarter over the mean of the first quarter."""
    q = max(1, len(values) // 4)
    first, last = sum(values[:q]) / q, sum(values[-q:]) / q
    return last / first if first else float('inf')


def run_soak(args) -> int:
    domain = claim_domain_id()
    workdir = tempfile.mkdtemp(prefix='soak_node_')
    ros = RosHarness(domain)
    launch = Launcher(domain, workdir, stop_timeout_s=10.0)
    problems = []
    samples = []
    procs = {}
    try:
        driver = Driver(ros)
        params = os.path.join(workdir, 'soak.yaml')
        with open(params, 'w') as stream:
            stream.write('/**:\n  ros__parameters:\n    publish_clock: true\n'
                         '    real_time_factor: 0.0\n    rate_hz: 100.0\n'
                         '    input_timeout_s: 0.0\n')
        rec_dir = os.path.join(workdir, 'bags')
        os.makedirs(rec_dir)
        warm_installed_kernel(domain, workdir)     # before the recorder: its own sim
        procs['recorder'] = launch.command('recorder', [
            sys.executable, os.path.abspath(__file__), '--role', 'recorder', '--out', rec_dir,
            '--segment', repr(args.segment)])
        procs['sim'] = launch('sim', params_files=[SEDAN, params])
        print(f'soak: sim (publish_clock, real_time_factor 0, {RATE_HZ:g} Hz) with random '
              f'pedals and a recorder, {args.duration:g} s of wall time ({args.warm_up:g} s '
              f'warm-up), ROS_DOMAIN_ID {domain}, {os.cpu_count()} CPUs, logs in {workdir}',
              flush=True)
        rng = random.Random(args.seed)
        deadline = time.monotonic() + 120.0
        while driver.ticks is None:
            if time.monotonic() > deadline or not all(p.running() for p in procs.values()):
                raise RuntimeError(f'the sim did not start (logs in {workdir})')
            ros.spin_for(0.1)
        t_start = time.monotonic()
        next_sample = t_start
        next_pedal = t_start
        checked, checked_lines = 0, 0
        segments = os.path.join(rec_dir, 'segments.jsonl')
        print(f'{"min":>5} {"sim RSS MB":>11} {"sim CPU %":>10} {"ticks/s":>9} '
              f'{"CPU ms/1000 ticks":>18} {"rec RSS MB":>11} {"rec CPU %":>10}', flush=True)
        while True:
            now = time.monotonic()
            for name, proc in procs.items():
                if not proc.running():
                    raise RuntimeError(f'{name} exited with status {proc.proc.returncode} '
                                       f'(log {proc.log_path})')
            if now >= next_pedal:
                driver.pedals(rng)
                next_pedal += PEDAL_PERIOD_S
            if now >= next_sample:
                sim_rss, sim_cpu = proc_stats(procs['sim'].proc.pid)
                rec_rss, rec_cpu = proc_stats(procs['recorder'].proc.pid)
                sample = dict(t=now - t_start, ticks=driver.ticks, sim_rss=sim_rss,
                              sim_cpu=sim_cpu, rec_rss=rec_rss, rec_cpu=rec_cpu)
                if samples:
                    prev = samples[-1]
                    dt = sample['t'] - prev['t']
                    dticks = sample['ticks'] - prev['ticks']
                    sample.update(rate=dticks / dt,
                                  sim_pct=100 * (sim_cpu - prev['sim_cpu']) / dt,
                                  rec_pct=100 * (rec_cpu - prev['rec_cpu']) / dt,
                                  cost=1e6 * (sim_cpu - prev['sim_cpu']) / max(dticks, 1))
                    print(f'{sample["t"] / 60:5.1f} {sim_rss / 1e6:11.2f} '
                          f'{sample["sim_pct"]:10.1f} {sample["rate"]:9.1f} '
                          f'{sample["cost"]:18.1f} {rec_rss / 1e6:11.2f} '
                          f'{sample["rec_pct"]:10.1f}', flush=True)
                samples.append(sample)
                next_sample += SAMPLE_PERIOD_S
                if sample['t'] >= args.duration:
                    break
            if os.path.exists(segments):
                with open(segments) as stream:
                    lines = stream.read().splitlines()
                for line in lines[checked_lines:]:
                    seg = json.loads(line)
                    why = check_segment(seg)
                    if why:
                        problems.append(why)
                    else:
                        checked += 1
                    shutil.rmtree(seg['path'], ignore_errors=True)
                checked_lines = len(lines)
            ros.spin_once(0.005)
        status = {name: proc.interrupt(signal.SIGINT, timeout_s=30.0)
                  for name, proc in procs.items()}
        for name, rc in status.items():
            if rc != 0:
                problems.append(f'{name} exited with status {rc} on SIGINT')
        with open(segments) as stream:
            records = [json.loads(line) for line in stream]
        for seg in records[checked_lines:]:
            why = check_segment(seg)
            if why:
                problems.append(why)
            else:
                checked += 1
            shutil.rmtree(seg['path'], ignore_errors=True)
        for name, proc in procs.items():
            for line in warnings_in(proc.log_path):
                problems.append(f'unexpected warning in the {name} log: {line}')
        problems += report(samples, records, checked, args)
    finally:
        launch.stop_all()
        ros.close()
        release_domain_id(domain)
    for text in problems:
        print(f'soak: FAIL: {text}', flush=True)
    if not problems:
        shutil.rmtree(workdir, ignore_errors=True)
    print('soak: ' + ('FAILED' if problems else 'passed'), flush=True)
    return 1 if problems else 0


def report(samples, records, checked, args):
    """Print the figures against the goals; return the failures."""
    problems = []
    after = [s for s in samples if s['t'] >= args.warm_up]
    if len(after) < 2:
        return [f'too short to judge: {len(samples)} samples, none after the warm-up']
    base = after[0]
    growth = [(s['sim_rss'] - base['sim_rss']) / 1e6 for s in after]
    rec_growth = [(s['rec_rss'] - base['rec_rss']) / 1e6 for s in after]
    rated = [s for s in after[1:]]
    rates = [s['rate'] for s in rated]
    cpus = [s['sim_pct'] for s in rated]
    costs = [s['cost'] for s in rated]
    total_ticks = samples[-1]['ticks'] - samples[0]['ticks']
    recorded = sum(r['counts'].get('/odom', 0) for r in records)
    foreign = sum(r.get('foreign_dropped', 0) for r in records)
    missed = sum(r['missed_ticks'] for r in records)
    wall = samples[-1]['t']
    print(f'soak figures ({wall / 60:.1f} min of wall time, {wall - args.warm_up:.0f} s after '
          f'the warm-up; {total_ticks} ticks = {total_ticks / RATE_HZ:.0f} s of sim time, '
          f'{total_ticks / RATE_HZ / wall:.1f}x real time):')
    print(f'  sim RSS after the warm-up: {base["sim_rss"] / 1e6:.2f} MB, growth at the end '
          f'{growth[-1]:+.2f} MB, largest {max(growth):+.2f} MB (goal < {RSS_GOAL_MB:g} MB)')
    print(f'  recorder RSS growth at the end {rec_growth[-1]:+.2f} MB, largest '
          f'{max(rec_growth):+.2f} MB')
    lo, mid, hi = spread(rates)
    print(f'  output rate per minute: min {lo:.0f}, median {mid:.0f}, max {hi:.0f} ticks/s; '
          f'last quarter / first quarter {quarter_ratio(rates):.3f}')
    lo, mid, hi = spread(cpus)
    print(f'  sim CPU per minute: min {lo:.1f}, median {mid:.1f}, max {hi:.1f} % of one core; '
          f'last quarter / first quarter {quarter_ratio(cpus):.3f}')
    lo, mid, hi = spread(costs)
    print(f'  sim CPU per 1000 ticks: min {lo:.1f}, median {mid:.1f}, max {hi:.1f} ms; '
          f'last quarter / first quarter {quarter_ratio(costs):.3f}')
    print(f'  recorder: {recorded} odom messages in {len(records)} segments ({checked} checked '
          f'with the mcap reader), {missed} ticks missed by the recorder '
          f'({100 * missed / max(recorded + missed, 1):.2f} %: a Python subscriber behind a '
          'sim at full speed); /odom messages of another publisher in the domain: '
          f'{foreign}')
    if max(growth) >= RSS_GOAL_MB:
        problems.append(f'sim RSS grew {max(growth):.2f} MB after the warm-up (goal < '
                        f'{RSS_GOAL_MB:g} MB)')
    if quarter_ratio(costs) > 2.0:
        problems.append(f'the CPU cost of a tick grew {quarter_ratio(costs):.2f}x over the soak')
    if checked != len(records) or not records:
        problems.append(f'{checked} of {len(records)} recorder segments passed their check')
    return problems


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=3600.0, help='wall seconds')
    parser.add_argument('--warm-up', type=float, default=600.0, help='wall seconds')
    parser.add_argument('--segment', type=float, default=300.0,
                        help='wall seconds per recorder bag segment')
    parser.add_argument('--seed', type=int, default=14)
    parser.add_argument('--role', choices=('soak', 'recorder'), default='soak')
    parser.add_argument('--out', help='(recorder) the directory of the segments')
    args = parser.parse_args(argv)
    if args.role == 'recorder':
        return run_recorder(args.out, args.segment)
    return run_soak(args)


if __name__ == '__main__':
    raise SystemExit(main())
