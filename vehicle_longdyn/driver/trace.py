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

import math
from dataclasses import dataclass
from typing import Tuple

import numpy as np

from vehicle_longdyn.driver.interp import interp_slopes, interp_walk
from vehicle_longdyn.interfaces import KM_PER_H_TO_M_PER_S
from vehicle_longdyn.physics.blocks import output_block
from vehicle_longdyn.physics.layout import jit, jit_inline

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
    t, v = _arrays(time_s, speed, name)
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
        raise ValueError(f'{name}: time and speed must be finite')
    if np.any(np.diff(t) <= 0.0):
        raise ValueError(f'{name}: time must increase strictly')
    return t, v


def _arrays(time_s, speed, name):
    """``time_s`` and ``speed`` as float64 arrays of one length >= 1 (:func:`_check`'s first
    check; the others are made by the caller)."""
    t = np.asarray(time_s, dtype=np.float64)
    v = np.asarray(speed, dtype=np.float64)
    if t.ndim != 1 or v.shape != t.shape or t.size == 0:
        raise ValueError(f'{name}: time and speed must be 1-D arrays of one length >= 1, got '
                         f'{t.shape} and {v.shape}')
    return np.ascontiguousarray(t), np.ascontiguousarray(v)


@jit
def _valid(t, v):
    """True if ``t`` and ``v`` are finite and ``t`` increases strictly (:func:`_check`'s
    conditions, in one pass)."""
    for i in range(t.shape[0]):
        if not (math.isfinite(t[i]) and math.isfinite(v[i])):
            return False
        if i > 0 and not t[i] > t[i - 1]:
            return False
    return True


@jit
def _widen_by_knots(tt, vt, t, tol, lo, hi, queue_lo, queue_hi):
    """Widen ``lo[i]`` / ``hi[i]`` to the least / greatest knot ``vt[k]`` with ``tt[k]``
    strictly inside ``(t[i] - tol, t[i] + tol)``; ``t`` non-decreasing.

    One pass: the windows slide forwards, so the knots inside are a range whose two ends only
    advance (entering at ``t + tol``, leaving at ``t - tol``), and its extremes are the heads
    of two monotonic queues (``queue_lo`` / ``queue_hi``, scratch of the knots' count): every
    knot enters and leaves each queue once, whatever a window holds (:func:`_slide`).
    """
    first = end = h_lo = e_lo = h_hi = e_hi = 0
    w_lo = w_hi = 0.0
    for i in range(t.shape[0]):
        lo[i], hi[i], first, end, h_lo, e_lo, h_hi, e_hi, w_lo, w_hi = _slide(
            tt, vt, t[i], tol, lo[i], hi[i], queue_lo, queue_hi, first, end, h_lo, e_lo, h_hi,
            e_hi, w_lo, w_hi)


@jit_inline
def _slide(tt, vt, x, tol, lo, hi, queue_lo, queue_hi, first, end, h_lo, e_lo, h_hi, e_hi,
           w_lo, w_hi):
    """One window of :func:`_widen_by_knots`: the window of ``x`` (not before the last one's)
    slid forwards, ``lo`` / ``hi`` widened by its knots. The state of the slide, returned
    after ``lo`` and ``hi`` and passed on to the next window (all 0 for the first):
    ``first`` the first knot strictly after ``x - tol``, ``end`` the first at or after
    ``x + tol``, each queue's head and end, and the least and greatest knot of the window
    (the queues' heads, read again only when a knot entered or left)."""
    n = tt.shape[0]
    b = x + tol
    moved = False
    while end < n and tt[end] < b:
        v = vt[end]
        while e_lo > h_lo and vt[queue_lo[e_lo - 1]] >= v:
            e_lo -= 1
        queue_lo[e_lo] = end
        e_lo += 1
        while e_hi > h_hi and vt[queue_hi[e_hi - 1]] <= v:
            e_hi -= 1
        queue_hi[e_hi] = end
        e_hi += 1
        end += 1
        moved = True
    a = x - tol
    while first < n and tt[first] <= a:
        first += 1
        moved = True
    if moved:
        while h_lo < e_lo and queue_lo[h_lo] < first:
            h_lo += 1
        while h_hi < e_hi and queue_hi[h_hi] < first:
            h_hi += 1
        if h_lo < e_lo:
            w_lo = vt[queue_lo[h_lo]]
            w_hi = vt[queue_hi[h_hi]]
    if h_lo < e_lo and b == b:         # (a NaN time has no window)
        lo = min(lo, w_lo)
        hi = max(hi, w_hi)
    return lo, hi, first, end, h_lo, e_lo, h_hi, e_hi, w_lo, w_hi


