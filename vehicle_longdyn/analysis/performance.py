"""Performance analyses of a whole vehicle config (Mashadi & Crolla 3.7-3.13).

Fixed throttle (here: wide open throttle, WOT) performance per gear: tractive force and
resistance, dynamic balance points with the engine-speed check (3.109-3.112), gradeability
(3.140-3.144), equivalent mass (3.130-3.132), power split (3.114-3.116), best shift points
(3.7.5) and the 0-100 km/h run of the equivalent-mass model with shift interruptions (3.7.3).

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
from scipy.optimize import brentq, minimize_scalar

from vehicle_longdyn.interfaces import KM_PER_H_TO_M_PER_S, RPM_TO_RAD_PER_S
from vehicle_longdyn.physics import sources
from vehicle_longdyn.physics.model import (axle_peak_force_n, launch_speed_rad_per_s,
                                           max_source_speed_rad_per_s,
                                           min_source_speed_rad_per_s, road_load_function,
                                           road_load_n, source_inertia_kg_m2, wot_torque_nm)
from vehicle_longdyn.physics.params import VehicleConfig
from vehicle_longdyn.physics.sources import LIMITER_START

SPEED_100_KMH_M_PER_S = 100.0 * KM_PER_H_TO_M_PER_S
_GRID = 4001   # torque-table resolution (0.025 % of the speed range)


# --------------------------------------------------------------------------------------------
# Driveline kinematics and forces at WOT
# --------------------------------------------------------------------------------------------
def _check_gear(config: VehicleConfig, gear: int) -> int:
    if isinstance(gear, bool) or int(gear) != gear or not 1 <= gear <= config.n_gears:
        raise ValueError(f'gear = {gear!r} is invalid: allowed 1..{config.n_gears}')
    return int(gear)


def engaged_min_speed_rad_per_s(config: VehicleConfig) -> float:
    """Lowest source speed with the clutch engaged: the launch speed (>= idle), rad/s."""
    return max(launch_speed_rad_per_s(config), min_source_speed_rad_per_s(config))


def kinematic_speed_m_per_s(config: VehicleConfig, gear: int) -> float:
    """Vehicle speed at the engine (motor) speed limit in ``gear``: ``r w_max / n`` (3.47)."""
    gear = _check_gear(config, gear)
    return config.vehicle.wheel_radius_m * max_source_speed_rad_per_s(config) \
        / config.overall_ratio(gear)


def engine_speed_rad_per_s(config: VehicleConfig, gear: int, speed_m_per_s):
    """Engine speed with the clutch engaged, ``w_e = n v / r`` (3.47), rad/s."""
    gear = _check_gear(config, gear)
    return config.overall_ratio(gear) * np.asarray(speed_m_per_s, dtype=float) \
        / config.vehicle.wheel_radius_m


def tractive_force_n(config: VehicleConfig, gear: int, speed_m_per_s):
    """WOT tractive force at the wheels, ``F_T = eta n T_WOT(n v / r) / r`` (3.102, 3.196).

    Below the launch speed the clutch slips and passes the WOT torque at the launch speed
    (docs/model.md#launch-clutch); above the speed limit the rev limiter leaves the motoring
    torque.
    The torque is the simulator's :func:`~vehicle_longdyn.physics.model.wot_torque_nm`.
    """
    gear = _check_gear(config, gear)
    n, r = config.overall_ratio(gear), config.vehicle.wheel_radius_m
    omega = np.maximum(n * np.asarray(speed_m_per_s, dtype=float) / r,
                       engaged_min_speed_rad_per_s(config))
    torque = np.asarray(wot_torque_nm(config, omega), dtype=float)
    eta = np.where(torque >= 0.0, config.gear_efficiency(gear),
                   1.0 / config.driveline.efficiency_reverse)          # (3.196, 3.199)
    drag, viscous = config.driveline_drag(gear)                         # (3.194)
    w = np.asarray(speed_m_per_s, dtype=float) / r
    out = (eta * n * torque - (drag * np.sign(w) + viscous * w)) / r
    return out if out.ndim else float(out)


def resistance_n(config: VehicleConfig, speed_m_per_s, grade=0.0):
    """Road load ``F_R = F_RR + F_A + F_G`` at steady speed (3.24-3.37), N.

    This is the simulator's :func:`~vehicle_longdyn.physics.model.road_load_n` (with wind).
    """
    out = np.asarray(road_load_n(config, speed_m_per_s, grade), dtype=float)
    return out if out.ndim else float(out)


class _Curves:
    """Fast evaluators of the WOT force and road load for integration and root finding.

    The source torque is tabulated once from :func:`wot_torque_nm` on a fine grid that
    contains the launch speed, the limiter start and the speed limit (linear interpolation
    error far below 1e-4 N m for the shipped curves); the road load is the simulator's own
    function (:func:`~vehicle_longdyn.physics.model.road_load_function`).
    """

    def __init__(self, config: VehicleConfig, grade: float = 0.0):
        self.config = config
        w_max = max_source_speed_rad_per_s(config)
        extra = [engaged_min_speed_rad_per_s(config), LIMITER_START * w_max,
                 w_max * (1.0 - 1e-12), w_max]
        self.omega = np.unique(np.concatenate([np.linspace(0.0, w_max, _GRID), extra]))
        self.torque = np.asarray(wot_torque_nm(config, self.omega), dtype=float)
        self.w_max = w_max
        self.w_min = engaged_min_speed_rad_per_s(config)
        self.r = config.vehicle.wheel_radius_m
        if config.road_load.mode == 'coefficients':   # rolling coefficients of F0, F1
            weight = config.vehicle.mass_kg * config.environment.gravity_m_per_s2
            self.f0 = config.road_load_f0_n / weight
            self.f1 = config.road_load_f1_n_per_m_per_s / weight
        else:
            self.f0, self.f1 = config.rolling_resistance.f0, config.rolling_resistance.f1_s_per_m
        self.drag = [config.driveline_drag(g) for g in range(1, config.n_gears + 1)]
        self._road_load = road_load_function(config, grade)
        self._aero = road_load_function(config, 0.0, terms=('aero',))

    def torque_at(self, omega):
        omega = max(omega, self.w_min)
        if omega >= self.w_max:
            return float(self.torque[-1])
        return float(np.interp(omega, self.omega, self.torque))

    def force(self, gear, v):
        cfg = self.config
        n = cfg.overall_ratio(gear)
        torque = self.torque_at(n * v / self.r)
        eta = cfg.gear_efficiency(gear) if torque >= 0.0 \
            else 1.0 / cfg.driveline.efficiency_reverse
        drag, viscous = self.drag[gear - 1]
        w = v / self.r
        return (eta * n * torque - (drag * (1.0 if w > 0.0 else (-1.0 if w < 0.0 else 0.0))
                                    + viscous * w)) / self.r

    def road_load(self, v):
        """F_R = F_RR + F_A + F_G at speed v on the curves' grade, N (3.37)."""
        return self._road_load(v)

    def aero(self, v):
        """F_A at speed v (with wind), N (3.28-3.31)."""
        return self._aero(v)


# --------------------------------------------------------------------------------------------
# Equivalent mass (3.130-3.132)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class EquivalentMass:
    """Equivalent (translational + rotational) mass in one gear.

    Attributes
    ----------
    gear : 0 for neutral (clutch open), else the gear.
    mass_kg : vehicle mass m.
    equivalent_mass_kg : ``m_eq`` (3.132).
    ratio : ``m_eq / m``, the mass factor (largest in first gear).
    """

    gear: int
    mass_kg: float
    equivalent_mass_kg: float
    ratio: float


def equivalent_mass(config: VehicleConfig, gear: int) -> EquivalentMass:
    """``m_eq = m + I_w / r^2 + I_g n_f^2 / r^2 + I_e n_i^2 / r^2`` (3.130-3.132).

    ``I_w`` is the front plus the rear axle (each with its wheels), ``I_g`` the gearbox
    output / propshaft, ``I_e`` the engine side (the motor rotor for an electric drive) and
    ``n_i = n_g n_f`` the overall ratio. ``gear = 0`` is neutral: only ``I_w`` and
    ``I_g n_f^2`` turn with the wheels (3.172).
    """
    if gear != 0:
        _check_gear(config, gear)
    m, r = config.vehicle.mass_kg, config.vehicle.wheel_radius_m
    i_w = config.wheels.front_axle_inertia_kg_m2 + config.wheels.rear_axle_inertia_kg_m2
    n_f = config.gearbox.final_drive
    m_eq = m + i_w / r ** 2 + config.gearbox.output_inertia_kg_m2 * n_f ** 2 / r ** 2     # (3.131)
    if gear:
        m_eq += source_inertia_kg_m2(config) * config.overall_ratio(gear) ** 2 / r ** 2  # (3.132)
    return EquivalentMass(gear=int(gear), mass_kg=m, equivalent_mass_kg=m_eq, ratio=m_eq / m)


def equivalent_masses(config: VehicleConfig) -> Tuple[EquivalentMass, ...]:
    """:func:`equivalent_mass` of neutral and every gear (index = gear)."""
    return tuple(equivalent_mass(config, g) for g in range(config.n_gears + 1))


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
    gear = _check_gear(config, gear)
    curves = _Curves(config, grade)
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
    gear = _check_gear(config, gear)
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
    curves = _Curves(config, 0.0)
    return _grade_at(curves, _check_gear(config, gear), float(speed_m_per_s))


def _grade_at(curves: _Curves, gear: int, v: float) -> float:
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
    curves = _Curves(config, 0.0)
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
    gear = _check_gear(config, gear)
    curves = _Curves(config, 0.0)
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
    gear = _check_gear(config, gear)
    if speeds_m_per_s is None:
        speeds_m_per_s = np.linspace(0.0, kinematic_speed_m_per_s(config, gear), 200)
    v = np.asarray(speeds_m_per_s, dtype=float)
    p_t = np.asarray(tractive_force_n(config, gear, v)) * v                  # (3.114)
    p_r = np.asarray(resistance_n(config, v, grade)) * v                     # (3.115)
    return PowerSplit(gear, v, p_t, p_r, p_t - p_r)                          # (3.116)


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
    curves = _Curves(config, 0.0)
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
    curves = _Curves(config, grade)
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
