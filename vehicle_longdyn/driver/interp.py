"""``np.interp`` in compiled code without its allocations, the same numbers to the bit.

numba's ``np.interp`` allocates two arrays per call, and compiled code that runs without
reference counting (:func:`~vehicle_longdyn.physics.layout.jit`) may not allocate at all:
:func:`interp_at` interpolates one point (the control law's lookups) and :func:`interp_walk`
an array of points (the driver's target samples, the trace report). Each is numpy's algorithm: its
interval (the last ``j`` with ``xp[j] <= x``), its formula, its special cases (one knot, the
ends, NaN) and its NaN fall-backs, tested against ``np.interp`` to the bit.
"""

import math

from vehicle_longdyn.physics.layout import jit, jit_inline


@jit
def interp_at(x, xp, fp):
    """``np.interp(x, xp, fp)`` for one point ``x`` and non-decreasing ``xp``: numpy's (and
    numba's) algorithm, so the same number to the bit (the interval is the last ``j`` with
    ``xp[j] <= x``), without the two arrays numba's ``np.interp`` allocates per call."""
    n = xp.shape[0]
    if n == 1:
        return fp[0]
    if math.isnan(x):
        return x
    if x > xp[n - 1]:
        return fp[n - 1]
    if x < xp[0]:
        return fp[0]
    lo, hi = 0, n - 1               # xp[lo] <= x; the answer is in [lo, hi]
    while lo < hi:
        mid = (lo + hi + 1) >> 1
        if xp[mid] <= x:
            lo = mid
        else:
            hi = mid - 1
    return interp_on(x, lo, n, xp[lo], xp[lo + 1] if lo + 1 < n else xp[lo], fp)


@jit
def interp_on(x, j, n, x0, x1, fp):
    """numpy's interpolation on interval ``j`` (``x0 = xp[j] <= x < x1 = xp[j + 1]``),
    its special cases and its NaN fall-backs included."""
    if j == n - 1 or x0 == x:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (x1 - x0)
    res = slope * (x - x0) + fp[j]
    if math.isnan(res):
        res = slope * (x - x1) + fp[j + 1]
        if math.isnan(res) and fp[j] == fp[j + 1]:
            res = fp[j]
    return res


@jit_inline
def _sloped(x, x0, x1, f0, f1, slope):
    """numpy's interpolation on the interval ``x0 <= x < x1`` with numpy's ``slope`` of it:
    ``f0`` at ``x0``, its NaN fall-backs included (:func:`interp_walk`)."""
    if x == x0:
        return f0
    res = slope * (x - x0) + f0
    if math.isnan(res):
        res = slope * (x - x1) + f1
        if math.isnan(res) and f0 == f1:
            res = f0
    return res


@jit_inline
def interp_slopes(xp, fp, slopes):
    """numpy's interpolation slopes into ``slopes``, ``(fp[1:] - fp[:-1]) / (xp[1:] -
    xp[:-1])``, as ``np.interp`` computes them for many points (:func:`interp_walk`'s)."""
    for j in range(slopes.shape[0]):
        slopes[j] = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])


@jit
def interp_walk(x, xp, fp, slopes, out):
    """``out[:] = np.interp(x, xp, fp)`` for points ``x`` in non-decreasing order (any order
    gives the same numbers, slower) and non-decreasing ``xp``; ``slopes`` are numpy's
    interpolation slopes ``(fp[1:] - fp[:-1]) / (xp[1:] - xp[:-1])``, which ``np.interp``
    precomputes for many points; ``out`` may be ``x``. The same numbers as ``np.interp`` to
    the bit: its interval (the last ``j`` with ``xp[j] <= x``), its formula and its special
    cases (ends, NaN). The interval is walked forwards from the last point's, and the points
    of one interval are taken in one tight loop (2.5x a walk per point on a 10 Hz trace of a
    1 Hz cycle)."""
    n = xp.shape[0]
    m = x.shape[0]
    j = 0
    i = 0
    while i < m:
        xi = x[i]
        if n == 1 or not xp[0] <= xi <= xp[n - 1]:        # outside, or NaN
            out[i] = interp_at(xi, xp, fp)
            i += 1
            continue
        if xp[j] > xi:          # (an earlier point than the last: search from the start)
            j = 0
        while j + 1 < n and xp[j + 1] <= xi:
            j += 1
        if j == n - 1:
            out[i] = fp[j]
            i += 1
            continue
        x0 = xp[j]
        x1 = xp[j + 1]
        f0 = fp[j]
        f1 = fp[j + 1]
        slope = slopes[j]
        while True:             # the points on [x0, x1): interval j
            out[i] = _sloped(xi, x0, x1, f0, f1, slope)
            i += 1
            if i == m:
                break
            xi = x[i]
            if not x0 <= xi < x1:
                break
