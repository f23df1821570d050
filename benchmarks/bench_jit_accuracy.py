"""How close the pure-Python kernel (no numba) is to the compiled one: figures, no asserts.

Replays the shipped WLTC class 3b pedal bag on ``sedan.yaml`` (1800 s, 1 kHz physics, 100 Hz
outputs) once with ``VEHICLE_LONGDYN_JIT=1`` and once with ``VEHICLE_LONGDYN_JIT=0`` (each in
its own process: the switch is read at import) and prints, per output channel, how many
samples differ, the largest difference in units in the last place (ulp) and relative to the
channel's range. The README states these figures ("The no-numba path").

Run: python benchmarks/bench_jit_accuracy.py [DURATION_S]   (the no-JIT run takes ~1 minute)
"""

import os
import pathlib
import subprocess
import sys
import tempfile

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
CHANNELS = ('speed_m_per_s', 'wheel_speed_rad_per_s', 'tractive_force_n', 'slip',
            'engine_speed_rad_per_s', 'distance_m')
CODE = """
import sys, numpy as np
from vehicle_longdyn.io.bags import read_pedal_cycle
from vehicle_longdyn.io.config import load_config
from vehicle_longdyn.physics import kernel
from vehicle_longdyn.physics.model import simulate
root, duration, target = sys.argv[1], float(sys.argv[2]), sys.argv[3]
config = load_config(root + '/config/sedan.yaml')
cycle = read_pedal_cycle(root + '/vehicle_longdyn/data/pedal_cycles/wltc_class3b_sedan',
                         config=config)
keep = cycle.time_s <= duration
cycle = type(cycle)(*(np.asarray(getattr(cycle, f))[keep] for f in cycle.__dataclass_fields__))
r = simulate(config, cycle, physics_rate_hz=1000.0, output_rate_hz=100.0)
np.save(target, np.vstack([np.asarray(getattr(r, c), dtype=np.float64) for c in %r]
                          + [np.asarray(r.gear, dtype=np.float64)]))
print(kernel.JIT_ENABLED)
""" % (CHANNELS,)


def run(flag, duration_s, target):
    env = dict(os.environ, VEHICLE_LONGDYN_JIT=flag,
               PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get('PYTHONPATH', '')]))
    proc = subprocess.run([sys.executable, '-c', CODE, str(ROOT), str(duration_s), target],
                          capture_output=True, text=True, env=env, check=True)
    return proc.stdout.strip(), np.load(target)


def ulps(a, b):
    """|a - b| in units in the last place of the larger magnitude (0 where equal)."""
    spacing = np.spacing(np.maximum(np.abs(a), np.abs(b)))
    return np.where(a == b, 0.0, np.abs(a - b) / np.where(spacing > 0, spacing, 1.0))


def main():
    duration_s = float(sys.argv[1]) if len(sys.argv) > 1 else 1800.0
    with tempfile.TemporaryDirectory() as tmp:
        jit_flag, jit = run('1', duration_s, os.path.join(tmp, 'jit.npy'))
        py_flag, py = run('0', duration_s, os.path.join(tmp, 'py.npy'))
    print(f'WLTC class 3b on sedan.yaml, {duration_s:g} s, 1 kHz physics, {jit.shape[1]} output '
          f'samples per channel; numba path JIT_ENABLED={jit_flag}, pure Python '
          f'JIT_ENABLED={py_flag}')
    total_diff = 0
    for name, a, b in zip(CHANNELS + ('gear',), jit, py):
        diff = a != b
        total_diff += int(diff.sum())
        span = float(np.ptp(a)) or 1.0
        print(f'  {name:<15} {int(diff.sum()):6d} of {a.size} samples differ; max '
              f'{ulps(a, b).max():8.3g} ulp, max |diff| / range {np.abs(a - b).max() / span:.3g}')
    print(f'  all channels: {total_diff} of {jit.size} values differ')


if __name__ == '__main__':
    main()
