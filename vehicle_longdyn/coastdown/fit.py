"""Coast-down fit: road load F0 + f1 v + c v^2 and the rotating inertia, honestly (3.12).

The per-run speed fits (:mod:`~vehicle_longdyn.coastdown.methods`) give the road load per
unit equivalent mass ``m_eq = m + I_rot / r^2`` (3.168). Forces need ``m_eq``; this module
gets it from one independent fact, and says which (``method``):

``tractive_force``
    a measured longitudinal force signal: the rotating parts obey ``F_x = -J v' - F_RR(v)``
    (3.136; ``F_RR`` the rolling resistance the signal carries, fitted, zero for
    ``force_signal='rotating'``), regressed on each run's fitted deceleration
    (:mod:`~vehicle_longdyn.coastdown.inertia`). A non-physical ``J <= 0`` or a residual far
    above the signal's noise is refused with one line.
``two_masses``
    runs at two or more known masses: rolling resistance scales with mass
    (``F_RR = (f0 + f1 v) m g``, 3.24-3.27), aero does not, so per mass group
    ``a = alpha m / (m + J)``, ``b = beta m / (m + J)``, ``d = c / (m + J)`` with one
    ``J = I / r^2`` for all. Poorly conditioned (J is a few % of m): read the interval.
``given_inertia``
    ``I_rot`` supplied by the user (``--rotating-inertia``).
``speed_only``
    none of the above: the inertia cannot be determined and is reported as None; forces assume
    ``m_eq = 1.03 m``, the UN GTR 15 default rotating-mass allowance, and the intervals are
    labelled conditional on it (``conditional_on``); ``ci95_incl_m_eq`` holds for any rotating
    mass in 1 % .. 5 % of m (the union of the conditional intervals over that m_eq range).

Intervals: each run's fit covariance is residual-based (Newey-West), pairs are averaged and
the run-to-run scatter beyond those covariances widens them (Birge ratio,
:func:`average_pairs`).

Opposite-direction runs are paired and averaged (grade and wind cancel) before run-to-run
statistics (SAE J2263 / UN GTR 15 practice).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
from scipy import stats
from scipy.optimize import least_squares

from vehicle_longdyn.coastdown.inertia import inertia_from_force
from vehicle_longdyn.coastdown.methods import (crossing_time_s, polish_gauss_newton,
                                               PRIMARY_METHOD, RunFit, SPEED_METHODS)
from vehicle_longdyn.coastdown.segments import CoastdownError, CoastRun
from vehicle_longdyn.interfaces import KM_PER_H_TO_M_PER_S

GTR15_ROTATING_MASS_FRACTION = 0.03    # UN GTR 15: default rotating mass, 3 % of the mass
# The speed-only fit's honest doubt about that default: the rotating mass may be anywhere in
# 1 % .. 5 % of m, the range the default sits in the middle of (a car's wheels, tyres, brakes
# and the driveline after the gearbox); a stated allowance f gets the same +- 2 % of m.
ROTATING_FRACTION_HALF_RANGE = 0.02
CONDITIONAL_TEXT = ('m_eq = 1.03 m (UN GTR 15 default rotating mass, assumed, not measured): '
                    'the intervals exclude its uncertainty')
FORCE_SIGNAL_TEXT = {'road': 'tyre force at the road, carrying the rolling resistance',
                     'rotating': 'force on the rotating parts only, no rolling resistance'}
GTR15_PRECISION_LIMIT = 0.03           # statistical accuracy p_j <= 3 %
GTR15_HALF_BAND_M_PER_S = 5.0 * KM_PER_H_TO_M_PER_S    # reference speed +- 5 km/h
METHODS = ('tractive_force', 'two_masses', 'given_inertia', 'speed_only')
COEFFICIENTS = ('f0', 'f1', 'c')
# Not fitted at the start of each run: the gear disengaging, the driver's foot, and a lagging
# speed sensor's start transient (a first-order sensor with 0.3 s lag is within 0.1 % of its
# steady lag after 2 s; the suite's lagged sensor biases f1 by 11 % without this).
SETTLE_S = 2.0
AIR_SPEED_METHOD = 'regression_integrated'


@dataclass(frozen=True)
class Coefficients:
    """Road load ``F0 + f1 v + c v^2`` from one estimator, with 95 % half-widths (NaN = none)."""

    f0_n: float
    f1_n_s_per_m: float
    c_n_s2_per_m2: float
    half_width95: Tuple[float, float, float] = (float('nan'),) * 3

    def as_array(self) -> np.ndarray:
        return np.array([self.f0_n, self.f1_n_s_per_m, self.c_n_s2_per_m2])


@dataclass(frozen=True)
class Precision:
    """Run-to-run statistical precision (needs two or more direction pairs).

    ``coefficient`` : J2263-style ``t s / (sqrt(n) |mean|)`` per coefficient (f0, f1, c).
    ``gtr15`` : per reference speed (m/s) the UN GTR 15 statistical accuracy of the pair-
    averaged coast-down times through +- 5 km/h, ``p_j = t h_j / (sqrt(n) dt_j)``.
    ``passed`` : every ``p_j <= 0.03``; None when it cannot be computed.
    """

    n_pairs: int
    coefficient: Dict[str, float] = field(default_factory=dict)
    gtr15: Dict[float, float] = field(default_factory=dict)
    passed: Optional[bool] = None


@dataclass(frozen=True)
class CoastdownFit:
    """The result of :func:`fit_coastdown` (SI; forces at the reference mass)."""

    f0_n: float
    f1_n_s_per_m: float
    c_n_s2_per_m2: float
    rotating_inertia_kg_m2: Optional[float]
    method: str
    ci95: Dict[str, Optional[Tuple[float, float]]]
    runs: int
    mass_kg: float
    equivalent_mass_kg: float
    assumption: str
    by_method: Dict[str, Coefficients]
    inertia_by_method: Dict[str, float]
    run_fits: List[RunFit]
    precision: Precision
    conditional_on: Optional[str] = None
    ci95_incl_m_eq: Optional[Dict[str, Optional[Tuple[float, float]]]] = None
    m_eq_range_kg: Optional[Tuple[float, float]] = None
    force_signal: Optional[str] = None
    rolling_in_signal: Optional[Tuple[float, float]] = None
    primary: str = PRIMARY_METHOD

    def to_json(self) -> dict:
        """The keys of docs/interfaces.md#coastdown_fit-json: f0, f1, c, rotating_inertia, ....

        ``ci95_conditional_on``: what the intervals assume (null when nothing unmeasured);
        ``ci95_incl_m_eq``: speed_only, the intervals with the assumed m_eq's uncertainty.
        """
        return {'f0': self.f0_n, 'f1': self.f1_n_s_per_m, 'c': self.c_n_s2_per_m2,
                'rotating_inertia': self.rotating_inertia_kg_m2, 'method': self.method,
                'ci95': _json_intervals(self.ci95), 'runs': self.runs,
                'ci95_conditional_on': self.conditional_on,
                'ci95_incl_m_eq': (None if self.ci95_incl_m_eq is None
                                   else _json_intervals(self.ci95_incl_m_eq))}


def _json_intervals(ci):
    return {k: (None if v is None else [float(v[0]), float(v[1])]) for k, v in ci.items()}


def t95(dof: float) -> float:
    """Two-sided 95 % Student t factor (normal for infinite dof)."""
    return float(stats.norm.ppf(0.975)) if not np.isfinite(dof) else float(
        stats.t.ppf(0.975, dof))


def pair_runs(runs: Sequence[CoastRun]) -> List[List[int]]:
    """Indices grouped into opposite-direction pairs (consecutive +1/-1), else singles."""
    groups, i = [], 0
    while i < len(runs):
        if (i + 1 < len(runs) and runs[i].direction != 0
                and runs[i].direction == -runs[i + 1].direction):
            groups.append([i, i + 1])
            i += 2
        else:
            groups.append([i])
            i += 1
    return groups


def average_pairs(values: np.ndarray, covs: np.ndarray, pairs: List[List[int]]):
    """Pair-average per-run vectors; return (mean, cov of the mean, dof, pair values).

    The covariance is the runs' propagated fit covariance (the residual-based
    :func:`methods.hac_covariance`), scaled per coefficient by the Birge ratio
    ``max(1, chi^2 / (n - 1))`` of the pair values' scatter around their mean when there are
    two or more pairs: what the runs disagree by beyond their own intervals (wind that varies,
    a grade profile, a misfit) widens the interval; agreeing runs do not shrink it below the
    fits' own (dof = inf). Runs without a covariance (NaN: the two-point methods) use the
    run-to-run scatter alone (dof = n - 1).
    """
    pv = np.array([values[p].mean(axis=0) for p in pairs])
    n = len(pairs)
    mean = pv.mean(axis=0)
    pcovs = np.array([sum(covs[i] for i in p) / len(p) ** 2 for p in pairs])
    pcov = pcovs.sum(axis=0) / n ** 2
    if not np.all(np.isfinite(pcov)):
        if n >= 2:
            return mean, np.atleast_2d(np.cov(pv.T, ddof=1)) / n, n - 1, pv
        return mean, pcov, np.inf, pv
    if n >= 2:
        var = np.array([np.diagonal(c) for c in pcovs])
        with np.errstate(divide='ignore', invalid='ignore'):
            chi2 = np.where(var > 0, (pv - mean) ** 2 / var, 0.0).sum(axis=0)
        scale = np.sqrt(np.maximum(1.0, chi2 / (n - 1)))
        pcov = pcov * np.outer(scale, scale)
    return mean, pcov, np.inf, pv


def _group_stats(rel, covs, idx, runs):
    """Pair-averaged (a, b, d) of one mass group and a full-rank covariance for weighting."""
    pairs = pair_runs([runs[i] for i in idx])
    mean, cov, _dof, _pv = average_pairs(rel[idx], covs[idx], pairs)
    if not np.all(np.isfinite(cov)) or np.any(np.diag(cov) <= 0):
        cov = np.diag((np.abs(mean) * 1e-3) ** 2)
    return mean, cov


def _two_mass_fit(groups: Dict[float, Tuple[np.ndarray, np.ndarray]]):
    """(alpha, beta, c, J) and covariance from per-mass (a, b, d) means and covariances."""
    masses = sorted(groups)
    weights = []
    for m in masses:
        cov = groups[m][1]
        scale = np.abs(groups[m][0]) * 1e-3 + 1e-12
        cov = np.where(np.isfinite(cov), cov, 0.0) + np.diag(scale ** 2) * 1e-6
        weights.append(np.linalg.cholesky(np.linalg.inv(cov)).T)

    def resid(p):
        alpha, beta, c, j = p
        out = []
        for m, wt in zip(masses, weights):
            model = np.array([alpha * m, beta * m, c]) / (m + j)
            out.append(wt @ (groups[m][0] - model))
        return np.concatenate(out)

    def jac(p):
        """Exact: d model / d (alpha, beta, c, J) = (m, m, 1 on the diagonal, -model) / (m + J)."""
        alpha, beta, c, j = p
        out = []
        for m, wt in zip(masses, weights):
            model = np.array([alpha * m, beta * m, c]) / (m + j)
            dmodel = np.column_stack([np.diag([m, m, 1.0]) / (m + j), -model / (m + j)])
            out.append(-wt @ dmodel)
        return np.vstack(out)

    m0 = masses[0]
    a0, b0, d0 = groups[m0][0]
    p0 = np.array([a0, b0, d0 * m0, 0.03 * m0])
    sol = least_squares(resid, p0, jac=jac, x_scale=np.abs(p0) + 1e-6, method='lm',
                        xtol=1e-14, ftol=1e-14)
    # As the trace fit: the stationary point, not where the optimiser's tolerance stopped.
    x, _r, jx = polish_gauss_newton(resid, jac, sol.x)
    cov = np.linalg.pinv(jx.T @ jx)
    return x, cov


def _absolute(rel_mean, rel_cov, m_eq, var_m_eq, dof):
    """Scale (a, b, d) by m_eq (delta method), return Coefficients with 95 % half-widths."""
    val = rel_mean * m_eq
    cov = rel_cov * m_eq ** 2 + np.outer(rel_mean, rel_mean) * var_m_eq
    hw = t95(dof) * np.sqrt(np.abs(np.diag(cov)))
    return Coefficients(*map(float, val), half_width95=tuple(map(float, hw)))


def union_over_m_eq(rel_mean, rel_cov, dof, m_eq_lo, m_eq_hi):
    """95 % intervals that hold for every ``m_eq`` in ``[m_eq_lo, m_eq_hi]``: the union of the
    conditional intervals ``m_eq (rel +- t s_rel)`` over that range.

    Every coefficient is ``rel m_eq`` (force = deceleration per unit mass x m_eq) and the
    interval's ends are linear in ``m_eq``, so the union's ends are at the range's ends.
    Whatever the true ``m_eq`` in the range, the union contains the conditional interval at
    it, so it covers the truth at least as often as that one (>= 95 %); a probability spread
    over the range (the delta method) under-covers a truth near an end of it.
    """
    hw = t95(dof) * np.sqrt(np.abs(np.diag(rel_cov)))
    out = {}
    for k, name in enumerate(COEFFICIENTS):
        if not np.isfinite(hw[k]):
            out[name] = None
            continue
        ends = [m * (rel_mean[k] + s * hw[k]) for m in (m_eq_lo, m_eq_hi) for s in (-1, 1)]
        out[name] = (float(min(ends)), float(max(ends)))
    return out


def _intervals(coef: Coefficients) -> Dict[str, Optional[Tuple[float, float]]]:
    """``{f0, f1, c: (lo, hi) or None}`` from a :class:`Coefficients`' half-widths."""
    out = {}
    for k, name in enumerate(COEFFICIENTS):
        hw = coef.half_width95[k]
        val = coef.as_array()[k]
        out[name] = (val - hw, val + hw) if np.isfinite(hw) else None
    return out


