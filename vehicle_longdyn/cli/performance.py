"""``performance``: the textbook analyses of a vehicle config, as a report, JSON and plots.

::

    performance --params CONFIG [--json FILE] [--plot DIR]

CONFIG is a params YAML path or a shipped name (``sedan``, ``ev``, ...). The report gives,
per gear, the maximum WOT speed and what limits it (``kinematic``: the engine speed limit;
``balance``: a dynamic balance point, 3.109-3.112), the steepest grade held at constant
speed (3.140-3.144), the equivalent mass (3.130-3.132) and the best upshift (3.7.5); then the
top speed and the 0-100 km/h time and distance. ``--json`` writes::

    {"top_speed_m_per_s": .., "time_0_100_s": .., "distance_0_100_m": ..,
     "gears": [{"gear": 1, "max_speed_m_per_s": .., "limit": "kinematic" | "balance",
                "max_grade": ..}, ...]}

(``time_0_100_s`` and ``distance_0_100_m`` are ``null`` if 100 km/h is never reached);
``--plot`` writes five PNGs into DIR (see :mod:`vehicle_longdyn.io.plots_performance`).
A bad config or argument is one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import List, Optional

from vehicle_longdyn.cli.common import (check_new_file, check_parent_dir, OneLineParser,
                                        run_main, UsageError)
from vehicle_longdyn.interfaces import M_PER_S_TO_KM_PER_H, RAD_PER_S_TO_RPM


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog='performance', description='Textbook performance analyses of a '
                      'vehicle config: per-gear limits, gradeability, top speed, 0-100 km/h, '
                      'with plots.')
    p.add_argument('--params', required=True, metavar='CONFIG',
                   help='vehicle params YAML (a path, or a shipped name such as sedan)')
    p.add_argument('--json', metavar='FILE', help='write the results as JSON to FILE')
    p.add_argument('--plot', metavar='DIR', help='write the PNG plots into DIR (created in an '
                   'existing folder)')
    p.add_argument('--overwrite', action='store_true',
                   help='replace existing outputs (--json, the PNGs in --plot DIR)')
    return p


def _check_outputs(args) -> None:
    from vehicle_longdyn.io.plots_performance import PLOT_FILES
    if args.json:
        check_new_file('--json', args.json, args.overwrite)
    if args.plot:
        check_parent_dir('--plot', os.path.normpath(args.plot))
        if os.path.exists(args.plot) and not os.path.isdir(args.plot):
            raise UsageError(f'--plot {args.plot} is a file; expected a folder')
        for name in PLOT_FILES:
            if os.path.lexists(os.path.join(args.plot, name)) and not args.overwrite:
                raise UsageError(f'--plot {args.plot}: {name} exists already; pass '
                                 '--overwrite to replace the plots')


def _fmt(value, unit='', fmt='.2f'):
    return 'not reached' if value is None else f'{value:{fmt}}{unit}'


def format_report(name: str, config, report) -> str:
    """Format the readable report (a few aligned tables); ``--json`` holds every figure."""
    from vehicle_longdyn.analysis.performance import PERFORMANCE_MODEL
    lines = [f'performance of {name} ({config.powertrain_type}, {config.n_gears} gear'
             f'{"s" if config.n_gears != 1 else ""}, {config.vehicle.mass_kg:g} kg)', '']
    lines.append('gear  max speed        limit      max grade            at speed   m_eq/m  '
                 'best upshift')
    shifts = {s.from_gear: s for s in report.shift_points}
    for g in report.gears:
        sp = shifts.get(g.gear)
        if sp is None:
            up = '-'
        elif sp.limit == 'hold':
            up = 'hold (next gear no better)'
        else:
            up = (f'{sp.speed_m_per_s * M_PER_S_TO_KM_PER_H:6.1f} km/h at '
                  f'{sp.engine_speed_before_rad_per_s * RAD_PER_S_TO_RPM:5.0f} rpm '
                  f'({sp.limit})')
        lines.append(f'{g.gear:>4}  {g.max_speed_m_per_s * M_PER_S_TO_KM_PER_H:6.1f} km/h  '
                     f'{g.limit:<9}  {g.max_grade * 100:7.1f} % {g.grade_limit:<9}  '
                     f'{g.max_grade_speed_m_per_s * M_PER_S_TO_KM_PER_H:5.1f} km/h  '
                     f'{g.equivalent_mass_kg / config.vehicle.mass_kg:6.3f}  {up}')
    lines += ['',
              f'top speed        {report.top_speed_m_per_s * M_PER_S_TO_KM_PER_H:.1f} km/h '
              f'({report.top_speed_m_per_s:.2f} m/s) in gear {report.top_speed_gear}',
              f'0-100 km/h       {_fmt(report.time_0_100_s, " s")} over '
              f'{_fmt(report.distance_0_100_m, " m", ".1f")} (WOT, best shifts, shift time '
              'from the config)',
              f'model            {PERFORMANCE_MODEL}']
    return '\n'.join(lines)


def run(args) -> str:
    from vehicle_longdyn.analysis.performance import performance_report
    from vehicle_longdyn.io.config import load_config, resolve_config_path
    path = resolve_config_path(args.params)
    _check_outputs(args)
    config = load_config(path)
    from vehicle_longdyn.analysis.consumption import format_steady
    report = performance_report(config)
    text = format_report(os.path.basename(path), config, report)
    text += '\nsteady speed     ' + format_steady(report.steady_consumption).replace(
        '\n', '\n                 ')
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as stream:
            json.dump(report.to_json(), stream, indent=2)
            stream.write('\n')
        text += f'\njson             {args.json}'
    if args.plot:
        from vehicle_longdyn.io.plots_performance import write_performance_plots
        paths = write_performance_plots(config, report, args.plot)
        text += f'\nplots            {", ".join(sorted(paths.values()))}'
    return text


def main(argv: Optional[List[str]] = None) -> int:
    return run_main('performance', build_parser, run, argv)   # ConfigError is a ValueError


if __name__ == '__main__':
    sys.exit(main())
