"""The compiled driver loop and the error-controlled step scheme (issue 13).

* the compiled loop writes the rows that replaying its pedals gives (fixed steps, to the bit),
  and the per-period ``Driver.control`` (what the cruise node calls) drives the same pedals;
* without an explicit physics rate, ``drive_cycle`` / ``simulate`` take steps of up to 100 ms
  refined to 1 kHz at events: the issue's accuracy criteria against the fixed 1 kHz run
  (trace RMS +-0.01 km/h, positive tractive energy +-0.1 %, shift times +-10 ms, peak slip
  within 5 % at a full-throttle launch and a full brake stop on mu = 0.3) on UDDS and HWFET
  with two shipped configs (manual, automated manual) and the two FASTSim vehicles of
  ``benchmarks/bench_vs_fastsim.py`` (automatic petrol, electric; their mapped configs in
  ``test/data``, written by ``bench_vs_fastsim.py --write-configs test/data``).

The oracle is always the fixed-step 1 kHz run (the reference the node computes).
"""

import json
import pathlib

import numpy as np
import pytest

import vehicle_longdyn as vl
from vehicle_longdyn.api import DEFAULT_MAX_STEP_S
from vehicle_longdyn.driver import Driver, DriverParams
from vehicle_longdyn.io.cycles import load_speed_cycle
from vehicle_longdyn.physics.model import constant_inputs, simulate, Simulator

KMH = 3.6
DATA = pathlib.Path(__file__).resolve().parent / 'data'
#: kernel steps per simulated second the scheme may take on a drive cycle (fixed: 1000;
#: steps of at most 10 ms: >= 100; measured 13-17 on UDDS, 11-12 on HWFET)
MAX_STEPS_PER_S = 25.0


def _config(name):
    if name.startswith('fastsim_'):
        return vl.config_from_flat(json.loads((DATA / f'{name}.json').read_text()))
    return vl.load_config(name)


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


@pytest.mark.parametrize('config', ['sedan', 'diesel_van',             # manual, automated manual
                                    'fastsim_fusion', 'fastsim_zoe'])  # automatic, electric
@pytest.mark.parametrize('cycle', ['udds', 'hwfet'])
def test_refined_steps_meet_the_accuracy_criteria_of_the_fixed_1_khz_run(config, cycle):
    cfg = _config(config)
    fixed = vl.drive_cycle(cfg, cycle, physics_rate_hz=1000.0)
    refined = vl.drive_cycle(cfg, cycle)
    # fewer steps: what the scheme is for (counts, not times)
    duration = fixed.result['time_s'][-1]
    assert sum(fixed.drive.kernel_steps.values()) == fixed.drive.kernel_steps['fine'] \
        == round(duration * 1000.0)
    steps = refined.drive.kernel_steps
    assert steps['macro'] > 0 and steps['fine'] > 0
    assert sum(steps.values()) <= MAX_STEPS_PER_S * duration, steps
    assert abs(refined.trace.rms_error_m_per_s - fixed.trace.rms_error_m_per_s) * KMH <= 0.01
    e_fixed = _positive_tractive_j(fixed.result)
    assert _positive_tractive_j(refined.result) == pytest.approx(e_fixed, rel=1e-3)
    assert refined.result.energy['source'] == pytest.approx(fixed.result.energy['source'],
                                                            rel=1e-3)
    a, b = _shift_times(fixed.result), _shift_times(refined.result)
    assert a.size == b.size and a.size > (1 if cfg.n_gears == 1 else 5)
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
    peak_refined, refined = _peak_slip(cfg, cycle, DEFAULT_MAX_STEP_S)
    assert peak_fixed > 0.05                       # a real slip event
    assert peak_refined == pytest.approx(peak_fixed, rel=0.05)
    assert refined.speed_m_per_s[-1] == pytest.approx(fixed.speed_m_per_s[-1], abs=0.01)


