"""Trace-following metrics: the WLTP tolerance envelope and violation counting, checked on
constructed traces whose violations are known in closed form."""

import numpy as np
import pytest

from vehicle_longdyn.driver import (target_envelope, trace_report, trace_violations,
                                    WLTP_SPEED_TOL_M_PER_S)
from vehicle_longdyn.interfaces import KM_PER_H_TO_M_PER_S

DT = 0.1                       # 10 Hz actual samples
TOL = WLTP_SPEED_TOL_M_PER_S   # 2 km/h


def ramp_target():
    """0 m/s to 10 s, 1 m/s^2 ramp to 10 m/s at 20 s, then 10 m/s to 40 s (1 Hz samples)."""
    t = np.arange(0.0, 41.0)
    return t, np.clip(t - 10.0, 0.0, 10.0)


def actual_grid():
    return np.round(np.arange(0.0, 40.0 + DT / 2, DT), 10)


def test_tolerance_is_two_km_per_h():
    assert WLTP_SPEED_TOL_M_PER_S == pytest.approx(2.0 / 3.6, rel=1e-15)
    assert KM_PER_H_TO_M_PER_S * 3.6 == pytest.approx(1.0, rel=1e-15)


def test_envelope_is_exact_for_a_peak_inside_the_window():
    tt, vt = [0.0, 1.0, 2.0], [0.0, 5.0, 0.0]
    lo, hi = target_envelope(tt, vt, [1.0, 0.5], time_tol_s=0.25)
    assert lo == pytest.approx([3.75, 1.25]) and hi == pytest.approx([5.0, 3.75])
    lo, hi = target_envelope(tt, vt, [1.0], time_tol_s=1.0)
    assert lo[0] == pytest.approx(0.0) and hi[0] == pytest.approx(5.0)


def test_perfect_following_has_no_violation_and_zero_error():
    tt, vt = ramp_target()
    t = actual_grid()
    rep = trace_report(tt, vt, t, np.interp(t, tt, vt))
    assert rep.violation_count == 0
    assert rep.violation_duration_s == 0.0
    assert rep.rms_error_m_per_s == pytest.approx(0.0, abs=1e-12)


def test_one_bump_is_one_violation_of_its_duration():
    # 1 m/s too fast on [25, 27] s where the target is constant: samples 25.0 .. 27.0 (21)
    tt, vt = ramp_target()
    t = actual_grid()
    v = np.interp(t, tt, vt)
    bump = (t >= 25.0 - 1e-9) & (t <= 27.0 + 1e-9)
    v[bump] += 1.0
    (viol,) = trace_violations(tt, vt, t, v)
    assert viol.start_s == pytest.approx(25.0) and viol.end_s == pytest.approx(27.0)
    assert viol.duration_s == pytest.approx(21 * DT)
    assert viol.worst_excess_m_per_s == pytest.approx(1.0 - TOL)
    rep = trace_report(tt, vt, t, v)
    assert rep.max_error_m_per_s == pytest.approx(1.0)
    assert rep.rms_error_m_per_s == pytest.approx(np.sqrt(21 / t.size))


def test_a_bump_inside_the_band_is_not_a_violation():
    tt, vt = ramp_target()
    t = actual_grid()
    v = np.interp(t, tt, vt)
    v[(t > 30.0) & (t < 31.0)] -= 0.5       # 1.8 km/h < 2 km/h
    assert trace_violations(tt, vt, t, v) == ()


@pytest.mark.parametrize('delay_s', [0.9, 1.5])
def test_a_lag_within_the_time_tolerance_is_allowed(delay_s):
    # on the 1 m/s^2 ramp the error is delay_s m/s, more than 2 km/h, but the +-1 s window
    # plus 2 km/h covers a lag up to 1 s + 0.556 s
    tt, vt = ramp_target()
    t = actual_grid()
    v = np.interp(t - delay_s, tt, vt)
    assert trace_violations(tt, vt, t, v) == ()
    assert trace_report(tt, vt, t, v).max_error_m_per_s == pytest.approx(delay_s)


