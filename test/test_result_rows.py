"""The simulator's output rows as a result: the output grid's times (issue 13).

``result_from_rows`` takes the times of rows that fall on the output grid (every
``out_every`` physics steps from step 0, what the kernel's, the stepper's and the driver's
loops write) from the grid instead of from a strided pass over the rows' time column; the
times must be exactly those of the rows, ``rint(t * rate) / rate``, the hand figure of each
row's step count over the rate, for fixed and refined steps alike.
"""

import numpy as np
import pytest

import vehicle_longdyn as vl
from vehicle_longdyn.io.cycles import load_speed_cycle
from vehicle_longdyn.physics import kernel as K
from vehicle_longdyn.physics.model import result_from_rows

RATE_HZ = 1000.0


def _udds_start(seconds=120.0):
    t, v = load_speed_cycle('udds')
    keep = t <= seconds
    return t[keep], v[keep]


def _rows(n, every, noise=0.0):
    """Rows on the grid (step k * every) whose time column carries ``n * dt`` noise."""
    out = np.zeros((n, K.N_OUT))
    dt = 1.0 / RATE_HZ
    out[:, 0] = (np.arange(n) * every) * dt * (1.0 + noise)
    out[:, 6] = 2.0
    return out


def test_grid_times_are_the_step_count_over_the_rate():
    res = result_from_rows(_rows(401, 10, noise=1e-15), RATE_HZ, {}, 10)
    # row k is step 10 k: 10 k / 1000 s, the double nearest (hand figures)
    assert res.time_s[0] == 0.0 and res.time_s[1] == 0.01 and res.time_s[3] == 0.03
    assert res.time_s[400] == 4.0 and res.time_s[123] == 1.23
    assert res.gear.dtype == np.int64 and np.all(res.gear == 2)


@pytest.mark.parametrize('every', [1, 10, 40])
def test_grid_times_equal_the_rows_times_bit_for_bit(every):
    out = _rows(5000, every, noise=3e-16)
    np.testing.assert_array_equal(result_from_rows(out, RATE_HZ, {}, every).time_s,
                                  result_from_rows(out, RATE_HZ, {}).time_s)


def test_rows_off_the_grid_keep_their_own_times():
    out = _rows(300, 10)
    # a block that does not start at step 0, one whose last row is off the grid: the rows'
    # own times
    for block in (out[5:], np.concatenate([out[:-1], out[-1:] + 0.0005])):
        got = result_from_rows(block, RATE_HZ, {}, 10).time_s
        np.testing.assert_array_equal(got, np.rint(block[:, 0] * RATE_HZ) / RATE_HZ)
    gap = np.delete(out, 100, axis=0)     # a row missing inside: the last row is off the grid
    np.testing.assert_array_equal(result_from_rows(gap, RATE_HZ, {}, 10).time_s,
                                  np.rint(gap[:, 0] * RATE_HZ) / RATE_HZ)


@pytest.mark.parametrize('physics_rate_hz', [None, 1000.0, 100.0])
def test_driven_and_replayed_rows_fall_on_the_output_grid(physics_rate_hz):
    config = vl.load_config('sedan')
    run = vl.drive_cycle(config, _udds_start(), physics_rate_hz=physics_rate_hz)
    again = vl.simulate(config, run, physics_rate_hz)
    for res in (run.result, again):
        t = res.time_s
        k = np.arange(t.size)
        # 100 Hz outputs: row k at k / 100 s exactly, from 0 to the last control instant
        np.testing.assert_array_equal(t, k / 100.0)
        assert t[-1] == pytest.approx(120.0)
