"""Kernel steps and accuracy of the error-controlled scheme, and how robust the accuracy is.

The pairs of ``test/test_speed_scheme.py`` (shipped ``sedan`` and ``diesel_van``, the FASTSim
Fusion and Zoe configs in ``test/data``; UDDS and HWFET) are driven by
``vl.drive_cycle(config, cycle)`` without a physics rate (error-controlled steps, the issue-13
path) and at a fixed 1 kHz (the oracle); per pair the kernel steps and issue 13's criteria:
trace RMS +-0.01 km/h, positive tractive energy +-0.1 %, every shift within 10 ms.

The driver decides its gear (and the stop) at its 100 ms control instants from the speed, so
a speed error at an instant where the 1 kHz run is within that error of a threshold moves the
decision by a whole control period: the shift criterion then fails on a vehicle for reasons
of luck, not of the scheme's order. ``--variants N`` measures that: each pair is run again
with the mass scaled by 1 + 0.002 k (k = 1..N; new vehicles, each its own 1 kHz oracle) and
the pairs meeting every criterion are counted. A scheme that takes fewer steps should not
meet fewer of them.

Run: python benchmarks/bench_speed_scheme.py [--variants 4] [--config NAME] [--cycle udds]
Prints figures, asserts nothing.
"""

import argparse
import json
import os
import pathlib
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import vehicle_longdyn as vl  # noqa: E402

DATA = ROOT / 'test' / 'data'
CONFIGS = ('sedan', 'diesel_van', 'fastsim_fusion', 'fastsim_zoe')
CYCLES = ('udds', 'hwfet')
KMH = 3.6
MASS_SCALE_STEP = 2e-3


def config_for(name, scale):
    if name.startswith('fastsim_'):
        flat = json.loads((DATA / f'{name}.json').read_text())
        base = vl.config_from_flat(flat)
    else:
        base = vl.load_config(name)
    if scale == 1.0:
        return base
    return vl.config_from_flat({'vehicle.mass': base.vehicle.mass_kg * scale}, base=base)


def positive_tractive_j(result):
    """Positive work of the tyre forces on the body, from the output rows (trapezoid)."""
    p = np.maximum(result['tractive_force_n'] * result['speed_m_per_s'], 0.0)
    return float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(result['time_s'])))


def shift_times(result):
    gear = result['gear']
    return result['time_s'][np.flatnonzero(np.diff(gear) != 0) + 1]


def compare(config, cycle):
    """Kernel steps of the error-controlled run and its criteria against the fixed 1 kHz run."""
    fixed = vl.drive_cycle(config, cycle, physics_rate_hz=1000.0)
    run = vl.drive_cycle(config, cycle)
    a, b = shift_times(fixed.result), shift_times(run.result)
    shift = float(np.max(np.abs(a - b))) if a.size == b.size and a.size else \
        (0.0 if a.size == b.size else float('inf'))
    moved = int(np.count_nonzero(np.abs(a - b) > 0.010 + 1e-9)) if a.size == b.size else -1
    rms = abs(run.trace.rms_error_m_per_s - fixed.trace.rms_error_m_per_s) * KMH
    e_plus = positive_tractive_j(run.result) / positive_tractive_j(fixed.result) - 1.0
    ok = rms <= 0.01 and abs(e_plus) <= 1e-3 and shift <= 0.010 + 1e-9
    return {'steps': run.drive.kernel_steps, 'rms': rms, 'e_plus': e_plus, 'shifts': a.size,
            'shifts_run': b.size, 'shift': shift, 'moved': moved, 'ok': ok}


def line(r):
    st = r['steps']
    shifts = (f'{r["shifts"]} shifts, worst {r["shift"] * 1e3:.1f} ms'
              if r['shifts'] == r['shifts_run'] else
              f'{r["shifts_run"]} shifts against {r["shifts"]}')
    if r['moved'] > 0:
        shifts += f' ({r["moved"]} moved by more than 10 ms)'
    return (f'{sum(st.values()):7,} kernel steps ({st["macro"]:,} macro, {st["rejected"]:,} '
            f'rejected, {st["fine"]:,} fine); RMS {r["rms"]:.5f} km/h, E+ '
            f'{r["e_plus"] * 100:+.4f} %, {shifts}: {"met" if r["ok"] else "NOT met"}')


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--variants', type=int, default=4,
                    help='mass-scaled variants of each pair (0: the pairs alone)')
    ap.add_argument('--config', choices=CONFIGS, action='append')
    ap.add_argument('--cycle', choices=CYCLES, action='append')
    args = ap.parse_args(argv)
    if args.variants < 0:
        ap.error(f'--variants = {args.variants} is invalid: allowed >= 0')
    print(f'error-controlled drive_cycle against the fixed 1 kHz run; load average '
          f'{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores')
    t0 = time.perf_counter()
    total, met, runs, steps_all = 0, 0, 0, 0
    for name in args.config or CONFIGS:
        for cycle in args.cycle or CYCLES:
            r = compare(config_for(name, 1.0), cycle)
            total += sum(r['steps'].values())
            print(f'{name} {cycle}: {line(r)}')
            for k in range(1, args.variants + 1):
                scale = 1.0 + MASS_SCALE_STEP * k
                v = compare(config_for(name, scale), cycle)
                runs += 1
                met += v['ok']
                steps_all += sum(v['steps'].values())
                print(f'  mass x {scale:.3f}: {line(v)}')
    print(f'the pairs: {total:,} kernel steps')
    if runs:
        print(f'mass-scaled variants: every criterion met on {met} of {runs} '
              f'({steps_all:,} kernel steps)')
    print(f'({time.perf_counter() - t0:.0f} s)')


if __name__ == '__main__':
    main()