def test_a_two_second_lag_violates_where_the_closed_form_says():
    # actual(t) = target(t - 2); lower(t) = target(t - 1) - tol; outside on
    # (11 + tol, 21 + (1 - tol)) = (11.556, 21.444) s: samples 11.6 .. 21.4
    tt, vt = ramp_target()
    t = actual_grid()
    v = np.interp(t - 2.0, tt, vt)
    (viol,) = trace_violations(tt, vt, t, v)
    assert viol.start_s == pytest.approx(11.6) and viol.end_s == pytest.approx(21.4)
    assert viol.duration_s == pytest.approx(99 * DT)
    assert viol.worst_excess_m_per_s == pytest.approx(-(1.0 - TOL))


def test_two_separate_runs_are_counted_separately():
    tt, vt = ramp_target()
    t = actual_grid()
    v = np.interp(t, tt, vt)
    v[np.abs(t - 5.0) < 0.25] += 1.0        # 5 samples too fast at standstill
    v[np.abs(t - 35.0) < 0.05] -= 1.0       # 1 sample too slow
    rep = trace_report(tt, vt, t, v)
    assert rep.violation_count == 2
    assert rep.violation_duration_s == pytest.approx(6 * DT)
    assert [round(x.worst_excess_m_per_s, 9) > 0 for x in rep.violations] == [True, False]


def test_bad_arrays_are_refused_with_one_line():
    with pytest.raises(ValueError, match='time must increase strictly'):
        trace_report([0.0, 1.0], [0.0, 1.0], [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match='finite'):
        trace_report([0.0, 1.0], [0.0, np.nan], [0.0], [0.0])


def _envelope_by_loop(tt, vt, t, tol):
    """The envelope by hand: per sample, the target at both window ends and every knot
    strictly inside the window (a plain loop)."""
    lo, hi = [], []
    for x in t:
        vals = [np.interp(x - tol, tt, vt), np.interp(x + tol, tt, vt)]
        vals += [v for tk, v in zip(tt, vt) if x - tol < tk < x + tol]
        lo.append(min(vals))
        hi.append(max(vals))
    return np.array(lo), np.array(hi)


@pytest.mark.parametrize('seed', range(6))
def test_envelope_equals_a_loop_over_the_window_s_knots(seed):
    # windows holding 0 .. ~80 knots (1 Hz, 10 Hz and uneven targets, tolerances up to 4 s),
    # samples before, inside and after the target, on and between its knots
    rng = np.random.default_rng(seed)
    n = 60 + 40 * seed
    step = (1.0, 0.1, None)[seed % 3]
    tt = np.arange(n) * step if step else np.cumsum(rng.uniform(0.02, 2.0, n))
    vt = rng.uniform(0.0, 30.0, n)
    if seed % 2:
        vt = np.round(vt)                      # ties between knots
    t = np.unique(np.concatenate([rng.uniform(tt[0] - 6.0, tt[-1] + 6.0, 150), tt[::7]]))
    for tol in (0.0, 0.05, 1.0, 4.0):
        lo, hi = target_envelope(tt, vt, t, time_tol_s=tol)
        lo_ref, hi_ref = _envelope_by_loop(tt, vt, t, tol)
        assert np.array_equal(lo, lo_ref) and np.array_equal(hi, hi_ref), tol
        # samples in any order, repeated: each keeps its own window
        shuffled = rng.permutation(np.concatenate([t, t[:5]]))
        lo, hi = target_envelope(tt, vt, shuffled, time_tol_s=tol)
        lo_ref, hi_ref = _envelope_by_loop(tt, vt, shuffled, tol)
        assert np.array_equal(lo, lo_ref) and np.array_equal(hi, hi_ref), tol


def test_report_and_violations_agree_on_a_dense_trace():
    # a 10 Hz target with a 3 s, 3 m/s dip below it: a window of +-1 s holds 20 knots;
    # the violation is where the actual is 3 m/s under a target that is constant there
    tt = np.round(np.arange(0.0, 60.0 + 0.05, 0.1), 10)
    vt = np.where(tt < 10.0, 0.0, 15.0)
    t = actual_grid()
    v = np.interp(t, tt, vt)
    v[(t > 20.0 - 1e-9) & (t < 23.0 + 1e-9)] -= 3.0
    (viol,) = trace_violations(tt, vt, t, v)
    assert viol.start_s == pytest.approx(20.0) and viol.end_s == pytest.approx(23.0)
    assert viol.worst_excess_m_per_s == pytest.approx(-(3.0 - TOL))
    rep = trace_report(tt, vt, t, v)
    assert rep.violations == (viol,)
    assert rep.max_error_m_per_s == pytest.approx(3.0)
