"""What a drive cycle costs: L/100 km and CO2 g/km, or Wh/km, for the cycle and per phase.

Inputs are the cumulative series of a run on one time base (``SimResult`` columns): distance
(m), fuel (g) and the energy drawn from the battery (J, net of regeneration: the SOC drop times
the capacity, SOC being energy-based, so the battery's resistive loss is included).  Phase
values are differences of the cumulative series at the phase boundaries (linear interpolation
in time, exact on an output grid that contains the boundaries).

* fuel: ``L/100 km = fuel_g / (1000 rho) / (d_km / 100)``, ``CO2 g/km = fuel_L * CO2_per_L /
  d_km`` with the fuel's density and CO2 per litre (:data:`~vehicle_longdyn.physics.fuel.FUELS`);
* battery: ``Wh/km = E_battery / 3600 / d_km``; at the plug ``Wh/km / charger_efficiency``,
  the charger efficiency covering the path from the socket into the battery.

Phases (:data:`CYCLE_PHASES`) as the regulations define them: WLTC class 3b (UN GTR 15)
low 0-589 s, medium 589-1022 s, high 1022-1477 s, extra high 1477-1800 s; UDDS (40 CFR 86,
appendix I) the cold-start transient phase 0-505 s and the stabilized phase 505 s to the
end; NEDC (UN R83) urban ECE 0-780 s, extra-urban EUDC 780-1180 s; US06 (40 CFR 600.115,
the 5-cycle method's two bags) city 0-130 s and 495 s to the end, highway 130-495 s.  A phase
named more than once (US06 city) is one row over all its spans.  HWFET is one phase (one
bag).  The FTP-75's hot-start phase repeats the UDDS's first 505 s after a 10 min soak: the
model has no thermal state, so its figures would be the cold phase's and it is not reported
(nor is the FTP's 43/57 cold/hot weighting).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

import numpy as np

from vehicle_longdyn.interfaces import KM_PER_H_TO_M_PER_S
from vehicle_longdyn.physics.fuel import FUELS

J_PER_WH = 3600.0
J_PER_KWH = 3.6e6
CYCLE_PHASES = {
    'wltc_class3b': (('low', 0.0, 589.0), ('medium', 589.0, 1022.0),
                     ('high', 1022.0, 1477.0), ('extra_high', 1477.0, 1800.0)),
    'udds': (('cold_transient', 0.0, 505.0), ('stabilized', 505.0, None)),
    'nedc': (('urban', 0.0, 780.0), ('extra_urban', 780.0, None)),
    'us06': (('city', 0.0, 130.0), ('highway', 130.0, 495.0), ('city', 495.0, None)),
}


@dataclass(frozen=True)
class PhaseConsumption:
    """Figures of one phase (or of the whole cycle, ``name == 'cycle'``); None when the run
    has no such source (no fuel model, no battery) or the phase has no distance.  ``spans``
    are the phase's time spans (one, or several for a phase such as US06 city);
    ``start_s``/``end_s`` the first start and the last end."""

    name: str
    start_s: float
    end_s: float
    distance_km: float
    fuel_g: Optional[float] = None
    fuel_l: Optional[float] = None
    l_per_100km: Optional[float] = None
    co2_g_per_km: Optional[float] = None
    battery_wh: Optional[float] = None
    battery_wh_per_km: Optional[float] = None
    plug_wh_per_km: Optional[float] = None
    spans: Tuple[Tuple[float, float], ...] = ()

    def as_dict(self) -> dict:
        out = dict(self.__dict__)
        out['spans'] = [list(span) for span in self.spans]
        return out


def phases_of(cycle_name: str, duration_s: float) -> Tuple[Tuple[str, float, float], ...]:
    """The phases of a shipped cycle clipped to ``duration_s``; other cycles: none."""
    out = []
    for name, start, end in CYCLE_PHASES.get(cycle_name, ()):
        end = duration_s if end is None else min(end, duration_s)
        if end > start:
            out.append((name, start, end))
    return tuple(out)


def _per_km(value, km):
    return None if value is None or km <= 0.0 else value / km


def consumption(time_s, distance_m, *, fuel_g=None, fuel_type: str = 'petrol',
                battery_energy_j=None, charger_efficiency: float = 0.9,
                phases: Sequence[Tuple[str, float, float]] = ()):
    """Whole-cycle figures, then one :class:`PhaseConsumption` per phase name (a list, in
    the order of first appearance; the spans of a name are added up)."""
    if not 0.0 < charger_efficiency <= 1.0:
        raise ValueError(f'charger_efficiency = {charger_efficiency!r} is invalid: allowed > 0 '
                         'and <= 1')
    t = np.asarray(time_s, dtype=float)
    series = {'d': np.asarray(distance_m, dtype=float)}
    if fuel_g is not None:
        series['f'] = np.asarray(fuel_g, dtype=float)
        fuel = FUELS[fuel_type]
    if battery_energy_j is not None:
        series['b'] = np.asarray(battery_energy_j, dtype=float)
    spans = {'cycle': [(float(t[0]), float(t[-1]))]}
    for name, start, end in phases:
        spans.setdefault(name, []).append((float(start), float(end)))
    out = []
    for name, parts in spans.items():
        delta = {k: sum(float(np.interp(end, t, v) - np.interp(start, t, v))
                        for start, end in parts)
                 for k, v in series.items()}
        km = delta['d'] / 1000.0
        row = dict(name=name, start_s=parts[0][0], end_s=parts[-1][1], distance_km=km,
                   spans=tuple(parts))
        if 'f' in delta:
            litres = delta['f'] / (1000.0 * fuel.density_kg_per_l)
            row.update(fuel_g=delta['f'], fuel_l=litres,
                       l_per_100km=_per_km(100.0 * litres, km),
                       co2_g_per_km=_per_km(litres * fuel.co2_g_per_l, km))
        if 'b' in delta:
            wh = delta['b'] / J_PER_WH
            per_km = _per_km(wh, km)
            row.update(battery_wh=wh, battery_wh_per_km=per_km,
                       plug_wh_per_km=None if per_km is None else per_km / charger_efficiency)
        out.append(PhaseConsumption(**row))
    return out


def result_consumption(config, result, phases=()):
    """:func:`consumption` of a :class:`~vehicle_longdyn.physics.records.SimResult` with its
    config: fuel for an engine with a fuel model, battery energy for an electric car."""
    kwargs = {}
    if config.powertrain_type == 'electric':
        cap_j = config.battery.capacity_kwh * J_PER_KWH
        kwargs['battery_energy_j'] = (config.battery.initial_soc
                                      - np.asarray(result.battery_soc)) * cap_j
        kwargs['charger_efficiency'] = config.electrical.charger_efficiency
    elif config.engine.fuel_model != 'none':
        kwargs['fuel_g'] = result.fuel_g
        kwargs['fuel_type'] = config.engine.fuel_type
    return consumption(result.time_s, result.distance_m, phases=phases, **kwargs)


def consumption_text(config, rows) -> str:
    """The lines a tool prints after its report (nothing for an engine without a fuel
    model): a heading and one indented line per row."""
    if config.powertrain_type != 'electric' and config.engine.fuel_model == 'none':
        return ''
    lines = ['  ' + line for line in format_consumption(rows).splitlines()]
    return '\nConsumption:\n' + '\n'.join(lines)


def format_consumption(rows) -> str:
    """The printed table: one line per row, the figures the run has."""
    lines = []
    for r in rows:
        when = '+'.join(f'{a:.0f}-{b:.0f}' for a, b in r.spans) if r.spans \
            else f'{r.start_s:.0f}-{r.end_s:.0f}'
        parts = [f'{r.name} {when} s {r.distance_km:.3f} km']
        if r.l_per_100km is not None:
            parts.append(f'{r.l_per_100km:.2f} L/100 km, CO2 {r.co2_g_per_km:.1f} g/km')
        elif r.fuel_g is not None:
            parts.append(f'fuel {r.fuel_g:.1f} g')
        if r.battery_wh_per_km is not None:
            parts.append(f'{r.battery_wh_per_km:.1f} Wh/km at the battery, '
                         f'{r.plug_wh_per_km:.1f} Wh/km at the plug')
        elif r.battery_wh is not None:
            parts.append(f'battery {r.battery_wh:.1f} Wh')
        lines.append(': '.join([parts[0], ', '.join(parts[1:])]) if len(parts) > 1
                     else parts[0])
    return '\n'.join(lines)


STEADY_SPEEDS_KM_PER_H = (50.0, 90.0, 120.0)


@dataclass(frozen=True)
class SteadyConsumption:
    """Consumption at a steady speed on a level road (None where the powertrain has no such
    figure or cannot hold the speed)."""

    speed_km_per_h: float
    road_load_n: float
    gear: Optional[int] = None
    source_speed_rad_per_s: Optional[float] = None
    source_torque_nm: Optional[float] = None
    fuel_g_per_s: Optional[float] = None
    l_per_100km: Optional[float] = None
    co2_g_per_km: Optional[float] = None
    battery_w: Optional[float] = None
    battery_wh_per_km: Optional[float] = None
    plug_wh_per_km: Optional[float] = None

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def steady_speed_consumption(config, speeds_km_per_h=STEADY_SPEEDS_KM_PER_H):
    """Steady-speed consumption on a level road, one :class:`SteadyConsumption` per speed.

    The road load ``F_R(v)`` is met at the wheels; engine: in the gear that burns the least
    fuel among those that keep the engine between idle and its maximum speed and under its
    full-load torque, ``T_e = F_R r / (eta n)``; motor: the single reduction, the battery's
    chemical power at ``battery.initial_soc``. The accessory load is included.
    """
    from vehicle_longdyn.physics.model import (battery_power_w, fuel_rate_g_per_s,
                                               max_source_speed_rad_per_s,
                                               min_source_speed_rad_per_s, road_load_n,
                                               wot_torque_nm)
    r = config.vehicle.wheel_radius_m
    w_lo, w_hi = min_source_speed_rad_per_s(config), max_source_speed_rad_per_s(config)
    electric = config.powertrain_type == 'electric'
    out = []
    for kmh in speeds_km_per_h:
        v = kmh * KM_PER_H_TO_M_PER_S
        f_r = float(road_load_n(config, v))
        best = None
        for gear in range(1, config.n_gears + 1):
            n = config.overall_ratio(gear)
            w = n * v / r
            torque = f_r * r / (config.gear_efficiency(gear) * n)
            if not w_lo <= w <= w_hi or torque > float(wot_torque_nm(config, w)):
                continue
            if electric:
                cost = float(battery_power_w(config, torque, w)[1])
            elif config.engine.fuel_model == 'none':
                cost = 0.0
            else:
                cost = float(fuel_rate_g_per_s(config, w, torque))
            if best is None or cost < best[0]:
                best = (cost, gear, w, torque)
        row = dict(speed_km_per_h=float(kmh), road_load_n=f_r)
        if best is not None:
            cost, gear, w, torque = best
            row.update(gear=gear, source_speed_rad_per_s=w, source_torque_nm=torque)
            if electric:
                wh_km = cost / v * 1000.0 / J_PER_WH     # J/m -> Wh/km
                row.update(battery_w=cost, battery_wh_per_km=wh_km,
                           plug_wh_per_km=wh_km / config.electrical.charger_efficiency)
            elif config.engine.fuel_model != 'none':
                fuel = FUELS[config.engine.fuel_type]
                litres_per_s = cost / (1000.0 * fuel.density_kg_per_l)
                row.update(fuel_g_per_s=cost, l_per_100km=litres_per_s / v * 1e5,
                           co2_g_per_km=litres_per_s * fuel.co2_g_per_l / v * 1e3)
        out.append(SteadyConsumption(**row))
    return out


def format_steady(rows) -> str:
    """One line per steady speed."""
    lines = []
    for r in rows:
        head = f'{r.speed_km_per_h:.0f} km/h (road load {r.road_load_n:.0f} N)'
        if r.gear is None:
            lines.append(f'{head}: not reachable')
        elif r.l_per_100km is not None:
            lines.append(f'{head}: {r.l_per_100km:.2f} L/100 km, CO2 {r.co2_g_per_km:.0f} g/km '
                         f'in gear {r.gear}')
        elif r.battery_wh_per_km is not None:
            lines.append(f'{head}: {r.battery_wh_per_km:.0f} Wh/km at the battery, '
                         f'{r.plug_wh_per_km:.0f} Wh/km at the plug')
        else:
            lines.append(f'{head}: no fuel model (engine.fuel_model none)')
    return '\n'.join(lines)
