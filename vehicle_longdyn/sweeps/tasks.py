"""What one point of a study computes: rows of KPIs, one per task (the code a worker runs).

:func:`run_chunk` takes a group of points with everything they need (the base parameters,
the overrides, the tasks with their cycles and pedal inputs loaded), so a worker needs only
the package installed. Each point's config is built here; a config that breaks a rule, or a
run that fails, becomes an error row (``error`` = the one-line reason) and the next point
goes on. KPI names follow the channel grammar ``<name>_<unit>`` (ratios and counts carry no
unit):

* ``performance``: ``time_0_100_s``, ``distance_0_100_m``, ``top_speed_m_per_s``,
  ``top_speed_gear``, ``max_grade`` and per gear ``gear_<i>_max_speed_m_per_s``,
  ``gear_<i>_max_grade`` (:func:`~vehicle_longdyn.analysis.performance_report`).
* ``drive_cycle``: the trace statistics of the driver model (``rms_error_m_per_s``,
  ``max_error_m_per_s``, ``violation_count``, ``violation_duration_s``), ``duration_s``,
  ``distance_m``, the simulator's energy terms ``<term>_energy_j`` and what the cycle costs
  (:data:`CONSUMPTION_KPIS`, null where the powertrain has no such figure): ``fuel_g``,
  ``fuel_l_per_100km``, ``co2_g_per_km`` for an engine with a fuel model; ``battery_wh``
  (drawn, net of regeneration), ``battery_wh_per_km``, ``plug_wh_per_km``, ``regen_wh``
  and ``final_battery_soc`` for an electric car
  (:func:`~vehicle_longdyn.analysis.consumption.consumption`).
* ``coastdown``: a virtual coast-down on the simulator (neutral coasts in alternating
  directions, wind and grade flipping with the direction, seeded Gaussian noise on speed,
  wheel speed and tractive force) fitted with :func:`~vehicle_longdyn.coastdown.fit_coastdown`,
  against the truth of the config: ``f0_n``, ``f1_n_s_per_m``, ``c_n_s2_per_m2``,
  ``rotating_inertia_kg_m2``, their ``true_*`` values, ``f0_rel_error``, ``c_rel_error``,
  ``rotating_inertia_rel_error`` (relative, signed), ``f1_error_n_s_per_m``, ``run_count``,
  ``precision_passed`` (GTR 15, 1 or 0).
* ``replay``: a pedal cycle on the simulator: ``duration_s``, ``distance_m``,
  ``max_speed_m_per_s``, ``mean_speed_m_per_s``, the energy terms and the consumption KPIs.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import re
import socket
import time
from typing import Any, Dict, List, Mapping, Optional

import numpy as np

from vehicle_longdyn.io.config import config_from_flat, to_flat
from vehicle_longdyn.io.node_settings import SIM_SETTINGS, SimSettings
from vehicle_longdyn.physics.model import ENERGY_TERMS
from vehicle_longdyn.physics.params import VehicleConfig
from vehicle_longdyn.physics.vehicle import (neutral_equivalent_mass_kg,
                                             neutral_rotating_inertia_kg_m2)

#: Options of each task: ``(default, low, high, integer, low_open)``; ``None``: a list of
#: names the study reads (cycles, pedal inputs).
TASK_OPTIONS: Dict[str, Dict[str, Any]] = {
    'performance': {},
    'drive_cycle': {'cycles': None, 'control_rate_hz': (10.0, 0.0, 1000.0, False, True)},
    'coastdown': {
        'runs': (4, 2, 100, True, False),
        'start_speed_m_per_s': (33.0, 0.0, 100.0, False, True),
        'end_speed_m_per_s': (4.0, 0.0, 100.0, False, True),
        'speed_sigma_m_per_s': (0.05, 0.0, 5.0, False, False),
        'force_sigma_n': (10.0, 0.0, 1e4, False, False),
        'grade': (0.0, -0.2, 0.2, False, False),
        'rate_hz': (10.0, 0.0, 1000.0, False, True),
        'seed': (0, 0, 2 ** 31 - 1, True, False),
    },
    'replay': {'inputs': None},
}

ENERGY_KPIS = tuple(f'{term}_energy_j' for term in ENERGY_TERMS + ('stored',))
CONSUMPTION_KPIS = ('fuel_g', 'fuel_l_per_100km', 'co2_g_per_km', 'battery_wh',
                    'battery_wh_per_km', 'plug_wh_per_km', 'regen_wh', 'final_battery_soc')
KPIS: Dict[str, tuple] = {
    'performance': ('time_0_100_s', 'distance_0_100_m', 'top_speed_m_per_s', 'top_speed_gear',
                    'max_grade'),
    'drive_cycle': ('duration_s', 'distance_m', 'rms_error_m_per_s', 'max_error_m_per_s',
                    'violation_count', 'violation_duration_s') + ENERGY_KPIS
    + CONSUMPTION_KPIS,
    'coastdown': ('f0_n', 'f1_n_s_per_m', 'c_n_s2_per_m2', 'rotating_inertia_kg_m2',
                  'true_f0_n', 'true_f1_n_s_per_m', 'true_c_n_s2_per_m2',
                  'true_rotating_inertia_kg_m2', 'f0_rel_error', 'c_rel_error',
                  'rotating_inertia_rel_error', 'f1_error_n_s_per_m', 'run_count',
                  'precision_passed'),
    'replay': ('duration_s', 'distance_m', 'max_speed_m_per_s', 'mean_speed_m_per_s')
    + ENERGY_KPIS + CONSUMPTION_KPIS,
}
#: The KPIs plotted against the factors, per task kind.
HEADLINE_KPIS: Dict[str, tuple] = {
    'performance': ('time_0_100_s', 'top_speed_m_per_s', 'max_grade'),
    'drive_cycle': ('source_energy_j', 'brake_energy_j', 'rms_error_m_per_s'),
    'coastdown': ('f0_rel_error', 'c_rel_error', 'rotating_inertia_rel_error'),
    'replay': ('distance_m', 'source_energy_j', 'max_speed_m_per_s'),
}
_PER_GEAR = re.compile(r'gear_[1-9][0-9]*_(max_speed_m_per_s|max_grade)')
#: A row's columns besides the factors and the KPIs.
ROW_KEYS = ('point_id', 'task', 'base', 'error', 'config_sha256', 'package_version', 'worker')
#: Errors that are no property of the point (a worker died): a restart computes them again.
TRANSIENT_ERROR_PREFIX = 'worker lost: '


def is_kpi(kind: str, name: str) -> bool:
    """Whether ``name`` is a KPI of tasks of ``kind``."""
    return name in KPIS[kind] or (kind == 'performance' and bool(_PER_GEAR.fullmatch(name)))


@functools.lru_cache(maxsize=None)
def package_version() -> str:
    """The installed version of the package (looked up once per process)."""
    try:
        from importlib.metadata import version
        return version('vehicle_longdyn')
    except Exception:  # noqa: BLE001 - not installed as a distribution (a source checkout)
        return 'unknown'


def worker_id() -> str:
    """``host:pid`` of this process."""
    return f'{socket.gethostname()}:{os.getpid()}'


def config_sha256(flat: Mapping[str, Any]) -> str:
    """SHA-256 of the dotted parameters as canonical JSON (sorted names, lists for tuples)."""
    text = json.dumps({k: list(v) if isinstance(v, tuple) else v for k, v in flat.items()},
                      sort_keys=True, separators=(',', ':'))
    return hashlib.sha256(text.encode('utf-8')).hexdigest()


def _value(x: Any) -> Optional[float]:
    """A KPI cell: a finite float, else None (null)."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _energies(energy: Mapping[str, float]) -> Dict[str, float]:
    return {f'{term}_energy_j': energy[term] for term in ENERGY_TERMS + ('stored',)
            if term in energy}


