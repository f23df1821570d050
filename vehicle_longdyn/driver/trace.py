"""How well a speed trace was followed: RMS/maximum error and WLTP-style trace violations.

The tolerance band of UN GTR 15 (WLTP, Annex 6, 2.6.8.3): the actual speed at time t must lie
inside the envelope of the target speed over ``[t - time_tol_s, t + time_tol_s]``, widened by
``speed_tol_m_per_s`` above and below (2 km/h and 1 s in the regulation)::

    lower(t) = min over [t-1, t+1] of v_target - 2 km/h
    upper(t) = max over [t-1, t+1] of v_target + 2 km/h

The target is the piecewise-linear interpolation of its samples (held at the first and last
value outside them), so the envelope is exact: the extremes of a piecewise-linear function over
a window are at the window ends or at sample times inside it.  A violation is a maximal run of
consecutive actual-speed samples outside the band; its duration is the time spanned by the run
plus one sample period (a single bad sample at 10 Hz counts 0.1 s).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

import numpy as np

from vehicle_longdyn.interfaces import KM_PER_H_TO_M_PER_S

WLTP_SPEED_TOL_M_PER_S = 2.0 * KM_PER_H_TO_M_PER_S
WLTP_TIME_TOL_S = 1.0

__all__ = ['WLTP_SPEED_TOL_M_PER_S', 'WLTP_TIME_TOL_S', 'TraceViolation',
           'TraceReport', 'target_envelope', 'trace_violations', 'trace_report']


@dataclass(frozen=True)
class TraceViolation:
    """One run of samples outside the tolerance band (times in s, speeds in m/s)."""

    start_s: float
    end_s: float
    duration_s: float
    worst_excess_m_per_s: float       # signed: > 0 too fast, < 0 too slow, beyond the band
    target_speed_m_per_s: float       # target at the worst sample
    actual_speed_m_per_s: float       # actual at the worst sample


@dataclass(frozen=True)
class TraceReport:
    """Trace-following figures of one run (speeds in m/s, times in s)."""

    rms_error_m_per_s: float
    max_error_m_per_s: float
    max_error_time_s: float
    violations: Tuple[TraceViolation, ...]

    @property
    def violation_count(self) -> int:
        return len(self.violations)

    @property
    def violation_duration_s(self) -> float:
        return float(sum(v.duration_s for v in self.violations))


def _check(time_s, speed, name):
    t = np.asarray(time_s, dtype=np.float64)
    v = np.asarray(speed, dtype=np.float64)
    if t.ndim != 1 or v.shape != t.shape or t.size == 0:
        raise ValueError(f'{name}: time and speed must be 1-D arrays of one length >= 1, got '
                         f'{t.shape} and {v.shape}')
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
        raise ValueError(f'{name}: time and speed must be finite')
    if np.any(np.diff(t) <= 0.0):
        raise ValueError(f'{name}: time must increase strictly')
    return t, v


def _range_extremes(values, start, stop):
    """``(min, max)`` of ``values[start[i]:stop[i]]`` for every i (each range non-empty).

    A sparse table: level k holds the extremes of the 2**k values from each index, so a range
    of c values is covered by the two (overlapping) blocks of level floor(log2 c) at its two
    ends; min and max are exact, so the result is that of a loop over the range, in a few
    passes over the queries whatever their lengths.
    """
    count = stop - start
    levels = np.frexp(count.astype(np.float64))[1] - 1          # floor(log2 c), exact
    lo_table, hi_table = [values], [values]
    for k in range(1, int(levels.max()) + 1 if count.size else 1):
        half = 1 << (k - 1)
        lo, hi = lo_table[-1], hi_table[-1]
        lo_table.append(np.minimum(lo[:-half], lo[half:]))
        hi_table.append(np.maximum(hi[:-half], hi[half:]))
    lo_out = np.empty(count.size)
    hi_out = np.empty(count.size)
    for k in np.unique(levels):
        sel = np.flatnonzero(levels == k)
        a, b = start[sel], stop[sel] - (1 << int(k))
        lo_out[sel] = np.minimum(lo_table[k][a], lo_table[k][b])
        hi_out[sel] = np.maximum(hi_table[k][a], hi_table[k][b])
    return lo_out, hi_out


def _envelope(tt, vt, t, time_tol_s):
    """:func:`target_envelope` of checked arrays."""
    a = t - time_tol_s
    b = t + time_tol_s
    va = np.interp(a, tt, vt)
    vb = np.interp(b, tt, vt)
    lo = np.minimum(va, vb)
    hi = np.maximum(va, vb)
    i0 = np.searchsorted(tt, a, side='right')    # first knot strictly after a
    i1 = np.searchsorted(tt, b, side='left')     # first knot at or after b
    inside = np.flatnonzero(i1 > i0)
    if inside.size:
        # the knots vt[i0:i1] strictly inside each window
        k_lo, k_hi = _range_extremes(vt, i0[inside], i1[inside])
        lo[inside] = np.minimum(lo[inside], k_lo)
        hi[inside] = np.maximum(hi[inside], k_hi)
    return lo, hi


def target_envelope(target_time_s, target_speed_m_per_s, time_s, *,
                    time_tol_s: float = WLTP_TIME_TOL_S):
    """Min and max of the piecewise-linear target over ``[t - tol, t + tol]`` for each t.

    Returns ``(lower, upper)`` arrays (m/s) without the speed tolerance.
    """
    tt, vt = _check(target_time_s, target_speed_m_per_s, 'target')
    t = np.asarray(time_s, dtype=np.float64)
    if not time_tol_s >= 0.0:
        raise ValueError(f'time_tol_s = {time_tol_s!r} is invalid: allowed >= 0 s')
    return _envelope(tt, vt, t, time_tol_s)


def trace_violations(target_time_s, target_speed_m_per_s, time_s, speed_m_per_s, *,
                     speed_tol_m_per_s: float = WLTP_SPEED_TOL_M_PER_S,
                     time_tol_s: float = WLTP_TIME_TOL_S) -> Tuple[TraceViolation, ...]:
    """Runs of actual samples outside the WLTP tolerance band (module docstring)."""
    t, v = _check(time_s, speed_m_per_s, 'actual')
    tt, vt = _check(target_time_s, target_speed_m_per_s, 'target')
    _check_tolerances(speed_tol_m_per_s, time_tol_s)
    return _violations(tt, vt, t, v, np.interp(t, tt, vt), speed_tol_m_per_s, time_tol_s)


def _check_tolerances(speed_tol_m_per_s, time_tol_s):
    if not speed_tol_m_per_s >= 0.0:
        raise ValueError(f'speed_tol_m_per_s = {speed_tol_m_per_s!r} is invalid: allowed >= 0')
    if not time_tol_s >= 0.0:
        raise ValueError(f'time_tol_s = {time_tol_s!r} is invalid: allowed >= 0 s')


def _violations(tt, vt, t, v, target, speed_tol_m_per_s, time_tol_s):
    """:func:`trace_violations` of checked arrays; ``target`` is the target at ``t``."""
    lo, hi = _envelope(tt, vt, t, time_tol_s)
    lo -= speed_tol_m_per_s
    hi += speed_tol_m_per_s
    excess = np.where(v > hi, v - hi, np.where(v < lo, v - lo, 0.0))
    bad = excess != 0.0
    if not bad.any():
        return ()
    period = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    out = []
    edges = np.flatnonzero(np.diff(np.concatenate(([0], bad.astype(np.int8), [0]))))
    for start, stop in zip(edges[::2], edges[1::2]):       # run = [start, stop)
        k = start + int(np.argmax(np.abs(excess[start:stop])))
        out.append(TraceViolation(
            start_s=float(t[start]), end_s=float(t[stop - 1]),
            duration_s=float(t[stop - 1] - t[start] + period),
            worst_excess_m_per_s=float(excess[k]), target_speed_m_per_s=float(target[k]),
            actual_speed_m_per_s=float(v[k])))
    return tuple(out)


def trace_report(target_time_s, target_speed_m_per_s, time_s, speed_m_per_s, *,
                 speed_tol_m_per_s: float = WLTP_SPEED_TOL_M_PER_S,
                 time_tol_s: float = WLTP_TIME_TOL_S) -> TraceReport:
    """RMS and maximum of ``actual - target(t)`` and the trace violations."""
    tt, vt = _check(target_time_s, target_speed_m_per_s, 'target')
    t, v = _check(time_s, speed_m_per_s, 'actual')
    _check_tolerances(speed_tol_m_per_s, time_tol_s)
    target = np.interp(t, tt, vt)
    err = v - target
    k = int(np.argmax(np.abs(err)))
    return TraceReport(
        rms_error_m_per_s=float(np.sqrt(np.mean(err * err))),
        max_error_m_per_s=float(abs(err[k])), max_error_time_s=float(t[k]),
        violations=_violations(tt, vt, t, v, target, speed_tol_m_per_s, time_tol_s))
