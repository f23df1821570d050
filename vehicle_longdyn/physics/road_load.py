"""Road load: rolling resistance, aerodynamic drag and grade (Mashadi & Crolla 3.24-3.37).

One function, :func:`road_load_terms`, is the road load of the whole package: the kernel's
step, the analyses (``analysis/wot_forces.py``), the driver model and the synthetic
coast-down generator all call it (the last through :func:`coefficient_road_load_n`)::

    F_RR = (A + B |v|) cos(theta) sgn(v)      A = f0 m g, B = f1 m g   (3.24-3.27, 3.36)
    F_A  = c v_A |v_A|, v_A = v - v_w        c = rho Cd A_f / 2       (3.28-3.31)
    F_G  = m g sin(theta)                                             (3.34)

``v_w`` is the wind component along the direction of travel, positive for a tail wind
(:func:`wind_along_track_m_per_s`); the air density comes from
``Environment.rho_kg_per_m3`` (3.30). Parameter groups: ``rolling_resistance``,
``environment`` and the aero fields of ``vehicle``; or, with ``road_load.mode: coefficients``,
the target coefficients ``road_load.f0_n``, ``f1_n_per_m_per_s``, ``f2_n_per_m2_per_s2`` (a
coast-down fit, as chassis dynamometers use them) in place of rolling resistance and aero.
"""

import math

import numpy as np

from vehicle_longdyn.physics.layout import jit, PARAMS

A_N, B_N_S_PER_M, C_AERO, WEIGHT_N, GRAVITY, WIND = PARAMS.allocate(
    'road_load', 'a_n', 'b_n_s_per_m', 'c_aero', 'weight_n', 'gravity', 'wind')


@jit
def road_load_terms(v, wind, a_n, b_n_s_per_m, c_aero, weight_n, cth, sth):
    """(F_RR, F_A, F_G) in N at speed ``v`` on a grade of angle theta (cos, sin given)."""
    sgn_v = 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)
    f_rr = (a_n + b_n_s_per_m * abs(v)) * cth * sgn_v       # (3.24-3.27, 3.36)
    v_air = v - wind                                         # (3.31)
    f_aero = c_aero * v_air * abs(v_air)                     # (3.28-3.29)
    f_grade = weight_n * sth                                 # (3.34)
    return f_rr, f_aero, f_grade


@jit
def forces(p, v, cth, sth):
    """:func:`road_load_terms` with the packed vehicle's coefficients."""
    return road_load_terms(v, p[WIND], p[A_N], p[B_N_S_PER_M], p[C_AERO], p[WEIGHT_N], cth,
                           sth)


@jit
def slopes(p, v, cth):
    """``(dF_RR/dv, dF_A/dv)`` at speed ``v``, N s/m: ``B cos(theta)`` and ``2 c |v_A|``."""
    return p[B_N_S_PER_M] * cth, 2.0 * p[C_AERO] * abs(v - p[WIND])


@jit
def grade_cos_sin(grade):
    """``(cos theta, sin theta)`` of the grade angle ``theta = atan(grade)`` (3.35), in the
    exact algebraic form ``1 / sqrt(1 + g^2)``, ``g / sqrt(1 + g^2)`` (no trigonometric call:
    the step's cheapest exact form; equal to the trigonometric values to rounding). On a flat
    road ``(1.0, grade)``, the same bits (``1 / sqrt(1 + 0)`` is 1, ``grade * 1`` keeps the
    sign of a zero) without the square root and the division that head the step's longest
    path (issue 13: their latency was 4 % of ``kernel.step``'s samples under perf on Fusion
    UDDS)."""
    if grade == 0.0:
        return 1.0, grade
    if abs(grade) > 1e150:      # g^2 would overflow: 1 / |g| and the sign, to rounding
        return 1.0 / abs(grade), math.copysign(1.0, grade)
    q = 1.0 / math.sqrt(1.0 + grade * grade)
    return q, grade * q