def _consumption(config: VehicleConfig, energy: Mapping[str, float],
                 distance_m: float) -> Dict[str, Any]:
    """The consumption KPIs of a whole run from its energy terms: the fuel's mass is its
    chemical energy over the heating value, the battery's energy is the SOC drop times the
    capacity (both exact in the simulator's balance)."""
    from vehicle_longdyn.analysis.consumption import consumption, J_PER_KWH, J_PER_WH
    from vehicle_longdyn.physics.fuel import FUELS
    out = dict.fromkeys(CONSUMPTION_KPIS)
    if config.powertrain_type == 'electric':
        drawn = energy.get('battery', 0.0)
        row, = consumption([0.0, 1.0], [0.0, distance_m], battery_energy_j=[0.0, drawn],
                           charger_efficiency=config.electrical.charger_efficiency)
        out.update(battery_wh=row.battery_wh, battery_wh_per_km=row.battery_wh_per_km,
                   plug_wh_per_km=row.plug_wh_per_km,
                   regen_wh=energy.get('regen', 0.0) / J_PER_WH,
                   final_battery_soc=config.battery.initial_soc
                   - drawn / (config.battery.capacity_kwh * J_PER_KWH))
    elif config.engine.fuel_model != 'none':
        fuel = FUELS[config.engine.fuel_type]
        fuel_g = energy.get('fuel', 0.0) / fuel.lhv_j_per_kg * 1000.0
        row, = consumption([0.0, 1.0], [0.0, distance_m], fuel_g=[0.0, fuel_g],
                           fuel_type=config.engine.fuel_type)
        out.update(fuel_g=row.fuel_g, fuel_l_per_100km=row.l_per_100km,
                   co2_g_per_km=row.co2_g_per_km)
    return out


