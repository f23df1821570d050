"""Batch benchmark (issue 13): ``drive_cycles`` and ``simulate_many`` on 1 thread against one per
core, timed alternately in one process (A B A B ..., median of the rounds).

A batch is ``--runs`` variants of one vehicle (FASTSim's 2012 Ford Fusion as
``bench_vs_fastsim.py`` maps it, from ``test/data``, or a shipped config) on one cycle, every
run a new mass (perturbed per run and per round, so nothing is cached between calls): the
driven cycle (``drive_cycles``, the public API as the issue times it: the cycle by its name, no
physics rate) and the replay of the driven pedals (``simulate_many``, refined steps). Both
thread counts are warmed up first (the threads run numba's code, which is loaded on the first
batch), and the results of one batch are dropped before the next starts (a sweep that keeps
one batch at a time; each batch's results are its own memory).

Printed per thread count: the median wall time of a batch and every round's, the ratio of the
medians and the median of the rounds' own ratios (goal >= 1.8x on 2 cores), and, per run: the
process CPU time (every thread), the thread CPU time of the run (inside its thread), how long
the run waited runnable for a core (Linux schedstat: the cores taken by other processes) and
how long it slept (its wall - CPU - that wait: waiting for the GIL), the page faults, the
voluntary context switches and how busy the cores were (process CPU / (threads x wall)).
On a shared machine the wall ratio is what the other processes leave; two figures say what
the package itself costs: the thread CPU per run on 2 threads against 1 (contention: memory
traffic, page faults) and a figure derived for free cores, the batch without its waits for a
core (the runs' CPU + sleep / threads + the process CPU outside the runs) on 1 thread / on 2.
How much of the cores other processes used during each batch is printed (/proc/stat less this
process's CPU), and the ratio over the rounds where that was at most 10 % in both batches: the
figure on free cores (``--wait-quiet S`` waits up to S s before each round for quiet cores). The
load average is printed before and after every batch. Every batch is checked bit for bit
against the serial calls. The first round of each thread count may be slow: its batch takes
memory the process has not used before (on a VM its pages may first have to come from the
host), which later rounds reuse after the batch before them is dropped.

Run: python benchmarks/bench_batch.py [--runs 10] [--rounds 7] [--vehicle fusion|sedan|...]
    [--cycle udds] [--skip-simulate] [--wait-quiet S]
(prints figures, asserts nothing about time)
"""

import argparse
import json
import os
import pathlib
import resource
import statistics
import sys
import threading
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import vehicle_longdyn as vl  # noqa: E402
from vehicle_longdyn import api  # noqa: E402

DATA = ROOT / 'test' / 'data'
MASS_STEP = 2e-6
QUIET = 0.1     # a round is quiet when other processes used at most this share of the cores
FASTSIM = ('fusion', 'zoe')


def cores():
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def load():
    return os.getloadavg()[0]


class Configs:
    """Every call a new batch of ``runs`` configs: a mass never used before on each run."""

    def __init__(self, vehicle, runs):
        if vehicle in FASTSIM:
            self.flat = json.loads((DATA / f'fastsim_{vehicle}.json').read_text())
            self.base = None
            self.mass = self.flat['vehicle.mass']
        else:
            self.flat = None
            self.base = vl.load_config(vehicle)
            self.mass = self.base.vehicle.mass_kg
        self.runs = runs
        self.calls = 0

    def one(self, k):
        mass = self.mass * (1.0 + MASS_STEP * k)
        if self.base is None:
            return vl.config_from_flat({**self.flat, 'vehicle.mass': mass})
        return vl.config_from_flat({'vehicle.mass': mass}, base=self.base)

    def batch(self, runs=None):
        runs = self.runs if runs is None else runs
        first = 1 + self.calls
        self.calls += runs
        return [self.one(first + i) for i in range(runs)]


