"""Coast-down fitter against known truth (docs/model.md#coast-down, Mashadi & Crolla 3.12).

Truth comes from the simulator (``physics.model.simulate``, sedan config, neutral coast from
33 m/s) with the Magic Formula and the rigid tyre, and from an independent ``solve_ivp``
integration of ``m_eq v' = -(F0 + f1 v + c v^2)`` (:mod:`coastdown.synthetic`). Noise, fixed
seeds: speed sigma 0.05 m/s at 10 Hz, force sigma 10 N.
Goals: noise-free F0 and c within 1 %, inertia within 5 %; with noise 3 % and 10 %.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vehicle_longdyn.analysis import coastdown_two_point
from vehicle_longdyn.coastdown import (CoastdownError, CoastRun, find_coast_segments,
                                       fit_coastdown, fit_two_point, riccati_speed,
                                       RunMarker, two_point_bands)
from vehicle_longdyn.coastdown.fit import SETTLE_S
from vehicle_longdyn.coastdown.methods import fit_trace, riccati_jacobian
from vehicle_longdyn.coastdown.synthetic import coast_run, coast_runs, CoastTruth
from vehicle_longdyn.io.config import config_from_flat, load_config
from vehicle_longdyn.physics.model import constant_inputs, simulate
from vehicle_longdyn.physics.records import PedalCycle

from conftest import config_path

SPEED_SIGMA_M_PER_S = 0.05
FORCE_SIGMA_N = 10.0
RATE_HZ = 10.0
GOAL_COEF_CLEAN, GOAL_INERTIA_CLEAN = 0.01, 0.05
GOAL_COEF_NOISY, GOAL_INERTIA_NOISY = 0.03, 0.10
# The simulator's tractive_force slows only the rotating parts (its rolling resistance acts on
# the body), and so does coastdown.synthetic's: the fitter is told so. A road-force signal
# (what a logger gives) is test_coastdown_hostile.py's.
SIM_SIGNAL = 'rotating'


def rel_err(value, truth):
    return abs(value - truth) / abs(truth)


def sim_truth(cfg):
    """F0, f1, c (N, N s/m, N s^2/m^2) and I_rot at the wheels in neutral (3.172)."""
    g = cfg.environment.gravity_m_per_s2
    m = cfg.vehicle.mass_kg
    inertia = (cfg.wheels.front_axle_inertia_kg_m2 + cfg.wheels.rear_axle_inertia_kg_m2
               + cfg.gearbox.output_inertia_kg_m2 * cfg.gearbox.final_drive ** 2)
    return dict(f0=cfg.rolling_resistance.f0 * m * g, f1=cfg.rolling_resistance.f1_s_per_m * m * g,
                c=cfg.aero_coefficient, inertia=inertia, mass=m,
                radius=cfg.vehicle.wheel_radius_m)


def sim_runs(n_runs, *, tyre='magic_formula', noise=False, seed=7, grade=0.0, mass=None,
             v0=33.0, duration_s=150.0, with_force=True):
    """``n_runs`` neutral coasts of the simulator, alternating direction (grade sign flips)."""
    flat = {'initial.speed': v0, 'initial.gear': 0, 'tyre.model': tyre}
    if mass is not None:
        flat['vehicle.mass'] = mass
    cfg = config_from_flat(flat, load_config(config_path('sedan.yaml')))
    rng = np.random.default_rng(seed)
    runs = []
    for k in range(n_runs):
        direction = 1 if k % 2 == 0 else -1
        res = simulate(cfg, constant_inputs(duration_s, gear=0, road_grade=grade * direction),
                       physics_rate_hz=1000.0, output_rate_hz=RATE_HZ)
        v, w, f = res.speed_m_per_s, res.wheel_speed_rad_per_s, res.tractive_force_n
        if noise:
            v = v + rng.normal(0.0, SPEED_SIGMA_M_PER_S, v.size)
            w = w + rng.normal(0.0, SPEED_SIGMA_M_PER_S / cfg.vehicle.wheel_radius_m, w.size)
            f = f + rng.normal(0.0, FORCE_SIGMA_N, f.size)
        keep = res.speed_m_per_s > 1.0
        runs.append(CoastRun(res.time_s[keep], v[keep], mass_kg=cfg.vehicle.mass_kg,
                             direction=direction,
                             wheel_speed_rad_per_s=w[keep] if with_force else None,
                             tractive_force_n=f[keep] if with_force else None,
                             label=f'sim run {k + 1}'))
    return runs, sim_truth(cfg)


@pytest.fixture(scope='module')
def mf_clean():
    return sim_runs(2)


@pytest.fixture(scope='module')
def mf_noisy():
    return sim_runs(4, noise=True)


# ---- closed forms ------------------------------------------------------------------------------
def test_riccati_is_the_textbook_tan_law_without_f1():
    a, d, v0 = 0.1, 2.8e-4, 33.0
    t = np.linspace(0.0, 150.0, 301)
    tan_law = np.sqrt(a / d) * np.tan(np.arctan(v0 * np.sqrt(d / a)) - np.sqrt(a * d) * t)
    np.testing.assert_allclose(riccati_speed(t, v0, a, 0.0, d), tan_law, rtol=1e-12)


@pytest.mark.parametrize('a, b, d', [(0.1, 5e-4, 2.8e-4), (1e-5, 0.02, 1e-4), (0.1, 0.0, 0.0)])
def test_riccati_matches_numerical_ode(a, b, d):
    """Closed form (4ad > b^2) and the ODE fallback (4ad <= b^2, no drag) against solve_ivp."""
    t = np.linspace(0.0, 100.0, 201)
    ref = solve_ivp(lambda _t, y: [-(a + b * y[0] + d * y[0] ** 2)], (0.0, 100.0), [30.0],
                    t_eval=t, rtol=1e-12, atol=1e-12).y[0]
    np.testing.assert_allclose(riccati_speed(t, 30.0, a, b, d), np.maximum(ref, 0.0),
                               rtol=1e-7, atol=1e-7)


def central_jacobian(t, v0, a, b, d, rel=1e-5):
    """d v / d (a, b, d, v0) by central differences of riccati_speed (the oracle)."""
    p = np.array([a, b, d, v0])
    cols = []
    for k in range(4):
        h = rel * max(abs(p[k]), 1e-6)
        hi, lo = p.copy(), p.copy()
        hi[k] += h
        lo[k] -= h
        cols.append((riccati_speed(t, hi[3], *hi[:3]) - riccati_speed(t, lo[3], *lo[:3]))
                    / (2.0 * h))
    return np.column_stack(cols)


@pytest.mark.parametrize('a, b, d', [(0.1, 5e-4, 2.8e-4), (0.1, 0.0, 2.8e-4),
                                     (0.25, 0.01, 4e-4)])
def test_riccati_jacobian_against_central_differences(a, b, d):
    """The exact derivatives by (a, b, d, v0), up to and past the stop (v = 0: all zero)."""
    t = np.linspace(0.0, 400.0, 801)
    v = riccati_speed(t, 30.0, a, b, d)
    assert v[-1] == 0.0 and v[0] > 0.0          # the window holds the stop
    moving = v > 0.5                            # central differences straddle the kink at 0
    jac = riccati_jacobian(t, 30.0, a, b, d)
    ref = central_jacobian(t, 30.0, a, b, d)
    scale = np.max(np.abs(ref[moving]), axis=0)
    np.testing.assert_array_less(np.max(np.abs(jac[moving] - ref[moving]), axis=0),
                                 1e-6 * scale)
    assert np.all(jac[v == 0.0] == 0.0)


def test_trace_fit_is_the_least_squares_stationary_point():
    """J^T r = 0 at the fit to rounding (J by central differences), not where an optimiser's
    cost tolerance stopped: scipy 1.11's MINPACK left f1 1.3e-6 off it, so the same log in SI
    and in km/h fitted 1.3e-6 apart; a 1-ulp change of every speed now moves f1 by < 1e-10."""
    truth = CoastTruth(mass_kg=1400.0, rotating_inertia_kg_m2=0.0, wheel_radius_m=0.3,
                       f0_n=150.0, f1_n_s_per_m=0.7, c_n_s2_per_m2=0.4)
    run = coast_run(truth, speed_sigma_m_per_s=0.03, seed=11, with_force=False)
    fit = fit_trace(run)
    t = run.time_s - run.time_s[0]
    jac = central_jacobian(t, fit.v0_m_per_s, *fit.coefficients)
    r = riccati_speed(t, fit.v0_m_per_s, *fit.coefficients) - run.speed_m_per_s
    grad = np.abs(jac.T @ r) / (np.sqrt(np.sum(jac * jac, axis=0)) * np.sqrt(r @ r))
    np.testing.assert_array_less(grad, 1e-10)
    nudged = CoastRun(run.time_s, np.nextafter(run.speed_m_per_s, np.inf),
                      mass_kg=run.mass_kg, direction=run.direction, label=run.label)
    again = fit_trace(nudged)
    np.testing.assert_allclose(again.coefficients, fit.coefficients, rtol=1e-10)


def test_two_mass_fit_is_the_stationary_point():
    """The two-mass fit (alpha, beta, c, J) is polished to its stationary point as well: a
    1-ulp nudge of every speed moves it < 1e-9 (MINPACK's stop: 3e-7 in f1 between scipy 1.11
    and 1.17 on these runs)."""
    runs = []
    for m in (1400.0, 1700.0):
        runs += coast_runs(CoastTruth(mass_kg=m), 4, seed=int(m), speed_sigma_m_per_s=0.05,
                           with_force=False)
    nudged = [CoastRun(r.time_s, np.nextafter(r.speed_m_per_s, np.inf), mass_kg=r.mass_kg,
                       direction=r.direction, label=r.label) for r in runs]
    a, b = (fit_coastdown(rr, wheel_radius_m=0.31) for rr in (runs, nudged))
    assert a.method == b.method == 'two_masses'
    np.testing.assert_allclose([b.f0_n, b.f1_n_s_per_m, b.c_n_s2_per_m2],
                               [a.f0_n, a.f1_n_s_per_m, a.c_n_s2_per_m2], rtol=1e-9)


# ---- identifiability: tyre force + wheel speed -------------------------------------------------
@pytest.mark.parametrize('tyre', ['magic_formula', 'rigid'])
def test_simulator_noise_free_tractive_force(tyre, mf_clean):
    runs, truth = mf_clean if tyre == 'magic_formula' else sim_runs(2, tyre='rigid')
    res = fit_coastdown(runs, wheel_radius_m=truth['radius'])
    assert res.method == 'tractive_force'
    assert rel_err(res.f0_n, truth['f0']) < GOAL_COEF_CLEAN
    assert rel_err(res.c_n_s2_per_m2, truth['c']) < GOAL_COEF_CLEAN
    assert rel_err(res.rotating_inertia_kg_m2, truth['inertia']) < GOAL_INERTIA_CLEAN
    # Far better than the goals in fact: the fit is exact up to the solver.
    assert rel_err(res.f0_n, truth['f0']) < 1e-3
    assert rel_err(res.rotating_inertia_kg_m2, truth['inertia']) < 1e-3


def test_simulator_noisy_tractive_force(mf_noisy):
    runs, truth = mf_noisy
    res = fit_coastdown(runs, wheel_radius_m=truth['radius'], force_signal=SIM_SIGNAL)
    assert res.method == 'tractive_force'
    assert rel_err(res.f0_n, truth['f0']) < GOAL_COEF_NOISY
    assert rel_err(res.c_n_s2_per_m2, truth['c']) < GOAL_COEF_NOISY
    assert rel_err(res.rotating_inertia_kg_m2, truth['inertia']) < GOAL_INERTIA_NOISY
    assert res.precision.n_pairs == 2 and set(res.precision.coefficient) == {'f0', 'f1', 'c'}
    assert res.precision.gtr15 and res.precision.passed is not None


def test_confidence_intervals_cover_the_truth():
    """20 seeds x 4 noisy runs: every estimate meets the goals, and the 95 % intervals hold the
    truth about 95 % of the time (19 of 20 expected; >= 17 required)."""
    hits = {'f0': 0, 'c': 0, 'rotating_inertia': 0}
    for seed in range(20):
        runs, truth = sim_runs(4, noise=True, tyre='rigid', seed=100 + seed)
        res = fit_coastdown(runs, wheel_radius_m=truth['radius'], force_signal=SIM_SIGNAL)
        assert rel_err(res.f0_n, truth['f0']) < GOAL_COEF_NOISY
        assert rel_err(res.c_n_s2_per_m2, truth['c']) < GOAL_COEF_NOISY
        assert rel_err(res.rotating_inertia_kg_m2, truth['inertia']) < GOAL_INERTIA_NOISY
        for key, value in (('f0', truth['f0']), ('c', truth['c']),
                           ('rotating_inertia', truth['inertia'])):
            lo, hi = res.ci95[key]
            hits[key] += lo <= value <= hi
    assert min(hits.values()) >= 17, hits


def test_synthetic_noisy_ten_runs():
    """Independent truth (solve_ivp), f1 != 0, 10 noisy runs with wind: CIs hold the truth."""
    truth = CoastTruth(mass_kg=1600.0, rotating_inertia_kg_m2=5.0, wheel_radius_m=0.33,
                       f0_n=180.0, f1_n_s_per_m=1.5, c_n_s2_per_m2=0.45)
    runs = coast_runs(truth, 10, seed=3, speed_sigma_m_per_s=SPEED_SIGMA_M_PER_S,
                      force_sigma_n=FORCE_SIGMA_N, wind_m_per_s=2.0)
    res = fit_coastdown(runs, wheel_radius_m=truth.wheel_radius_m, force_signal=SIM_SIGNAL)
    # A steady wind adds c w^2 to F0 (v_A = v - w, 3.31); direction pairs cancel the rest.
    f0_wind = truth.f0_n + truth.c_n_s2_per_m2 * 2.0 ** 2
    assert rel_err(res.f0_n, f0_wind) < GOAL_COEF_NOISY
    assert rel_err(res.c_n_s2_per_m2, truth.c_n_s2_per_m2) < GOAL_COEF_NOISY
    assert rel_err(res.rotating_inertia_kg_m2, truth.rotating_inertia_kg_m2) < \
        GOAL_INERTIA_NOISY
    assert res.ci95['f0'][0] <= f0_wind <= res.ci95['f0'][1]
    assert res.ci95['c'][0] <= truth.c_n_s2_per_m2 <= res.ci95['c'][1]
    assert res.precision.n_pairs == 5


# ---- identifiability: speed only, given inertia, two masses -----------------------------------
def test_speed_only_reports_null_inertia():
    runs, truth = sim_runs(2, with_force=False)
    res = fit_coastdown(runs, wheel_radius_m=truth['radius'])
    assert res.method == 'speed_only'
    assert res.rotating_inertia_kg_m2 is None
    out = res.to_json()
    assert out['rotating_inertia'] is None and out['ci95']['rotating_inertia'] is None
    assert 'not identifiable' in res.assumption
    # What the speed does fix, it fixes: F0/m_eq and c/m_eq.
    m_eq = truth['mass'] + truth['inertia'] / truth['radius'] ** 2
    assert rel_err(res.f0_n / res.equivalent_mass_kg, truth['f0'] / m_eq) < 1e-3
    assert rel_err(res.c_n_s2_per_m2 / res.equivalent_mass_kg, truth['c'] / m_eq) < 1e-3
    json.dumps(out)   # null, not NaN


def test_given_inertia_is_used_as_given():
    runs, truth = sim_runs(2, with_force=False)
    res = fit_coastdown(runs, wheel_radius_m=truth['radius'],
                        rotating_inertia_kg_m2=truth['inertia'])
    assert res.method == 'given_inertia'
    assert res.rotating_inertia_kg_m2 == truth['inertia']
    assert rel_err(res.f0_n, truth['f0']) < GOAL_COEF_CLEAN
    assert rel_err(res.c_n_s2_per_m2, truth['c']) < GOAL_COEF_CLEAN
    with pytest.raises(CoastdownError, match='wheel radius'):
        fit_coastdown(runs, rotating_inertia_kg_m2=4.0)


def test_two_masses_noise_free():
    light, truth = sim_runs(2, with_force=False, tyre='rigid')
    heavy, _ = sim_runs(2, with_force=False, tyre='rigid', mass=2000.0)
    res = fit_coastdown(light + heavy, wheel_radius_m=truth['radius'])
    assert res.method == 'two_masses'
    assert rel_err(res.f0_n, truth['f0']) < GOAL_COEF_CLEAN      # at the first run's mass
    assert rel_err(res.c_n_s2_per_m2, truth['c']) < GOAL_COEF_CLEAN
    assert rel_err(res.rotating_inertia_kg_m2, truth['inertia']) < GOAL_INERTIA_CLEAN


def test_two_masses_noisy_interval_is_honest():
    """J = I/r^2 is ~3 % of m, so two masses pin it only loosely: the CI must say so."""
    light, truth = sim_runs(4, with_force=False, noise=True, tyre='rigid', seed=11)
    heavy, _ = sim_runs(4, with_force=False, noise=True, tyre='rigid', mass=2000.0, seed=12)
    res = fit_coastdown(light + heavy, wheel_radius_m=truth['radius'])
    assert res.method == 'two_masses'
    assert rel_err(res.f0_n, truth['f0']) < GOAL_COEF_NOISY
    assert rel_err(res.c_n_s2_per_m2, truth['c']) < GOAL_COEF_NOISY
    lo, hi = res.ci95['rotating_inertia']
    assert lo <= truth['inertia'] <= hi
    assert rel_err(res.rotating_inertia_kg_m2, truth['inertia']) < GOAL_INERTIA_NOISY


def test_force_runs_at_two_masses_report_at_the_first_mass():
    light = CoastTruth()
    heavy = CoastTruth(mass_kg=2000.0, f0_n=light.f0_n * 2000.0 / 1400.0,
                       f1_n_s_per_m=light.f1_n_s_per_m * 2000.0 / 1400.0)
    runs = coast_runs(light, 2) + coast_runs(heavy, 2, seed=5)
    res = fit_coastdown(runs, wheel_radius_m=light.wheel_radius_m)
    assert res.method == 'tractive_force' and res.mass_kg == light.mass_kg
    assert rel_err(res.f0_n, light.f0_n) < 1e-4
    assert rel_err(res.f1_n_s_per_m, light.f1_n_s_per_m) < 1e-3
    assert rel_err(res.c_n_s2_per_m2, light.c_n_s2_per_m2) < 1e-4
    assert rel_err(res.rotating_inertia_kg_m2, light.rotating_inertia_kg_m2) < 1e-4


def test_opposite_direction_runs_cancel_grade():
    runs, truth = sim_runs(2, grade=0.01, tyre='rigid')
    single = fit_coastdown(runs[:1], wheel_radius_m=truth['radius'])
    assert rel_err(single.f0_n, truth['f0']) > 0.5        # +1 % grade: m g sin(theta) ~ 137 N
    both = fit_coastdown(runs, wheel_radius_m=truth['radius'])
    assert rel_err(both.f0_n, truth['f0']) < GOAL_COEF_CLEAN
    assert rel_err(both.c_n_s2_per_m2, truth['c']) < GOAL_COEF_CLEAN


# ---- two-point method --------------------------------------------------------------------------
def test_two_point_agrees_with_analysis(mf_clean):
    runs, truth = mf_clean
    res = fit_coastdown(runs, wheel_radius_m=truth['radius'])
    m_eq = res.equivalent_mass_kg
    per_run = []
    for run in runs:
        run = run.after(SETTLE_S)          # what the fitter fits
        high, low = two_point_bands(run)
        per_run.append(coastdown_two_point(mass=m_eq, high=high, low=low))
        rf = fit_two_point(run)
        np.testing.assert_allclose([rf.a_m_per_s2 * m_eq, rf.d_per_m * m_eq], per_run[-1],
                                   rtol=1e-12)
    tp = res.by_method['two_point']
    np.testing.assert_allclose([tp.f0_n, tp.c_n_s2_per_m2], np.mean(per_run, axis=0),
                               rtol=1e-12)


def test_two_point_exact_recovers_constant_f0_truth():
    """On tan-law data (f1 = 0) the exact two-band solution is exact, the textbook one close."""
    truth = CoastTruth(f1_n_s_per_m=0.0)
    run = coast_run(truth, v_end_m_per_s=2.0)
    m_eq = truth.equivalent_mass_kg
    exact = fit_two_point(run, exact=True)
    assert rel_err(exact.a_m_per_s2 * m_eq, truth.f0_n) < 2e-3
    assert rel_err(exact.d_per_m * m_eq, truth.c_n_s2_per_m2) < 2e-3


def test_every_method_close_on_f1_free_data():
    truth = CoastTruth(f1_n_s_per_m=0.0)
    runs = coast_runs(truth, 2, v_end_m_per_s=2.0)
    res = fit_coastdown(runs, wheel_radius_m=truth.wheel_radius_m)
    for name in ('trace_fit', 'tan_law', 'regression_integrated', 'two_point_exact'):
        coef = res.by_method[name]
        assert rel_err(coef.f0_n, truth.f0_n) < GOAL_COEF_CLEAN, name
        assert rel_err(coef.c_n_s2_per_m2, truth.c_n_s2_per_m2) < GOAL_COEF_CLEAN, name
    # The textbook simple method neglects drag in the low band: it over-reads F0.
    assert res.by_method['two_point'].f0_n > truth.f0_n


# ---- result shape, segments, layering, errors --------------------------------------------------
def test_json_has_exactly_the_interface_keys(mf_clean):
    runs, truth = mf_clean
    out = fit_coastdown(runs, wheel_radius_m=truth['radius']).to_json()
    assert set(out) == {'f0', 'f1', 'c', 'rotating_inertia', 'method', 'ci95', 'runs',
                        'ci95_conditional_on', 'ci95_incl_m_eq'}
    assert out['ci95_conditional_on'] is None and out['ci95_incl_m_eq'] is None
    assert out['runs'] == 2 and isinstance(out['method'], str)
    json.dumps(out)


def test_segments_from_gear_and_speed():
    cfg = config_from_flat({'gearbox.mode': 'auto', 'tyre.model': 'rigid'},
                           load_config(config_path('sedan.yaml')))
    times, throttle, gear = [], [], []
    t = 0.0
    for _ in range(2):
        for dur, th, g in ((45.0, 1.0, 1), (100.0, 0.0, 0)):
            times += [t, t + dur - 1e-3]
            throttle += [th, th]
            gear += [g, g]
            t += dur
    cycle = PedalCycle(time_s=times, throttle=throttle, brake=[0.0] * len(times), gear=gear,
                       road_grade=[0.0] * len(times))
    res = simulate(cfg, cycle, physics_rate_hz=1000.0, output_rate_hz=RATE_HZ)
    segs = find_coast_segments(res.time_s, res.speed_m_per_s, gear_time_s=res.time_s,
                               gear=res.gear)
    assert len(segs) == 2       # the auto gearbox's shift gaps (gear 0 for 0.3 s) are not runs
    for (i0, i1, _), start in zip(segs, (45.0, 190.0)):
        assert abs(res.time_s[i0] - start) < 1.0
        assert np.all(res.gear[i0:i1] == 0)
        assert res.speed_m_per_s[i0] > res.speed_m_per_s[i1 - 1] + 10.0


def test_markers_with_gear_keep_only_the_neutral_part():
    """A marker that opens before the car is in neutral (command latency) is cut to the coast."""
    t = np.arange(0.0, 100.0, 0.1)
    v = np.where(t < 10.0, 20.0 + t, 30.0 * np.exp(-(t - 10.0) / 60.0))
    gear = np.where(t < 10.0, 4, 0)
    markers = [RunMarker(0.0, 99.0, direction=-1), RunMarker(50.0, 60.0, partial=True)]
    segs = find_coast_segments(t, v, gear_time_s=t, gear=gear, markers=markers)
    assert len(segs) == 1
    i0, i1, direction = segs[0]
    assert abs(t[i0] - 10.0) < 0.6 and direction == -1 and i1 >= len(t) - 11


def test_coastdown_package_is_pure():
    code = ('import sys, vehicle_longdyn.coastdown, vehicle_longdyn.coastdown.synthetic; '
            'bad = [m for m in ("rclpy", "matplotlib", "rosbags") if m in sys.modules]; '
            'print(bad); sys.exit(1 if bad else 0)')
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_bad_input_is_one_line():
    run = coast_run(CoastTruth(), with_force=False)
    bare = CoastRun(run.time_s, run.speed_m_per_s)
    with pytest.raises(CoastdownError) as exc:
        fit_coastdown([bare])
    assert 'mass' in str(exc.value) and '\n' not in str(exc.value)
    with pytest.raises(CoastdownError, match='allowed > 0'):
        fit_coastdown([run], mass_kg=-3.0)
    with pytest.raises(CoastdownError, match='too few'):
        CoastRun([0.0, 1.0], [3.0, 2.0])