@jit
def total(p, v, grade):
    """F_R = F_RR + F_A + F_G on a grade (rise/run), N (3.37)."""
    cth, sth = grade_cos_sin(grade)                          # (3.35)
    f_rr, f_aero, f_grade = forces(p, v, cth, sth)
    return f_rr + f_aero + f_grade


def wind_along_track_m_per_s(environment) -> float:
    """Wind component along the direction of travel, tail wind positive (3.31)."""
    return environment.wind_speed_m_per_s * math.cos(math.radians(environment.wind_direction_deg))


def pack(config, p, tab):
    """``road_load.mode: physical`` packs ``A = f0 m g``, ``B = f1 m g``, ``c``;
    ``coefficients`` packs the target coefficients ``A = F0``, ``B = F1``, ``c = F2`` instead
    (the same function then gives ``F0 + F1 v + F2 v^2`` on a level road in still air; the
    grade term stays ``m g sin(theta)``)."""
    m, g = config.vehicle.mass_kg, config.environment.gravity_m_per_s2
    p[A_N] = config.road_load_f0_n
    p[B_N_S_PER_M] = config.road_load_f1_n_per_m_per_s
    p[C_AERO] = config.road_load_f2_n_per_m2_per_s2
    p[WEIGHT_N] = m * g
    p[GRAVITY] = g
    p[WIND] = wind_along_track_m_per_s(config.environment)


MAX_F0_PER_WEIGHT = 0.5      # rolling_resistance.f0's upper bound: F0 <= 0.5 m g


def check(config):
    """Refuse target coefficients the model cannot run (``road_load.mode: coefficients``).

    ``F0`` at most ``0.5 m g`` (the physical mode's rolling-resistance range: a dry friction
    of 17 m g reversed a car within one step), and ``F1 >= -2 sqrt(F0 F2)``, so that
    ``F0 + F1 v + F2 v^2`` stays >= 0 at every speed (a negative F1 of a fit is fine; a road
    load that turns into a push is not).
    """
    from vehicle_longdyn.physics.errors import fail
    rl = config.road_load
    if rl.mode != 'coefficients':
        return
    weight = config.vehicle.mass_kg * config.environment.gravity_m_per_s2
    if rl.f0_n > MAX_F0_PER_WEIGHT * weight:
        fail('road_load.f0_n', rl.f0_n, f'<= {MAX_F0_PER_WEIGHT:g} m g = '
             f'{MAX_F0_PER_WEIGHT * weight:.6g} N (rolling_resistance.f0 <= 0.5)')
    if rl.f1_n_per_m_per_s < -2.0 * math.sqrt(rl.f0_n * rl.f2_n_per_m2_per_s2):
        fail('road_load.f1_n_per_m_per_s', rl.f1_n_per_m_per_s,
             f'>= -2 sqrt(F0 F2) = {-2.0 * math.sqrt(rl.f0_n * rl.f2_n_per_m2_per_s2):.6g} '
             'N/(m/s) (F0 + F1 v + F2 v^2 >= 0 at every speed: else the road load pushes)')


def coefficient_road_load_n(speed_m_per_s, *, a_n, b_n_s_per_m, c_n_s2_per_m2, weight_n,
                            grade=0.0, wind_m_per_s=0.0):
    """Road load from coast-down style coefficients (A, B, C, m g), N; arrays broadcast."""
    v, gr = np.broadcast_arrays(np.asarray(speed_m_per_s, dtype=float),
                                np.asarray(grade, dtype=float))
    out = np.empty(v.shape)
    flat_v, flat_g, res = v.ravel(), gr.ravel(), out.ravel()
    for i in range(res.size):
        cth, sth = grade_cos_sin(float(flat_g[i]))
        f_rr, f_aero, f_grade = road_load_terms(float(flat_v[i]), wind_m_per_s, a_n,
                                                b_n_s_per_m, c_n_s2_per_m2, weight_n, cth, sth)
        res[i] = f_rr + f_aero + f_grade
    return out if out.ndim else float(out)
