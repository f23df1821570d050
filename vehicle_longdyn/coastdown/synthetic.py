"""Synthetic coast-downs with known truth, for tests and benchmarks.

Integrates ``m_eq v' = -(F0 + f1 v + c v_A |v_A| + m g sin(theta))`` (3.145 with grade and
wind, 3.31, 3.34) with scipy ``solve_ivp`` and returns :class:`CoastRun` s carrying the
speed, the wheel speed ``v / r`` and the tyre force that decelerates the rotating parts,
``F_x = -(I_rot / r^2) v'`` (3.136), plus seeded Gaussian sensor noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from vehicle_longdyn.coastdown.segments import CoastRun
from vehicle_longdyn.physics.params import Environment
from vehicle_longdyn.physics.road_load import road_load_terms

GRAVITY_M_PER_S2 = Environment().gravity_m_per_s2   # the package's one default gravity


@dataclass(frozen=True)
class CoastTruth:
    """The road load and inertia a synthetic coast-down is generated from."""

    mass_kg: float = 1400.0
    rotating_inertia_kg_m2: float = 4.04
    wheel_radius_m: float = 0.31
    f0_n: float = 151.0
    f1_n_s_per_m: float = 0.69
    c_n_s2_per_m2: float = 0.404

    @property
    def equivalent_mass_kg(self) -> float:
        return self.mass_kg + self.rotating_inertia_kg_m2 / self.wheel_radius_m ** 2  # (3.168)


def coast_run(truth: CoastTruth, *, v0_m_per_s: float = 33.0, v_end_m_per_s: float = 4.0,
              rate_hz: float = 10.0, direction: int = 0, grade: float = 0.0,
              wind_m_per_s: float = 0.0, speed_sigma_m_per_s: float = 0.0,
              force_sigma_n: float = 0.0, seed: int = 0, with_force: bool = True,
              label: str = 'synthetic') -> CoastRun:
    """One coast from ``v0`` down to ``v_end`` sampled at ``rate_hz``.

    ``direction`` flips the sign of ``grade`` and of the tail wind ``wind_m_per_s``, as a run
    the other way along the same track does.
    """
    m_eq = truth.equivalent_mass_kg
    sgn = direction if direction else 1
    theta = float(np.arctan(grade * sgn))
    cth, sth = float(np.cos(theta)), float(np.sin(theta))
    wind = wind_m_per_s * sgn                                # (3.31), tail wind positive
    weight_n = truth.mass_kg * GRAVITY_M_PER_S2

    def resist(v):
        f_rr, f_aero, f_grade = road_load_terms(float(v), wind, truth.f0_n, truth.f1_n_s_per_m,
                                                truth.c_n_s2_per_m2, weight_n, cth, sth)
        return f_rr + f_aero + f_grade                       # the simulator's road load

    def rhs(_t, y):
        return [-resist(y[0]) / m_eq]

    def stop(_t, y):
        return y[0] - v_end_m_per_s
    stop.terminal = True
    sol = solve_ivp(rhs, (0.0, 1e4), [v0_m_per_s], events=stop, rtol=1e-11, atol=1e-11,
                    dense_output=True)
    t_end = float(sol.t_events[0][0])
    t = np.arange(0.0, t_end, 1.0 / rate_hz)
    v = sol.sol(t)[0]
    accel = np.array([rhs(0.0, [vv])[0] for vv in v])
    j_kg = truth.rotating_inertia_kg_m2 / truth.wheel_radius_m ** 2
    force = -j_kg * accel                                      # I w' = -r F_x (3.136)
    rng = np.random.default_rng(seed)
    v_meas = v + rng.normal(0.0, speed_sigma_m_per_s, v.size) if speed_sigma_m_per_s else v
    w_meas = (v + rng.normal(0.0, speed_sigma_m_per_s, v.size) if speed_sigma_m_per_s
              else v) / truth.wheel_radius_m
    f_meas = force + rng.normal(0.0, force_sigma_n, v.size) if force_sigma_n else force
    return CoastRun(time_s=t, speed_m_per_s=v_meas, mass_kg=truth.mass_kg, direction=direction,
                    wheel_speed_rad_per_s=w_meas if with_force else None,
                    tractive_force_n=f_meas if with_force else None, label=label)


def coast_runs(truth: CoastTruth, n_runs: int, *, seed: int = 0, **kwargs):
    """``n_runs`` alternating-direction runs (+1, -1, ...), each with its own noise seed."""
    return [coast_run(truth, direction=1 if i % 2 == 0 else -1, seed=seed + i,
                      label=f'synthetic run {i + 1}', **kwargs) for i in range(n_runs)]
