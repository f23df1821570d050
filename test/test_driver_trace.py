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


GOOD = ([0.0, 1.0, 2.0], [0.0, 1.0, 0.5])
SHAPE = 'time and speed must be 1-D arrays of one length'
BAD = {
    'a NaN speed': (([0.0, 1.0, 2.0], [0.0, np.nan, 0.5]), 'time and speed must be finite'),
    'an inf time': (([0.0, np.inf, 2.0], [0.0, 1.0, 0.5]), 'time and speed must be finite'),
    'a repeated time': (([0.0, 1.0, 1.0], [0.0, 1.0, 0.5]), 'time must increase strictly'),
    'a time going back': (([0.0, 2.0, 1.0], [0.0, 1.0, 0.5]), 'time must increase strictly'),
    'two lengths': (([0.0, 1.0, 2.0], [0.0, 1.0]), SHAPE),
    'no sample': (([], []), SHAPE),
}


@pytest.mark.parametrize('case', sorted(BAD))
def test_each_bad_trace_is_named_in_one_line(case):
    """The target's checks before the actual's in trace_report and the driver's report (whose
    report pass checks the actual trace first), the actual's first in trace_violations (as
    the numpy checks ran); the message names the trace."""
    from vehicle_longdyn.driver.trace import driven_trace_report
    bad, message = BAD[case]
    for fn, first in ((trace_report, 'target'), (driven_trace_report, 'target'),
                      (trace_violations, 'actual')):
        with pytest.raises(ValueError, match=f'^target: {message}') as exc:
            fn(*bad, *GOOD)
        assert '\n' not in str(exc.value)
        with pytest.raises(ValueError, match=f'^actual: {message}'):
            fn(*GOOD, *bad)
        with pytest.raises(ValueError, match=f'^{first}: '):
            fn(*bad, *bad)
    for kwargs in ({'speed_tol_m_per_s': -1.0}, {'time_tol_s': np.nan}):
        with pytest.raises(ValueError, match=f'^{next(iter(kwargs))} = .* is invalid'):
            trace_report(*GOOD, *GOOD, **kwargs)
        with pytest.raises(ValueError, match='^target: '):      # the arrays' checks first
            trace_report(*BAD['a NaN speed'][0], *GOOD, **kwargs)
    # tolerances that cannot be compared: the actual trace's error still comes first
    for tol in (None, 'x', np.array([1.0, 2.0])):
        with pytest.raises(ValueError, match='^actual: time and speed must be finite'):
            trace_report(*GOOD, *BAD['a NaN speed'][0], speed_tol_m_per_s=tol)
        with pytest.raises(ValueError, match=r'^speed_tol_m_per_s = .* is invalid: allowed >= 0$'):
            trace_report(*GOOD, *GOOD, speed_tol_m_per_s=tol)
        with pytest.raises(ValueError, match=r'^time_tol_s = .* is invalid: allowed >= 0 s$'):
            trace_violations(*GOOD, *GOOD, time_tol_s=tol)


def _report_by_numpy(tt, vt, t, v, tol_v=TOL, tol_t=1.0):
    """The report as numpy computes it (the formulas of the module docstring, the envelope by
    the loop over each window's knots below): RMS, maximum error, and per sample the excess
    beyond the band."""
    target = np.interp(t, tt, vt)
    err = v - target
    k = int(np.argmax(np.abs(err)))
    lo, hi = _envelope_by_loop(tt, vt, t, tol_t)
    lo, hi = lo - tol_v, hi + tol_v
    excess = np.where(v > hi, v - hi, np.where(v < lo, v - lo, 0.0))
    return float(np.sqrt(np.mean(err * err))), float(abs(err[k])), float(t[k]), excess


