"""``coastdown_fit``: offline fit of recorded coast-down bags (docs/model.md#coast-down).

    coastdown_fit BAG... [--mass KG] [--wheel-radius M] [--rotating-inertia KGM2]
                  [--force-signal road|rotating] [--no-force] [--json FILE] [--plot FILE.png]

Topics are matched by their last name component, whatever the namespace (``/car1/speed`` is
``speed``): ``speed`` (required), ``current_gear``, ``wheel_speed``, ``tractive_force`` and a
``metadata`` topic (JSON: ``mass_kg``, ``wheel_radius_m``, ``runs`` = list of
``{start_s|start_ns, end_s|end_ns, direction, partial}``, or ``directions``). Flags override
the metadata. Bad input: one line on stderr, exit status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Dict, List, Optional, Sequence

import numpy as np

from vehicle_longdyn.cli.common import (bounded_float, check_new_file, describe_os_error,
                                        EXIT_INTERRUPTED, EXIT_USAGE, one_line_warnings,
                                        UsageError)
from vehicle_longdyn.coastdown.assess import assess
from vehicle_longdyn.coastdown.corrections import ZERO_CELSIUS_K
from vehicle_longdyn.coastdown.fit import CoastdownFit, fit_coastdown
from vehicle_longdyn.coastdown.inertia import FORCE_SIGNALS
from vehicle_longdyn.coastdown.logger import runs_from_channels
from vehicle_longdyn.coastdown.methods import KNOWN_BIAS
from vehicle_longdyn.coastdown.segments import (CoastdownError, CoastRun,
                                                find_coast_segments, RunMarker)
from vehicle_longdyn.io.coastdown_log import (CoastdownSetup, parse_mapping, read_logger_csv,
                                              read_test_description)
from vehicle_longdyn.interfaces import M_PER_S_TO_KM_PER_H, NS_PER_S

CHANNELS = ('speed', 'current_gear', 'wheel_speed', 'tractive_force', 'metadata')


def _positive(name):
    return bounded_float('> 0', lambda value: value > 0, name)


def _non_negative(name):
    return bounded_float('>= 0', lambda value: value >= 0, name)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='coastdown_fit',
        description='Fit F0 + f1 v + c v^2 and the rotating inertia to coast-down bags.')
    p.add_argument('bags', nargs='+', metavar='BAG', help='rosbag2 directories (MCAP) or '
                   'logger CSV files (*.csv)')
    p.add_argument('--mass', type=_positive('--mass'), metavar='KG',
                   help='test mass, kg (overrides the bag metadata)')
    p.add_argument('--wheel-radius', type=_positive('--wheel-radius'), metavar='M',
                   help='rolling radius, m (overrides the bag metadata)')
    p.add_argument('--rotating-inertia', type=_non_negative('--rotating-inertia'),
                   metavar='KGM2', help='known rotating inertia at the wheels, kg m^2')
    p.add_argument('--force-signal', choices=FORCE_SIGNALS, default='road',
                   help='what tractive_force is: road = tyre force at the road, carrying the '
                        'rolling resistance (default; a logger or wheel-force transducer); '
                        "rotating = force on the rotating parts only (the simulator's)")
    p.add_argument('--no-force', action='store_true',
                   help='ignore tractive_force (speed-only fit)')
    p.add_argument('--columns', metavar='SPEC',
                   help='CSV column mapping, e.g. speed_m_per_s=v_gps:km/h,'
                        'air_temperature_k=T:degC (units: km/h, mph, m/s, degC, degF, K, hPa, '
                        'kPa, Pa, ms, s)')
    p.add_argument('--test', metavar='YAML',
                   help='test description: mass_kg, reference_mass_kg, rotating_mass_fraction, '
                        'wheel_radius_m, tyre: {k0_per_k}, columns: {...}')
    p.add_argument('--reference-mass', type=_positive('--reference-mass'), metavar='KG',
                   help='reference mass: the corrected coefficients are also given at it')
    p.add_argument('--rotating-mass-fraction', metavar='F',
                   type=bounded_float('0 .. 0.2', lambda value: 0.0 <= value <= 0.2,
                                      '--rotating-mass-fraction'),
                   help='stated rotating-mass allowance m_r/m for a speed-only fit '
                        '(default 0.03, UN GTR 15)')
    p.add_argument('--json', metavar='FILE', help='write the result as JSON')
    p.add_argument('--plot', metavar='FILE.png', help='write a PNG of data, fits, residuals')
    p.add_argument('--report', metavar='FILE.html',
                   help='write a one-page HTML report (plots, coefficients, corrections, '
                        'validity, the standard and the package version)')
    p.add_argument('--params-out', metavar='FILE.yaml',
                   help='write the corrected coefficients as a road_load.mode: coefficients '
                        'params snippet for the simulator')
    p.add_argument('--overwrite', action='store_true',
                   help='replace existing outputs (--json, --plot, --report, --params-out)')
    return p


def match_topics(topics: Sequence[str], path) -> Dict[str, str]:
    """``{channel: topic}`` for the channels present, matched on the last name component."""
    found: Dict[str, List[str]] = {}
    for topic in topics:
        last = topic.rstrip('/').rsplit('/', 1)[-1]
        if last in CHANNELS:
            found.setdefault(last, []).append(topic)
    out = {}
    for channel, names in found.items():
        if channel == 'metadata' and len(names) > 1:
            names = [n for n in names if 'coastdown' in n] or names
        if len(names) > 1:
            raise CoastdownError(f'{path}: several {channel} topics ({", ".join(sorted(names))})'
                                 ': record one vehicle per bag')
        out[channel] = names[0]
    return out


def _first(meta: dict, *keys):
    for key in keys:
        if key in meta and meta[key] is not None:
            return meta[key]
    return None


def _markers(meta: dict, path, t0_s: float) -> Optional[List[RunMarker]]:
    """Run markers of the metadata, in seconds from the first speed sample.

    ``*_ns`` times are log times (absolute); ``*_s`` times are seconds from the first speed
    sample, or log times when larger than 1e6 s (wall clock).
    """
    runs = meta.get('runs')
    if not isinstance(runs, list) or not runs:
        return None
    out = []
    for i, run in enumerate(runs):
        if not isinstance(run, dict):
            raise CoastdownError(f'{path}: metadata runs[{i}] is not an object')
        partial = bool(run.get('partial', False)) or run.get('status', 'complete') != 'complete'
        start = _first(run, 'start_ns', 'start_time_ns')
        end = _first(run, 'end_ns', 'end_time_ns')
        if partial and (start is None or end is None):
            continue      # interrupted before it started or ended: nothing to fit
        if start is not None and end is not None:
            start, end = float(start) / NS_PER_S - t0_s, float(end) / NS_PER_S - t0_s
        else:
            start, end = _first(run, 'start_s', 'start'), _first(run, 'end_s', 'end')
            if start is None or end is None:
                raise CoastdownError(f'{path}: metadata runs[{i}] has no start/end time')
            start, end = float(start), float(end)
            if start > 1e6:
                start, end = start - t0_s, end - t0_s
        direction = run.get('direction', 0)
        if isinstance(direction, str):
            direction = {'forward': 1, 'reverse': -1, 'backward': -1, '+': 1, '-': -1}.get(
                direction.lower(), 0)
        out.append(RunMarker(float(start), float(end), int(np.sign(direction)), partial))
    return out


def runs_from_bag(path, *, mass_kg: Optional[float] = None,
                  wheel_radius_m: Optional[float] = None):
    """Read one bag and cut it into :class:`CoastRun` s. Returns (runs, mass, wheel radius)."""
    from vehicle_longdyn.io.bags import bag_topics, read_bag, read_metadata
    present = list(bag_topics(path))
    topics = match_topics(present, path)
    meta = read_metadata(path, topics['metadata']) if 'metadata' in topics else {}
    if 'speed' not in topics:
        from vehicle_longdyn.io.suggest import did_you_mean
        lasts = [t.rstrip('/').rsplit('/', 1)[-1] for t in present]
        raise CoastdownError(f'{path}: no speed topic: a coast-down bag needs speed (m/s)'
                             f'{did_you_mean("speed", lasts)} (topics in the bag: '
                             f'{", ".join(sorted(present)) or "none"})')
    wanted = [topics[c] for c in ('speed', 'current_gear', 'wheel_speed', 'tractive_force')
              if c in topics]
    data = read_bag(path, wanted)
    speed = data[topics['speed']]
    t_ns = speed.times_ns
    keep = np.concatenate(([True], np.diff(t_ns) > 0))   # duplicate stamps: keep the first
    t = (t_ns[keep] - t_ns[0]) / NS_PER_S
    t0_s = t_ns[0] / NS_PER_S
    v = np.asarray(speed.values, dtype=np.float64)[keep]
    channels = {}
    for name in ('wheel_speed', 'tractive_force'):
        if name in topics:
            s = data[topics[name]]
            channels[name] = np.interp(t, (s.times_ns - t_ns[0]) / NS_PER_S,
                                       np.asarray(s.values, dtype=np.float64))
    mass = mass_kg if mass_kg is not None else _first(meta, 'mass_kg', 'vehicle_mass_kg',
                                                      'mass')
    radius = wheel_radius_m if wheel_radius_m is not None else _first(
        meta, 'wheel_radius_m', 'wheel_radius')
    markers = _markers(meta, path, t0_s)
    gear_kw = {}
    if 'current_gear' in topics:
        gear = data[topics['current_gear']]
        gear_kw = dict(gear_time_s=(gear.times_ns - t_ns[0]) / NS_PER_S,
                       gear=np.asarray(gear.values))
    elif markers is None:
        raise CoastdownError(f'{path}: no current_gear topic and no run markers in the '
                             'metadata: cannot find the coast segments')
    segments = find_coast_segments(t, v, markers=markers, **gear_kw)
    directions = meta.get('directions')
    runs = []
    for k, (i0, i1, direction) in enumerate(segments):
        if not direction and isinstance(directions, list) and k < len(directions):
            direction = int(np.sign(directions[k]))
        runs.append(CoastRun(
            time_s=t[i0:i1], speed_m_per_s=v[i0:i1],
            mass_kg=None if mass is None else float(mass), direction=direction,
            wheel_speed_rad_per_s=channels['wheel_speed'][i0:i1] if 'wheel_speed' in channels
            else None,
            tractive_force_n=channels['tractive_force'][i0:i1] if 'tractive_force' in channels
            else None,
            label=f'{path} run {k + 1}'))
    return runs, mass, radius


def _fmt(value, hw, digits):
    if value is None:
        return 'n/a'
    text = f'{value:.{digits}f}'
    if hw is not None and np.isfinite(hw):
        text += f' ± {hw:.{digits}f}'
    return text


def format_report(result: CoastdownFit, *, n_bags: int, wheel_radius_m) -> str:
    """The table ``coastdown_fit`` prints."""
    lines = []
    radius = f'{wheel_radius_m:g} m' if wheel_radius_m else 'unknown'
    lines.append(f'coast-down fit: {result.runs} runs from {n_bags} bag(s), '
                 f'{result.precision.n_pairs} after pairing opposite directions; '
                 f'mass {result.mass_kg:g} kg; wheel radius {radius}')
    lines.append(f'method: {result.method} - {result.assumption}')
    lines.append(f'equivalent mass m_eq = {result.equivalent_mass_kg:.1f} kg (3.168)')
    lines.append('')
    head = f'{"estimator":<24}{"F0 [N]":>22}{"f1 [N s/m]":>22}{"c [N s^2/m^2]":>24}'
    lines.append(head)
    lines.append('-' * len(head))
    for name, coef in result.by_method.items():
        hw = coef.half_width95
        tag = name + (' *' if name == result.primary else '')
        tag += ' (biased)' if name in KNOWN_BIAS else ''
        lines.append(f'{tag:<24}{_fmt(coef.f0_n, hw[0], 2):>22}'
                     f'{_fmt(coef.f1_n_s_per_m, hw[1], 4):>22}'
                     f'{_fmt(coef.c_n_s2_per_m2, hw[2], 5):>24}')
    lines.append('(* reported; ± = 95 % half-width: residual-based fit covariance of the '
                 'pair means, widened by their scatter)')
    for name in result.by_method:
        if name in KNOWN_BIAS:
            lines.append(f'(biased) {name}: {KNOWN_BIAS[name]}')
    if result.conditional_on:
        lines.append(f'CONDITIONAL: the ± assume {result.conditional_on}')
        incl = result.ci95_incl_m_eq or {}
        parts = [f'{k} {v[0]:.4g} .. {v[1]:.4g}' for k, v in incl.items() if v]
        if parts:
            lo, hi = (m / result.mass_kg - 1.0 for m in result.m_eq_range_kg)
            lines.append(f'95 % CI for any rotating mass {100 * lo:.3g} % .. {100 * hi:.3g} % '
                         'of m (union of the conditional intervals): ' + ', '.join(parts))
    lines.append('')
    if result.rotating_inertia_kg_m2 is None:
        lines.append('rotating inertia: null (not determined by these data)')
    else:
        ci = result.ci95.get('rotating_inertia')
        ci_text = f' (95 % CI {ci[0]:.3f} .. {ci[1]:.3f})' if ci else ''
        extra = ', '.join(f'{k} {v:.3f}' for k, v in result.inertia_by_method.items())
        lines.append(f'rotating inertia at the wheels: {result.rotating_inertia_kg_m2:.3f} kg m^2'
                     f'{ci_text}' + (f' [{extra}]' if extra else ''))
        if result.rolling_in_signal is not None:
            p0, p1 = result.rolling_in_signal
            lines.append(f'force signal: {result.force_signal} '
                         f'(rolling resistance it carries: {p0:.1f} N + {p1:.3f} N s/m v)')
    prec = result.precision
    if prec.coefficient:
        coef = ', '.join(f'{k} {100 * v:.2f} %' for k, v in prec.coefficient.items())
        lines.append(f'coefficient precision (SAE J2263: t s / (sqrt(n) |mean|), '
                     f'{prec.n_pairs} pairs): {coef}')
        if prec.gtr15:
            worst = max(prec.gtr15, key=prec.gtr15.get)
            verdict = 'pass' if prec.passed else 'FAIL'
            lines.append(f'GTR 15 statistical accuracy: max p_j = {100 * prec.gtr15[worst]:.2f}'
                         f' % at {worst * M_PER_S_TO_KM_PER_H:.0f} km/h (limit 3 %): {verdict}')
    else:
        lines.append('precision: needs two or more direction pairs')
    return '\n'.join(lines)


def _read_inputs(args, setup):
    """Runs (with ambient records) from every bag and CSV; rejected = one line each."""
    runs: List[CoastRun] = []
    ambients: list = []
    rejected: List[str] = []
    radius = args.wheel_radius if args.wheel_radius is not None else setup.wheel_radius_m
    mass = args.mass if args.mass is not None else setup.mass_kg
    mapping = dict(setup.columns)
    if args.columns:
        mapping.update(parse_mapping(args.columns))
    for path in args.bags:
        if str(path).lower().endswith('.csv'):
            try:
                found = runs_from_channels(read_logger_csv(path, mapping), mass_kg=mass,
                                           label=str(path))
            except CoastdownError as exc:
                rejected.append(f'{exc}; file not fitted')
                continue
            rejected.extend(found.rejected)
            if not found.runs and not found.rejected:
                rejected.append(f'{path}: no coast run found (speed falling by >= 3 m/s over '
                                '>= 5 s, in neutral when a gear column is given)')
            runs.extend(found.runs)
            ambients.extend(found.ambient)
            continue
        bag_runs, _mass, bag_radius = runs_from_bag(path, mass_kg=mass, wheel_radius_m=radius)
        if not bag_runs:
            raise CoastdownError(f'{path}: no coast segment found (needs current_gear = 0 with '
                                 'speed falling by >= 3 m/s over >= 5 s, or complete run '
                                 'markers)')
        if radius is None and bag_radius is not None:
            radius = float(bag_radius)
        runs.extend(bag_runs)
        ambients.extend([None] * len(bag_runs))
    return runs, ambients, rejected, radius, mass


def format_assessment(corrected, validity) -> str:
    """The corrected coefficients next to the measured ones, and the validity rules."""
    lines = ['']
    if corrected is not None:
        c = corrected.conditions
        lines.append(f'at reference conditions (20 degC, 100 kPa; {c["standard"]}): '
                     f'F0 {corrected.f0_n:.2f} N, f1 {corrected.f1_n_s_per_m:.4f} N s/m, '
                     f'c {corrected.c_n_s2_per_m2:.5f} N s^2/m^2 (measured at '
                     f'{c["air_temperature_k"] - ZERO_CELSIUS_K:.1f} degC, '
                     f'{c["air_pressure_pa"] / 1000:.2f} kPa: K2 {c["k2_air_density"]:.4f}, '
                     f'rolling x {c["rolling_factor"]:.4f}; wind: {c["wind"]})')
        if corrected.mass_corrected:
            m = corrected.mass_corrected
            lines.append(f'at the reference mass {m["reference_mass_kg"]:g} kg: F0 '
                         f'{m["f0"]:.2f} N, f1 {m["f1"]:.4f} N s/m, c {m["c"]:.5f} N s^2/m^2')
    marks = {True: 'pass', False: 'FAIL', None: 'n/a '}
    lines.append('validity:')
    for v in validity:
        lines.append(f'  {marks[v["passed"]]}  {v["rule"]}: {v["detail"]}')
    return '\n'.join(lines)


def write_params_snippet(path, result, corrected) -> None:
    """The road-load target of the tested vehicle as a params snippet (energy issue's mode)."""
    if corrected is None:
        raise CoastdownError('--params-out needs air_temperature_k and air_pressure_pa in the '
                             'data: the snippet holds coefficients at reference conditions')
    coef = corrected.mass_corrected or {'f0': corrected.f0_n, 'f1': corrected.f1_n_s_per_m,
                                        'c': corrected.c_n_s2_per_m2}
    mass = (corrected.mass_corrected or {}).get('reference_mass_kg', result.mass_kg)
    text = (f'# coastdown_fit: road load at reference conditions (20 degC, 100 kPa), at '
            f'{mass:g} kg\n'
            f'# {corrected.conditions["standard"]}\n'
            '/**:\n  ros__parameters:\n    road_load:\n      mode: coefficients\n'
            f'      f0_n: {coef["f0"]!r}\n      f1_n_per_m_per_s: {coef["f1"]!r}\n'
            f'      f2_n_per_m2_per_s2: {coef["c"]!r}\n')
    with open(path, 'w', encoding='utf-8') as fh:
        fh.write(text)


def run(argv: Optional[Sequence[str]] = None) -> int:
    args = build_parser().parse_args(argv)
    for flag, path in (('--json', args.json), ('--plot', args.plot), ('--report', args.report),
                       ('--params-out', args.params_out)):
        if path:
            check_new_file(flag, path, args.overwrite)
    setup = read_test_description(args.test) if args.test else CoastdownSetup()
    runs, ambients, rejected, radius, mass = _read_inputs(args, setup)
    for line in rejected:
        print(f'coastdown_fit: warning: {line}', file=sys.stderr)
    if len(runs) < 2:
        raise CoastdownError(f'only {len(runs)} coast run(s) in {", ".join(args.bags)}: a '
                             'coast-down needs at least 2 runs (a pair in opposite directions) '
                             'to average grade and wind and to estimate its precision')
    fraction = (args.rotating_mass_fraction if args.rotating_mass_fraction is not None
                else setup.rotating_mass_fraction)
    result = fit_coastdown(runs, mass_kg=mass, wheel_radius_m=radius,
                           rotating_inertia_kg_m2=args.rotating_inertia,
                           force_signal=args.force_signal, use_force=not args.no_force,
                           rotating_mass_fraction=fraction)
    reference_mass = (args.reference_mass if args.reference_mass is not None
                      else setup.reference_mass_kg)
    corrected, validity = assess(result, runs, ambients, reference_mass_kg=reference_mass,
                                 k0_per_k=setup.k0_per_k)
    print(format_report(result, n_bags=len(args.bags), wheel_radius_m=radius))
    print(format_assessment(corrected, validity))
    if args.json:
        doc = result.to_json()
        doc['corrected'] = None if corrected is None else corrected.to_json()
        doc['validity'] = validity
        with open(args.json, 'w', encoding='utf-8') as fh:
            json.dump(doc, fh, indent=2)
            fh.write('\n')
    if args.plot:
        from vehicle_longdyn.io.plots_coastdown import plot_coastdown
        plot_coastdown(result, runs, args.plot, corrected)
    if args.report:
        from vehicle_longdyn.io.report_coastdown import write_report
        write_report(args.report, result, runs, sources=[str(b) for b in args.bags],
                     corrected=corrected, validity=validity, rejected=rejected)
    if args.params_out:
        write_params_snippet(args.params_out, result, corrected)
    return 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point; bad input prints one line to stderr and exits 2."""
    try:
        with one_line_warnings('coastdown_fit'):     # a truncated bag: one warning line
            code = run(argv)
    except (CoastdownError, ValueError, OSError, UsageError) as exc:
        if isinstance(exc, OSError) and exc.strerror:
            exc = describe_os_error(exc)
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f'coastdown_fit: error: {message}', file=sys.stderr)
        code = EXIT_USAGE
    except KeyboardInterrupt:
        code = EXIT_INTERRUPTED
    sys.exit(code)


if __name__ == '__main__':
    main()
