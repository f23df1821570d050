"""The driver model on the shipped sedan: it follows the NEDC and the first 300 s of the WLTC
class 3b within the goal (RMS < 1 km/h, no WLTP trace violation), with legal pedals (0..1, never
both pressed), a sane gear strategy, and a pedal cycle that replays to the same run."""

import os
import subprocess
import sys

import numpy as np
import pytest

from vehicle_longdyn.driver import drive_cycle, Driver, DriverParams, limit_reason
from vehicle_longdyn.io.config import load_config, resolve_config_path
from vehicle_longdyn.io.cycles import load_speed_cycle
from vehicle_longdyn.physics.model import simulate

RMS_GOAL_M_PER_S = 1.0 / 3.6        # 1 km/h
RAD_PER_S_TO_RPM = 30.0 / np.pi


@pytest.fixture(scope='module')
def sedan():
    return load_config(resolve_config_path('sedan'))


@pytest.fixture(scope='module')
def nedc(sedan):
    t, v = load_speed_cycle('nedc')
    return t, v, drive_cycle(sedan, t, v)


@pytest.fixture(scope='module')
def wltc_300(sedan):
    t, v = load_speed_cycle('wltc_class3b')
    keep = t <= 300.0
    return t[keep], v[keep], drive_cycle(sedan, t[keep], v[keep])


@pytest.mark.parametrize('run', ['nedc', 'wltc_300'])
def test_goal_rms_below_1_km_per_h_and_no_violation(run, request):
    _, _, res = request.getfixturevalue(run)
    rep = res.report
    assert rep.rms_error_m_per_s < RMS_GOAL_M_PER_S
    assert rep.violation_count == 0, rep.violations
    assert rep.violation_duration_s == 0.0


@pytest.mark.parametrize('run', ['nedc', 'wltc_300'])
def test_pedals_in_range_and_never_both_pressed(run, request):
    _, _, res = request.getfixturevalue(run)
    thr, brk = res.pedals.throttle, res.pedals.brake
    assert np.all((thr >= 0.0) & (thr <= 1.0))
    assert np.all((brk >= 0.0) & (brk <= 1.0))
    assert not np.any((thr > 0.0) & (brk > 0.0))


def _runs(mask):
    """Number of maximal runs of True."""
    m = np.asarray(mask, dtype=np.int8)
    return int(np.count_nonzero(np.diff(np.concatenate(([0], m))) == 1))


def test_no_brake_chatter_on_nedc(nedc):
    # every brake application belongs to a deceleration of the target; the NEDC has a known
    # number of decelerations, so chatter (throttle/brake/throttle at 10 Hz) would show up as
    # many more brake applications than that
    t, v, res = nedc
    decelerations = _runs(np.diff(v) < 0.0)
    brake = res.pedals.brake > 0.0
    starts = np.flatnonzero(np.diff(np.concatenate(([0], brake.astype(np.int8)))) == 1)
    moving_starts = starts[res.speed_m_per_s[starts] > 0.0]     # not the hold at the start
    assert moving_starts.size <= decelerations
    # and the pedal never flips throttle -> brake -> throttle within 0.5 s
    pedal = np.where(res.pedals.brake > 0, -1, np.where(res.pedals.throttle > 0, 1, 0))
    changes = np.flatnonzero(np.diff(pedal[pedal != 0]) != 0)
    times = res.time_s[pedal != 0][changes + 1]
    assert np.all(np.diff(times) > 0.5)


def test_gear_strategy(sedan, nedc):
    t, v, res = nedc
    gears = res.pedals.gear
    n_max = sedan.n_gears
    assert gears.min() == 0 and gears.max() == n_max
    # standstill: neutral with the brake held
    still = (np.interp(res.time_s, t, v) == 0.0) & (res.speed_m_per_s == 0.0)
    still &= np.interp(res.time_s + 1.0, t, v) == 0.0
    assert np.all(gears[still] == 0) and np.all(res.pedals.brake[still] > 0.0)
    # every launch from neutral is in first gear
    launches = np.flatnonzero((gears[:-1] == 0) & (gears[1:] > 0) & (res.speed_m_per_s[1:] < 1.0))
    assert launches.size >= 10 and np.all(gears[launches + 1] == 1)
    # the engine never over-revs, and there are no more shifts than the cycle needs
    assert res.engine_speed_rad_per_s.max() * RAD_PER_S_TO_RPM <= sedan.engine.max_rpm
    assert np.count_nonzero(np.diff(gears)) < 200


