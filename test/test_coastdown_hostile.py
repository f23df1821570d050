"""The coast-down fitter against a truth that breaks its assumptions (issue 10 item 6).

The data come from :mod:`coast_truth` (an independent ``solve_ivp`` of body, rotating parts,
road and sensor; not :mod:`vehicle_longdyn.coastdown.synthetic`): rotating mass 5 % and 1.5 %
of m (the speed-only fit assumes 3 %), a force signal that is the tyre force at the road and
so carries the rolling resistance, a wind that varies during every run (2 m/s mean, two
1 m/s gust harmonics of 12-50 s period, a new draw per run), a 0.3 % grade (opposite sign on
the way back), and a speed sensor with a 0.3 s first-order lag quantised to 0.1 km/h on top
of 0.05 m/s noise. 6 runs (3 direction pairs) per seed, 10 Hz.

Goals (the issue's): where the data determine a quantity the 95 % interval covers the truth
in 85-99 % of >= 200 seeds with a mean width <= 3x the spread of the estimates (spread = the
central 95 % range of the estimates across seeds, what an honest interval's width should
match); where they cannot, the fitter says so. A steady wind adds ``c <w^2>`` to F0 (3.31):
that is the truth the data can give without an anemometer, and the one checked.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from vehicle_longdyn.coastdown import CoastdownError, CoastRun, fit_coastdown
from vehicle_longdyn.coastdown.assess import assess

from coast_truth import generate, Truth

N_SEEDS = 200
N_RUNS = 6
COVERAGE = (0.85, 0.99)
MAX_WIDTH_PER_SPREAD = 3.0
HOSTILE = dict(wind_mean_m_per_s=2.0, wind_gust_m_per_s=1.0, grade_mean=0.003, lag_s=0.3,
               quantum_m_per_s=0.1 / 3.6)
KEYS = ('f0', 'f1', 'c', 'rotating_inertia')


def as_runs(seed_runs, truth, *, force=True, grade=False):
    return [CoastRun(r['t'], r['v'], mass_kg=truth.mass_kg, direction=r['direction'],
                     wheel_speed_rad_per_s=r['w'] if force else None,
                     tractive_force_n=r['fx'] if force else None, label=f'run {k + 1}',
                     road_grade=r['grade'] if grade else None)
            for k, r in enumerate(seed_runs)]


def reachable_truth(truth):
    """What the data can give: F0 carries c <w^2> of the wind (two harmonics: amp^2 / 2 each)."""
    w2 = truth.wind_mean_m_per_s ** 2 + truth.wind_gust_m_per_s ** 2
    return dict(f0=truth.f0_n + truth.c_n_s2_per_m2 * w2, f1=truth.f1_n_s_per_m,
                c=truth.c_n_s2_per_m2, rotating_inertia=truth.inertia_kg_m2)


def study(truth, *, force, n_seeds=N_SEEDS, seed=0, grade=False):
    """Per key: (estimates, lows, highs) over the seeds, and the results' JSON."""
    out = {k: ([], [], []) for k in KEYS}
    incl = {k: ([], []) for k in KEYS[:3]}
    docs = []
    for seed_runs in generate(truth, n_seeds, N_RUNS, seed=seed):
        res = fit_coastdown(as_runs(seed_runs, truth, force=force, grade=grade),
                            wheel_radius_m=truth.radius_m, methods=())
        doc = res.to_json()
        docs.append(doc)
        for k in KEYS:
            if doc[k] is not None:
                out[k][0].append(doc[k])
                out[k][1].append(doc['ci95'][k][0])
                out[k][2].append(doc['ci95'][k][1])
        if doc['ci95_incl_m_eq']:
            for k in incl:
                incl[k][0].append(doc['ci95_incl_m_eq'][k][0])
                incl[k][1].append(doc['ci95_incl_m_eq'][k][1])
    return ({k: tuple(np.array(a) for a in v) for k, v in out.items() if v[0]},
            {k: tuple(np.array(a) for a in v) for k, v in incl.items() if v[0]}, docs)


def coverage_and_width(est, lo, hi, truth):
    covered = float(np.mean((lo <= truth) & (truth <= hi)))
    spread = float(np.percentile(est, 97.5) - np.percentile(est, 2.5))
    return covered, float(np.mean(hi - lo)) / spread


@pytest.fixture(scope='module')
def hostile_5pct():
    truth = Truth(rotating_fraction=0.05, **HOSTILE)
    return truth, study(truth, force=True), study(truth, force=False, seed=1)


def test_force_signal_fit_is_honest_under_every_breaker(hostile_5pct):
    """Road force (with rolling resistance), 5 % rotating mass, wind, grade, lagged sensor."""
    truth, (stats, _incl, docs), _ = hostile_5pct
    target = reachable_truth(truth)
    assert all(d['method'] == 'tractive_force' for d in docs)
    assert all(d['ci95_conditional_on'] is None for d in docs)
    report = {}
    for k in KEYS:
        report[k] = coverage_and_width(*stats[k], target[k])
    print('coverage, width/spread:', report)
    for k, (covered, ratio) in report.items():
        assert COVERAGE[0] <= covered <= COVERAGE[1], (k, covered)
        assert ratio <= MAX_WIDTH_PER_SPREAD, (k, ratio)


