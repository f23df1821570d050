"""Where the time of ``drive_cycle(config, cycle)`` goes (issue 13): the parts of one call.

For the two FASTSim vehicles of ``bench_vs_fastsim.py`` (their mapped configs in ``test/data``,
so FASTSim need not be installed) on the shipped UDDS and HWFET, ``vl.drive_cycle(config,
name)`` is called as the issue times it (the public API, the cycle by its name, no physics
rate: error-controlled steps), a new mass on every call, ``--repeat`` calls; each part's
thread CPU time is measured by wrapping the function the driver calls for it:

* cycle lookup (the shipped cycle by its name), config -> arrays (the kernel's packed
  parameters and the driver's tables), the target samples of every control period;
* the compiled loop (control law, kernel steps, output rows), and inside it the output rows:
  the same call at a 1 Hz output rate (the same kernel steps, checked) takes the loop without
  99 % of its rows;
* the trace report, the pedal cycle, the result (rows -> channels), the rest (argument
  checks, the call's own Python).

Run: python benchmarks/bench_drive_parts.py [--repeat 15] [--vehicle fusion|zoe] [--cycle ...]
Prints medians of thread CPU time (ms) per part, asserts nothing about time.
"""

import argparse
import collections
import json
import os
import pathlib
import statistics
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import vehicle_longdyn as vl  # noqa: E402
from vehicle_longdyn.driver import compiled, controller  # noqa: E402
from vehicle_longdyn.io import cycles  # noqa: E402

DATA = ROOT / 'test' / 'data'
VEHICLES = ('fusion', 'zoe')
CYCLES = ('udds', 'hwfet')
MASS_STEP = 2e-6
#: part -> (module, attribute) of the function the driver calls for it (of several names, the
#: first the module has: the same part in an older version of the package)
PARTS = {
    'cycle lookup': (cycles, 'load_speed_cycle'),
    'config -> arrays': (controller, 'pack'),
    'driver tables': (compiled, 'pack_driver'),
    'target samples': (compiled, 'ref_rows'),
    'compiled loop': (compiled, 'drive_loop'),
    'trace report': (controller, ('driven_trace_report', 'trace_report')),
    'pedal cycle': (controller, ('checked_pedal_cycle', 'PedalCycle')),
    'result': (controller, ('rows_result', 'result_from_rows')),
}


class Spent:
    """The thread CPU time of each part in the call being measured (:func:`instrument`)."""

    def __init__(self):
        self.parts = collections.defaultdict(float)

    def reset(self):
        self.parts = collections.defaultdict(float)


def instrument(spent):
    """Wrap every part's function to add its thread CPU time to ``spent.parts``."""
    for part, (module, names) in PARTS.items():
        names = (names,) if isinstance(names, str) else names
        name = next((name for name in names if hasattr(module, name)), names[0])
        fn = getattr(module, name, None)
        if fn is None:
            print(f'  (part {part!r}: {module.__name__}.{name} not found, not measured)')
            continue

        def timed(*args, _fn=fn, _part=part, **kwargs):
            t0 = time.thread_time()
            try:
                return _fn(*args, **kwargs)
            finally:
                spent.parts[_part] += time.thread_time() - t0
        setattr(module, name, timed)


def config_for(vehicle, mass_kg):
    flat = json.loads((DATA / f'fastsim_{vehicle}.json').read_text())
    flat['vehicle.mass'] = mass_kg
    return vl.config_from_flat(flat)


def measure(vehicle, cycle, repeat, spent):
    """``repeat`` calls at the default output rate, each followed by one at 1 Hz."""
    m0 = json.loads((DATA / f'fastsim_{vehicle}.json').read_text())['vehicle.mass']
    vl.drive_cycle(config_for(vehicle, m0), cycle)              # warm (compiled code, tables)
    vl.drive_cycle(config_for(vehicle, m0), cycle, output_rate_hz=1.0)
    parts = collections.defaultdict(list)
    total, loop_1hz = [], []
    steps, same_steps, prev = None, True, None
    for k in range(repeat):
        config = config_for(vehicle, m0 * (1.0 + MASS_STEP * (k + 1)))
        spent.reset()
        t0 = time.thread_time()
        run = vl.drive_cycle(config, cycle)
        total.append(time.thread_time() - t0)
        for part in PARTS:
            parts[part].append(spent.parts[part])
        if prev is not None and run.result.energy['source'] == prev:
            raise SystemExit('bench_drive_parts: the result did not move with the mass')
        prev = run.result.energy['source']
        steps = run.drive.kernel_steps
        spent.reset()
        few = vl.drive_cycle(config, cycle, output_rate_hz=1.0)
        loop_1hz.append(spent.parts['compiled loop'])
        same_steps = same_steps and few.drive.kernel_steps == steps
    return {'total': total, 'parts': parts, 'loop_1hz': loop_1hz, 'steps': steps,
            'same_steps': same_steps, 'rows': len(run.result)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--repeat', type=int, default=15, help='calls per vehicle and cycle (>= 3)')
    ap.add_argument('--vehicle', choices=VEHICLES, action='append')
    ap.add_argument('--cycle', choices=CYCLES, action='append')
    args = ap.parse_args(argv)
    if args.repeat < 3:
        ap.error(f'--repeat = {args.repeat} is invalid: allowed >= 3')
    spent = Spent()
    instrument(spent)
    print(f'drive_cycle(config, name) per call, thread CPU ms, median of {args.repeat}; load '
          f'average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores')
    for vehicle in args.vehicle or VEHICLES:
        for cycle in args.cycle or CYCLES:
            r = measure(vehicle, cycle, args.repeat, spent)
            med = {part: statistics.median(v) * 1e3 for part, v in r['parts'].items()}
            total = statistics.median(r['total']) * 1e3
            loop = med['compiled loop']
            rows = loop - statistics.median(r['loop_1hz']) * 1e3
            st = r['steps']
            print(f'{vehicle} {cycle}: {total:.2f} ms (min {min(r["total"]) * 1e3:.2f}); '
                  f'compiled loop {loop:.2f} ms ({sum(st.values()):,} kernel steps: '
                  f'{st["macro"]:,} macro, {st["rejected"]:,} rejected, {st["fine"]:,} fine), '
                  f'of which the {r["rows"]:,} output rows {rows:.2f} ms (against the loop '
                  f'at a 1 Hz output rate, {"the same" if r["same_steps"] else "OTHER"} kernel '
                  f'steps); around the loop {total - loop:.2f} ms:')
            rest = total - loop
            for part, value in med.items():
                if part != 'compiled loop':
                    rest -= value
                    print(f'    {part:<18}{value:>8.3f} ms')
            print(f'    {"the rest":<18}{rest:>8.3f} ms  (argument checks, the calls\' own '
                  'Python)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
