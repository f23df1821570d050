"""The kernel's table lookup (``physics.fuel.bracket``, used by the BSFC map, the motor-loss
map and the engine torque map) finds the interval a scan from the first breakpoint finds.

The oracle is that scan, written out here, on seeded strictly increasing axes of 2 to 120
breakpoints, at random points, at every breakpoint and beyond both ends.
"""

import numpy as np

from vehicle_longdyn.physics.fuel import bracket


def _scan(xs, x):
    """Index i and weight u with xs[i] <= x <= xs[i+1], clamped: the first such i."""
    n = xs.size
    if x <= xs[0]:
        return 0, 0.0
    if x >= xs[-1]:
        return n - 2, 1.0
    i = 0
    while xs[i + 1] < x:
        i += 1
    return i, (x - xs[i]) / (xs[i + 1] - xs[i])


def test_bracket_is_the_scan_on_seeded_axes():
    rng = np.random.default_rng(20261216)
    checked = 0
    for _ in range(400):
        n = int(rng.integers(2, 121))
        xs = np.cumsum(rng.uniform(0.01, 5.0, n)) - 10.0
        off = int(rng.integers(0, 4))
        tab = np.concatenate([rng.normal(size=off), xs, rng.normal(size=2)])
        points = np.concatenate([rng.uniform(xs[0] - 2.0, xs[-1] + 2.0, 25), xs])
        for x in points:
            assert bracket(tab, off, n, float(x)) == _scan(xs, float(x)), (n, x)
            checked += 1
    assert checked > 10000


def test_bracket_of_a_single_breakpoint_is_its_value():
    tab = np.array([7.0, 3.0])
    assert bracket(tab, 1, 1, 5.0) == (0, 0.0)