def _envelope(tt, vt, t, time_tol_s):
    """:func:`target_envelope` of checked arrays."""
    va = np.interp(t - time_tol_s, tt, vt)      # the target at both ends of each window
    vb = np.interp(t + time_tol_s, tt, vt)
    lo = np.minimum(va, vb)
    hi = np.maximum(va, vb)
    order = None
    if t.size > 1 and not np.all(t[1:] >= t[:-1]):
        order = np.argsort(t, kind='stable')     # the one pass wants the windows in order
        t, lo, hi = t[order], lo[order], hi[order]
    queues = np.empty((2, tt.size), dtype=np.int64)
    _widen_by_knots(np.ascontiguousarray(tt), np.ascontiguousarray(vt),
                    np.ascontiguousarray(t), float(time_tol_s), lo, hi, queues[0], queues[1])
    if order is not None:
        lo[order], hi[order] = lo.copy(), hi.copy()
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
    tt, vt, t, v = _checked(target_time_s, target_speed_m_per_s, time_s, speed_m_per_s,
                            speed_tol_m_per_s, time_tol_s, actual_first=True)
    return _report_pass(tt, vt, t, v, speed_tol_m_per_s, time_tol_s)[4]


def _at_least_zero(tol) -> bool:
    # False for what cannot be compared with 0 (None, a string, an array of several)
    try:
        return bool(tol >= 0.0)
    except (TypeError, ValueError):
        return False


def _check_tolerances(speed_tol_m_per_s, time_tol_s):
    if not _at_least_zero(speed_tol_m_per_s):
        raise ValueError(f'speed_tol_m_per_s = {speed_tol_m_per_s!r} is invalid: allowed >= 0')
    if not _at_least_zero(time_tol_s):
        raise ValueError(f'time_tol_s = {time_tol_s!r} is invalid: allowed >= 0 s')


def _tolerances_valid(speed_tol_m_per_s, time_tol_s) -> bool:
    """Whether :func:`_check_tolerances` passes them (else the trace checks come first and
    raise their own error, then the tolerances' one line)."""
    return _at_least_zero(speed_tol_m_per_s) and _at_least_zero(time_tol_s)


def _checked(target_time_s, target_speed_m_per_s, time_s, speed_m_per_s, speed_tol_m_per_s,
             time_tol_s, actual_first=False, defer_actual=False):
    """The four arrays, checked (:func:`_check`, :func:`_check_tolerances`; the actual
    trace's checks first if ``actual_first``): the finite values and increasing times of
    both traces in one compiled pass each, the error naming the first bad one found as the
    numpy checks find it. ``defer_actual`` (the target checked first, valid tolerances)
    leaves the actual trace's values to :func:`_pass` (its ``check``), which finds the same
    bad trace first in its own pass."""
    order = ((time_s, speed_m_per_s, 'actual'), (target_time_s, target_speed_m_per_s, 'target'))
    if not actual_first:
        order = order[::-1]
    arrays = {}
    for time_k, speed_k, name in order:
        t, v = _arrays(time_k, speed_k, name)
        if not (defer_actual and name == 'actual') and not _valid(t, v):
            _check(t, v, name)      # raises the one-line error
        arrays[name] = (t, v)
    _check_tolerances(speed_tol_m_per_s, time_tol_s)
    return arrays['target'] + arrays['actual']