def test_speed_only_fit_is_conditional_on_m_eq_and_says_so(hostile_5pct):
    """Speed alone cannot see the rotating mass: the intervals are labelled conditional on
    m_eq = 1.03 m and cover the truth scaled to that m_eq; the m_eq-inclusive intervals are
    wider and cover the true (5 %) rotating mass's values in 85-99 % of the seeds."""
    truth, _, (stats, incl, docs) = hostile_5pct
    assert all(d['method'] == 'speed_only' and d['rotating_inertia'] is None for d in docs)
    assert all('1.03 m' in d['ci95_conditional_on'] for d in docs)
    json.dumps(docs[0])
    target = reachable_truth(truth)
    scale = 1.03 / (1.0 + truth.rotating_fraction)       # what the assumed m_eq gives
    report = {}
    for k in ('f0', 'f1', 'c'):
        report[k] = coverage_and_width(*stats[k], target[k] * scale)
    print('conditional coverage, width/spread:', report)
    for k, (covered, ratio) in report.items():
        assert COVERAGE[0] <= covered <= COVERAGE[1], (k, covered)
        assert ratio <= MAX_WIDTH_PER_SPREAD, (k, ratio)
    # Unconditional: ci95_incl_m_eq holds for any rotating mass in 1-5 % of m (the union of
    # the conditional intervals over that range), so it covers the true 5 % rotating mass's
    # values in 85-99 % of the seeds; its width is the m_eq range's (4 % of the force), far
    # more than the estimates' spread (the data cannot narrow what they cannot see): printed.
    for k in ('f0', 'f1', 'c'):
        lo, hi = incl[k]
        est, clo, chi = stats[k]
        inside = float(np.mean((lo <= target[k]) & (target[k] <= hi)))
        inside_conditional = float(np.mean((clo <= target[k]) & (target[k] <= chi)))
        spread = float(np.percentile(est, 97.5) - np.percentile(est, 2.5))
        print(f'{k}: incl m_eq coverage {inside:.3f} (conditional {inside_conditional:.3f}), '
              f'mean width {np.mean(hi - lo):.4g} = {np.mean(hi - lo) / spread:.2f}x the '
              'spread of the estimates')
        assert COVERAGE[0] <= inside <= COVERAGE[1], (k, inside)
        assert np.all(hi - lo > chi - clo)
        if k != 'f1':           # f1's own scatter is larger than the 2 % of m_eq offset
            assert inside > inside_conditional + 0.1, (k, inside, inside_conditional)


def test_m_eq_inclusive_interval_by_hand():
    """The union over m_eq in [1.01 m, 1.05 m] of the conditional interval ``m_eq (r +- h)``
    (r, h the per-mass values at the assumed 1.03 m): ends at 1.01/1.03 x the conditional low
    end and 1.05/1.03 x its high end for a positive coefficient, by hand; a stated 0.5 %
    allowance gets 0 % .. 2.5 %."""
    truth = Truth(rotating_fraction=0.03)
    runs = as_runs(one_test(truth), truth, force=False)
    res = fit_coastdown(runs, methods=())
    assert res.m_eq_range_kg == pytest.approx((1.01 * truth.mass_kg, 1.05 * truth.mass_kg))
    for k in ('f0', 'c'):
        lo, hi = res.ci95[k]
        ilo, ihi = res.ci95_incl_m_eq[k]
        assert ilo == pytest.approx(lo * 1.01 / 1.03, rel=1e-12)
        assert ihi == pytest.approx(hi * 1.05 / 1.03, rel=1e-12)
    res = fit_coastdown(runs, methods=(), rotating_mass_fraction=0.005)
    assert res.m_eq_range_kg == pytest.approx((truth.mass_kg, 1.025 * truth.mass_kg))
    lo, hi = res.ci95['f0']
    ilo, ihi = res.ci95_incl_m_eq['f0']
    assert ilo == pytest.approx(lo / 1.005, rel=1e-12)
    assert ihi == pytest.approx(hi * 1.025 / 1.005, rel=1e-12)


def test_low_rotating_mass_force_signal():
    """1.5 % rotating mass (half the default): identified from the force signal, 100 seeds."""
    truth = Truth(rotating_fraction=0.015, **HOSTILE)
    (stats, _incl, _docs) = study(truth, force=True, n_seeds=100, seed=2)
    target = reachable_truth(truth)
    for k in KEYS:
        covered, ratio = coverage_and_width(*stats[k], target[k])
        print(k, covered, ratio)
        # 100 seeds: the 85-99 % goal with binomial slack (P < 1 % outside for 88-98 %)
        assert 0.78 <= covered <= 1.0 and ratio <= MAX_WIDTH_PER_SPREAD, (k, covered, ratio)


