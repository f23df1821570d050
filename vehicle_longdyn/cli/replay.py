"""``replay``: run the model over a pedal cycle with no middleware, as fast as the CPU allows.

::

    replay --params CONFIG --inputs IN(.csv|bag dir) --output OUT(.csv|bag dir)
           [--physics-rate HZ] [--output-rate HZ] [--namespace NS] [--overwrite]
           [--plot FILE.png]

A path ending in ``.csv`` is a CSV file; a directory, or any other path, is a rosbag2 (MCAP)
bag, so every combination works (CSV -> bag, bag -> CSV, ...).  The output bag carries the
sim's output topics with their ROS types, stamped with sim time (see
:mod:`vehicle_longdyn.io.bags`).  The rates default to the config's ``physics_rate_hz`` and
``rate_hz`` (what the ``sim`` node would use).  An existing output (CSV, bag or plot) is only
replaced with ``--overwrite``, and its folder must exist (``cli.common.OUTPUT_POLICY``).

Prints one paragraph: duration, distance, max speed and the real-time factor; then the
consumption (L/100 km and CO2 g/km, or Wh/km at the battery and at the plug) for the whole run
and per phase of the cycle given by ``--phases`` (or the one the input is named after, such
as ``wltc_class3b_sedan``).  Every error is
one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import List, Optional

from vehicle_longdyn.cli.common import (check_new_file, check_output, OneLineParser,
                                        output_size_note, physics_rate_hz, rate_hz, run_main,
                                        UsageError)
from vehicle_longdyn.interfaces import M_PER_S_TO_KM_PER_H, RAD_PER_S_TO_RPM


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog='replay', description='Run the vehicle model over a pedal cycle '
                      '(CSV or bag) as fast as possible and write the outputs (CSV or bag).')
    p.add_argument('--params', required=True, metavar='CONFIG',
                   help='vehicle params YAML (a path, or a shipped name such as sedan)')
    p.add_argument('--inputs', required=True, metavar='IN',
                   help='pedal cycle: FILE.csv (time_s,throttle,brake,gear,road_grade) or a bag')
    p.add_argument('--output', required=True, metavar='OUT', help='FILE.csv or a bag directory')
    p.add_argument('--physics-rate', type=physics_rate_hz, metavar='HZ',
                   help="fixed physics step rate (default: the config's physics_rate_hz)")
    p.add_argument('--output-rate', type=rate_hz, metavar='HZ',
                   help='output sample rate, a whole divisor of the physics rate '
                        "(default: the config's rate_hz)")
    p.add_argument('--namespace', default='/', metavar='NS',
                   help='topic namespace of the input and output bags (default /)')
    p.add_argument('--overwrite', action='store_true',
                   help='replace existing outputs (--output, --plot)')
    p.add_argument('--plot', metavar='FILE.png', help='also write a plot of the run')
    p.add_argument('--phases', metavar='CYCLE',
                   help='report consumption per phase of this cycle (wltc_class3b, udds, nedc, '
                        'us06; default: the cycle the input is named after, if any)')
    return p


def _check_output(args) -> None:
    if os.path.abspath(args.output) == os.path.abspath(args.inputs):
        raise UsageError(f'--output {args.output} is the input; choose another path')
    check_output(args.output, args.overwrite)
    if args.plot:
        if not args.plot.lower().endswith('.png'):
            raise UsageError(f'--plot {args.plot}: expected a .png file name')
        check_new_file('--plot', args.plot, args.overwrite)


def plot_run(path: str, cycle, result, title: str) -> None:
    """Speed, gear, engine speed, slip and the pedals against time, as a PNG."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(5, 1, figsize=(11, 11), sharex=True)
    t = result.time_s
    axes[0].plot(t, np.asarray(result.speed_m_per_s) * M_PER_S_TO_KM_PER_H, lw=1.0)
    axes[0].set_ylabel('speed [km/h]')
    axes[1].step(t, result.gear, where='post', lw=1.0)
    axes[1].set_ylabel('gear')
    axes[2].plot(t, np.asarray(result.engine_speed_rad_per_s) * RAD_PER_S_TO_RPM, lw=1.0)
    axes[2].set_ylabel('engine [rpm]')
    axes[3].plot(t, result.slip, lw=1.0)
    axes[3].set_ylabel('slip [-]')
    axes[4].step(cycle.time_s, cycle.throttle, where='post', lw=1.0, label='throttle')
    axes[4].step(cycle.time_s, cycle.brake, where='post', lw=1.0, label='brake')
    axes[4].set_ylabel('pedal [0..1]')
    axes[4].legend(loc='upper right')
    axes[4].set_xlabel('time [s]')
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[0].set_title(title)
    fig.tight_layout()
    try:
        fig.savefig(path, dpi=100)
    except OSError as exc:
        raise UsageError(f'--plot {path}: cannot write: {exc.strerror}') from None
    finally:
        plt.close(fig)