def test_a_stop_is_located_at_the_fixed_run_s_step(sedan):
    """A full brake stop on mu = 0.3 from 25 m/s (locked wheels): the first output at rest is
    the fixed 1 kHz run's, to the millisecond."""
    cfg = vl.config_from_flat({'road.friction_scale': 0.3, 'initial.speed': 25.0,
                               'initial.gear': 0}, base=sedan)
    cycle = constant_inputs(16.0, brake=1.0, gear=0)
    fixed = simulate(cfg, cycle, physics_rate_hz=1000.0, output_rate_hz=1000.0)
    refined = simulate(cfg, cycle, physics_rate_hz=1000.0, output_rate_hz=1000.0,
                       max_step_s=DEFAULT_MAX_STEP_S)
    t_fixed = fixed.time_s[np.argmax(fixed.speed_m_per_s == 0.0)]
    t_refined = refined.time_s[np.argmax(refined.speed_m_per_s == 0.0)]
    # mu g (1 - ...) ~ 2.9 m/s^2 with the load transfer: about 8.6 s; at rest at the end
    assert 5.0 < t_fixed < 15.0 and fixed.speed_m_per_s[-1] == 0.0
    assert abs(t_refined - t_fixed) <= 0.001 + 1e-9
    assert np.all(refined.speed_m_per_s[refined.time_s >= t_refined] == 0.0)


def test_long_steps_converge_to_the_fixed_run_at_first_order(sedan):
    """A 20 s coast-down in top gear at part throttle (nothing switches; the rows at 100 Hz
    fall inside and at the end of the macro steps): the scheme is the linearly implicit Euler
    step at the macro step's length, so its error against the fixed 1 kHz run is first order:
    about twice as large with 20 ms steps as with 10 ms ones, and small."""
    cfg = vl.config_from_flat({'initial.speed': 25.0, 'initial.gear': 5}, base=sedan)
    cycle = constant_inputs(20.0, throttle=0.3, gear=5)
    fixed = simulate(cfg, cycle, physics_rate_hz=1000.0, output_rate_hz=100.0)
    assert np.all(fixed.gear == 5) and fixed.speed_m_per_s[-1] < 24.0   # it moves
    err = {}
    for max_step in (0.01, 0.02):
        run = simulate(cfg, cycle, physics_rate_hz=1000.0, output_rate_hz=100.0,
                       max_step_s=max_step)
        np.testing.assert_array_equal(run.time_s, fixed.time_s)
        err[max_step] = np.abs(run.speed_m_per_s - fixed.speed_m_per_s).max()
        assert np.abs(run.distance_m - fixed.distance_m).max() < 0.02
    # error ~ (steps per macro step - 1) dt: 19 / 9 with 1 ms fine steps
    assert 1.6 < err[0.02] / err[0.01] < 2.6, err
    assert err[0.02] < 1e-3


def test_rows_inside_a_macro_step_are_the_implicit_step_s_dense_output(sedan):
    """A part-throttle stretch in top gear, rows at 100 Hz, macro steps of up to 100 ms: a
    row inside a macro step holds the forces the implicit step applied over it (the values of
    the step's end row, to the bit) while the speed and distance run linearly between the ends,
    so the speed changes by the held acceleration (the step's mean) times 10 ms per row. The
    fixed 1 kHz run has no such runs of equal forces."""
    cfg = vl.config_from_flat({'initial.speed': 25.0, 'initial.gear': 5}, base=sedan)
    cycle = constant_inputs(20.0, throttle=0.3, gear=5)
    fixed = simulate(cfg, cycle, physics_rate_hz=1000.0, output_rate_hz=100.0)
    run = simulate(cfg, cycle, physics_rate_hz=1000.0, output_rate_hz=100.0,
                   max_step_s=DEFAULT_MAX_STEP_S)
    force = run['tractive_force_n']
    held = np.flatnonzero(force[1:] == force[:-1]) + 1       # row k held like row k - 1
    assert held.size > 0.5 * force.size                       # most rows inside a macro step
    assert np.count_nonzero(fixed['tractive_force_n'][1:] == fixed['tractive_force_n'][:-1]) \
        < 0.01 * force.size
    for name in ('front_tyre_force_n', 'rear_tyre_force_n', 'front_slip', 'rear_slip',
                 'front_normal_load_n', 'rear_normal_load_n'):
        np.testing.assert_array_equal(getattr(run, name)[held], getattr(run, name)[held - 1],
                                      err_msg=name)
    for name in ('slip', 'acceleration_m_per_s2', 'fuel_rate_g_per_s'):
        np.testing.assert_array_equal(run[name][held], run[name][held - 1], err_msg=name)
    dv = run.speed_m_per_s[held] - run.speed_m_per_s[held - 1]
    np.testing.assert_allclose(dv, run.acceleration_m_per_s2[held] * 0.01, rtol=1e-9,
                               atol=1e-12)
    dx = run.distance_m[held] - run.distance_m[held - 1]
    assert np.all(np.diff(dx) <= 1e-12) and np.all(dx > 0.0)   # linear steps: speed falls
    # the first-order error of 100 ms steps (test_long_steps_converge...: 20 ms < 1 mm/s)
    assert np.abs(run.speed_m_per_s - fixed.speed_m_per_s).max() < 5e-3


