"""The cruise node's target (driver/command.py): held, ramped, clamped, timed out.

Oracles are hand calculations: a ramp of slope a from v0 reaches v0 + a t; a clamped command
is the limit; the stop ramp falls from the target of the moment at stop_decel.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from vehicle_longdyn.driver.command import CommandLimits, SpeedCommand

LIMITS = CommandLimits(max_speed_m_per_s=50.0, max_accel_m_per_s2=4.0, max_decel_m_per_s2=9.0)


def command(timeout_s=1.0):
    return SpeedCommand(LIMITS, timeout_s, accel_limit_m_per_s2=2.0, decel_limit_m_per_s2=1.0,
                        stop_decel_m_per_s2=3.0, lead_m_per_s=1.0)


def test_a_step_is_a_ramp_from_the_measured_speed():
    cmd = command()
    assert cmd.set_speed(20.0, 0.0) is None
    ref, refs, commanded = cmd.target(0.0, 0.0)
    assert commanded
    assert ref(0.0) == 0.0 and ref(0.5) == pytest.approx(1.0) and ref(100.0) == 20.0
    np.testing.assert_allclose(refs(np.array([0.0, 1.0, 30.0])), [0.0, 2.0, 20.0])
    # the vehicle follows: 0.1 s later the target has moved 0.2 m/s
    ref, _, _ = cmd.target(0.1, 0.15)
    assert ref(0.1) == pytest.approx(0.2)
    # down to a lower command at decel_limit (1 m/s^2), from the target of the moment
    cmd.set_speed(0.0, 0.2)
    ref, _, _ = cmd.target(0.2, 0.3)
    assert ref(0.2) == pytest.approx(0.1) and ref(0.25) == pytest.approx(0.05)
    assert ref(0.3) == pytest.approx(0.0, abs=1e-12) and ref(1.0) == 0.0


def test_the_ramp_waits_for_a_vehicle_that_lags_it():
    cmd = command(timeout_s=0.0)
    cmd.set_speed(20.0, 0.0)
    cmd.target(0.0, 0.0)
    for k in range(1, 31):                   # 3 s, vehicle stuck at 0 (a launch, a shift)
        ref, _, _ = cmd.target(0.1 * k, 0.0)
    assert ref(3.0) == pytest.approx(1.0), 'at most the lead ahead of the vehicle'
    assert ref(3.5) == pytest.approx(2.0), 'the slope (feedforward) is still the ramp'
    ref, _, _ = cmd.target(3.1, 5.0)         # the vehicle catches up: the ramp goes on
    assert ref(3.1) == pytest.approx(1.2)


def test_out_of_range_commands_are_clamped_and_said_so():
    cmd = command()
    key, text = cmd.set_speed(-3.0, 0.0)
    assert key == 'cmd_speed.low' and cmd.speed_m_per_s == 0.0
    assert text == 'cmd_speed = -3 m/s is out of range 0..50 m/s (no reverse): clamped to 0'
    key, text = cmd.set_speed(70.0, 0.0)
    assert key == 'cmd_speed.high' and cmd.speed_m_per_s == 50.0
    assert 'above the top speed of the vehicle' in text and 'clamped to 50' in text
    key, text = cmd.set_accel(12.0, 0.0)
    assert key == 'cmd_accel.high' and cmd.accel_m_per_s2 == 4.0 and 'powertrain' in text
    key, text = cmd.set_accel(-20.0, 0.0)
    assert key == 'cmd_accel.low' and cmd.accel_m_per_s2 == -9.0 and 'brakes' in text
    assert cmd.set_speed(float('nan'), 0.0)[0] == 'cmd_speed.nonfinite'
    assert cmd.speed_m_per_s == 50.0, 'a NaN is dropped, the last valid command held'
    assert cmd.set_accel(math.inf, 0.0)[0] == 'cmd_accel.nonfinite'


def test_an_acceleration_command_is_the_target_profile():
    cmd = command()
    cmd.set_speed(10.0, 1.0)
    cmd.set_accel(-0.5, 1.0)
    ref, refs, commanded = cmd.target(1.2, 10.0)
    assert commanded
    assert ref(1.2) == pytest.approx(9.9) and ref(3.0) == pytest.approx(9.0)
    np.testing.assert_allclose(refs(np.array([1.0, 41.0])), [10.0, 0.0])   # clamped at 0


def test_without_a_command_the_target_ramps_to_a_stop():
    cmd = command()
    ref, _, commanded = cmd.target(0.0, 7.0)          # before the first command
    assert not commanded and ref(1.0) == pytest.approx(4.0) and ref(10.0) == 0.0
    assert cmd.timeouts == 0
    cmd = command()
    cmd.set_speed(10.0, 0.0)
    assert cmd.fresh(1.0) and not cmd.fresh(1.01)
    for k in range(0, 60):                             # 6 s at the command (10 Hz)
        cmd.set_speed(10.0, 0.1 * k)
        ref, _, _ = cmd.target(0.1 * k, min(0.2 * k, 10.0))
    for t in (6.0, 6.5, 6.9):
        assert cmd.target(t, 10.0)[2], 'fresh up to cmd_timeout_s after the last one'
    ref, _, commanded = cmd.target(7.0, 10.0)
    assert not commanded and cmd.timeouts == 1
    # from the target of the last period (10 m/s at 6.9 s) down at 3 m/s^2
    assert ref(7.0) == pytest.approx(9.7) and ref(8.0) == pytest.approx(6.7)
    cmd.target(7.1, 9.6)
    assert cmd.timeouts == 1, 'one timeout, counted once'
    cmd.set_speed(10.0, 7.2)
    assert cmd.target(7.2, 9.5)[2], 'a new command is tracked again'


def test_timeout_zero_never_times_out():
    cmd = command(timeout_s=0.0)
    cmd.set_speed(5.0, 0.0)
    assert cmd.fresh(1e6)