# -- the tasks ------------------------------------------------------------------------------
def performance_kpis(config: VehicleConfig, options: Mapping, point_id: int) -> Dict[str, Any]:
    from vehicle_longdyn.analysis.performance import performance_report
    rep = performance_report(config)
    out = {'time_0_100_s': rep.time_0_100_s, 'distance_0_100_m': rep.distance_0_100_m,
           'top_speed_m_per_s': rep.top_speed_m_per_s, 'top_speed_gear': rep.top_speed_gear,
           'max_grade': max(g.max_grade for g in rep.gears)}
    for g in rep.gears:
        out[f'gear_{g.gear}_max_speed_m_per_s'] = g.max_speed_m_per_s
        out[f'gear_{g.gear}_max_grade'] = g.max_grade
    return out


def drive_cycle_kpis(config: VehicleConfig, options: Mapping, point_id: int) -> Dict[str, Any]:
    from vehicle_longdyn.driver import drive_cycle, DriverParams
    params = DriverParams(control_rate_hz=options['control_rate_hz'],
                          physics_rate_hz=config.simulation.physics_rate_hz)
    res = drive_cycle(config, options['time_s'], options['speed_m_per_s'], params=params)
    rep = res.report
    out = {'duration_s': float(res.time_s[-1]), 'distance_m': res.distance_m,
           'rms_error_m_per_s': rep.rms_error_m_per_s,
           'max_error_m_per_s': rep.max_error_m_per_s,
           'violation_count': rep.violation_count,
           'violation_duration_s': rep.violation_duration_s}
    out.update(_energies(res.energy))
    out.update(_consumption(config, res.energy, res.distance_m))
    return out