# ---- the force signal: which force it is, and refusals ----------------------------------------
def one_test(truth, seed=5):
    return generate(truth, 1, 4, seed=seed)[0]


def test_road_force_with_rolling_resistance_is_not_a_negative_inertia():
    """The issue's case: a road-force signal carries F_RR. Fitted as such it gives the inertia
    and F0; declared as a rotating-parts-only force, it is refused, not reported as < 0."""
    truth = Truth(speed_sigma_m_per_s=0.02, force_sigma_n=2.0)
    runs = as_runs(one_test(truth), truth)
    res = fit_coastdown(runs, wheel_radius_m=truth.radius_m)
    assert res.force_signal == 'road'
    lo, hi = res.ci95['rotating_inertia']
    assert lo <= truth.inertia_kg_m2 <= hi and lo > 0
    assert abs(res.f0_n - truth.f0_n) / truth.f0_n < 0.01
    p0, p1 = res.rolling_in_signal
    assert abs(p0 - truth.f0_n) / truth.f0_n < 0.05       # the signal's rolling resistance
    with pytest.raises(CoastdownError) as exc:
        fit_coastdown(runs, wheel_radius_m=truth.radius_m, force_signal='rotating')
    assert '\n' not in str(exc.value) and 'allowed' in str(exc.value)


def test_force_of_the_wrong_sign_is_refused():
    truth = Truth()
    runs = [CoastRun(r.time_s, r.speed_m_per_s, mass_kg=r.mass_kg, direction=r.direction,
                     wheel_speed_rad_per_s=r.wheel_speed_rad_per_s,
                     tractive_force_n=-r.tractive_force_n, label=r.label)
            for r in as_runs(one_test(truth), truth)]
    with pytest.raises(CoastdownError, match=r'non-physical .* allowed > 0') as exc:
        fit_coastdown(runs, wheel_radius_m=truth.radius_m)
    assert '\n' not in str(exc.value)


def test_force_that_is_not_a_tyre_force_is_refused():
    """A signal with a slow 40 N wander the road-load law cannot explain: residual too large."""
    truth = Truth()
    runs = as_runs(one_test(truth), truth)
    bad = [CoastRun(r.time_s, r.speed_m_per_s, mass_kg=r.mass_kg, direction=r.direction,
                    wheel_speed_rad_per_s=r.wheel_speed_rad_per_s,
                    tractive_force_n=r.tractive_force_n + 40.0 * np.sin(0.2 * r.time_s),
                    label=r.label) for r in runs]
    with pytest.raises(CoastdownError, match='residual variance') as exc:
        fit_coastdown(bad, wheel_radius_m=truth.radius_m)
    assert '\n' not in str(exc.value) and 'run 1' in str(exc.value)
    ok = fit_coastdown(bad, wheel_radius_m=truth.radius_m, use_force=False)
    assert ok.method == 'speed_only'


# ---- a grade profile the pairs share ---------------------------------------------------------
PROFILE = dict(grade_amp=0.001, grade_wavelength_m=500.0)


def test_shared_grade_profile_is_flagged_without_and_taken_out_with_the_grade_channel():
    """A 0.1 % / 500 m undulation on the same stretch for every pair biases every pair alike:
    the speed trace alone cannot tell it from the road load (the intervals then hold the truth
    in ~10 % of seeds, make soak). The fitter says so (rule 'follows the road-load law'), and
    with the logged road grade it takes it out: coverage back in 85-99 %."""
    truth = Truth(**PROFILE)
    seed_runs = generate(truth, 1, N_RUNS, seed=7)[0]
    runs = as_runs(seed_runs, truth, force=False)
    res = fit_coastdown(runs, methods=())
    _corrected, validity = assess(res, runs, [None] * len(runs))
    law = [v for v in validity if v['rule'].endswith('follows the road-load law')]
    assert len(law) == N_RUNS and not any(v['passed'] for v in law), law
    assert 'road_grade' in law[0]['detail']
    flat = Truth()
    clean = as_runs(generate(flat, 1, N_RUNS, seed=7)[0], flat, force=False)
    res = fit_coastdown(clean, methods=())
    _corrected, validity = assess(res, clean, [None] * len(clean))
    assert all(v['passed'] for v in validity if v['rule'].endswith('road-load law'))
    stats, _incl, docs = study(truth, force=False, grade=True, n_seeds=N_SEEDS, seed=3)
    assert all(d['method'] == 'speed_only' for d in docs)
    target = reachable_truth(truth)
    scale = 1.03 / (1.0 + truth.rotating_fraction)
    for k in ('f0', 'f1', 'c'):
        covered, ratio = coverage_and_width(*stats[k], target[k] * scale)
        print('grade logged', k, covered, ratio)
        assert COVERAGE[0] <= covered <= COVERAGE[1], (k, covered)
        assert ratio <= MAX_WIDTH_PER_SPREAD, (k, ratio)
