"""Performance analyses of a whole vehicle config (Mashadi & Crolla 3.7-3.13): best shift
points (3.7.5), the 0-100 km/h run of the equivalent-mass model with shift interruptions
(3.7.3), the driveline efficiency from measured torques and the performance report.

The WOT forces and the equivalent mass (3.130-3.132) are :mod:`.wot_forces`, the balance points
(3.109-3.112), gradeability (3.140-3.144) and the power split (3.114-3.116) :mod:`.grades`.
The torque of the engine or motor always comes from the simulator's own functions
(:func:`vehicle_longdyn.physics.model.wot_torque_nm`): one source of truth for the WOT curve,
the mt part-throttle factor at full throttle, the electric envelope and the rev limiter. The
analyses idealise the tyre as rigid (no slip) and ignore load transfer - the textbook model of
sections 3.5-3.9. The simulator with the Magic Formula tyre differs from them by the slip
(a few %) and by traction-limited launches; ``test/test_performance_vs_sim.py`` bounds both.

Results are frozen dataclasses; speeds in m/s, forces in N, powers in W, grades rise/run.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Optional, Sequence, Tuple

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from vehicle_longdyn.analysis.grades import balance_point, balance_points, gradeability
from vehicle_longdyn.analysis.wot_forces import (equivalent_mass, kinematic_speed_m_per_s,
                                                 SPEED_100_KMH_M_PER_S, WotCurves)
from vehicle_longdyn.physics.model import max_source_speed_rad_per_s
from vehicle_longdyn.physics.params import VehicleConfig
from vehicle_longdyn.physics.sources import LIMITER_START


# --------------------------------------------------------------------------------------------
# Best shift points (3.7.5)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ShiftPoint:
    """Best upshift for WOT acceleration from ``from_gear`` to ``from_gear + 1``.

    Attributes
    ----------
    speed_m_per_s : vehicle speed of the shift.
    engine_speed_before_rad_per_s, engine_speed_after_rad_per_s : engine speed in the two gears.
    limit : ``'crossing'`` (the accelerations of the two gears are equal there) or
        ``'rev_limit'`` (the lower gear accelerates harder up to the rev limiter, so it is held
        to where the limiter starts) or ``'hold'`` (the lower gear is balance-limited and
        better at every speed it reaches: never upshift, ``speed_m_per_s`` is ``inf``).
    """

    from_gear: int
    to_gear: int
    speed_m_per_s: float
    engine_speed_before_rad_per_s: float
    engine_speed_after_rad_per_s: float
    limit: str


def optimal_shift_points(config: VehicleConfig) -> Tuple[ShiftPoint, ...]:
    """Upshift speeds that maximise WOT acceleration (3.7.5).

    The acceleration in gear i is ``a_i(v) = (F_T,i(v) - F_R(v)) / m_eq,i`` with the
    equivalent mass of the gear (3.130-3.132). Holding gear i is best while
    ``a_i > a_{i+1}``; the best shift is where the two curves cross, or at the start of the
    rev limiter (``LIMITER_START w_max``) if gear i is better all the way there. Only speeds
    gear i can reach count (up to its balance point).
    """
    curves = WotCurves(config, 0.0)
    r = config.vehicle.wheel_radius_m
    out = []
    for gear in range(1, config.n_gears):
        m_lo = equivalent_mass(config, gear).equivalent_mass_kg
        m_hi = equivalent_mass(config, gear + 1).equivalent_mass_kg

        def gain(v, gear=gear, m_lo=m_lo, m_hi=m_hi):
            a_lo = (curves.force(gear, v) - curves.road_load(v)) / m_lo
            a_hi = (curves.force(gear + 1, v) - curves.road_load(v)) / m_hi
            return a_lo - a_hi

        lim = balance_point(config, gear)
        if lim.limit == 'kinematic':
            v_top = LIMITER_START * lim.kinematic_speed_m_per_s
        else:
            v_top = lim.max_speed_m_per_s
        speeds = np.linspace(0.0, v_top, 801)
        values = np.array([gain(v) for v in speeds])
        # the first speed from which the higher gear is better for good
        bad = np.flatnonzero(values > 0.0)
        if lim.limit == 'balance' and (bad.size == 0 or bad[-1] == len(speeds) - 1):
            v_shift, limit = math.inf, 'hold'
        elif bad.size == 0 or bad[-1] == len(speeds) - 1:
            v_shift, limit = v_top, 'rev_limit'
        else:
            i = bad[-1]
            v_shift = brentq(gain, speeds[i], speeds[i + 1], xtol=1e-12, rtol=1e-14)
            limit = 'crossing'
        out.append(ShiftPoint(gear, gear + 1, float(v_shift),
                              config.overall_ratio(gear) * v_shift / r,
                              config.overall_ratio(gear + 1) * v_shift / r, limit))
    return tuple(out)


# --------------------------------------------------------------------------------------------
# WOT acceleration run (3.7.3, 3.126-3.132)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class WotRun:
    """WOT acceleration from rest of the equivalent-mass model with shifts.

    Arrays are sampled on the solver's dense output every ``sample_dt_s``. ``gear`` is 0
    while a shift interrupts the drive. ``shifts`` holds ``(time_s, from_gear, to_gear)`` of
    every upshift (the start of the interruption). ``time_to_target_s`` and
    ``distance_to_target_m`` are ``None`` if the target speed is never reached.
    """

    time_s: np.ndarray
    speed_m_per_s: np.ndarray
    distance_m: np.ndarray
    acceleration_m_per_s2: np.ndarray
    gear: np.ndarray
    shifts: Tuple[Tuple[float, int, int], ...]
    shift_speeds_m_per_s: Tuple[float, ...]
    target_speed_m_per_s: float
    time_to_target_s: Optional[float]
    distance_to_target_m: Optional[float]


def wot_run(config: VehicleConfig, *, target_speed_m_per_s: float = SPEED_100_KMH_M_PER_S,
            shift_speeds_m_per_s: Optional[Sequence[float]] = None,
            duration_s: Optional[float] = None, sample_dt_s: float = 0.01,
            grade: float = 0.0) -> WotRun:
    """Integrate WOT from rest, ``m_eq,i v' = F_T,i(v) - F_R(v)`` (3.126, 3.132), with shifts.

    Phases, as in the simulator: in first gear below the launch speed the clutch slips and
    passes the WOT torque at the launch speed while the engine's inertia does not load the
    wheels; engaged in gear i the equivalent mass is ``m_eq,i``; at the shift speed of gear
    i the drive is interrupted for the shift time of the pair (``gearbox.shift_time``) with
    the neutral equivalent mass (3.172) while the road load keeps acting (3.7.3).

    Parameters
    ----------
    config : the vehicle.
    target_speed_m_per_s : speed whose time and distance are reported (default 100 km/h).
    shift_speeds_m_per_s : vehicle speed of each upshift (n_gears - 1 values); default the
        :func:`optimal_shift_points`.
    duration_s : integrate this long (default: until the target speed, or 120 s). A run
        also ends where the rev limiter starts in a gear it does not leave.
    sample_dt_s : spacing of the returned samples.
    grade : road grade (rise/run).
    """
    curves = WotCurves(config, grade)
    n_gears = config.n_gears
    if shift_speeds_m_per_s is None:
        shift_speeds_m_per_s = [sp.speed_m_per_s for sp in optimal_shift_points(config)]
    shift_speeds = [float(v) for v in shift_speeds_m_per_s]
    if len(shift_speeds) != n_gears - 1:
        raise ValueError(f'shift_speeds_m_per_s has {len(shift_speeds)} values: allowed '
                         f'{n_gears - 1} (one per upshift)')
    r = config.vehicle.wheel_radius_m
    m_neutral = equivalent_mass(config, 0).equivalent_mass_kg
    t_end = 120.0 if duration_s is None else float(duration_s)

    t0, y0 = 0.0, np.array([0.0, 0.0])
    pieces = []
    shifts = []
    gear = 1
    t_target = s_target = None
    while t0 < t_end:
        # ---- drive in `gear` (with launch slip where n v / r < w_launch)
        m_eq = equivalent_mass(config, gear).equivalent_mass_kg
        n = config.overall_ratio(gear)

        def rhs(_t, y, gear=gear, m_eq=m_eq, n=n):
            v = y[0]
            slipping = n * v / r < curves.w_min
            mass = m_neutral if slipping else m_eq
            acc = (curves.force(gear, v) - curves.road_load(v)) / mass
            if v <= 0.0 and acc < 0.0:
                acc = 0.0          # cannot start backwards
            return [acc, v]

        def at_target(_t, y):
            return y[0] - target_speed_m_per_s
        at_target.terminal = duration_s is None

        v_lim = LIMITER_START * kinematic_speed_m_per_s(config, gear)
        if gear < n_gears and shift_speeds[gear - 1] <= v_lim * (1.0 + 1e-9):
            v_lim = math.inf              # the upshift comes first

        def at_limit(_t, y, v_lim=v_lim):
            return y[0] - v_lim           # the rev limiter: the run ends in this gear
        at_limit.terminal = True
        at_limit.direction = 1
        events = [at_target, at_limit]
        if gear < n_gears:
            def at_shift(_t, y, v_s=shift_speeds[gear - 1]):
                return y[0] - v_s
            at_shift.terminal = True
            at_shift.direction = 1
            events.append(at_shift)
        sol = solve_ivp(rhs, (t0, t_end), y0, events=events, dense_output=True,
                        rtol=1e-9, atol=1e-9, method='RK45', max_step=0.5)
        pieces.append((sol, gear, t0, sol.t[-1]))
        if sol.t_events[0].size and t_target is None:
            t_target, s_target = float(sol.t_events[0][0]), float(sol.y_events[0][0][1])
        t0, y0 = sol.t[-1], sol.y[:, -1].copy()
        shifted = gear < n_gears and sol.t_events[2].size > 0 and not sol.t_events[1].size
        if not shifted or (duration_s is None and t_target is not None):
            break
        # ---- shift: drive interrupted, road load acting on the neutral equivalent mass
        shifts.append((float(t0), gear, gear + 1))
        t_shift = config.shift_time_s(gear, gear + 1)
        if t_shift > 0.0:
            def rhs_n(_t, y):
                return [-curves.road_load(y[0]) / m_neutral, y[0]]
            sol = solve_ivp(rhs_n, (t0, min(t0 + t_shift, t_end)), y0, dense_output=True,
                            rtol=1e-9, atol=1e-9, method='RK45', events=at_target)
            pieces.append((sol, 0, t0, sol.t[-1]))
            if sol.t_events[0].size and t_target is None:
                t_target, s_target = float(sol.t_events[0][0]), float(sol.y_events[0][0][1])
            t0, y0 = sol.t[-1], sol.y[:, -1].copy()
        gear += 1

    t_stop = t0
    times = np.arange(0.0, t_stop + 1e-12, sample_dt_s)
    speed = np.empty_like(times)
    dist = np.empty_like(times)
    gears = np.zeros(times.shape, dtype=np.int64)
    for sol, g, ta, tb in pieces:
        sel = (times >= ta) & (times <= tb)
        if sel.any():
            y = sol.sol(times[sel])
            speed[sel], dist[sel], gears[sel] = y[0], y[1], g
    acc = np.empty_like(times)
    for k, (v, g) in enumerate(zip(speed, gears)):
        if g == 0:
            acc[k] = -curves.road_load(v) / m_neutral
        else:
            slipping = config.overall_ratio(g) * v / r < curves.w_min
            mass = m_neutral if slipping else equivalent_mass(config, g).equivalent_mass_kg
            acc[k] = (curves.force(g, v) - curves.road_load(v)) / mass
    return WotRun(times, speed, dist, acc, gears, tuple(shifts), tuple(shift_speeds),
                  float(target_speed_m_per_s), t_target, s_target)


def shift_speed_sweep(config: VehicleConfig, engine_fractions=None, *,
                      target_speed_m_per_s: float = SPEED_100_KMH_M_PER_S):
    """Time to the target speed against a common upshift engine speed (3.7.5).

    This is the textbook's best-shift-point figure.
    Every upshift happens at ``fraction * LIMITER_START * w_max``. Returns
    ``(fractions, times)``; ``nan`` where the target is not reached.
    """
    if engine_fractions is None:
        engine_fractions = np.linspace(0.4, 1.0, 25)
    w_top = LIMITER_START * max_source_speed_rad_per_s(config)
    r = config.vehicle.wheel_radius_m
    times = []
    for frac in engine_fractions:
        shifts = [frac * w_top * r / config.overall_ratio(g) for g in range(1, config.n_gears)]
        run = wot_run(config, target_speed_m_per_s=target_speed_m_per_s,
                      shift_speeds_m_per_s=shifts)
        times.append(math.nan if run.time_to_target_s is None else run.time_to_target_s)
    return np.asarray(engine_fractions, dtype=float), np.asarray(times)


# --------------------------------------------------------------------------------------------
# Driveline efficiency from a wheel-torque test (Examples 3.13.2-3.13.3)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class DrivelineEfficiency:
    """Driveline efficiency from a test.

    Attributes
    ----------
    efficiency : ``eta = T_w / (n T_e)`` with the rolling resistance handled as stated.
    efficiency_ignoring_rolling_resistance : the naive ratio of the measured torques.
    wheel_torque_nm : the driveline's output torque used for ``efficiency``.
    loss_power_w : driveline loss ``(1 - eta) T_e w_e`` at the test speed (0 if no speed).
    """

    efficiency: float
    efficiency_ignoring_rolling_resistance: float
    wheel_torque_nm: float
    loss_power_w: float


def driveline_efficiency(*, engine_torque_nm: float, wheel_torque_nm: float,
                         overall_ratio: float, rolling_resistance_n: float = 0.0,
                         wheel_radius_m: float = 0.0,
                         engine_speed_rad_per_s: float = 0.0) -> DrivelineEfficiency:
    """Overall driveline efficiency from a steady wheel-torque test (3.195-3.196).

    Forward flow ``T_w = eta n T_e`` (3.196), so ``eta = T_w / (n T_e)``.

    * Without rolling resistance (Example 3.13.2): the wheel torque is measured at the hub
      (hub dynamometer, or wheels off the ground), ``rolling_resistance_n = 0``.
    * With rolling resistance (Example 3.13.3): the torque is measured at the road or the
      roller (chassis dynamometer), downstream of the tyre, so the tyre's rolling resistance
      ``F_RR`` has already been taken out of it. That loss belongs to the tyre, not the
      driveline (docs/model.md#ratios-and-efficiency: unloaded friction is inside rolling
      resistance), so the
      driveline output is ``T_w = T_measured + r F_RR`` and ``eta = (T_meas + r F_RR) / (n T_e)``;
      the naive ratio under-estimates eta.

    Parameters
    ----------
    engine_torque_nm : engine torque T_e, N m (> 0).
    wheel_torque_nm : measured wheel (or roller-equivalent) torque, N m.
    overall_ratio : n = n_g n_f.
    rolling_resistance_n : rolling resistance of the driven tyres during the test, N.
    wheel_radius_m : r, m (needed when ``rolling_resistance_n`` > 0).
    engine_speed_rad_per_s : optional, for the loss power.
    """
    for name, value in (('engine_torque_nm', engine_torque_nm),
                        ('overall_ratio', overall_ratio)):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f'{name} = {value!r} is invalid: allowed > 0')
    if not math.isfinite(wheel_torque_nm):
        raise ValueError(f'wheel_torque_nm = {wheel_torque_nm!r} is invalid: allowed finite')
    if not (math.isfinite(rolling_resistance_n) and rolling_resistance_n >= 0.0):
        raise ValueError(f'rolling_resistance_n = {rolling_resistance_n!r} is invalid: '
                         'allowed >= 0 N')
    if rolling_resistance_n > 0.0 and not (wheel_radius_m > 0.0):
        raise ValueError(f'wheel_radius_m = {wheel_radius_m!r} is invalid: allowed > 0 m '
                         'when rolling_resistance_n > 0')
    naive = wheel_torque_nm / (overall_ratio * engine_torque_nm)
    t_w = wheel_torque_nm + wheel_radius_m * rolling_resistance_n
    eta = t_w / (overall_ratio * engine_torque_nm)                          # (3.196)
    if not 0.0 < eta <= 1.0:
        raise ValueError(f'efficiency = {eta:.6g} from T_w = {t_w:g} N m, n = '
                         f'{overall_ratio:g}, T_e = {engine_torque_nm:g} N m is invalid: '
                         'allowed 0 < eta <= 1 (check the units and the ratio)')
    loss = (1.0 - eta) * engine_torque_nm * engine_speed_rad_per_s
    return DrivelineEfficiency(eta, naive, t_w, loss)


# --------------------------------------------------------------------------------------------
# The report behind the `performance` CLI
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class GearSummary:
    """One gear of :class:`PerformanceReport`."""

    gear: int
    max_speed_m_per_s: float
    limit: str
    max_grade: float
    max_grade_speed_m_per_s: float
    equivalent_mass_kg: float
    grade_limit: str = 'tractive'


PERFORMANCE_MODEL = ('rigid tyre (no slip), no load transfer, equivalent mass per gear '
                     '(Mashadi & Crolla 3.7-3.11); grades capped by the tyre adhesion; 0-100 km/h '
                     'at WOT with the best shifts and the shift time of the config')
"""The assumptions of :func:`performance_report`, printed and in its JSON (``model``)."""


@dataclass(frozen=True)
class PerformanceReport:
    """Everything ``performance`` prints (:meth:`to_json`: docs/interfaces.md#performance-json)."""

    top_speed_m_per_s: float
    top_speed_gear: int
    time_0_100_s: Optional[float]
    distance_0_100_m: Optional[float]
    gears: Tuple[GearSummary, ...]
    shift_points: Tuple[ShiftPoint, ...]
    wot: WotRun = field(repr=False)
    mass_kg: Optional[float] = None
    steady_consumption: tuple = ()      # analysis.consumption.SteadyConsumption per speed

    def to_json(self) -> dict:
        """Everything the ``performance`` table prints, in SI (``null`` = not reached/never)."""
        shifts = {s.from_gear: s for s in self.shift_points}

        def finite(value):
            return float(value) if value is not None and math.isfinite(value) else None

        def shift(s):
            return None if s is None else {
                'from_gear': s.from_gear, 'to_gear': s.to_gear,
                'speed_m_per_s': finite(s.speed_m_per_s),
                'engine_speed_before_rad_per_s': finite(s.engine_speed_before_rad_per_s),
                'engine_speed_after_rad_per_s': finite(s.engine_speed_after_rad_per_s),
                'limit': s.limit}

        return {
            'mass_kg': self.mass_kg,
            'top_speed_m_per_s': self.top_speed_m_per_s,
            'top_speed_gear': self.top_speed_gear,
            'time_0_100_s': self.time_0_100_s,
            'distance_0_100_m': self.distance_0_100_m,
            'gears': [{'gear': g.gear, 'max_speed_m_per_s': g.max_speed_m_per_s,
                       'limit': g.limit, 'max_grade': g.max_grade,
                       'max_grade_limit': g.grade_limit,
                       'max_grade_speed_m_per_s': g.max_grade_speed_m_per_s,
                       'equivalent_mass_kg': g.equivalent_mass_kg,
                       'equivalent_mass_ratio': (g.equivalent_mass_kg / self.mass_kg
                                                 if self.mass_kg else None),
                       'best_upshift': shift(shifts.get(g.gear))} for g in self.gears],
            'model': PERFORMANCE_MODEL,
            'steady_consumption': [row.as_dict() for row in self.steady_consumption],
        }


def performance_report(config: VehicleConfig) -> PerformanceReport:
    """Per-gear limits and gradeability, top speed, and 0-100 km/h with the best shifts."""
    limits = balance_points(config)
    gears = tuple(GearSummary(lim.gear, lim.max_speed_m_per_s, lim.limit,
                              (gr := gradeability(config, lim.gear)).max_grade,
                              gr.speed_m_per_s,
                              equivalent_mass(config, lim.gear).equivalent_mass_kg, gr.limit)
                  for lim in limits)
    top = max(limits, key=lambda lim: lim.max_speed_m_per_s)
    shifts = optimal_shift_points(config)
    run = wot_run(config, shift_speeds_m_per_s=[s.speed_m_per_s for s in shifts])
    from vehicle_longdyn.analysis.consumption import steady_speed_consumption
    return PerformanceReport(top.max_speed_m_per_s, top.gear, run.time_to_target_s,
                             run.distance_to_target_m, gears, shifts, run,
                             mass_kg=config.vehicle.mass_kg,
                             steady_consumption=tuple(steady_speed_consumption(config)))
