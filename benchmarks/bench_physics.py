"""Physics core benchmark (issue 2): 1800 s seeded pseudo-random pedal cycle on sedan.yaml,
Magic Formula tyre, auto gear, varying grade, 1 kHz physics. Prints the real-time factor and
peak memory; also the pure-Python path on a slice (same numbers, the speed-up of the JIT).

Run: python benchmarks/bench_physics.py   (no asserts on time: shared, noisy machines)

``--against DIR`` compares this source tree with another checkout of the package (e.g. a
``git worktree`` of an older commit) in one run: the timed 1800 s run in a fresh process per
tree, alternately A B A B (``--rounds``, default 5; the fastest of ``--repeats`` runs, default
3, in each process), and prints each tree's median real-time factor (wall and CPU) and the
ratio, so a change of the kernel is measured against its base under the same load.
"""

import argparse
import inspect
import os
import pathlib
import resource
import statistics
import subprocess
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vehicle_longdyn.io.config import config_from_flat, load_config  # noqa: E402
from vehicle_longdyn.physics import kernel  # noqa: E402
from vehicle_longdyn.physics.model import simulate  # noqa: E402
from vehicle_longdyn.physics.records import PedalCycle  # noqa: E402

DURATION_S = 1800.0
SEED = 20261213


def random_cycle(duration_s, seed=SEED, hold_s=4.0):
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s, hold_s)
    n = len(t)
    throttle = np.clip(rng.normal(0.35, 0.3, n), 0.0, 1.0)
    brake = np.where(rng.uniform(size=n) < 0.2, rng.uniform(0.05, 0.6, n), 0.0)
    throttle[brake > 0] = 0.0
    gear = np.ones(n, dtype=int)
    grade = np.clip(np.cumsum(rng.normal(0.0, 0.01, n)), -0.08, 0.08)
    # positional (time, throttle, brake, gear, grade): the fields of every version (--against)
    return PedalCycle(t, throttle, brake, gear, grade)


_TIMED = """
import sys, time
sys.path.insert(0, sys.argv[1])
import numpy as np
from vehicle_longdyn.io.config import config_from_flat, load_config
from vehicle_longdyn.physics.model import simulate
from vehicle_longdyn.physics.records import PedalCycle
SEED = %r
%s
cfg = config_from_flat({'gearbox.mode': 'auto'}, load_config(sys.argv[1] + '/config/sedan.yaml'))
simulate(cfg, random_cycle(5.0))
cycle = random_cycle(%r)
walls, cpus = [], []
for _ in range(int(sys.argv[3]) if sys.argv[2] == 'run' else 1):
    t0, c0 = time.perf_counter(), time.process_time()
    if sys.argv[2] == 'run':
        simulate(cfg, cycle, physics_rate_hz=1000.0, output_rate_hz=100.0)
    walls.append(time.perf_counter() - t0)
    cpus.append(time.process_time() - c0)
print(min(walls), min(cpus))
"""


