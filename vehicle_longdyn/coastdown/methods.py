"""Per-run coast-down fits from the speed trace alone (3.145-3.170).

A speed trace fixes only the road load per unit equivalent mass
(docs/model.md#identifiability): with
``m_eq v' = -(F0 + f1 v + c v^2)`` (3.145, 3.168) every method here returns

    a = F0 / m_eq  (m/s^2),   b = f1 / m_eq  (1/s),   d = c / m_eq  (1/m),

i.e. ``v' = -(a + b v + d v^2)``. Scaling to forces needs ``m_eq``, which
:mod:`vehicle_longdyn.coastdown.fit` identifies (or refuses to).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import cumulative_trapezoid, solve_ivp
from scipy.optimize import least_squares

from vehicle_longdyn.coastdown.segments import CoastdownError, CoastRun

NAN_COV = np.full((3, 3), np.nan)
GRAVITY_M_PER_S2 = 9.81             # as the simulator's default environment.gravity
GRADE_MASS_RATIO = 1.0 / 1.03


@dataclass(frozen=True)
class RunFit:
    """Road load per unit equivalent mass of one run, ``v' = -(a + b v + d v^2)``.

    Attributes
    ----------
    method : which estimator produced it.
    a_m_per_s2, b_per_s, d_per_m : F0/m_eq, f1/m_eq, c/m_eq.
    cov : 3x3 covariance of (a, b, d) from the Jacobian / normal equations (NaN if none).
    v0_m_per_s : fitted speed at the first sample (NaN if not fitted).
    rms_m_per_s : RMS speed residual of the fitted trace (NaN if not a trace fit).
    """

    method: str
    a_m_per_s2: float
    b_per_s: float
    d_per_m: float
    cov: np.ndarray
    v0_m_per_s: float = float('nan')
    rms_m_per_s: float = float('nan')

    @property
    def coefficients(self) -> np.ndarray:
        return np.array([self.a_m_per_s2, self.b_per_s, self.d_per_m])


def hac_covariance(jac: np.ndarray, resid: np.ndarray) -> np.ndarray:
    """Newey-West covariance of a least-squares estimate from its Jacobian and residual.

    ``(J^T J)^-1 S (J^T J)^-1`` with ``S`` the Bartlett-weighted sum of the residual-scaled
    Jacobian's autocovariances; the bandwidth is Andrews' (1991) AR(1) plug-in,
    ``1.1447 (4 rho^2 n / ((1 - rho)^2 (1 + rho)^2))^(1/3)``, from the residual's lag-1
    autocorrelation ``rho`` (clipped to 0.97). For white residuals it is ``s^2 (J^T J)^-1``;
    a correlated residual (sensor lag, wind, grade, a model that misfits) widens it.
    """
    jac = np.asarray(jac, dtype=np.float64)
    n = len(resid)
    r0 = float(resid @ resid)
    rho = float(resid[1:] @ resid[:-1]) / r0 if r0 > 0 else 0.0
    rho = min(max(rho, 0.0), 0.97)
    alpha = 4.0 * rho * rho / ((1.0 - rho) ** 2 * (1.0 + rho) ** 2)
    lags = int(min(np.ceil(1.1447 * (alpha * n) ** (1.0 / 3.0)), n // 4))
    g = jac * resid[:, None]
    meat = g.T @ g
    for lag in range(1, lags + 1):
        gamma = g[lag:].T @ g[:-lag]
        meat += (1.0 - lag / (lags + 1.0)) * (gamma + gamma.T)
    dof = max(n - jac.shape[1], 1)
    bread = np.linalg.pinv(jac.T @ jac)
    return bread @ meat @ bread * (n / dof)


def riccati_speed(t_s: np.ndarray, v0_m_per_s: float, a: float, b: float, d: float):
    """Speed of ``v' = -(a + b v + d v^2)`` from ``v0`` at ``t = 0``; zero once stopped.

    For ``4 a d > b^2`` (always, for a real road load) the closed form is the tan law
    generalised to a linear term: with ``u = 2 d v + b`` and ``q = sqrt(4 a d - b^2)``,
    ``u(t) = q tan(atan(u0 / q) - q t / 2)``; for ``b = 0`` it is exactly (3.158-3.167),
    ``v = sqrt(a/d) tan(atan(v0 sqrt(d/a)) - sqrt(a d) t)``. Otherwise the ODE is integrated
    numerically (LSODA, rtol 1e-10).
    """
    t = np.asarray(t_s, dtype=np.float64)
    disc = 4.0 * a * d - b * b
    if d > 0 and disc > 0:
        q = np.sqrt(disc)
        phi = np.arctan((2.0 * d * v0_m_per_s + b) / q) - 0.5 * q * t
        phi_stop = np.arctan(b / q)   # v = 0 there
        v = (q * np.tan(np.maximum(phi, phi_stop)) - b) / (2.0 * d)
        return np.maximum(v, 0.0)

    def rhs(_t, y):
        vv = max(y[0], 0.0)
        return [-(a + b * vv + d * vv * vv) if vv > 0 else 0.0]

    sol = solve_ivp(rhs, (0.0, float(t[-1])), [v0_m_per_s], method='LSODA', t_eval=t,
                    rtol=1e-10, atol=1e-10)
    v = np.zeros_like(t)
    v[:sol.y.shape[1]] = sol.y[0]
    return np.maximum(v, 0.0)


def riccati_jacobian(t_s: np.ndarray, v0_m_per_s: float, a: float, b: float, d: float):
    """Partial derivatives of :func:`riccati_speed` by ``(a, b, d, v0)``: an ``(n, 4)`` array.

    Exact on the closed form (``d > 0``, ``4 a d > b^2``): with ``u0 = 2 d v0 + b``,
    ``q = sqrt(4 a d - b^2)``, ``phi = atan(u0 / q) - q t / 2`` and
    ``v = (q tan(phi) - b) / (2 d)``, by the chain rule through ``q``, ``u0`` and ``phi``; zero
    once the car has stopped (``v`` is 0 there whatever the parameters). Elsewhere (the
    numerically integrated case) forward differences of :func:`riccati_speed`.
    """
    t = np.asarray(t_s, dtype=np.float64)
    p = np.array([a, b, d, v0_m_per_s], dtype=np.float64)
    disc = 4.0 * a * d - b * b
    if not (d > 0 and disc > 0):
        base = riccati_speed(t, v0_m_per_s, a, b, d)
        out = np.empty((len(t), 4))
        for k in range(4):
            h = np.sqrt(np.finfo(float).eps) * max(abs(p[k]), 1e-8)
            pk = p.copy()
            pk[k] += h
            out[:, k] = (riccati_speed(t, pk[3], pk[0], pk[1], pk[2]) - base) / h
        return out
    q = np.sqrt(disc)
    u0 = 2.0 * d * v0_m_per_s + b
    dq = np.array([2.0 * d, -b, 2.0 * a, 0.0]) / q
    du0 = np.array([0.0, 1.0, 2.0 * v0_m_per_s, 2.0 * d])
    dtheta0 = (q * du0 - u0 * dq) / (q * q + u0 * u0)
    phi = np.arctan(u0 / q) - 0.5 * q * t
    tan_phi = np.tan(phi)
    v = (q * tan_phi - b) / (2.0 * d)
    dphi = dtheta0[None, :] - 0.5 * t[:, None] * dq[None, :]
    dnum = (dq[None, :] * tan_phi[:, None] + (q * (1.0 + tan_phi * tan_phi))[:, None] * dphi
            - np.array([0.0, 1.0, 0.0, 0.0])[None, :])
    out = dnum / (2.0 * d)
    out[:, 2] -= v / d
    out[phi <= np.arctan(b / q)] = 0.0
    return out


def fit_integrated(run: CoastRun) -> RunFit:
    """Deceleration regression on integrated data (3.168-3.170, integrated form).

    Integrating ``v' = -(a + b v + d v^2)`` once gives, at every sample k,
    ``v_k = v0 - a T_k - b int_0^T_k v dt - d int_0^T_k v^2 dt``: linear in (v0, a, b, d),
    no differentiation of noisy samples. With the run's ``air_speed_m_per_s`` (an anemometer)
    the drag integral is ``int v_A |v_A| dt`` (3.31): the wind is in the fit. With its
    ``road_grade`` the known ``g sin(theta) m / m_eq`` is taken out (``m / m_eq`` at the GTR 15
    default 1/1.03: a 2 % error in it moves a 0.5 % grade's term by 1e-3 m/s^2).
    """
    t = run.time_s - run.time_s[0]
    v = run.speed_m_per_s
    v_air = v if run.air_speed_m_per_s is None else run.air_speed_m_per_s
    x = np.column_stack([np.ones_like(t), -t, -cumulative_trapezoid(v, t, initial=0.0),
                         -cumulative_trapezoid(v_air * np.abs(v_air), t, initial=0.0)])
    y = v
    if run.road_grade is not None:
        # The known grade force m g sin(theta) decelerates m_eq (3.34, 3.168).
        y = v + GRADE_MASS_RATIO * GRAVITY_M_PER_S2 * cumulative_trapezoid(
            np.sin(np.arctan(run.road_grade)), t, initial=0.0)
    scale = np.sqrt(np.sum(x * x, axis=0))
    coef, *_ = np.linalg.lstsq(x / scale, y, rcond=None)
    coef = coef / scale
    resid = y - x @ coef
    cov = hac_covariance(x, resid)
    return RunFit('regression_integrated', float(coef[1]), float(coef[2]), float(coef[3]),
                  cov[1:, 1:], float(coef[0]), float(np.sqrt(np.mean(resid ** 2))))


POLISH_ITERATIONS = 8
POLISH_STEP_REL = 1e-13
POLISH_COST_SLACK = 1e-10    # far above the cost's rounding (~1e-14), far below a real rise


def polish_gauss_newton(resid, jac, x0: np.ndarray):
    """Gauss-Newton steps from an optimiser's answer to the least-squares stationary point.

    The optimiser stops on its own tolerances (a relative cost change below ``ftol``): for a
    parameter the trace pins down loosely (f1, ~10 % per run) the cost is flat to ~1e-14
    relative, the level of its own rounding, over ~1e-6 of f1, so the optimiser ends wherever
    its path happened to (scipy 1.11's MINPACK and scipy 1.17's differed by 1.3e-6 in f1 on
    the same data). The stationary point ``J^T r = 0`` is sharp where the cost is not: each
    step here solves the linearised problem exactly (``lstsq(J, -r)``, exact Jacobian),
    which converges fast near the minimum. A step that raises the cost by more than its
    rounding (``POLISH_COST_SLACK``) is refused (the optimiser's answer was not near a
    minimum); the steps stop when they are below ``POLISH_STEP_REL`` of the parameters.
    Returns ``(x, r(x), J(x))``.
    """
    x = np.asarray(x0, dtype=np.float64).copy()
    r = resid(x)
    cost = float(r @ r)
    for _ in range(POLISH_ITERATIONS):
        jx = jac(x)
        col = np.sqrt(np.sum(jx * jx, axis=0))
        col[col == 0] = 1.0
        step, *_ = np.linalg.lstsq(jx / col, -r, rcond=None)
        step = step / col
        x_new = x + step
        r_new = resid(x_new)
        cost_new = float(r_new @ r_new)
        if not cost_new <= cost * (1.0 + POLISH_COST_SLACK):
            break
        x, r, cost = x_new, r_new, cost_new
        if np.all(np.abs(step) <= POLISH_STEP_REL * np.abs(x)):
            break
    return x, r, jac(x)


def fit_trace(run: CoastRun, *, with_f1: bool = True) -> RunFit:
    """Non-linear least squares of the whole speed trace (3.158-3.167).

    ``with_f1=False`` is the textbook analytical model with constant F0 (the tan law, fitting
    a, d and v0); ``with_f1=True`` adds the linear term (a, b, d, v0). Started from
    :func:`fit_integrated`. The covariance is :func:`hac_covariance` at the optimum (``s^2
    (J^T J)^-1`` for white residuals, wider when the residual is correlated).
    """
    t = run.time_s - run.time_s[0]
    v = run.speed_m_per_s
    start = fit_integrated(run)
    a0, b0, d0 = start.coefficients
    if not with_f1 or not (a0 > 0 and d0 > 0):
        # A quadratic-only seed: refit the integrated regression without the linear term.
        x = np.column_stack([np.ones_like(t), -t, -cumulative_trapezoid(v * v, t, initial=0.0)])
        coef, *_ = np.linalg.lstsq(x, v, rcond=None)
        a0, b0, d0 = max(coef[1], 1e-4), 0.0, max(coef[2], 1e-6)
    if with_f1:
        p0 = np.array([a0, b0, d0, v[0]])
        cols = [0, 1, 2, 3]

        def model(p):
            return p[3], p[0], p[1], p[2]
    else:
        p0 = np.array([a0, d0, v[0]])
        cols = [0, 2, 3]

        def model(p):
            return p[2], p[0], 0.0, p[1]

    def resid(p):
        return riccati_speed(t, *model(p)) - v

    def jac(p):
        return riccati_jacobian(t, *model(p))[:, cols]

    sol = least_squares(resid, p0, jac=jac, x_scale=np.abs(p0) + 1e-9, method='lm',
                        xtol=1e-12, ftol=1e-12)
    x, r, jx = polish_gauss_newton(resid, jac, sol.x)
    cov_p = hac_covariance(jx, r)
    if with_f1:
        a, b, d, v0 = x
        cov = cov_p[:3, :3]
    else:
        a, d, v0 = x
        b = 0.0
        cov = np.zeros((3, 3))
        cov[np.ix_([0, 2], [0, 2])] = cov_p[:2, :2]
    name = 'trace_fit' if with_f1 else 'tan_law'
    return RunFit(name, float(a), float(b), float(d), cov, float(v0),
                  float(np.sqrt(np.mean(r ** 2))))


def crossing_time_s(run: CoastRun, speed_m_per_s: float, half_width_m_per_s: float = 0.5):
    """Time at which the (noisy, falling) speed passes ``speed_m_per_s``.

    A straight line t(v) is fitted to the samples within ``half_width`` of the target, so
    sensor noise averages out instead of picking the first noisy crossing.
    """
    t, v = run.time_s, run.speed_m_per_s
    sel = np.flatnonzero(np.abs(v - speed_m_per_s) <= half_width_m_per_s)
    if sel.size >= 3 and np.ptp(v[sel]) > 0:
        vs, ts = v[sel] - v[sel].mean(), t[sel] - t[sel].mean()
        slope = float(vs @ ts) / float(vs @ vs)
        return float(t[sel].mean() + slope * (speed_m_per_s - v[sel].mean()))
    below = np.flatnonzero(v <= speed_m_per_s)
    if below.size == 0 or below[0] == 0:
        raise CoastdownError(f'{run.label}: speed never crosses {speed_m_per_s:.2f} m/s')
    i = int(below[0])
    return float(np.interp(speed_m_per_s, [v[i], v[i - 1]], [t[i], t[i - 1]]))


def two_point_bands(run: CoastRun):
    """The high and low speed intervals of the two-point method (3.147-3.157).

    High band: 90 % -> 70 % of the run's speed range; low band: 20 % -> 2 % (as low as the
    data go, where the simple method neglects drag). Returns ``(high, low)`` as
    ``(v1, v2, dt)`` and ``(v3, v4, dt)``.
    """
    v = run.speed_m_per_s
    n = max(len(v) // 20, 3)
    v_hi = float(np.median(v[:n]))
    v_lo = float(np.median(v[-n:]))
    span = v_hi - v_lo
    bands = []
    for upper, lower in ((0.9, 0.7), (0.2, 0.02)):
        v1, v2 = v_lo + upper * span, v_lo + lower * span
        dt = crossing_time_s(run, v2) - crossing_time_s(run, v1)
        if not dt > 0:
            raise CoastdownError(f'{run.label}: speed does not fall from {v1:.2f} to '
                                 f'{v2:.2f} m/s')
        bands.append((v1, v2, dt))
    return bands[0], bands[1]


def fit_two_point(run: CoastRun, *, exact: bool = False) -> RunFit:
    """The two-point method (3.147-3.157), by :func:`analysis.coastdown_two_point`.

    ``exact=False`` is the textbook simple method (drag neglected in the low band);
    ``exact=True`` solves both bands with the tan law. Called with unit mass, it returns
    F0/m_eq and c/m_eq; there is no linear term.
    """
    from vehicle_longdyn.analysis import coastdown_two_point
    high, low = two_point_bands(run)
    try:
        a, d = coastdown_two_point(mass=1.0, high=high, low=low,
                                   neglect_low_speed_drag=not exact)
    except ValueError as exc:
        raise CoastdownError(f'{run.label}: two-point method: {exc}') from None
    return RunFit('two_point_exact' if exact else 'two_point', float(a), 0.0, float(d),
                  NAN_COV.copy())


SPEED_METHODS = {
    'trace_fit': lambda run: fit_trace(run, with_f1=True),
    'tan_law': lambda run: fit_trace(run, with_f1=False),
    'regression_integrated': fit_integrated,
    'two_point': fit_two_point,
    'two_point_exact': lambda run: fit_two_point(run, exact=True),
}
PRIMARY_METHOD = 'trace_fit'
KNOWN_BIAS = {
    'two_point': 'the simple two-point method neglects drag in the low-speed band, so its F0 '
                 'is too high by about c v^2 there (two_point_exact solves both bands)',
}
"""Estimators with a known bias, and why: the table marks them (shown for comparison only)."""