@jit
def _pass(tt, vt, slopes, t, v, speed_tol, time_tol, target, known, err, excess, square,
          queue_lo, queue_hi, check):
    """:func:`trace_report`'s numbers of checked arrays in compiled passes (the same to the
    bit as the numpy expressions it replaces): numpy's interpolation ``slopes`` of the target
    (``(vt[1:] - vt[:-1]) / (tt[1:] - tt[:-1])``), per actual sample the target
    (``np.interp``, :func:`interp_walk`; already in ``target`` if ``known``), the error
    ``v - target`` and its square, the envelope (:func:`_envelope`'s ends of the window,
    widened by its knots as :func:`_widen_by_knots` does, :func:`_slide`) widened by
    ``speed_tol``, and the signed excess beyond it (0 inside). Returns the first sample of
    the largest ``|error|`` and the count of samples outside the band; ``(-1, 0)`` if
    ``check`` and the actual trace fails :func:`_valid` (checked first, nothing else done).
    The target at the windows' ends is interpolated into ``err`` and ``excess`` first (each
    read before its sample's own number is written there: no scratch of their own)."""
    if check and not _valid(t, v):
        return -1, 0
    interp_slopes(tt, vt, slopes)
    m = t.shape[0]
    if not known:
        interp_walk(t, tt, vt, slopes, target)
    va = err
    vb = excess
    for i in range(m):
        va[i] = t[i] - time_tol
        vb[i] = t[i] + time_tol
    interp_walk(va, tt, vt, slopes, va)
    interp_walk(vb, tt, vt, slopes, vb)
    first = end = h_lo = e_lo = h_hi = e_hi = 0
    w_lo = w_hi = 0.0
    worst = -1.0
    k = 0
    n_bad = 0
    for i in range(m):
        a_end = va[i]
        b_end = vb[i]
        e = v[i] - target[i]
        err[i] = e
        square[i] = e * e
        lo, hi, first, end, h_lo, e_lo, h_hi, e_hi, w_lo, w_hi = _slide(
            tt, vt, t[i], time_tol, min(a_end, b_end), max(a_end, b_end), queue_lo, queue_hi,
            first, end, h_lo, e_lo, h_hi, e_hi, w_lo, w_hi)
        a = abs(e)
        if a > worst:
            worst = a
            k = i
        up = hi + speed_tol
        down = lo - speed_tol
        if v[i] > up:
            excess[i] = v[i] - up
        elif v[i] < down:
            excess[i] = v[i] - down
        else:
            excess[i] = 0.0
        if excess[i] != 0.0:
            n_bad += 1
    return k, n_bad


def _report_pass(tt, vt, t, v, speed_tol_m_per_s, time_tol_s, target=None, check=False):
    """``(target, err, k_max, n_bad, violations, square)`` of checked arrays (:func:`_pass`;
    ``square`` the errors' squares); ``target``, if given, is the target at the actual
    samples (``np.interp(t, tt, vt)``); ``check``: the actual trace is checked here (the
    one-line error of :func:`_check`), not yet by the caller."""
    m = t.shape[0]
    known = target is not None
    if known:       # recycled memory (physics.blocks: 329 KB on Fusion UDDS, each run's again)
        err, excess, square = output_block(3, m)
    else:
        target, err, excess, square = output_block(4, m)
    queues = np.empty((2, tt.size), dtype=np.int64)
    slopes = np.empty(tt.size - 1)
    k, n_bad = _pass(tt, vt, slopes, t, v, float(speed_tol_m_per_s), float(time_tol_s),
                     target, known, err, excess, square, queues[0], queues[1], check)
    if k < 0:
        _check(t, v, 'actual')      # raises the one-line error
    return target, err, k, n_bad, _violations(t, v, target, excess) if n_bad else (), square