def _coast_duration_s(config: VehicleConfig, v0: float, v1: float, grade: float) -> float:
    """An upper bound of the coast time from v0 to v1 (tail wind, downhill), for the run."""
    m, g = config.vehicle.mass_kg, config.environment.gravity_m_per_s2
    m_eq = neutral_equivalent_mass_kg(config)                                      # (3.172)
    v = np.linspace(v1, v0, 400)
    wind = config.environment.wind_speed_m_per_s
    v_air = np.maximum(v - wind, 0.0)
    force = (config.road_load_f0_n + config.rolling_resistance.f1_s_per_m * m * g * v
             + config.aero_coefficient * v_air ** 2 - m * g * math.sin(math.atan(abs(grade))))
    if np.any(force <= 0.0):
        raise ValueError(f'coastdown: the vehicle does not slow down from {v0:g} to '
                         f'{v1:g} m/s (grade {grade:g}, wind {wind:g} m/s)')
    from scipy.integrate import trapezoid   # np.trapezoid is numpy >= 2 (noble has 1.26)
    return float(trapezoid(m_eq / force, v))


def coastdown_kpis(config: VehicleConfig, options: Mapping, point_id: int) -> Dict[str, Any]:
    from vehicle_longdyn.coastdown import CoastRun, fit_coastdown
    from vehicle_longdyn.physics.model import constant_inputs, simulate
    v0, v1 = options['start_speed_m_per_s'], options['end_speed_m_per_s']
    grade, rate = options['grade'], options['rate_hz']
    sd_v, sd_f = options['speed_sigma_m_per_s'], options['force_sigma_n']
    m, r, g = config.vehicle.mass_kg, config.vehicle.wheel_radius_m, \
        config.environment.gravity_m_per_s2
    duration = 1.2 * _coast_duration_s(config, v0, v1, grade) + 5.0
    rng = np.random.default_rng([int(options['seed']), int(point_id)])
    wind_deg = config.environment.wind_direction_deg
    runs = []
    for k in range(int(options['runs'])):
        direction = 1 if k % 2 == 0 else -1
        flat = {'initial.speed': v0, 'initial.gear': 0}
        if direction < 0:      # the other way along the track: the wind turns round
            flat['environment.wind_direction_deg'] = wind_deg + (180.0 if wind_deg <= 180.0
                                                                 else -180.0)
        cfg = config_from_flat(flat, config)
        res = simulate(cfg, constant_inputs(duration, gear=0, road_grade=grade * direction),
                       physics_rate_hz=config.simulation.physics_rate_hz, output_rate_hz=rate)
        below = np.flatnonzero(res.speed_m_per_s < v1)
        end = int(below[0]) if below.size else res.speed_m_per_s.size
        v = res.speed_m_per_s[:end] + rng.normal(0.0, sd_v, end)
        w = res.wheel_speed_rad_per_s[:end] + rng.normal(0.0, sd_v / r, end)
        f = res.tractive_force_n[:end] + rng.normal(0.0, sd_f, end)
        runs.append(CoastRun(res.time_s[:end], v, mass_kg=m, direction=direction,
                             wheel_speed_rad_per_s=w, tractive_force_n=f,
                             label=f'virtual run {k + 1}'))
    # the simulator's tractive_force slows only the rotating parts (coastdown.inertia)
    fit = fit_coastdown(runs, mass_kg=m, wheel_radius_m=r, force_signal='rotating')
    truth = {'f0_n': config.road_load_f0_n,
             'f1_n_s_per_m': config.rolling_resistance.f1_s_per_m * m * g,
             'c_n_s2_per_m2': config.aero_coefficient,
             'rotating_inertia_kg_m2': neutral_rotating_inertia_kg_m2(config)}   # (3.172)
    inertia = fit.rotating_inertia_kg_m2

    def rel(value, true):
        return None if value is None or true == 0.0 else (value - true) / true
    out = {'f0_n': fit.f0_n, 'f1_n_s_per_m': fit.f1_n_s_per_m,
           'c_n_s2_per_m2': fit.c_n_s2_per_m2, 'rotating_inertia_kg_m2': inertia}
    out.update((f'true_{k}', v) for k, v in truth.items())
    out.update(f0_rel_error=rel(fit.f0_n, truth['f0_n']),
               c_rel_error=rel(fit.c_n_s2_per_m2, truth['c_n_s2_per_m2']),
               rotating_inertia_rel_error=rel(inertia, truth['rotating_inertia_kg_m2']),
               f1_error_n_s_per_m=fit.f1_n_s_per_m - truth['f1_n_s_per_m'],
               run_count=fit.runs,
               precision_passed=None if fit.precision.passed is None
               else float(fit.precision.passed))
    return out