def against(other, rounds, repeats=3):
    """A B A B: this tree and ``other`` in fresh processes, each timing ``repeats`` runs and
    keeping its fastest (a loaded machine's spikes hit single runs); print the medians over
    the rounds and the ratio."""
    trees = {'this': ROOT, 'other': pathlib.Path(other).resolve()}
    # the same cycle and timing code for both trees (the other may predate this benchmark)
    code = _TIMED % (SEED, inspect.getsource(random_cycle), DURATION_S)
    for tree in trees.values():      # compile (or load the cache) of each tree once
        subprocess.run([sys.executable, '-c', code, str(tree), 'warm', '1'], check=True,
                       capture_output=True, cwd=tree)
    runs = {name: [] for name in trees}
    for _ in range(rounds):
        for name, tree in trees.items():
            out = subprocess.run([sys.executable, '-c', code, str(tree), 'run', str(repeats)],
                                 check=True, capture_output=True, text=True, cwd=tree)
            runs[name].append(tuple(float(x) for x in out.stdout.split()))
    print(f'physics A/B: {DURATION_S:.0f} s cycle, 1 kHz, MF tyre, sedan (auto); '
          f'{rounds} rounds alternating, a fresh process per round and tree, the fastest of '
          f'{repeats} runs in each; load average '
          f'{os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)')
    rtf = {}
    for name, tree in trees.items():
        wall = statistics.median(w for w, _ in runs[name])
        cpu = statistics.median(c for _, c in runs[name])
        rtf[name] = (DURATION_S / wall, DURATION_S / cpu)
        print(f'  {name:5s} {str(tree):50s} real-time factor {rtf[name][0]:7.0f} x wall, '
              f'{rtf[name][1]:7.0f} x CPU (median)')
    print(f'  this / other: {rtf["this"][0] / rtf["other"][0]:.3f} wall, '
          f'{rtf["this"][1] / rtf["other"][1]:.3f} CPU')


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--against', metavar='DIR', help='another checkout to compare with (A/B)')
    ap.add_argument('--rounds', type=int, default=5, help='A/B rounds (default 5)')
    ap.add_argument('--repeats', type=int, default=3,
                    help='timed runs per process in --against, the fastest kept (default 3)')
    args = ap.parse_args(argv)
    if args.against:
        against(args.against, max(args.rounds, 1), max(args.repeats, 1))
        return
    cfg = config_from_flat({'gearbox.mode': 'auto'}, load_config(str(ROOT / 'config/sedan.yaml')))
    cycle = random_cycle(DURATION_S)
    t0 = time.perf_counter()
    simulate(cfg, random_cycle(5.0))          # JIT compile (or load the cache)
    compile_s = time.perf_counter() - t0
    walls, cpus = [], []
    for _ in range(3):
        t0, c0 = time.perf_counter(), time.process_time()
        res = simulate(cfg, cycle, physics_rate_hz=1000.0, output_rate_hz=100.0)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    wall = min(walls)
    cpu = min(cpus)
    peak_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f'physics: {DURATION_S:.0f} s cycle, 1 kHz, MF tyre, sedan (auto), '
          f'jit={kernel.JIT_ENABLED}')
    print(f'  compile/cache load      {compile_s:8.2f} s')
    print(f'  wall (best of 3)        {wall:8.3f} s   (runs: '
          + ', '.join(f'{w:.3f}' for w in walls) + ')')
    print(f'  real-time factor        {DURATION_S / wall:8.0f} x   (wall clock; goal >= 5000 x, '
          'issue 13)')
    print(f'  real-time factor (CPU)  {DURATION_S / cpu:8.0f} x   (simulated s per CPU s of '
          f'this one-threaded process: what one core delivers when the machine is shared)')
    print(f'  load average            {os.getloadavg()[0]:8.2f}     ({os.cpu_count()} cores)')
    print(f'  steps per second        {DURATION_S * 1000.0 / wall:8.3g}     ('
          f'{wall / (DURATION_S * 1000.0) * 1e6:.3f} us per step wall, '
          f'{cpu / (DURATION_S * 1000.0) * 1e6:.3f} CPU; goal <= 0.2)')
    print(f'  peak RSS                {peak_mib:8.1f} MiB')
    print(f'  distance {res.distance_m[-1] / 1000:.2f} km, max speed '
          f'{res.speed_m_per_s.max() * 3.6:.1f} '
          f'km/h, max |slip| {np.abs(res.slip).max():.3f}, gears used {sorted(set(res.gear))}')
    if os.environ.get('VEHICLE_LONGDYN_JIT', '1') != '0':
        slice_s = 60.0
        code = ('import time, sys; sys.path.insert(0, sys.argv[1]); '
                'from benchmarks.bench_physics import *; '
                'cfg = config_from_flat({"gearbox.mode": "auto"}, '
                'load_config(sys.argv[1] + "/config/sedan.yaml")); c = random_cycle(%r); '
                't0 = time.perf_counter(); r = simulate(cfg, c); '
                'print(time.perf_counter() - t0, r.speed_m_per_s[-1])' % slice_s)
        env = dict(os.environ, VEHICLE_LONGDYN_JIT='0')
        out = subprocess.run([sys.executable, '-c', code, str(ROOT)], capture_output=True,
                             text=True, env=env, cwd=ROOT)
        py_wall, py_v = (float(x) for x in out.stdout.split())
        jit_res = simulate(cfg, random_cycle(slice_s))
        t0 = time.perf_counter()
        simulate(cfg, random_cycle(slice_s))
        jit_wall = time.perf_counter() - t0
        print(f'  pure Python ({slice_s:.0f} s slice) RTF {slice_s / py_wall:6.1f} x, '
              f'JIT speed-up '
              f'{py_wall / jit_wall:6.0f} x, same final speed: '
              f'{py_v == jit_res.speed_m_per_s[-1]}')


if __name__ == '__main__':
    main()