def test_pedal_cycle_replays_to_the_same_run(sedan, wltc_300):
    _, _, res = wltc_300
    pedals = res.pedals
    assert np.allclose(np.diff(pedals.time_s), 0.1)
    out = simulate(sedan, pedals, physics_rate_hz=1000.0, output_rate_hz=10.0)
    assert out.speed_m_per_s.shape == res.speed_m_per_s.shape
    np.testing.assert_allclose(out.speed_m_per_s, res.speed_m_per_s, rtol=0.0, atol=1e-9)


def test_auto_gearbox_gets_drive_only(sedan):
    from dataclasses import replace
    auto = replace(sedan, gearbox=replace(sedan.gearbox, mode='auto'))
    t = np.arange(0.0, 61.0)
    v = np.interp(t, [0, 5, 25, 45, 55, 60], [0, 0, 20, 20, 0, 0])
    res = drive_cycle(auto, t, v)
    assert set(np.unique(res.pedals.gear)) <= {0, 1}
    assert res.report.rms_error_m_per_s < RMS_GOAL_M_PER_S
    assert res.report.violation_count == 0


def test_where_the_vehicle_cannot_follow_the_reason_is_full_throttle():
    # the laden diesel van (2.8 t) cannot do the US06 launch at 143 s: the violation is there
    # and the driver was at full throttle, not mis-tracking
    van = load_config(resolve_config_path('diesel_van'))
    t, v = load_speed_cycle('us06')
    keep = t <= 160.0
    res = drive_cycle(van, t[keep], v[keep])
    assert res.report.violation_count >= 1
    for viol in res.report.violations:
        assert viol.worst_excess_m_per_s < 0.0                # too slow
        assert limit_reason(res, viol.start_s, viol.end_s) == 'full throttle'
    sel = (res.time_s >= res.report.violations[0].start_s) & \
        (res.time_s <= res.report.violations[0].end_s)
    assert np.all(res.pedals.brake[sel] == 0.0)


def test_cycle_time_origin_does_not_matter(sedan):
    t = np.arange(0.0, 41.0)
    v = np.interp(t, [0, 5, 17, 27, 35, 40], [0, 0, 13.9, 13.9, 0, 0])
    a = drive_cycle(sedan, t, v)
    b = drive_cycle(sedan, t + 7.0, v)
    # the same run up to rounding of the shifted sample times
    np.testing.assert_allclose(a.pedals.throttle, b.pedals.throttle, rtol=0.0, atol=1e-9)
    np.testing.assert_array_equal(a.pedals.gear, b.pedals.gear)
    np.testing.assert_allclose(a.speed_m_per_s, b.speed_m_per_s, rtol=0.0, atol=1e-9)
    assert a.report.violation_count == b.report.violation_count == 0


def test_a_rolling_start_keeps_the_initial_gear(sedan):
    from dataclasses import replace
    rolling = replace(sedan, initial=replace(sedan.initial, speed_m_per_s=20.0, gear=4))
    t = np.arange(0.0, 31.0)
    res = drive_cycle(rolling, t, np.full(t.size, 20.0))
    assert res.pedals.gear[0] == 4 and res.gear[0] == 4
    assert res.report.violation_count == 0
    assert res.report.max_error_m_per_s < 0.1


def test_throttle_inversion_matches_the_engine_map(sedan):
    from vehicle_longdyn.physics.model import source_torque_nm
    drv = Driver(sedan)
    w = 3000.0 / RAD_PER_S_TO_RPM
    for throttle in (0.1, 0.35, 0.8):
        torque = float(source_torque_nm(sedan, throttle, w))
        assert drv.throttle_for(torque, w) == pytest.approx(throttle, abs=0.01)


def test_bad_params_fail_with_one_line():
    with pytest.raises(ValueError, match=r'driver.control_rate_hz = 3.0 is invalid: allowed a '
                                         r'whole divisor'):
        DriverParams(control_rate_hz=3.0)
    with pytest.raises(ValueError, match=r'driver.hold_brake = 2 is invalid: allowed 0..1'):
        DriverParams(hold_brake=2)


def test_driver_is_pure():
    code = ('import sys, vehicle_longdyn.driver; '
            'bad = [m for m in sys.modules if m.split(".")[0] in '
            '("rclpy", "matplotlib", "rosbags", "mcap")]; '
            'print(bad); sys.exit(1 if bad else 0)')
    env = dict(os.environ)
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          env=env, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