def replay_kpis(config: VehicleConfig, options: Mapping, point_id: int) -> Dict[str, Any]:
    from vehicle_longdyn.physics.model import simulate
    res = simulate(config, options['pedals'], physics_rate_hz=config.simulation.physics_rate_hz,
                   output_rate_hz=options.get('output_rate_hz') or SimSettings().rate_hz)
    duration = float(res.time_s[-1])
    distance = float(res.distance_m[-1])
    out = {'duration_s': duration, 'distance_m': distance,
           'max_speed_m_per_s': float(np.max(res.speed_m_per_s)),
           'mean_speed_m_per_s': distance / duration if duration > 0 else None}
    out.update(_energies(res.energy))
    out.update(_consumption(config, res.energy, distance))
    return out


TASK_FUNCTIONS = {'performance': performance_kpis, 'drive_cycle': drive_cycle_kpis,
                  'coastdown': coastdown_kpis, 'replay': replay_kpis}


def _one_line(exc: BaseException) -> str:
    text = ' '.join(str(exc).split()) or type(exc).__name__
    return f'{type(exc).__name__}: {text}'


def run_point(flat: Mapping[str, Any], tasks, point_id: int) -> List[Dict[str, Any]]:
    """The rows of one point: ``{'task', 'kpis', 'error', 'config_sha256'}`` per task."""
    try:
        config = config_from_flat(dict(flat))
        # The sim node's rate_hz (a node setting, not the vehicle's) is the replay output rate.
        sim = SIM_SETTINGS.from_flat({k: v for k, v in flat.items() if k in SIM_SETTINGS.names})
    except ValueError as exc:           # ConfigError, ParameterError: a rule between values
        sha = config_sha256(flat)
        return [dict(task=t.name, kpis={}, error=_one_line(exc), config_sha256=sha)
                for t in tasks]
    sha = config_sha256(to_flat(config))
    rows = []
    for task in tasks:
        options = dict(task.options)
        if task.kind == 'replay':
            options.setdefault('output_rate_hz', sim.rate_hz)
        try:
            kpis = TASK_FUNCTIONS[task.kind](config, options, point_id)
            row = dict(kpis={k: _value(v) for k, v in kpis.items()}, error=None)
        except Exception as exc:  # noqa: BLE001 - a failed run is an error row, the study goes on
            row = dict(kpis={}, error=_one_line(exc))
        rows.append(dict(row, task=task.name, config_sha256=sha))
    return rows


def run_chunk(chunk: Mapping[str, Any]) -> Dict[str, Any]:
    """Compute a group of points; returns ``{'rows': [...], 'seconds': compute time}``.

    ``chunk``: ``bases`` (label -> dotted parameters), ``fixed`` (``set``), ``tasks``
    (:class:`~vehicle_longdyn.sweeps.study.Task` s) and ``points``: ``(point_id, base,
    values, factor_values, task_names)`` each.
    """
    start = time.perf_counter()
    version, worker = package_version(), worker_id()
    tasks = {t.name: t for t in chunk['tasks']}
    rows = []
    for point_id, base, values, factor_values, names in chunk['points']:
        flat = dict(chunk['bases'][base])
        flat.update(chunk['fixed'])
        flat.update(values)
        for row in run_point(flat, [tasks[n] for n in names], point_id):
            kpis = row.pop('kpis')
            rows.append(dict(point_id=point_id, task=row['task'], base=base, **factor_values,
                             **kpis, error=row['error'], config_sha256=row['config_sha256'],
                             package_version=version, worker=worker))
    return {'rows': rows, 'seconds': time.perf_counter() - start}