def precision_statistics(runs, fits, pairs, m_eq) -> Precision:
    """J2263-style coefficient precision and the UN GTR 15 statistical accuracy (p_j)."""
    n = len(pairs)
    if n < 2:
        return Precision(n_pairs=n)
    t = t95(n - 1)
    vals = np.array([f.coefficients * m_eq for f in fits])
    pv = np.array([vals[p].mean(axis=0) for p in pairs])
    coef = {name: float(t * pv[:, k].std(ddof=1) / (np.sqrt(n) * abs(pv[:, k].mean())))
            if abs(pv[:, k].mean()) > 0 else float('nan')
            for k, name in enumerate(COEFFICIENTS)}
    v_top = min(float(np.max(r.speed_m_per_s)) for r in runs) - GTR15_HALF_BAND_M_PER_S
    v_bot = max(float(np.min(r.speed_m_per_s)) for r in runs) + GTR15_HALF_BAND_M_PER_S
    gtr = {}
    for kmh in range(20, 200, 10):
        vj = kmh * KM_PER_H_TO_M_PER_S
        if not v_bot <= vj <= v_top:
            continue
        dts = []
        for r in runs:
            dts.append(crossing_time_s(r, vj - GTR15_HALF_BAND_M_PER_S)
                       - crossing_time_s(r, vj + GTR15_HALF_BAND_M_PER_S))
        dts = np.array(dts)
        pair_dt = np.array([len(p) / np.sum(1.0 / dts[p]) for p in pairs])  # harmonic mean
        gtr[round(vj, 4)] = float(t * pair_dt.std(ddof=1) / (np.sqrt(n) * pair_dt.mean()))
    passed = bool(all(p <= GTR15_PRECISION_LIMIT for p in gtr.values())) if gtr else None
    return Precision(n_pairs=n, coefficient=coef, gtr15=gtr, passed=passed)


