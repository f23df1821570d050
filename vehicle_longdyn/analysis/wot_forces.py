"""WOT forces of a whole vehicle config (Mashadi & Crolla 3.7): the driveline kinematics, the
tractive force per gear, the resistance, the curves the other analyses integrate and the
equivalent mass (3.130-3.132).

The torque of the engine or motor comes from the simulator's own functions
(:func:`vehicle_longdyn.physics.model.wot_torque_nm`) and the road load from its one road-load
function; the tyre is rigid (no slip) and there is no load transfer (the textbook model of
sections 3.5-3.9, see :mod:`vehicle_longdyn.analysis.performance`). Speeds in m/s, forces in N.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

import numpy as np

from vehicle_longdyn.interfaces import KM_PER_H_TO_M_PER_S
from vehicle_longdyn.physics.model import (launch_speed_rad_per_s, max_source_speed_rad_per_s,
                                           min_source_speed_rad_per_s, road_load_function,
                                           road_load_n, source_inertia_kg_m2, wot_torque_nm)
from vehicle_longdyn.physics.params import VehicleConfig
from vehicle_longdyn.physics.sources import LIMITER_START
from vehicle_longdyn.physics.vehicle import neutral_equivalent_mass_kg

SPEED_100_KMH_M_PER_S = 100.0 * KM_PER_H_TO_M_PER_S
TORQUE_GRID = 4001   # torque-table resolution (0.025 % of the speed range)


# --------------------------------------------------------------------------------------------
# Driveline kinematics and forces at WOT
# --------------------------------------------------------------------------------------------
def check_gear(config: VehicleConfig, gear: int) -> int:
    if isinstance(gear, bool) or int(gear) != gear or not 1 <= gear <= config.n_gears:
        raise ValueError(f'gear = {gear!r} is invalid: allowed 1..{config.n_gears}')
    return int(gear)


def engaged_min_speed_rad_per_s(config: VehicleConfig) -> float:
    """Lowest source speed with the clutch engaged: the launch speed (>= idle), rad/s."""
    return max(launch_speed_rad_per_s(config), min_source_speed_rad_per_s(config))


def kinematic_speed_m_per_s(config: VehicleConfig, gear: int) -> float:
    """Vehicle speed at the engine (motor) speed limit in ``gear``: ``r w_max / n`` (3.47)."""
    gear = check_gear(config, gear)
    return config.vehicle.wheel_radius_m * max_source_speed_rad_per_s(config) \
        / config.overall_ratio(gear)


def engine_speed_rad_per_s(config: VehicleConfig, gear: int, speed_m_per_s):
    """Engine speed with the clutch engaged, ``w_e = n v / r`` (3.47), rad/s."""
    gear = check_gear(config, gear)
    return config.overall_ratio(gear) * np.asarray(speed_m_per_s, dtype=float) \
        / config.vehicle.wheel_radius_m


def tractive_force_n(config: VehicleConfig, gear: int, speed_m_per_s):
    """WOT tractive force at the wheels, ``F_T = eta n T_WOT(n v / r) / r`` (3.102, 3.196).

    Below the launch speed the clutch slips and passes the WOT torque at the launch speed
    (docs/model.md#launch-clutch); above the speed limit the rev limiter leaves the motoring
    torque.
    The torque is the simulator's :func:`~vehicle_longdyn.physics.model.wot_torque_nm`.
    """
    gear = check_gear(config, gear)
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


class WotCurves:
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
        self.omega = np.unique(np.concatenate([np.linspace(0.0, w_max, TORQUE_GRID), extra]))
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
        check_gear(config, gear)
    m, r = config.vehicle.mass_kg, config.vehicle.wheel_radius_m
    m_eq = neutral_equivalent_mass_kg(config)                                 # (3.131, 3.172)
    if gear:
        m_eq += source_inertia_kg_m2(config) * config.overall_ratio(gear) ** 2 / r ** 2  # (3.132)
    return EquivalentMass(gear=int(gear), mass_kg=m, equivalent_mass_kg=m_eq, ratio=m_eq / m)


def equivalent_masses(config: VehicleConfig) -> Tuple[EquivalentMass, ...]:
    """:func:`equivalent_mass` of neutral and every gear (index = gear)."""
    return tuple(equivalent_mass(config, g) for g in range(config.n_gears + 1))