def _violations(t, v, target, excess):
    """The runs of samples with a non-zero ``excess`` beyond the band, as violations."""
    bad = excess != 0.0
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
    return _report(target_time_s, target_speed_m_per_s, time_s, speed_m_per_s,
                   speed_tol_m_per_s, time_tol_s)


def driven_trace_report(target_time_s, target_speed_m_per_s, time_s, speed_m_per_s,
                        target_at_times=None) -> TraceReport:
    """:func:`trace_report` at the WLTP tolerances, of a trace whose target at its sample
    times may be known: ``target_at_times``, if given, is ``np.interp(time_s, target_time_s,
    target_speed_m_per_s)`` to the bit (the driver's target samples at its control instants)
    and is not interpolated again; the same report, the same checks. Arrays as the driver
    makes them (C-contiguous float64, 1-D, of lengths that fit) go to the checks and the
    report pass as they are (written for speed: the conversions and checks of each argument
    are ~20 us of Python after a drive loop)."""
    arrays = (target_time_s, target_speed_m_per_s, time_s, speed_m_per_s)
    if target_at_times is not None:
        arrays += (target_at_times,)
    if _plain(arrays) and target_time_s.size == target_speed_m_per_s.size > 0 \
            and time_s.size == speed_m_per_s.size > 0 \
            and (target_at_times is None or target_at_times.size == time_s.size):
        if not _valid(target_time_s, target_speed_m_per_s):
            _check(target_time_s, target_speed_m_per_s, 'target')      # raises
        return _from_pass(time_s, *_report_pass(
            target_time_s, target_speed_m_per_s, time_s, speed_m_per_s,
            WLTP_SPEED_TOL_M_PER_S, WLTP_TIME_TOL_S, target_at_times, check=True))
    target = None
    if target_at_times is not None:
        target = np.ascontiguousarray(target_at_times, dtype=np.float64)
        if target.shape != np.shape(time_s):
            raise ValueError(f'target_at_times has {target.shape} samples and time_s '
                             f'{np.shape(time_s)}: allowed one per actual sample')
    return _report(target_time_s, target_speed_m_per_s, time_s, speed_m_per_s,
                   WLTP_SPEED_TOL_M_PER_S, WLTP_TIME_TOL_S, target)


def _plain(arrays) -> bool:
    """Whether each is a C-contiguous 1-D float64 ndarray (what :func:`_arrays` returns)."""
    for a in arrays:
        if type(a) is not np.ndarray or a.dtype != np.float64 or a.ndim != 1 \
                or not a.flags.c_contiguous:
            return False
    return True


def _report(target_time_s, target_speed_m_per_s, time_s, speed_m_per_s, speed_tol_m_per_s,
            time_tol_s, target=None) -> TraceReport:
    # with valid tolerances the actual trace's checks are the report pass's own first pass
    # (the same errors in the same order: the target's, the actual's, the tolerances')
    defer = _tolerances_valid(speed_tol_m_per_s, time_tol_s)
    tt, vt, t, v = _checked(target_time_s, target_speed_m_per_s, time_s, speed_m_per_s,
                            speed_tol_m_per_s, time_tol_s, defer_actual=defer)
    return _from_pass(t, *_report_pass(tt, vt, t, v, speed_tol_m_per_s, time_tol_s, target,
                                       check=defer))


def _from_pass(t, target, err, k, n_bad, violations, square) -> TraceReport:
    """The report of :func:`_report_pass`' numbers (``t`` the actual trace's times)."""
    # np.sqrt(np.mean(err * err)) to the bit: numpy's sum of the squares over their count
    return TraceReport(
        rms_error_m_per_s=math.sqrt(float(np.add.reduce(square)) / square.size),
        max_error_m_per_s=float(abs(err[k])), max_error_time_s=float(t[k]),
        violations=violations)