def fit_coastdown(runs: Sequence[CoastRun], *, mass_kg: Optional[float] = None,
                  wheel_radius_m: Optional[float] = None,
                  rotating_inertia_kg_m2: Optional[float] = None,
                  methods: Sequence[str] = tuple(SPEED_METHODS),
                  force_signal: str = 'road', use_force: bool = True,
                  settle_s: float = SETTLE_S,
                  rotating_mass_fraction: Optional[float] = None) -> CoastdownFit:
    """Fit F0, f1, c and the rotating inertia at the wheels to coast-down runs.

    Parameters
    ----------
    runs : the coast segments (:class:`CoastRun`), in recording order.
    mass_kg : test mass, kg; overrides every run's own ``mass_kg``.
    wheel_radius_m : rolling radius, m; needed to turn ``I_rot`` into ``I_rot / r^2``.
    rotating_inertia_kg_m2 : known inertia at the wheels (``--rotating-inertia``); used
        instead of identifying it.
    methods : the speed-only estimators to run (the primary ``trace_fit`` always runs).
    force_signal : what ``tractive_force`` is (:mod:`~vehicle_longdyn.coastdown.inertia`):
        ``road`` = tyre force at the road, carrying the rolling resistance (default);
        ``rotating`` = a force that slows only the rotating parts (the simulator's).
    use_force : False ignores ``tractive_force`` (speed-only fit).
    settle_s : the first seconds of every run that are not fitted (``SETTLE_S``).
    rotating_mass_fraction : the stated rotating-mass allowance m_r / m for a speed-only fit
        (default: the UN GTR 15 3 %); ``ci95_incl_m_eq`` holds for any allowance within
        +- 2 % of m of it (``ROTATING_FRACTION_HALF_RANGE``, not below 0).

    Returns
    -------
    CoastdownFit ; ``f0_n``, ``f1_n_s_per_m`` and ``c_n_s2_per_m2`` are from the whole-trace
    least-squares fit (``trace_fit``) at the mass of the first run.
    """
    if not runs:
        raise CoastdownError('no coast runs to fit')
    runs = [r.after(settle_s) for r in runs]
    masses = []
    for r in runs:
        m = mass_kg if mass_kg is not None else r.mass_kg
        if m is None:
            raise CoastdownError(f'{r.label}: vehicle mass unknown: pass --mass KG (> 0)')
        if not m > 0:
            raise CoastdownError(f'mass = {m!r} kg is invalid: allowed > 0 kg')
        masses.append(float(m))
    if wheel_radius_m is not None and not wheel_radius_m > 0:
        raise CoastdownError(f'wheel radius = {wheel_radius_m!r} m is invalid: allowed > 0 m')
    if rotating_mass_fraction is not None and not 0.0 <= rotating_mass_fraction <= 0.2:
        raise CoastdownError(f'rotating mass fraction = {rotating_mass_fraction!r} is invalid: '
                             'allowed 0 .. 0.2')
    if rotating_inertia_kg_m2 is not None and not rotating_inertia_kg_m2 >= 0:
        raise CoastdownError(f'rotating inertia = {rotating_inertia_kg_m2!r} kg m^2 is '
                             'invalid: allowed >= 0 kg m^2')
    # With an anemometer's air speed or the road grade on every run, the integrated regression
    # has them in (3.31, 3.34) and reports; the trace fits (still air, flat) are shown too.
    primary_name = (AIR_SPEED_METHOD if all(r.air_speed_m_per_s is not None
                                            or r.road_grade is not None for r in runs)
                    else PRIMARY_METHOD)
    names = [primary_name] + [m for m in methods if m != primary_name]
    fits = {primary_name: [SPEED_METHODS[primary_name](r) for r in runs]}
    for name in names[1:]:
        try:
            fits[name] = [SPEED_METHODS[name](r) for r in runs]
        except CoastdownError:
            pass        # a secondary estimator that cannot fit these runs is left out
    names = list(fits)
    primary = fits[primary_name]
    rel = np.array([f.coefficients for f in primary])
    covs = np.array([f.cov for f in primary])
    m_ref = masses[0]
    distinct = sorted(set(round(m, 1) for m in masses))
    with_force = [i for i, r in enumerate(runs) if r.tractive_force_n is not None]
    inertia_by_method: Dict[str, float] = {}
    var_j = 0.0
    inertia_ci = None
    conditional_on = None
    rolling_in_signal = None

    if rotating_inertia_kg_m2 is not None:
        if wheel_radius_m is None:
            raise CoastdownError('--rotating-inertia needs the wheel radius: pass '
                                 '--wheel-radius M (> 0)')
        method = 'given_inertia'
        inertia = float(rotating_inertia_kg_m2)
        j_kg = inertia / wheel_radius_m ** 2
        assumption = f'rotating inertia given: {inertia:g} kg m^2 at the wheels'
    elif with_force and use_force:
        if wheel_radius_m is None:
            raise CoastdownError('tractive_force is in the data but the wheel radius is '
                                 'unknown: pass --wheel-radius M (> 0)')
        method = 'tractive_force'
        force = inertia_from_force([runs[i] for i in with_force],
                                   [primary[i] for i in with_force], force_signal)
        j_kg, var_j = force.j_kg, force.var_j
        inertia = j_kg * wheel_radius_m ** 2
        hw = t95(np.inf) * np.sqrt(var_j) * wheel_radius_m ** 2
        inertia_ci = (inertia - hw, inertia + hw)
        inertia_by_method['force_regression'] = inertia
        rolling_in_signal = force.rolling_n
        what = FORCE_SIGNAL_TEXT[force_signal]
        assumption = (f'rotating inertia from the force signal ({what}) regressed on the '
                      'fitted deceleration, with the known mass')
    elif len(distinct) >= 2:
        method = 'two_masses'
        groups = {m: _group_stats(rel, covs, [i for i, mm in enumerate(masses)
                                              if round(mm, 1) == m], runs)
                  for m in distinct}
        p, pcov = _two_mass_fit(groups)
        j_kg, var_j = float(p[3]), float(pcov[3, 3])
        assumption = ('rotating inertia from runs at known masses ' + ', '.join(
            f'{m:g}' for m in distinct) + ' kg (rolling resistance proportional to mass, '
            'aero independent of it)')
        if wheel_radius_m is not None:
            inertia = j_kg * wheel_radius_m ** 2
            hw = t95(np.inf) * np.sqrt(var_j) * wheel_radius_m ** 2
            inertia_ci = (inertia - hw, inertia + hw)
            inertia_by_method['two_masses'] = inertia
        else:
            inertia = None
            assumption += '; no wheel radius, so only I/r^2 = %.4g kg is known' % j_kg
    else:
        method = 'speed_only'
        inertia = None
        fraction = (GTR15_ROTATING_MASS_FRACTION if rotating_mass_fraction is None
                    else float(rotating_mass_fraction))
        j_kg = fraction * m_ref
        conditional_on = (CONDITIONAL_TEXT if rotating_mass_fraction is None else
                          f'm_eq = {1 + fraction:.4g} m (stated rotating-mass allowance, not '
                          'measured): the intervals exclude its uncertainty')
        assumption = ('speed alone fixes only F0/m_eq and c/m_eq: the rotating inertia is not '
                      'identifiable and is not reported; forces assume m_eq = 1.03 m (UN GTR '
                      '15 default rotating mass), so the 95 % intervals are conditional on '
                      'it (ci95_incl_m_eq holds for any rotating mass within 2 % of m of '
                      'it). Give --rotating-inertia, or record tractive_force and '
                      'wheel_speed, or runs at two masses')

    pairs = pair_runs(runs)
    by_method = {}
    if method == 'two_masses':
        # One model for all masses: report the coefficients at the reference mass.
        for name in names:
            rel_n = np.array([f.coefficients for f in fits[name]])
            cov_n = np.array([f.cov for f in fits[name]])
            groups = {m: _group_stats(rel_n, cov_n, [i for i, mm in enumerate(masses)
                                                     if round(mm, 1) == m], runs)
                      for m in distinct}
            pp, ppcov = _two_mass_fit(groups) if name != primary_name else (p, pcov)
            val = np.array([pp[0] * m_ref, pp[1] * m_ref, pp[2]])
            jac = np.diag([m_ref, m_ref, 1.0])
            cv = jac @ ppcov[:3, :3] @ jac.T
            hw = t95(np.inf) * np.sqrt(np.abs(np.diag(cv)))
            by_method[name] = Coefficients(*map(float, val), half_width95=tuple(map(float, hw)))
        m_eq_ref = m_ref + j_kg
    else:
        m_eq = np.array(masses) + j_kg
        m_eq_ref = m_ref + j_kg
        for name in names:
            rel_n = np.array([f.coefficients for f in fits[name]])
            cov_n = np.array([f.cov for f in fits[name]])
            # Each run at its own m_eq; rolling resistance (F0, f1) is proportional to the
            # mass (3.24-3.27), so runs at another mass are expressed at the reference mass.
            mass_ratio = m_ref / np.array(masses)
            scaled = rel_n * (m_eq / m_eq_ref)[:, None] * np.column_stack(
                [mass_ratio, mass_ratio, np.ones_like(mass_ratio)])
            mean, cov, dof, _ = average_pairs(scaled, cov_n, pairs)
            by_method[name] = _absolute(mean, cov, m_eq_ref, var_j, dof)
            if name == primary_name:
                pair_mean, pair_cov, pair_dof = mean, cov, dof
    best = by_method[primary_name]
    ci = _intervals(best)
    ci['rotating_inertia'] = inertia_ci
    ci_m_eq = m_eq_range = None
    if conditional_on is not None:
        # The same pair means, for any rotating mass within +- 2 % of m of the assumed one.
        m_eq_range = (m_ref * (1.0 + max(fraction - ROTATING_FRACTION_HALF_RANGE, 0.0)),
                      m_ref * (1.0 + fraction + ROTATING_FRACTION_HALF_RANGE))
        ci_m_eq = union_over_m_eq(pair_mean, pair_cov, pair_dof, *m_eq_range)
    prec = precision_statistics(runs, primary, pairs, m_eq_ref)
    return CoastdownFit(
        f0_n=best.f0_n, f1_n_s_per_m=best.f1_n_s_per_m, c_n_s2_per_m2=best.c_n_s2_per_m2,
        rotating_inertia_kg_m2=inertia, method=method, ci95=ci, runs=len(runs), mass_kg=m_ref,
        equivalent_mass_kg=float(m_eq_ref), assumption=assumption, by_method=by_method,
        inertia_by_method=inertia_by_method, run_fits=primary, precision=prec,
        conditional_on=conditional_on, ci95_incl_m_eq=ci_m_eq, m_eq_range_kg=m_eq_range,
        force_signal=force_signal if method == 'tractive_force' else None,
        rolling_in_signal=rolling_in_signal, primary=primary_name)
