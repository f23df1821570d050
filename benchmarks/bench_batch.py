"""Batch benchmark (issue 13): ``drive_cycles`` and ``simulate_many`` on 1 thread against one per
core, timed alternately in one process (A B A B ..., median of the rounds).

A batch is N variants of the sedan (the mass perturbed per variant) on one cycle: the driven
cycle (``drive_cycles``) and the replay of the driven pedals (``simulate_many``), both with the
default refined steps. Prints the median wall time of each thread count, the ratio
(goal >= 1.8x on 2 cores), the CPU time per run (all threads of this process), a figure derived
for free cores from the CPU per run (what the wall ratio is when nobody else uses the cores),
the load average, and whether every batch equals the serial calls bit for bit.

Run: python benchmarks/bench_batch.py [--runs 6] [--rounds 5] [--cycle udds]
(prints figures, asserts nothing about time)
"""

import argparse
import os
import pathlib
import statistics
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import vehicle_longdyn as vl  # noqa: E402


def cores():
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def same_results(a, b):
    """Bit-identical result channels and energies of two lists of SimResult."""
    return len(a) == len(b) and all(
        x.energy == y.energy and all(np.array_equal(x[k], y[k]) for k in x.keys())
        for x, y in zip(a, b))


def timed(fn):
    wall, cpu = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - wall, time.process_time() - cpu


def compare(label, batch, n_runs, rounds, threads):
    """A B A B ... of ``batch(workers)`` for 1 and ``threads`` workers; print the figures."""
    walls = {1: [], threads: []}
    cpus = {1: [], threads: []}
    outputs = {}
    for _ in range(rounds):
        for workers in (1, threads):
            out, wall, cpu = timed(lambda: batch(workers))
            walls[workers].append(wall)
            cpus[workers].append(cpu)
            outputs[workers] = out
    w1, wn = statistics.median(walls[1]), statistics.median(walls[threads])
    c1 = statistics.median(cpus[1]) / n_runs
    cn = statistics.median(cpus[threads]) / n_runs
    print(f'{label}: {n_runs} runs per batch, median of {rounds} rounds, A B A B')
    print(f'  1 thread    wall {w1:7.3f} s   ({", ".join(f"{w:.3f}" for w in walls[1])})   '
          f'CPU {1000.0 * c1:7.1f} ms per run')
    print(f'  {threads} threads   wall {wn:7.3f} s   '
          f'({", ".join(f"{w:.3f}" for w in walls[threads])})   CPU {1000.0 * cn:7.1f} ms '
          'per run')
    print(f'  speed-up {threads} threads / 1 thread: {w1 / wn:.2f}x wall (goal >= 1.8x on 2 '
          f'cores); CPU per run {threads} vs 1 thread: {cn / c1:.2f}x')
    print(f'  derived, for {threads} free cores ({threads} x CPU per run on 1 / on {threads} '
          f'threads; not a wall measurement): {threads * c1 / cn:.2f}x')
    return outputs


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--runs', type=int, default=6, help='configs per batch')
    parser.add_argument('--rounds', type=int, default=5, help='A B rounds (median)')
    parser.add_argument('--cycle', default='udds', help='shipped speed cycle')
    args = parser.parse_args(argv)
    threads = max(2, cores())
    base = vl.load_config('sedan')
    configs = [vl.config_from_flat({'vehicle.mass': base.vehicle.mass_kg + 0.5 * i}, base=base)
               for i in range(args.runs)]
    print(f'batch benchmark: sedan x {args.runs} masses on {args.cycle}, {cores()} cores, '
          f'load average {", ".join(f"{x:.1f}" for x in os.getloadavg())}')
    vl.drive_cycle(configs[0], args.cycle)            # load the compiled code once
    _, wall, _ = timed(lambda: vl.drive_cycle(configs[0], args.cycle))
    print(f'  one drive_cycle: {wall:.3f} s wall')

    drives = compare('drive_cycles (driver model, refined steps)',
                     lambda w: vl.drive_cycles(configs, args.cycle, workers=w), args.runs,
                     args.rounds, threads)
    serial = [vl.drive_cycle(config, args.cycle) for config in configs]
    same = all(same_results([a.result for a in drives[w]], [b.result for b in serial])
               for w in drives)
    moved = serial[0].result['distance_m'][-1] != serial[-1].result['distance_m'][-1]
    print(f'  every batch = the serial drive_cycle calls, bit for bit: {same}; the mass '
          f'perturbation moves the result: {moved}')

    pedals = serial[0].pedals
    sims = compare('simulate_many (replay of the driven pedals, refined steps)',
                   lambda w: vl.simulate_many(configs, pedals, workers=w), args.runs,
                   args.rounds, threads)
    reference = [vl.simulate(config, pedals) for config in configs]
    print('  every batch = the serial simulate calls, bit for bit: '
          f'{all(same_results(sims[w], reference) for w in sims)}')
    print(f'load average at the end {", ".join(f"{x:.1f}" for x in os.getloadavg())}')


if __name__ == '__main__':
    main()