class RunClock:
    """The thread CPU time and wall time of every run of a batch, measured in the thread that
    runs it (around ``api.drive_cycle`` / ``api.simulate``, which the batch calls per run)."""

    def __init__(self):
        self.runs = []
        self.lock = threading.Lock()

    def wrap(self, name):
        fn = getattr(api, name)

        def timed(*args, **kwargs):
            d0, t0, w0 = run_delay(), time.thread_time(), time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                spent = (time.thread_time() - t0, time.perf_counter() - w0, run_delay() - d0,
                         threading.get_ident())
                with self.lock:
                    self.runs.append(spent)
        setattr(api, name, timed)
        return fn

    def take(self):
        with self.lock:
            runs, self.runs = self.runs, []
        return runs


def run_delay():
    """The time this thread has waited runnable for a core so far, s (Linux schedstat; 0.0
    where it is not available)."""
    try:
        with open('/proc/thread-self/schedstat') as f:
            return int(f.read().split()[1]) * 1e-9
    except (OSError, IndexError, ValueError):
        return 0.0


def machine_busy():
    """CPU seconds every core has spent busy so far (/proc/stat: all but idle and iowait,
    steal included), or None where it cannot be read."""
    try:
        with open('/proc/stat') as f:
            fields = [int(x) for x in f.readline().split()[1:9]]
    except (OSError, ValueError):
        return None
    user, nice, system, _idle, _iowait, irq, softirq, steal = fields
    return (user + nice + system + irq + softirq + steal) / os.sysconf('SC_CLK_TCK')


def wait_quiet(seconds, share=QUIET):
    """Wait up to ``seconds`` for half a second in which the cores were busy at most ``share``
    of the time (this process idle): True if it came."""
    deadline = time.perf_counter() + seconds
    while True:
        b0, t0 = machine_busy(), time.perf_counter()
        if b0 is None:
            return False
        time.sleep(0.5)
        busy = (machine_busy() - b0) / (cores() * (time.perf_counter() - t0))
        if busy <= share:
            return True
        if time.perf_counter() > deadline:
            return False


def autogroup_note():
    """A line on Linux's per-session CPU share, when it is on (or '')."""
    try:
        with open('/proc/sys/kernel/sched_autogroup_enabled') as f:
            enabled = f.read().strip() == '1'
    except OSError:
        return ''
    if not enabled:
        return ''
    return ('  (sched_autogroup is on: while other sessions keep the cores busy this process '
            'gets the share of one session, whatever its thread count, so the wall ratio '
            'shows the goal only when nothing else runs)')


def usage():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_minflt + r.ru_majflt, r.ru_nvcsw


def timed_batch(batch, workers, clock):
    """One batch; its wall and process CPU time, the runs' thread CPU, faults, switches."""
    load0 = load()
    faults0, switches0 = usage()
    busy0 = machine_busy()
    wall0, cpu0 = time.perf_counter(), time.process_time()
    out = batch(workers)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    busy1 = machine_busy()
    others = None if busy0 is None else max(0.0, busy1 - busy0 - cpu) / (cores() * wall)
    faults1, switches1 = usage()
    runs = clock.take()
    threads = len({ident for _, _, _, ident in runs})
    serial = cpu - sum(c for c, _, _, _ in runs)     # the batch's own Python, outside the runs
    # a run's sleep: its wall - CPU - wait for a core, >= 0 (the scheduler's clock and this
    # process's differ by up to ~1 ms on a VM)
    sleeps = [max(0.0, w - c - q) for c, w, q, _ in runs]
    return out, {'wall': wall, 'cpu': cpu, 'run_cpu': sum(c for c, _, _, _ in runs),
                 'run_queue': sum(q for _, _, q, _ in runs), 'run_sleep': sum(sleeps),
                 'runs': len(runs),
                 'free_wall': (sum(c for c, _, _, _ in runs) + sum(sleeps)) / max(threads, 1)
                 + serial,
                 'faults': faults1 - faults0, 'switches': switches1 - switches0,
                 'load': (load0, load()), 'others': others}


