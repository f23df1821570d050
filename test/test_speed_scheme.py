"""The compiled driver loop and the error-controlled step scheme (issue 13).

* the compiled loop writes the rows that replaying its pedals gives (fixed steps, to the bit),
  and the per-period ``Driver.control`` (what the cruise node calls) drives the same pedals;
* without an explicit physics rate, ``drive_cycle`` / ``simulate`` take steps of up to 10 ms
  refined to 1 kHz at events: the issue's accuracy criteria against the fixed 1 kHz run
  (trace RMS +-0.01 km/h, positive tractive energy +-0.1 %, shift times +-10 ms, peak slip
  within 5 % at a full-throttle launch and a full brake stop on mu = 0.3).

The oracle is always the fixed-step 1 kHz run (the reference the node computes).
"""

import numpy as np
import pytest

import vehicle_longdyn as vl
from vehicle_longdyn.driver import Driver, DriverParams
from vehicle_longdyn.io.cycles import load_speed_cycle
from vehicle_longdyn.physics.model import constant_inputs, simulate, Simulator

KMH = 3.6


@pytest.fixture(scope='module')
def sedan():
    return vl.load_config('sedan')


def _first(cycle, seconds):
    t, v = load_speed_cycle(cycle)
    keep = t <= seconds
    return t[keep], v[keep]


def test_compiled_loop_rows_are_the_fixed_step_replay_of_its_pedals(sedan):
    run = vl.drive_cycle(sedan, _first('udds', 200.0), physics_rate_hz=1000.0)
    again = vl.simulate(sedan, run.pedals, 1000.0)
    assert run.result['speed_m_per_s'].max() > 10.0
    for channel in run.result.keys():
        np.testing.assert_array_equal(again[channel], run.result[channel], err_msg=channel)
    assert again.energy == run.result.energy


def test_control_one_period_at_a_time_drives_the_same_pedals(sedan):
    t, v = _first('udds', 120.0)
    params = DriverParams()
    drv = Driver(sedan, params)
    whole = drv.drive(t, v)
    sim = Simulator(sedan, physics_rate_hz=params.physics_rate_hz)
    state = drv.initial_state(sim.state.gear)
    per = int(round(params.physics_rate_hz / params.control_rate_hz))

    def ref(x):
        return float(np.interp(x + t[0], t, v))

    def refs(x):
        return np.interp(x + t[0], t, v)

    for k in range(whole.time_s.size - 1):
        st = sim.state
        thr, brk, gear = drv.control(state, whole.time_s[k], st.speed_m_per_s, st.gear, ref, refs)
        assert (thr, brk, gear) == (whole.pedals.throttle[k], whole.pedals.brake[k],
                                    whole.pedals.gear[k]), k
        sim.advance(per, thr, brk, gear, 0.0)
    assert sim.state.speed_m_per_s == whole.speed_m_per_s[-1]


def _positive_tractive_j(result):
    """Positive work of the tyre forces on the body, from the output rows (trapezoid)."""
    p = np.maximum(result['tractive_force_n'] * result['speed_m_per_s'], 0.0)
    return float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(result['time_s'])))


def _shift_times(result):
    gear = result['gear']
    return result['time_s'][np.flatnonzero(np.diff(gear) != 0) + 1]


@pytest.mark.parametrize('config', ['sedan', 'diesel_van'])     # manual, automated manual
@pytest.mark.parametrize('cycle', ['udds', 'hwfet'])
def test_refined_steps_meet_the_accuracy_criteria_of_the_fixed_1_khz_run(config, cycle):
    cfg = vl.load_config(config)
    fixed = vl.drive_cycle(cfg, cycle, physics_rate_hz=1000.0)
    refined = vl.drive_cycle(cfg, cycle)
    assert abs(refined.trace.rms_error_m_per_s - fixed.trace.rms_error_m_per_s) * KMH <= 0.01
    e_fixed = _positive_tractive_j(fixed.result)
    assert _positive_tractive_j(refined.result) == pytest.approx(e_fixed, rel=1e-3)
    assert refined.result.energy['source'] == pytest.approx(fixed.result.energy['source'],
                                                            rel=1e-3)
    a, b = _shift_times(fixed.result), _shift_times(refined.result)
    assert a.size == b.size and a.size > 5
    assert np.max(np.abs(a - b)) <= 0.010 + 1e-9
    # the outputs stay on the output grid
    np.testing.assert_array_equal(refined.result['time_s'], fixed.result['time_s'])
    # and the refined run is what replaying its pedals without a rate gives
    again = vl.simulate(cfg, refined.pedals)
    np.testing.assert_array_equal(again['speed_m_per_s'], refined.result['speed_m_per_s'])


def _peak_slip(config, cycle, max_step_s):
    res = simulate(config, cycle, physics_rate_hz=1000.0, output_rate_hz=1000.0,
                   max_step_s=max_step_s)
    return float(np.max(np.abs(res.slip))), res


@pytest.mark.parametrize('case', ['launch', 'brake_stop'])
def test_no_slip_event_is_missed_on_low_friction(sedan, case):
    cfg = vl.config_from_flat({'road.friction_scale': 0.3}, base=sedan)
    if case == 'launch':
        cycle = constant_inputs(6.0, throttle=1.0, gear=1)
    else:
        cfg = vl.config_from_flat({'initial.speed': 25.0, 'initial.gear': 0}, base=cfg)
        cycle = constant_inputs(12.0, brake=1.0, gear=0)
    peak_fixed, fixed = _peak_slip(cfg, cycle, 0.0)
    peak_refined, refined = _peak_slip(cfg, cycle, 0.01)
    assert peak_fixed > 0.05                       # a real slip event
    assert peak_refined == pytest.approx(peak_fixed, rel=0.05)
    assert refined.speed_m_per_s[-1] == pytest.approx(fixed.speed_m_per_s[-1], abs=0.01)


def test_a_bad_max_step_is_one_line(sedan):
    for bad in (0.02, 0.0015, -0.001, float('nan')):
        with pytest.raises(ValueError, match=r'max_step_s = .* is invalid: allowed 0'):
            DriverParams(max_step_s=bad)
        with pytest.raises(ValueError, match=r'max_step_s = .* is invalid: allowed 0'):
            simulate(sedan, constant_inputs(1.0), max_step_s=bad)