def _kernel_note() -> str:
    """What the warm-up run did: load the kernel compiled ahead of time or by numba, or run
    the pure-Python one."""
    from vehicle_longdyn.physics.layout import compiled_by
    how = compiled_by()
    if how == 'ahead-of-time':
        return 'loading the ahead-of-time compiled kernel'
    if how == 'numba':
        return 'loading the compiled kernel'
    return ('warming up the pure-Python kernel: numba is off (VEHICLE_LONGDYN_JIT=0 or not '
            'installed), the same physics about 50-100x slower')


def run(args) -> str:
    """Do the replay; return the summary paragraph."""
    import numpy as np

    from vehicle_longdyn.io.bags import read_pedal_cycle, write_result
    from vehicle_longdyn.io.config import load_config, load_settings, resolve_config_path
    from vehicle_longdyn.io.node_settings import SIM_SETTINGS
    from vehicle_longdyn.physics.model import constant_inputs, simulate

    _check_output(args)
    phases = _phases_name(args)
    config_path = resolve_config_path(args.params)
    config = load_config(config_path)
    physics_rate = args.physics_rate or config.simulation.physics_rate_hz
    output_rate = args.output_rate or load_settings(SIM_SETTINGS, config_path).rate_hz
    ratio = physics_rate / output_rate
    if output_rate > physics_rate or abs(ratio - round(ratio)) > 1e-9:
        raise UsageError(f'--output-rate {output_rate:g} is invalid: allowed a whole divisor '
                         f'of the physics rate ({physics_rate:g} Hz)')
    cycle = read_pedal_cycle(args.inputs, config=config, namespace=args.namespace)

    wall_jit = time.perf_counter()  # load/compile the numba kernel once, outside the RTF
    simulate(config, constant_inputs(2.0 / output_rate), physics_rate_hz=physics_rate,
             output_rate_hz=output_rate)
    wall_jit = time.perf_counter() - wall_jit
    wall0 = time.perf_counter()
    result = simulate(config, cycle, physics_rate_hz=physics_rate, output_rate_hz=output_rate)
    wall_sim = time.perf_counter() - wall0

    metadata = {'tool': 'replay', 'params': os.path.abspath(config_path),
                'inputs': os.path.abspath(args.inputs), 'physics_rate_hz': physics_rate,
                'output_rate_hz': output_rate}
    wall1 = time.perf_counter()
    counts = write_result(args.output, result, namespace=args.namespace,
                          overwrite=args.overwrite, metadata=metadata)
    wall_write = time.perf_counter() - wall1
    if args.plot:
        plot_run(args.plot, cycle, result,
                 f'replay of {os.path.basename(os.path.normpath(args.inputs))} on '
                 f'{os.path.basename(config_path)}')

    duration = float(result.time_s[-1]) if len(result) else 0.0
    distance = float(result.distance_m[-1]) if len(result) else 0.0
    v_max = float(np.max(result.speed_m_per_s)) if len(result) else 0.0
    rtf = duration / wall_sim if wall_sim > 0 else float('inf')
    rtf_total = duration / (wall_sim + wall_write) if wall_sim + wall_write > 0 else rtf
    n_written = sum(counts.values())
    what = (f'{n_written} messages on {len(counts)} topics'
            if 'rows' not in counts else f'{n_written} rows')
    text = (f'Replayed {args.inputs} ({len(cycle.time_s)} input samples) on '
            f'{os.path.basename(config_path)}: {duration:.1f} s simulated at '
            f'{physics_rate:g} Hz physics, {distance / 1000.0:.3f} km driven, max speed '
            f'{v_max * M_PER_S_TO_KM_PER_H:.1f} km/h ({v_max:.2f} m/s), final gear '
            f'{int(result.gear[-1])}. '
            f'Real-time factor {rtf:.0f}x for the physics ({wall_sim:.3f} s wall, after '
            f'{wall_jit:.2f} s {_kernel_note()}), '
            f'{rtf_total:.0f}x including writing {what} to {args.output} '
            f'at {output_rate:g} Hz ({wall_write:.3f} s, '
            f'{output_size_note(args.output, output_rate)}).')
    if args.plot:
        text += f' Plot: {args.plot}.'
    from vehicle_longdyn.analysis.consumption import (consumption_text, phases_of,
                                                      result_consumption)
    rows = result_consumption(config, result, phases_of(phases, duration))
    return text + consumption_text(config, rows)


def _phases_name(args) -> str:
    """``--phases``, else the shipped cycle the input file or bag is named after."""
    from vehicle_longdyn.analysis.consumption import CYCLE_PHASES
    if args.phases:
        if args.phases not in CYCLE_PHASES:
            raise UsageError(f'--phases {args.phases} is invalid: allowed '
                             f'{" | ".join(sorted(CYCLE_PHASES))}')
        return args.phases
    stem = os.path.basename(os.path.normpath(args.inputs)).lower()
    for name in sorted(CYCLE_PHASES, key=len, reverse=True):
        if stem.startswith(name):
            return name
    return ''


def main(argv: Optional[List[str]] = None) -> int:
    return run_main('replay', build_parser, run, argv)


if __name__ == '__main__':
    sys.exit(main())
