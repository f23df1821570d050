"""Dynamic balance points (3.109-3.112), gradeability (3.140-3.144) and the power split
(3.114-3.116) of a whole vehicle config, on the WOT forces of :mod:`.wot_forces`.

Results are frozen dataclasses; speeds in m/s, forces in N, powers in W, grades rise/run.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Optional, Tuple

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from vehicle_longdyn.analysis.wot_forces import (check_gear, kinematic_speed_m_per_s,
                                                 resistance_n, tractive_force_n, WotCurves)
from vehicle_longdyn.interfaces import RPM_TO_RAD_PER_S
from vehicle_longdyn.physics import sources
from vehicle_longdyn.physics.model import axle_peak_force_n
from vehicle_longdyn.physics.params import VehicleConfig
from vehicle_longdyn.physics.sources import LIMITER_START


# --------------------------------------------------------------------------------------------
# Dynamic balance points and the engine-speed check (3.109-3.112)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class GearLimit:
    """Maximum steady speed in one gear at WOT and what limits it.

    Attributes
    ----------
    gear : the gear.
    max_speed_m_per_s : the gear's maximum speed.
    limit : ``'kinematic'`` (the engine/motor speed limit, 3.112) or ``'balance'`` (a
        dynamic balance point F_T = F_R, 3.109-3.111).
    kinematic_speed_m_per_s : ``r w_max / n``.
    balance_speed_m_per_s : the balance point, or ``None`` when the tractive force exceeds
        the resistance up to the speed limit (then the balance lies beyond it).
    engine_speed_rad_per_s : engine speed at the maximum speed.
    grade : the road grade the point was computed for.
    """

    gear: int
    max_speed_m_per_s: float
    limit: str
    kinematic_speed_m_per_s: float
    balance_speed_m_per_s: Optional[float]
    engine_speed_rad_per_s: float
    grade: float = 0.0


def balance_point(config: VehicleConfig, gear: int, grade: float = 0.0) -> GearLimit:
    """Highest steady WOT speed of ``gear`` for any engine model, numerically (3.109-3.112).

    The surplus ``F_T(v) - F_R(v)`` is sampled on ``[0, v_kin]``; the maximum speed is the
    highest speed at which it is still >= 0, refined by Brent's method. If the surplus is
    positive up to where the rev limiter starts cutting torque (``LIMITER_START w_max``), the
    balance point lies beyond the speed limit and the gear is kinematically limited: its
    maximum speed is ``v_kin = r w_max / n`` (3.112). If the vehicle cannot hold any speed in
    this gear on this grade, the maximum speed is 0 (limit ``balance``).
    """
    gear = check_gear(config, gear)
    curves = WotCurves(config, grade)
    v_kin = kinematic_speed_m_per_s(config, gear)
    v_lim = LIMITER_START * v_kin

    def surplus_fast(v):
        return curves.force(gear, v) - curves.road_load(v)

    def surplus(v):      # exact: the model's torque function, for the root itself
        return tractive_force_n(config, gear, v) - curves.road_load(v)

    n = config.overall_ratio(gear)
    r = config.vehicle.wheel_radius_m
    if surplus(v_lim) > 0.0:
        return GearLimit(gear, v_kin, 'kinematic', v_kin, None, n * v_kin / r, grade)
    speeds = np.linspace(0.0, v_lim, 801)[1:]
    values = np.array([surplus_fast(v) for v in speeds])
    ok = np.flatnonzero(values >= 0.0)
    if ok.size == 0:
        return GearLimit(gear, 0.0, 'balance', v_kin, 0.0, 0.0, grade)
    i = ok[-1]
    lo, hi = (speeds[i - 1] if i else 0.0), speeds[min(i + 2, len(speeds) - 1)]
    if surplus(lo) < 0.0 or surplus(hi) > 0.0:   # table and exact curve disagree in sign
        lo, hi = 0.0, v_lim
    v_bal = brentq(surplus, lo, hi, xtol=1e-12, rtol=1e-14)
    return GearLimit(gear, v_bal, 'balance', v_kin, v_bal, n * v_bal / r, grade)


def balance_points(config: VehicleConfig, grade: float = 0.0) -> Tuple[GearLimit, ...]:
    """:func:`balance_point` of every gear."""
    return tuple(balance_point(config, g, grade) for g in range(1, config.n_gears + 1))


def balance_point_quadratic(config: VehicleConfig, gear: int,
                            grade: float = 0.0) -> GearLimit:
    """Balance point in closed form for a quadratic WOT curve (3.109-3.112).

    With ``T(N) = k2 N^2 + k1 N + k0`` (N in rpm, ``N = kappa v``, ``kappa = 60 n / (2 pi r)``)
    the surplus ``eta n T / r - F_R`` is the quadratic ``A v^2 + B v + C`` (3.110) with
    ``A = eta n k2 kappa^2 / r - c``, ``B = eta n k1 kappa / r - f1 m g cos(theta)``,
    ``C = eta n k0 / r - f0 m g cos(theta) - m g sin(theta)``; the balance speed is the root
    where it turns negative (3.111), ``v = (-B - sqrt(B^2 - 4 A C)) / (2 A)`` for ``A < 0``.
    The engine-speed check (3.112): if ``n v / r`` exceeds the speed limit, the gear is
    kinematically limited at ``v_kin``. Needs ``engine.wot_torque_poly`` of degree <= 2,
    ``part_throttle: linear`` (so that WOT is the polynomial itself), no wind.
    """
    gear = check_gear(config, gear)
    eng = config.engine
    if sources.source_of(config) is not sources.ice or not eng.wot_torque_poly \
            or len(eng.wot_torque_poly) > 3 or eng.part_throttle != 'linear':
        raise ValueError('balance_point_quadratic needs powertrain.type ice, '
                         'engine.wot_torque_poly of degree <= 2 and engine.part_throttle '
                         f'linear; got {config.powertrain_type}, '
                         f'{list(eng.wot_torque_poly) or "a table"}, {eng.part_throttle}')
    if config.environment.wind_speed_m_per_s != 0.0:
        raise ValueError(f'environment.wind_speed = {config.environment.wind_speed_m_per_s!r}: '
                         f'the '
                         'closed form needs still air (0 m/s)')
    k0, k1, k2 = (list(reversed(eng.wot_torque_poly)) + [0.0, 0.0])[:3]
    n, r = config.overall_ratio(gear), config.vehicle.wheel_radius_m
    eta = config.gear_efficiency(gear)
    m, g = config.vehicle.mass_kg, config.environment.gravity_m_per_s2
    theta = math.atan(grade)
    kappa = n / r / RPM_TO_RAD_PER_S
    a = eta * n * k2 * kappa ** 2 / r - config.road_load_f2_n_per_m2_per_s2
    b = eta * n * k1 * kappa / r - config.road_load_f1_n_per_m_per_s * math.cos(theta)
    c = eta * n * k0 / r - config.road_load_f0_n * math.cos(theta) \
        - m * g * math.sin(theta)                                               # (3.110)
    v_kin = kinematic_speed_m_per_s(config, gear)
    disc = b * b - 4.0 * a * c
    if a < 0.0:
        v_bal = (-b - math.sqrt(disc)) / (2.0 * a) if disc >= 0.0 else 0.0     # (3.111)
    elif a == 0.0:
        v_bal = -c / b if b < 0.0 else math.inf
    else:
        v_bal = (-b + math.sqrt(disc)) / (2.0 * a) if disc >= 0.0 and c > 0.0 else math.inf
        v_bal = v_bal if b < 0.0 else math.inf
    v_bal = max(v_bal, 0.0)
    if v_bal >= v_kin:                                                          # (3.112)
        return GearLimit(gear, v_kin, 'kinematic', v_kin, None, n * v_kin / r, grade)
    return GearLimit(gear, v_bal, 'balance', v_kin, v_bal, n * v_bal / r, grade)


# --------------------------------------------------------------------------------------------
# Gradeability (3.140-3.144)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class GearGrade:
    """Steepest grade a gear holds at constant speed at WOT.

    Attributes
    ----------
    gear : the gear.
    max_grade : rise/run (0.25 = 25 %); negative if even the level road is too steep.
    speed_m_per_s : the speed at which it is reached.
    limit : ``'tractive'`` (the WOT tractive force, 3.140-3.144) or ``'adhesion'`` (the
        driven tyres' peak force on that grade is lower).
    tractive_grade : the grade the tractive force alone would hold (ignoring adhesion).
    """

    gear: int
    max_grade: float
    speed_m_per_s: float
    limit: str = 'tractive'
    tractive_grade: float = math.nan


def max_grade(config: VehicleConfig, gear: int, speed_m_per_s: float) -> float:
    """Steepest grade held at constant speed in ``gear`` at WOT (3.140-3.144).

    ``F_T - F_A = m g (sin(theta) + f_R cos(theta))`` with ``f_R = f0 + f1 v`` (3.141) gives
    ``theta = asin((F_T - F_A) / (m g sqrt(1 + f_R^2))) - atan(f_R)`` (3.143); the grade is
    ``tan(theta)`` (3.35). Above the wheel's reach (argument > 1) the limit is 90 degrees.
    """
    curves = WotCurves(config, 0.0)
    return _grade_at(curves, check_gear(config, gear), float(speed_m_per_s))


def _grade_at(curves: WotCurves, gear: int, v: float) -> float:
    cfg = curves.config
    m, g = cfg.vehicle.mass_kg, cfg.environment.gravity_m_per_s2
    f_excess = curves.force(gear, v) - curves.aero(v)                   # F_T - F_A (3.140)
    f_r = curves.f0 + curves.f1 * v
    x = f_excess / (m * g * math.sqrt(1.0 + f_r * f_r))
    theta = math.asin(min(max(x, -1.0), 1.0)) - math.atan(f_r)          # (3.143)
    return math.tan(min(theta, math.radians(89.9)))


def adhesion_grade(config: VehicleConfig, speed_m_per_s: float = 0.0) -> float:
    """Steepest grade at constant speed that the driven tyres' adhesion allows.

    On a grade theta the axle loads are the static split of ``m g cos(theta)`` with the
    grade load transfer ``-+ m g sin(theta) h / L`` (front / rear), as in the simulator; the
    driven axle(s) give at most their tyres' peak force, ``n F_peak(Fz_axle / n)`` (the tyre
    model's own peak, docs/model.md#magic-formula; road friction scale included). The grade solves
    ``F_peak(theta) = m g (sin(theta) + f_R cos(theta)) + F_A(v)``. ``inf`` for the rigid
    tyre, which has no adhesion limit.
    """
    if math.isinf(axle_peak_force_n(config, 'front', 1e3)):
        return math.inf          # the rigid tyre: no adhesion limit
    veh = config.vehicle
    m, g = veh.mass_kg, config.environment.gravity_m_per_s2
    transfer = veh.cg_height_m \
        / veh.wheelbase_m if veh.wheelbase_m > 0.0 and veh.cg_height_m > 0.0 \
        else 0.0
    curves = WotCurves(config, 0.0)
    v = float(speed_m_per_s)
    f_aero = curves.aero(v)
    f_r = curves.f0 + curves.f1 * v

    def margin(theta):
        fz = m * g * math.cos(theta)
        dfz = m * g * math.sin(theta) * transfer
        front = fz * veh.front_axle_load_fraction - dfz
        rear = fz * (1.0 - veh.front_axle_load_fraction) + dfz
        peak = {'front': lambda: axle_peak_force_n(config, 'front', front),
                'rear': lambda: axle_peak_force_n(config, 'rear', rear),
                'all': lambda: (axle_peak_force_n(config, 'front', front)
                                + axle_peak_force_n(config, 'rear', rear))}[veh.driven_axle]()
        return peak - m * g * (math.sin(theta) + f_r * math.cos(theta)) - f_aero

    hi = math.radians(80.0)
    if margin(hi) >= 0.0:
        return math.tan(hi)
    lo = -math.radians(30.0)
    if margin(lo) <= 0.0:
        return math.tan(lo)
    return math.tan(brentq(margin, lo, hi, xtol=1e-12))


def gradeability(config: VehicleConfig, gear: int) -> GearGrade:
    """Maximum of :func:`max_grade` over the engaged speed range of ``gear`` (3.144).

    The range runs from the launch speed (the clutch engaged; 0 for idle = launch = 0 and
    for electric drives) to where the rev limiter starts. The result is capped by the
    driven tyres' adhesion (:func:`adhesion_grade`, at the speed found).
    """
    gear = check_gear(config, gear)
    curves = WotCurves(config, 0.0)
    n, r = config.overall_ratio(gear), config.vehicle.wheel_radius_m
    v_lo = curves.w_min * r / n
    v_hi = LIMITER_START * kinematic_speed_m_per_s(config, gear)
    speeds = np.linspace(v_lo, v_hi, 401)
    grades = np.array([_grade_at(curves, gear, v) for v in speeds])
    i = int(np.argmax(grades))
    lo, hi = speeds[max(i - 1, 0)], speeds[min(i + 1, len(speeds) - 1)]
    best_v, best = speeds[i], grades[i]
    if hi > lo:
        res = minimize_scalar(lambda v: -_grade_at(curves, gear, v), bounds=(lo, hi),
                              method='bounded', options={'xatol': 1e-9})
        if -res.fun > best:
            best_v, best = float(res.x), float(-res.fun)
    grip = adhesion_grade(config, best_v)
    if grip < best:
        return GearGrade(gear, float(grip), float(best_v), 'adhesion', float(best))
    return GearGrade(gear, float(best), float(best_v), 'tractive', float(best))


# --------------------------------------------------------------------------------------------
# Power split (3.114-3.116)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PowerSplit:
    """WOT power at the wheels split into resisting and accelerating parts, per speed.

    ``P_T = F_T v`` (3.114), ``P_R = F_R v`` (3.115), ``P_acc = P_T - P_R`` (3.116), in W.
    """

    gear: int
    speed_m_per_s: np.ndarray
    tractive_power_w: np.ndarray
    resisting_power_w: np.ndarray
    accelerating_power_w: np.ndarray


def power_split(config: VehicleConfig, gear: int, speeds_m_per_s=None,
                grade: float = 0.0) -> PowerSplit:
    """:class:`PowerSplit` of ``gear`` over its speed range (default: 200 speeds to v_kin)."""
    gear = check_gear(config, gear)
    if speeds_m_per_s is None:
        speeds_m_per_s = np.linspace(0.0, kinematic_speed_m_per_s(config, gear), 200)
    v = np.asarray(speeds_m_per_s, dtype=float)
    p_t = np.asarray(tractive_force_n(config, gear, v)) * v                  # (3.114)
    p_r = np.asarray(resistance_n(config, v, grade)) * v                     # (3.115)
    return PowerSplit(gear, v, p_t, p_r, p_t - p_r)                          # (3.116)