def _stepped(cfg, cycle):
    """The error-controlled stepper alone (``stepper.run``: steps of up to 100 ms refined to
    1 kHz, a row every 10 ms) over ``cycle``: the rows written (channel-major, as
    ``kernel.record`` writes them) and the kernel step counts."""
    from vehicle_longdyn.physics import kernel as K
    from vehicle_longdyn.physics import stepper
    from vehicle_longdyn.physics.model import initial_state, pack
    p, tab = pack(cfg)
    s = initial_state(p, tab)
    n_steps = int(round(cycle.time_s[-1] / 0.001))
    out = np.zeros((K.N_OUT, n_steps // 10 + 1))
    ctl = stepper.control_memory(100)
    rows = stepper.run(p, tab, s, np.empty_like(s), ctl, cycle.time_s, cycle.throttle,
                       cycle.brake, cycle.gear, cycle.road_grade, 0.001, n_steps, 10, 100, out)
    _stepped.ctl = ctl          # the control memory at the end (its event slot)
    return out[:, :rows], stepper.step_counts(ctl)


def test_a_pedal_change_is_not_rejected_for_its_own_force_step(sedan):
    """Rigid tyres (the force follows the pedal at once), top gear at 25 m/s: a light brake for
    1 s, then 50 % throttle. The first step after each pedal change has an error estimate
    (half the step times the change of the mean acceleration from the step before, under the
    old pedal) of up to 0.5 x 0.1 s x ~1 m/s^2, five times stepper.SPEED_TOL_ACCEPT: it counts
    the pedal change itself, which the zero-order hold puts at the step's start exactly. Such
    a step is not rejected (4 rejected steps before), and the rows stay within the first-order
    error of 100 ms steps of the fixed 1 kHz run (test_long_steps_converge...)."""
    cfg = vl.config_from_flat({'tyre.model': 'rigid', 'initial.speed': 25.0,
                               'initial.gear': 5}, base=sedan)
    cycle = vl.PedalCycle(time_s=[0.0, 1.0, 3.0], throttle=[0.0, 0.5, 0.5],
                          brake=[0.05, 0.0, 0.0], gear=[5, 5, 5], road_grade=[0.0, 0.0, 0.0])
    fixed = simulate(cfg, cycle, physics_rate_hz=1000.0, output_rate_hz=100.0)
    out, counts = _stepped(cfg, cycle)
    assert np.all(fixed.gear == 5)
    # the pedal change moves the car: about -0.5 m/s^2 braked, +0.5 m/s^2 after
    accel = fixed.acceleration_m_per_s2
    assert accel[50] < -0.3 and accel[150] > 0.3
    assert counts['rejected'] == 0 and counts['fine'] == 0, counts
    assert counts['macro'] <= 40, counts
    assert out.shape[1] == fixed.time_s.size
    assert np.abs(out[1] - fixed.speed_m_per_s).max() < 1.5e-3
    assert np.abs(out[7] - fixed.distance_m).max() < 2e-3


def _alternating(seconds, low, high, gear, shift=None):
    """A pedal cycle switching the throttle between ``low`` and ``high`` every 100 ms; with
    ``shift = (t, gear)`` the gear command is ``gear`` from ``t`` on."""
    t = np.arange(0.0, seconds + 1e-9, 0.1)
    thr = np.where(np.arange(t.size) % 2 == 0, low, high)
    gears = np.full(t.size, gear)
    if shift is not None:
        gears[t >= shift[0] - 1e-9] = shift[1]
    return vl.PedalCycle(time_s=t, throttle=thr, brake=np.zeros(t.size), gear=gears,
                         road_grade=np.zeros(t.size))


def test_a_quiet_stretch_takes_one_step_per_control_period(sedan):
    """Top gear from 25 m/s, the throttle switched between 20 % and 40 % every 100 ms (the
    clutch locked, nothing switches). The first step of each period has an error estimate
    that counts the pedal change (0.5 x 0.1 s x the change of the mean acceleration, up to
    ~0.4 m/s^2 here, well above stepper.SPEED_TOL): within stepper.QUIET_S (5 s) of the
    run's start (an event) it shortens the next try, so the periods take 2-4 steps each;
    after it, it does not, and every period is one 100 ms step (3 steps per period there
    before). The rows stay within the first-order error of 100 ms steps of the fixed 1 kHz
    run (test_rows_inside_a_macro_step...: 5 mm/s; the distance within 2 cm of 289 m)."""
    from vehicle_longdyn.physics import stepper
    assert stepper.QUIET_S == 5.0
    cfg = vl.config_from_flat({'initial.speed': 25.0, 'initial.gear': 5}, base=sedan)
    counts = {}
    for seconds in (5.0, 6.0, 12.0):
        out, counts[seconds] = _stepped(cfg, _alternating(seconds, 0.2, 0.4, 5))
    total = {k: sum(c.values()) for k, c in counts.items()}
    assert counts[12.0]['rejected'] == 0 and counts[12.0]['fine'] == 0, counts
    assert total[5.0] >= 2 * 50, total                  # 50 periods, sized by the estimate
    assert total[12.0] - total[6.0] == 60, total        # 60 periods, one step each
    fixed = simulate(cfg, _alternating(12.0, 0.2, 0.4, 5), physics_rate_hz=1000.0,
                     output_rate_hz=100.0)
    assert np.all(fixed.gear == 5)
    # the pedal moves the car: it slows at 20 % and gains at 40 %
    assert fixed.acceleration_m_per_s2.min() < -0.3 and fixed.acceleration_m_per_s2.max() > 0.05
    assert out.shape[1] == fixed.time_s.size
    assert np.abs(out[1] - fixed.speed_m_per_s).max() < 5e-3
    assert np.abs(out[7] - fixed.distance_m).max() < 0.02


def test_a_shift_taken_in_a_fine_step_starts_a_stretch_sized_by_the_estimate(sedan):
    """The sedan with shifts that take no time (``shift_time: [0.0]``, as ev.yaml and the
    textbook configs have), top gear 4 from 25 m/s, the throttle switched between 20 % and
    40 % every 100 ms, the gear command 5 from 7 s. The shift is taken in the fine step a
    pending gear change starts its period with (no macro step is rejected for it): it is an
    event (stepper.CTL_EVENT at its step), so for stepper.QUIET_S after it the first step's
    estimate sizes the next try again, as after the run's start, and the periods take 2+
    steps each (one each before the fix: the waiver ran on from the last event before
    it). The rows stay within the first-order error of 100 ms steps of the fixed 1 kHz run,
    the shift on its step."""
    from vehicle_longdyn.physics import stepper
    cfg = vl.config_from_flat({'initial.speed': 25.0, 'initial.gear': 4,
                               'gearbox.shift_time': [0.0]}, base=sedan)
    counts, event = {}, {}
    for seconds in (7.0, 12.0):
        out, counts[seconds] = _stepped(cfg, _alternating(seconds, 0.2, 0.4, 4, (7.0, 5)))
        event[seconds] = _stepped.ctl[stepper.CTL_EVENT]
    total = {k: sum(c.values()) for k, c in counts.items()}
    assert counts[7.0]['rejected'] == 0 and counts[7.0]['fine'] == 0, counts
    assert event[7.0] == 0.0                         # no event since the start
    assert event[12.0] == 7001.0                     # the shift: the first step from 7 s
    assert total[12.0] - total[7.0] >= 2 * 50, total     # 50 periods within QUIET_S of it
    fixed = simulate(cfg, _alternating(12.0, 0.2, 0.4, 4, (7.0, 5)), physics_rate_hz=1000.0,
                     output_rate_hz=100.0)
    assert np.all(fixed.gear[fixed.time_s < 7.0] == 4) and np.all(fixed.gear[701:] == 5)
    np.testing.assert_array_equal(out[6], fixed.gear)
    assert np.abs(out[1] - fixed.speed_m_per_s).max() < 5e-3
    assert np.abs(out[7] - fixed.distance_m).max() < 0.03       # of 287 m


def test_an_event_is_located_by_bisection(sedan):
    """FASTSim's Fusion (automatic box) at a held 35 % throttle from rest for 40 s: four
    upshifts, each a threshold crossing and an engagement. A step that switched something
    bounds the event: the next steps halve what is left up to it (at most log2(100) = 7
    rejections from a 100 ms step per event) instead of growing past it after each accepted
    step (71 rejections before, 44 with the bisection); a threshold crossing (the launch
    speed, the upshift speed) is predicted from the driven speed, linear over the rejected
    step, and the steps go to just before it (28: at most 4 per event); the shifts fall on
    the run's own fine steps."""
    cfg = _config('fastsim_fusion')
    out, counts = _stepped(cfg, constant_inputs(40.0, throttle=0.35, gear=1))
    gear = out[6]
    events = np.count_nonzero(np.diff(gear) != 0)
    assert events >= 8 and gear.max() >= 5                   # 4 upshifts, out and in
    assert counts['rejected'] <= 4 * events, counts


def test_a_car_held_at_the_edge_of_the_hold_takes_long_steps():
    """FASTSim's Fusion in first gear at 10 % throttle from rest: the drive torque is at the
    edge of what the standstill hold and the static rolling resistance hold, so the solver
    lets go and catches the car again with speeds of 1e-21 m/s and 1e-4 rad/s, as the fixed
    run does. Such a flicker is no event (stepper.REST_BAND): the 3 s take a few hundred
    kernel steps, not 3,000 fine ones (3,057 before), and the car stays at rest as in the
    fixed 1 kHz run."""
    cfg = _config('fastsim_fusion')
    cycle = constant_inputs(3.0, throttle=0.1, gear=1)
    fixed = simulate(cfg, cycle, physics_rate_hz=1000.0, output_rate_hz=100.0)
    out, counts = _stepped(cfg, cycle)
    assert out.shape[1] == fixed.time_s.size
    assert np.abs(fixed.speed_m_per_s).max() < 1e-9          # held at rest
    assert np.abs(out[1]).max() < 1e-9
    assert sum(counts.values()) <= 600 and counts['macro'] > 0, counts
    # a real launch from rest is still an event located to the fine step: at 20 % throttle
    # the car moves off, the refined run within 0.1 mm/s of the fixed one
    cycle = constant_inputs(3.0, throttle=0.2, gear=1)
    fixed = simulate(cfg, cycle, physics_rate_hz=1000.0, output_rate_hz=100.0)
    run = simulate(cfg, cycle, physics_rate_hz=1000.0, output_rate_hz=100.0,
                   max_step_s=DEFAULT_MAX_STEP_S)
    assert fixed.speed_m_per_s[-1] > 1.0
    assert np.abs(run.speed_m_per_s - fixed.speed_m_per_s).max() < 1e-4
    moving = np.flatnonzero(fixed.speed_m_per_s > 1e-3)[0]
    assert np.flatnonzero(run.speed_m_per_s > 1e-3)[0] == moving


def test_a_bad_max_step_is_one_line(sedan):
    for bad in (0.101, 0.2, 0.0015, -0.001, float('nan')):
        with pytest.raises(ValueError, match=r'max_step_s = .* is invalid: allowed 0'):
            DriverParams(max_step_s=bad)
        with pytest.raises(ValueError, match=r'max_step_s = .* is invalid: allowed 0'):
            simulate(sedan, constant_inputs(1.0), max_step_s=bad)