@pytest.mark.parametrize('seed', range(4))
def test_report_equals_numpy_s_formulas_to_the_bit(seed):
    """Noisy 10 Hz traces around 1 Hz and uneven targets, starting before, at and after the
    target: RMS and maximum error equal to the bit, each violation where the numpy excess is
    non-zero, its worst sample the largest excess of the run."""
    rng = np.random.default_rng(seed)
    n = 200
    tt = np.arange(n) * 1.0 + (0.0, 3.7, 0.0, 1.0)[seed] if seed != 2 else \
        np.cumsum(rng.uniform(0.2, 2.0, n))
    vt = np.clip(np.cumsum(rng.normal(0.0, 1.0, n)), 0.0, None)
    t = np.arange(tt[0] - 2.0, tt[-1] + 2.0, 0.1)
    v = np.interp(t, tt, vt) + rng.normal(0.0, 0.4, t.size) * (1.0 + 2.0 * (seed % 2))
    rms, max_err, max_t, excess = _report_by_numpy(tt, vt, t, v)
    rep = trace_report(tt, vt, t, v)
    assert (rep.rms_error_m_per_s, rep.max_error_m_per_s, rep.max_error_time_s) == \
        (rms, max_err, max_t)
    bad = np.flatnonzero(excess)
    assert rep.violation_count > 0 and bad.size > rep.violation_count
    covered = np.zeros(t.size, dtype=bool)
    for viol in rep.violations:
        run = (t >= viol.start_s) & (t <= viol.end_s)
        assert np.all(excess[run] != 0.0)
        covered |= run
        k = np.flatnonzero(run)[np.argmax(np.abs(excess[run]))]
        assert viol.worst_excess_m_per_s == excess[k]
        assert viol.actual_speed_m_per_s == v[k]
        assert viol.target_speed_m_per_s == np.interp(t[k], tt, vt)
    assert np.array_equal(covered, excess != 0.0)
    assert trace_violations(tt, vt, t, v) == rep.violations


@pytest.mark.parametrize('seed', range(4))
def test_a_known_target_gives_the_same_report(seed):
    """The driver's report with the target at its samples handed in (np.interp's own numbers
    here) is the report that interpolates it, to the bit, violations included; a target of
    another length is refused in one line; a target too far off changes the errors (it is
    used, not recomputed)."""
    from vehicle_longdyn.driver.trace import driven_trace_report
    rng = np.random.default_rng(40 + seed)
    tt = np.cumsum(rng.uniform(0.3, 1.5, 150)) - (0.0, 0.0, 0.7, 2.0)[seed]
    vt = np.clip(np.cumsum(rng.normal(0.0, 1.0, tt.size)), 0.0, None)
    t = np.arange(0.0, tt[-1] + 1.0, 0.1)
    v = np.interp(t, tt, vt) + rng.normal(0.0, 0.6, t.size)
    rep = trace_report(tt, vt, t, v)
    assert rep.violation_count > 0
    assert driven_trace_report(tt, vt, t, v, np.interp(t, tt, vt)) == rep
    assert driven_trace_report(tt, vt, t, v) == rep
    off = driven_trace_report(tt, vt, t, v, np.interp(t, tt, vt) + 1.0)
    assert off.max_error_m_per_s != rep.max_error_m_per_s
    with pytest.raises(ValueError, match=r'^target_at_times has \(5,\) samples and time_s '
                       rf'\({t.size},\): allowed one per actual sample$'):
        driven_trace_report(tt, vt, t, v, np.zeros(5))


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


@pytest.mark.parametrize('shift_s', [0.0, 0.5])
def test_a_driven_cycle_s_report_is_trace_report_s(shift_s):
    """A driven cycle's report (its target at the control instants handed in when the cycle
    starts at 0, violations or none) is trace_report of its trace, to the bit."""
    import vehicle_longdyn as vl
    from vehicle_longdyn.io.cycles import load_speed_cycle
    tt, vt = load_speed_cycle('nedc')
    jump = np.array([0.0, 10.0, 11.0, 40.0]), np.array([0.0, 0.0, 30.0, 30.0])   # 30 m/s^2
    for name, (t_c, v_c) in (('sedan', (tt, vt)), ('ev', jump)):
        run = vl.drive_cycle(name, (t_c + shift_s, v_c))
        want = trace_report(t_c, v_c, run.drive.time_s, run.drive.speed_m_per_s)
        assert run.trace == want, name
    assert want.violation_count > 0            # (no car follows the jump)
