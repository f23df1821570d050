"""``cycle``: drive a speed cycle with the driver model and write the pedal cycle.

::

    cycle --cycle wltc_class3b|nedc|udds|hwfet|us06|FILE.csv --params CONFIG
          --output OUT(.csv|bag dir) [--control-rate HZ] [--physics-rate HZ]
          [--namespace NS] [--overwrite] [--json FILE] [--result OUT(.csv|bag dir)]

The driver (:mod:`vehicle_longdyn.driver`) runs closed loop on the simulator and records the
throttle, brake and gear it chose at the control rate (10 Hz by default), so ``replay`` or
``play`` of the written pedal cycle reproduces the run.  A path ending in ``.csv`` is a CSV file
(``time_s,throttle,brake,gear,road_grade``), anything else a rosbag2 (MCAP) bag with the four
input topics; an existing output (CSV, bag or JSON) is only replaced with ``--overwrite``.
``--result`` also writes what the vehicle did (the outputs ``replay`` of the pedal cycle
writes, at the config's ``rate_hz``: the result channels and the energy channels fuel rate,
fuel, battery power and SOC).

Prints how well the trace was followed: RMS and maximum speed error and the WLTP-style trace
violations (target +-2 km/h, +-1 s), each with where and why (full throttle = the vehicle
cannot accelerate harder; full brake; gear shift = drive interrupted; tracking = the
controller); then what the cycle costs (L/100 km and CO2 g/km, or Wh/km at the battery and at
the plug) for the whole cycle and per phase (WLTC low/medium/high/extra high, UDDS cold
transient and stabilized, NEDC urban and extra-urban, US06 city and highway).  ``--json``
writes the same figures.
Every error is one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import List, Optional

from vehicle_longdyn.cli.common import (check_new_file, check_output, OneLineParser,
                                        output_size_note, physics_rate_hz, rate_hz, run_main,
                                        UsageError)
from vehicle_longdyn.interfaces import M_PER_S_TO_KM_PER_H


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog='cycle', description='Drive a speed cycle with the driver model '
                      '(closed loop on the simulator) and write the pedal cycle (CSV or bag).')
    p.add_argument('--cycle', required=True, metavar='NAME|FILE.csv',
                   help='a shipped speed cycle (wltc_class3b, nedc, udds, hwfet, us06) or a '
                        'CSV file with time_s,speed_m_per_s')
    p.add_argument('--params', required=True, metavar='CONFIG',
                   help='vehicle params YAML (a path, or a shipped name such as sedan)')
    p.add_argument('--output', required=True, metavar='OUT',
                   help='pedal cycle: FILE.csv or a bag directory')
    p.add_argument('--control-rate', type=rate_hz, default=10.0, metavar='HZ',
                   help='driver rate = pedal-cycle sample rate (default 10 Hz)')
    p.add_argument('--physics-rate', type=physics_rate_hz, metavar='HZ',
                   help="physics step rate (default: the config's physics_rate_hz)")
    p.add_argument('--namespace', default='/', metavar='NS',
                   help='topic namespace of the output bag (default /)')
    p.add_argument('--overwrite', action='store_true',
                   help='replace existing outputs (--output, --json)')
    p.add_argument('--json', metavar='FILE', help='also write the report as JSON')
    p.add_argument('--result', metavar='OUT',
                   help="also write the driven run's outputs with the energy channels, at the "
                        "config's rate_hz: FILE.csv or a bag directory")
    return p


def _check_output(args) -> None:
    check_output(args.output, args.overwrite)
    if args.json:
        check_new_file('--json', args.json, args.overwrite)
    if args.result:
        if os.path.abspath(args.result) == os.path.abspath(args.output):
            raise UsageError(f'--result {args.result} is the --output; choose another path')
        check_output(args.result, args.overwrite)


def report_dict(name: str, config_path: str, result) -> dict:
    """The figures of a driven cycle as plain JSON types (SI units and km/h)."""
    from vehicle_longdyn.driver import limit_reason
    rep = result.report
    return {
        'cycle': name, 'params': config_path,
        'control_rate_hz': 1.0 / float(result.time_s[1] - result.time_s[0]),
        'duration_s': float(result.time_s[-1]),
        'rms_error_m_per_s': rep.rms_error_m_per_s,
        'rms_error_km_per_h': rep.rms_error_m_per_s * M_PER_S_TO_KM_PER_H,
        'max_error_m_per_s': rep.max_error_m_per_s,
        'max_error_km_per_h': rep.max_error_m_per_s * M_PER_S_TO_KM_PER_H,
        'max_error_time_s': rep.max_error_time_s,
        'violation_count': rep.violation_count,
        'violation_duration_s': rep.violation_duration_s,
        'violations': [{
            'start_s': v.start_s, 'end_s': v.end_s, 'duration_s': v.duration_s,
            'excess_km_per_h': v.worst_excess_m_per_s * M_PER_S_TO_KM_PER_H,
            'target_km_per_h': v.target_speed_m_per_s * M_PER_S_TO_KM_PER_H,
            'actual_km_per_h': v.actual_speed_m_per_s * M_PER_S_TO_KM_PER_H,
            'reason': limit_reason(result, v.start_s, v.end_s)} for v in rep.violations],
    }


_WHY = {
    'full throttle': 'full throttle: the vehicle cannot accelerate harder',
    'full brake': 'full brake: the vehicle cannot decelerate harder',
    'gear shift': 'gear shift: drive interrupted',
    'tracking': 'tracking: controller error',
}


TOLERANCE = ('the WLTP trace tolerance: the speed must stay within 2 km/h of the target '
             'speed at some time within +-1 s')


def summary(rep: dict, output: str, size: str = '') -> str:
    """The printed report: the figures, the tolerance they are judged by, one line per
    violation, the output."""
    lines = [f"{rep['cycle']} on {os.path.basename(rep['params'])}: "
             f"{rep['duration_s']:.1f} s at {rep['control_rate_hz']:g} Hz, "
             f"RMS error {rep['rms_error_km_per_h']:.3f} km/h, max error "
             f"{rep['max_error_km_per_h']:.2f} km/h at {rep['max_error_time_s']:.1f} s "
             '(against the target at the same time).',
             f"{rep['violation_count']} trace violations lasting "
             f"{rep['violation_duration_s']:.1f} s of {TOLERANCE}"
             + (' (so an error above 2 km/h where the target changes fast can be inside it).'
                if rep['max_error_km_per_h'] > 2.0 else '.')]
    for i, v in enumerate(rep['violations'], 1):
        side = 'too slow' if v['excess_km_per_h'] < 0 else 'too fast'
        lines.append(f"  violation {i}: {v['start_s']:.1f}-{v['end_s']:.1f} s "
                     f"({v['duration_s']:.1f} s), {abs(v['excess_km_per_h']):.2f} km/h {side} "
                     f"beyond the band at target {v['target_km_per_h']:.1f} km/h; "
                     f"{_WHY[v['reason']]}")
    lines.append(f'Pedal cycle: {output}' + (f' ({size}).' if size else '.'))
    return '\n'.join(lines)


def run(args) -> str:
    """Drive the cycle, write the pedal cycle (and JSON); return the printed report."""
    from vehicle_longdyn.driver import drive_cycle, DriverParams
    from vehicle_longdyn.io.bags import is_bag_path, write_pedal_bag
    from vehicle_longdyn.io.config import load_config, resolve_config_path
    from vehicle_longdyn.io.csvio import write_pedal_csv
    from vehicle_longdyn.io.cycles import load_speed_cycle, speed_cycle_path

    time_s, speed = load_speed_cycle(args.cycle)
    if time_s.size < 2:
        raise UsageError(f'--cycle {args.cycle}: needs at least 2 samples, got {time_s.size}')
    _check_output(args)
    config_path = resolve_config_path(args.params)
    config = load_config(config_path)
    physics_rate = args.physics_rate or config.simulation.physics_rate_hz
    try:
        params = DriverParams(control_rate_hz=args.control_rate, physics_rate_hz=physics_rate)
    except ValueError as exc:
        raise UsageError(str(exc).replace('driver.control_rate_hz', '--control-rate')) from None
    result = drive_cycle(config, time_s, speed, params=params)
    name = os.path.splitext(os.path.basename(speed_cycle_path(args.cycle)))[0]
    rep = report_dict(name, os.path.basename(config_path), result)
    output_rate = args.control_rate
    if args.result:
        from vehicle_longdyn.io.config import load_settings
        from vehicle_longdyn.io.node_settings import SIM_SETTINGS
        output_rate = load_settings(SIM_SETTINGS, config_path).rate_hz
        ratio = physics_rate / output_rate
        if output_rate > physics_rate or abs(ratio - round(ratio)) > 1e-9:
            raise UsageError(f"--result: the config's rate_hz {output_rate:g} is not a whole "
                             f'divisor of the physics rate ({physics_rate:g} Hz)')
    consumption, run = cycle_consumption(config, result.pedals, name, physics_rate, output_rate)
    rep['consumption'] = [row.as_dict() for row in consumption]
    if is_bag_path(args.output):
        meta = dict(rep, tool='cycle', physics_rate_hz=physics_rate)
        write_pedal_bag(args.output, result.pedals, namespace=args.namespace,
                        overwrite=args.overwrite, metadata=meta,
                        metadata_topic='/cycle/metadata')
    else:
        write_pedal_csv(args.output, result.pedals)
    if args.result:
        from vehicle_longdyn.io.bags import write_result
        write_result(args.result, run, namespace=args.namespace, overwrite=args.overwrite,
                     metadata={'tool': 'cycle', 'cycle': name, 'params': config_path,
                               'physics_rate_hz': physics_rate, 'output_rate_hz': output_rate})
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as stream:
            json.dump(rep, stream, indent=2)
            stream.write('\n')
    from vehicle_longdyn.analysis.consumption import consumption_text
    text = summary(rep, args.output, output_size_note(args.output, args.control_rate))
    if args.result:
        from vehicle_longdyn.cli.common import output_size_bytes, size_text
        text += (f'\nResult: {args.result} at {output_rate:g} Hz '
                 f'({size_text(output_size_bytes(args.result))}).')
    return text + consumption_text(config, consumption)


def cycle_consumption(config, pedals, cycle_name: str, physics_rate_hz: float,
                      output_rate_hz: float):
    """Whole-cycle and per-phase consumption of a pedal cycle, and the run (a replay of the
    pedal cycle at ``output_rate_hz``)."""
    from vehicle_longdyn.analysis.consumption import phases_of, result_consumption
    from vehicle_longdyn.physics.model import simulate
    run = simulate(config, pedals, physics_rate_hz=physics_rate_hz,
                   output_rate_hz=output_rate_hz)
    return result_consumption(config, run, phases_of(cycle_name, float(run.time_s[-1]))), run


def main(argv: Optional[List[str]] = None) -> int:
    return run_main('cycle', build_parser, run, argv)


if __name__ == '__main__':
    sys.exit(main())