def compare(label, make_batch, runs, rounds, threads, clock, wait=0.0):
    """A B A B ... of 1 and ``threads`` workers, each batch on new configs; print the figures.

    ``make_batch()`` returns a function of the worker count that runs one batch (its configs
    made outside the timed region). Returns the output of the last batch.
    """
    figures = {1: [], threads: []}
    outputs = {}
    waited = 0
    for _ in range(rounds):
        if wait > 0.0:
            waited += wait_quiet(wait)
        for workers in (1, threads):
            batch = make_batch()
            outputs.clear()                 # the last batch's results dropped before this one
            out = None
            out, fig = timed_batch(batch, workers, clock)
            assert fig['runs'] == runs, (fig['runs'], runs)
            figures[workers].append(fig)
            outputs[workers] = out

    def med(workers, key, per_run=True):
        value = statistics.median(f[key] for f in figures[workers])
        return value / runs if per_run else value

    loads = [x for figs in figures.values() for f in figs for x in f['load']]
    print(f'{label}: {runs} runs per batch, {rounds} rounds of 1 thread then {threads}, '
          f'load average {min(loads):.1f}-{max(loads):.1f} during the rounds'
          + (f'; {waited} of {rounds} rounds started on quiet cores (waited up to {wait:g} s)'
             if wait > 0.0 else ''))
    for workers in (1, threads):
        walls = ', '.join(f'{f["wall"]:.3f}' for f in figures[workers])
        busy = statistics.median(f['cpu'] / (workers * f['wall']) for f in figures[workers])
        name = 'threads' if workers > 1 else 'thread '
        print(f'  {workers} {name}  wall {med(workers, "wall", False):.3f} s ({walls})')
        print(f'             per run: wall {1000.0 * med(workers, "wall"):6.2f} ms, process CPU '
              f'{1000.0 * med(workers, "cpu"):6.2f} ms, thread CPU of the run '
              f'{1000.0 * med(workers, "run_cpu"):6.2f} ms,')
        print(f'             the run waited {1000.0 * med(workers, "run_queue"):6.2f} ms for a '
              f'core (runnable) and slept {1000.0 * med(workers, "run_sleep"):6.2f} ms (its '
              'wall - CPU - wait for a core: the GIL),')
        others = [f['others'] for f in figures[workers] if f['others'] is not None]
        print(f'             {med(workers, "faults"):.0f} page faults, '
              f'{med(workers, "switches"):.1f} voluntary switches; cores busy with this batch '
              f'{100.0 * busy:.0f} %'
              + (f', with other processes {100.0 * statistics.median(others):.0f} % (rounds: '
                 f'{", ".join(f"{100.0 * x:.0f}" for x in others)})' if others else ''))
    w1, wn = med(1, 'wall', False), med(threads, 'wall', False)
    paired = statistics.median(a['wall'] / b['wall'] for a, b in zip(figures[1], figures[threads]))
    inflation = med(threads, 'run_cpu') / med(1, 'run_cpu')
    print(f'  speed-up {threads} threads / 1: {w1 / wn:.2f}x wall (median of the ratios of '
          f'each round {paired:.2f}x; goal >= 1.8x on 2 cores)')
    quiet = [a['wall'] / b['wall'] for a, b in zip(figures[1], figures[threads])
             if a['others'] is not None and b['others'] is not None
             and max(a['others'], b['others']) <= QUIET]
    if quiet:
        print(f'  in the {len(quiet)} rounds where other processes used <= {100 * QUIET:.0f} % of '
              f'the cores in both batches: {threads} threads / 1 {statistics.median(quiet):.2f}x '
              f'wall (median; rounds: {", ".join(f"{x:.2f}" for x in quiet)})')
    else:
        print(f'  no round where other processes used <= {100 * QUIET:.0f} % of the cores in both '
              'batches: the wall ratio above is not a measurement on free cores')
    free = med(1, 'free_wall', False) / med(threads, 'free_wall', False)
    print(f'  thread CPU per run on {threads} threads / on 1: {inflation:.3f}x (contention); '
          f'derived for {threads} free cores (not a wall measurement): {free:.2f}x = the batch '
          'without its waits for a core (CPU + sleep of the runs / threads + the CPU outside '
          f'the runs) on 1 thread / on {threads}')
    return outputs


def same_results(a, b):
    """Bit-identical result channels and energies of two lists of SimResult."""
    return len(a) == len(b) and all(
        x.energy == y.energy and list(x.keys()) == list(y.keys())
        and all(np.array_equal(x[k], y[k]) for k in x.keys()) for x, y in zip(a, b))


def same_runs(a, b):
    """Bit-identical CycleRun lists: result, pedals, trace report, the drive's speed."""
    return same_results([x.result for x in a], [y.result for y in b]) and all(
        all(np.array_equal(getattr(x.pedals, n), getattr(y.pedals, n))
            for n in ('time_s', 'throttle', 'brake', 'gear', 'road_grade'))
        and x.trace == y.trace
        and np.array_equal(x.drive.speed_m_per_s, y.drive.speed_m_per_s)
        for x, y in zip(a, b))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--runs', type=int, default=10, help='runs per batch')
    parser.add_argument('--rounds', type=int, default=7, help='A B rounds (median)')
    parser.add_argument('--vehicle', default='fusion',
                        help="fusion | zoe (FASTSim's, test/data) or a shipped config name")
    parser.add_argument('--cycle', default='udds', help='shipped speed cycle')
    parser.add_argument('--skip-simulate', action='store_true', help='drive_cycles only')
    parser.add_argument('--wait-quiet', type=float, default=0.0, metavar='S',
                        help='before each round wait up to S seconds for quiet cores (other '
                        f'processes <= {100 * QUIET:.0f} %% busy for 0.5 s)')
    args = parser.parse_args(argv)
    if args.runs < 2 or args.rounds < 1:
        parser.error(f'--runs {args.runs} / --rounds {args.rounds}: allowed >= 2 / >= 1')
    threads = max(2, cores())
    configs = Configs(args.vehicle, args.runs)
    print(f'batch benchmark: {args.vehicle} x {args.runs} masses on {args.cycle}, {cores()} '
          f'cores, load average {", ".join(f"{x:.1f}" for x in os.getloadavg())}')
    note = autogroup_note()
    if note:
        print(note)
    clock = RunClock()
    clock.wrap('drive_cycle')
    simulate = clock.wrap('simulate')
    for workers in (1, threads, 1):                 # numba's code, the tables, the cycle
        vl.drive_cycles(configs.batch(2), args.cycle, workers=workers)
    clock.take()
    t0 = time.thread_time()
    vl.drive_cycle(configs.batch(1)[0], args.cycle)
    print(f'  one drive_cycle: {1000.0 * (time.thread_time() - t0):.2f} ms thread CPU')
    clock.take()

    def drives():
        batch = configs.batch()
        return lambda workers: vl.drive_cycles(batch, args.cycle, workers=workers)
    out = compare('drive_cycles (driver model, the cycle by its name, refined steps)', drives,
                  args.runs, args.rounds, threads, clock, args.wait_quiet)
    batch = configs.batch()
    serial = [vl.drive_cycle(config, args.cycle) for config in batch]
    clock.take()
    same = all(same_runs(got, serial) for got in
               (vl.drive_cycles(batch, args.cycle, workers=w) for w in (1, threads)))
    moved = serial[0].result['distance_m'][-1] != serial[-1].result['distance_m'][-1]
    print(f'  a batch on 1 and on {threads} threads = the serial drive_cycle calls, bit for bit: '
          f'{same}; the mass perturbation moves the result: {moved}')
    del out
    if args.skip_simulate:
        return
    pedals = serial[0].pedals
    del serial

    def replays():
        batch = configs.batch()
        return lambda workers: vl.simulate_many(batch, pedals, workers=workers)
    for workers in (1, threads):
        vl.simulate_many(configs.batch(2), pedals, workers=workers)
    clock.take()
    out = compare('simulate_many (replay of the driven pedals, refined steps)', replays,
                  args.runs, args.rounds, threads, clock, args.wait_quiet)
    del out
    batch = configs.batch()
    reference = [simulate(config, pedals) for config in batch]
    same = all(same_results(vl.simulate_many(batch, pedals, workers=w), reference)
               for w in (1, threads))
    print(f'  a batch on 1 and on {threads} threads = the serial simulate calls, bit for bit: '
          f'{same}')
    print(f'load average at the end {", ".join(f"{x:.1f}" for x in os.getloadavg())}')


if __name__ == '__main__':
    main()
