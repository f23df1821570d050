"""Actuator dynamics (issue 11 item 3): dead time, first-order lag, brake torque rate limit.

Oracles are by hand: with a rigid tyre, no air drag and speed-independent rolling resistance
the road load is constant while the car rolls, so the ground force is affine in the drive and
brake torques, ``F_x = (m / m_eq) (T_w / r - T_b / r - F_R) + F_R`` (3.126-3.132), and its
step response is the actuator's own: unchanged for the dead time, then
``1 - exp(-t / tau)`` of the change (63.2 % one time constant later), or a ramp at the rate
limit. The equivalent mass is computed here from the config's inertias.
"""

import math
import pathlib

import numpy as np
import pytest

from vehicle_longdyn.io.config import config_from_flat, load_config
from vehicle_longdyn.physics.actuators import DELAY_CAPACITY
from vehicle_longdyn.physics.model import simulate, Simulator
from vehicle_longdyn.physics.params import ParameterError
from vehicle_longdyn.physics.records import PedalCycle

CONFIG = pathlib.Path(__file__).resolve().parents[1] / 'config'
ONE_TAU = 1.0 - math.exp(-1.0)          # 63.2 %
# the lag is the exact discretisation of tau y' + y = u, so the fraction at a whole number of
# steps is 1 - exp(-t/tau) to round-off of the force (forces ~1e3 N, differences of 1e-9 N)
EXACT = 1e-9


def cfg(name, **flat):
    base = load_config(str(CONFIG / f'{name}.yaml'))
    return config_from_flat({k.replace('__', '.'): v for k, v in flat.items()}, base)


def constant_road_ev(**flat):
    """The shipped EV as a 20 t car on a rigid tyre, no drag, constant rolling resistance, at
    15 m/s (so over 40 time constants the speed changes little and the motor stays below its
    base speed, where its torque does not depend on the speed)."""
    flat = dict(dict(initial__speed=15.0, vehicle__mass=2e4), **flat)
    return cfg('ev', tyre__model='rigid', vehicle__drag_coefficient=0.0,
               rolling_resistance__f1=0.0, initial__gear=1, **flat)


def step_cycle(t_step, duration, *, throttle=(0.0, 0.0), brake=(0.0, 0.0)):
    return PedalCycle(time_s=[0.0, t_step, duration],
                      throttle=[throttle[0], throttle[1], throttle[1]],
                      brake=[brake[0], brake[1], brake[1]], gear=[1, 1, 1],
                      road_grade=[0.0, 0.0, 0.0])


def m_eq_kg(c):
    """Equivalent mass of the single-gear EV, by hand (3.132)."""
    r = c.vehicle.wheel_radius_m
    n = c.gearbox.ratios[0] * c.gearbox.final_drive
    j = (c.wheels.front_axle_inertia_kg_m2 + c.wheels.rear_axle_inertia_kg_m2
         + c.gearbox.output_inertia_kg_m2 * c.gearbox.final_drive ** 2
         + c.motor.inertia_kg_m2 * n ** 2)
    return c.vehicle.mass_kg + j / r ** 2


def response(res, t_step):
    """(time, fraction of the force change) from the row at the step on.

    The run must last 40 time constants after the step (exp(-40) of the change is left).
    """
    k0 = np.searchsorted(res.time_s, t_step - 1e-9)
    f = res.tractive_force_n[k0:]
    before = f[0]
    return res.time_s[k0:], (f - before) / (f[-1] - before), f[-1] - before


@pytest.mark.parametrize('rate', [1000.0, 100.0])
def test_throttle_step_dead_time_and_63_percent_after_one_time_constant(rate):
    dead, tau, t0 = 0.12, 0.25, 1.0
    c = constant_road_ev(motor__torque_dead_time=dead, motor__torque_time_constant=tau)
    res = simulate(c, step_cycle(t0, t0 + dead + 40 * tau, throttle=(0.0, 0.3)),
                   physics_rate_hz=rate,
                   output_rate_hz=rate)
    t, frac, change = response(res, t0)
    dt = 1.0 / rate
    moved = np.flatnonzero(np.abs(frac) > EXACT)
    first = t[moved[0]] - dt            # the step whose row first shows the change
    assert abs(first - (t0 + dead)) <= dt / 2 + 1e-12            # dead time, to one step
    k = np.argmin(np.abs(t - (t0 + dead + tau)))
    assert frac[k] == pytest.approx(ONE_TAU, abs=EXACT)
    k2 = np.argmin(np.abs(t - (t0 + dead + 2 * tau)))
    assert frac[k2] == pytest.approx(1.0 - math.exp(-2.0), abs=EXACT)
    # the size of the change: 0.3 of the motor's torque through the driveline, by hand
    n = c.gearbox.ratios[0] * c.gearbox.final_drive
    eta = c.driveline.efficiency_gearbox[0] * c.driveline.efficiency_final_drive \
        * c.driveline.efficiency_other
    expected = c.vehicle.mass_kg / m_eq_kg(c) * 0.3 * c.motor.max_torque_nm * n * eta \
        / c.vehicle.wheel_radius_m
    assert change == pytest.approx(expected, rel=1e-9)


def test_engine_torque_dead_time_and_lag():
    # an engine whose torque does not depend on its speed (a flat full-load curve, motoring
    # without the speed term, linear part throttle): T = th T_wot - (1 - th) k0, so the
    # ground force follows the engine's actuator exactly
    # the lagged torque starts at 0: 16 time constants of settling at throttle 0.2 first
    dead, tau, t0 = 0.05, 0.3, 5.0
    c = cfg('sedan', tyre__model='rigid', vehicle__drag_coefficient=0.0, vehicle__mass=2e4,
            rolling_resistance__f1=0.0, initial__speed=10.0, initial__gear=2,
            gearbox__mode='manual', engine__fuel_model='none', engine__wot_torque_poly=[200.0],
            engine__wot_speeds_rpm=[], engine__wot_torques=[], engine__part_throttle='linear',
            engine__friction_k1=0.0, engine__torque_dead_time=dead,
            engine__torque_time_constant=tau)
    cycle = PedalCycle(time_s=[0.0, t0, t0 + dead + 40 * tau], throttle=[0.2, 0.6, 0.6],
                       brake=[0.0] * 3, gear=[2, 2, 2], road_grade=[0.0] * 3)
    res = simulate(c, cycle, physics_rate_hz=1000.0, output_rate_hz=1000.0)
    t, frac, change = response(res, t0)
    assert res.gear[-1] == 2
    moved = np.flatnonzero(np.abs(frac) > 1e-7)
    assert abs(t[moved[0]] - 1e-3 - (t0 + dead)) <= 0.5e-3 + 1e-12
    k = np.argmin(np.abs(t - (t0 + dead + tau)))
    assert frac[k] == pytest.approx(ONE_TAU, abs=1e-7)   # exp(-16) of settling left before


def test_brake_step_dead_time_and_lag():
    dead, tau, t0 = 0.08, 0.15, 0.5
    c = constant_road_ev(motor__regen=False, brakes__dead_time=dead,
                         brakes__time_constant=tau, initial__speed=20.0)
    res = simulate(c, step_cycle(t0, t0 + dead + 40 * tau, brake=(0.0, 0.3)),
                   physics_rate_hz=1000.0, output_rate_hz=1000.0)
    t, frac, change = response(res, t0)
    assert res.speed_m_per_s[-1] > 5.0                                   # still rolling
    moved = np.flatnonzero(np.abs(frac) > EXACT)
    assert abs(t[moved[0]] - 1e-3 - (t0 + dead)) <= 0.5e-3 + 1e-12
    k = np.argmin(np.abs(t - (t0 + dead + tau)))
    assert frac[k] == pytest.approx(ONE_TAU, abs=EXACT)
    expected = -c.vehicle.mass_kg / m_eq_kg(c) * 0.3 * c.brakes.max_torque_nm \
        / c.vehicle.wheel_radius_m
    assert change == pytest.approx(expected, rel=1e-9)


def test_brake_torque_rate_limit_is_a_ramp():
    rate_limit, t0 = 4000.0, 0.5        # N m/s; 0.5 x 6000 N m takes 0.75 s
    c = constant_road_ev(motor__regen=False, brakes__torque_rate_limit=rate_limit,
                         initial__speed=25.0)
    target = 0.5 * c.brakes.max_torque_nm
    ramp = target / rate_limit
    res = simulate(c, step_cycle(t0, 2.0, brake=(0.0, 0.5)), physics_rate_hz=1000.0,
                   output_rate_hz=1000.0)
    t, frac, _ = response(res, t0)
    for share in (0.25, 0.5, 0.75):
        k = np.argmin(np.abs(t - (t0 + share * ramp)))
        assert frac[k] == pytest.approx(share, abs=1e-9)
    done = np.flatnonzero(np.abs(frac - 1.0) < 1e-12)
    assert abs(t[done[0]] - 1e-3 - (t0 + ramp)) <= 1e-3 + 1e-12   # full at the ramp's end
    # the release ramps down at the same rate
    cycle = PedalCycle(time_s=[0.0, 1.0, 3.0], throttle=[0.0] * 3, brake=[0.5, 0.0, 0.0],
                       gear=[1] * 3, road_grade=[0.0] * 3)
    res = simulate(c, cycle, physics_rate_hz=1000.0, output_rate_hz=1000.0)
    t, frac, _ = response(res, 1.0)
    k = np.argmin(np.abs(t - (1.0 + 0.5 * ramp)))
    assert frac[k] == pytest.approx(0.5, abs=1e-9)


def test_zero_delay_in_the_active_path_gives_the_default_numbers_bit_for_bit():
    # a dead time below half a step rounds to 0 steps: the actuator code runs but adds
    # nothing, so it must give exactly the numbers of the default (inactive) path
    rng = np.random.default_rng(4)
    t = np.arange(0.0, 60.0, 1.5)
    thr = np.clip(rng.uniform(-0.3, 1.0, t.size), 0.0, 1.0)
    brk = np.where(thr == 0.0, rng.uniform(0.0, 0.8, t.size), 0.0)
    cycle = PedalCycle(time_s=t, throttle=thr, brake=brk, gear=np.full(t.size, 1),
                       road_grade=np.zeros(t.size))
    for name, group in (('sedan', 'engine'), ('ev', 'motor')):
        base = cfg(name, gearbox__mode='auto')
        nudged = cfg(name, gearbox__mode='auto',
                     **{f'{group}__torque_dead_time': 1e-4, 'brakes__dead_time': 1e-4})
        a = simulate(base, cycle)
        b = simulate(nudged, cycle)
        for field in ('speed_m_per_s', 'tractive_force_n', 'engine_speed_rad_per_s', 'fuel_g',
                      'battery_soc'):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
        assert a.energy == b.energy


def _energy_residual(e):
    losses = sum(e[k] for k in ('driveline', 'clutch', 'tyre', 'brake', 'rolling', 'aero',
                                'stop'))
    scale = sum(abs(v) for v in e.values())
    return abs(e['stored'] - (e['source'] - losses)) / max(scale, 1.0)


@pytest.mark.parametrize('name,group', [('sedan', 'engine'), ('ev', 'motor'),
                                        ('diesel_van', 'engine')])
@pytest.mark.parametrize('tyre', ['magic_formula', 'rigid'])
@pytest.mark.parametrize('rate', [1000.0, 100.0])
def test_energy_balance_closes_with_actuator_dynamics(name, group, tyre, rate):
    rng = np.random.default_rng(11)
    t = np.arange(0.0, 40.0, 0.7)
    thr = np.clip(rng.uniform(-0.4, 1.0, t.size), 0.0, 1.0)
    brk = np.where(thr == 0.0, rng.uniform(0.0, 1.0, t.size), 0.0)
    cycle = PedalCycle(time_s=t, throttle=thr, brake=brk, gear=np.full(t.size, 1),
                       road_grade=rng.uniform(-0.08, 0.08, t.size))
    c = cfg(name, gearbox__mode='auto', tyre__model=tyre,
            **{f'{group}__torque_dead_time': 0.15, f'{group}__torque_time_constant': 0.4,
               'brakes__dead_time': 0.05, 'brakes__time_constant': 0.1,
               'brakes__torque_rate_limit': 2e4})
    res = simulate(c, cycle, physics_rate_hz=rate, output_rate_hz=10.0)
    assert res.speed_m_per_s.max() > 5.0 and np.all(np.isfinite(res.speed_m_per_s))
    assert _energy_residual(res.energy) < 1e-7        # the kernel's round-off bound
    if name != 'ev':
        e = res.energy
        assert e['fuel'] == pytest.approx(e['source'] + e['aux'] + e['engine'],
                                          abs=1e-12 * sum(abs(v) for v in e.values()))


def test_simulator_and_simulate_agree_with_actuators_on():
    c = constant_road_ev(motor__torque_dead_time=0.1, motor__torque_time_constant=0.2,
                         brakes__time_constant=0.05)
    res = simulate(c, step_cycle(0.3, 1.0, throttle=(0.0, 0.7)), physics_rate_hz=1000.0,
                   output_rate_hz=1000.0)
    sim = Simulator(c, 1000.0)
    sim.advance(300, 0.0, 0.0, 1, 0.0)
    sim.advance(700, 0.7, 0.0, 1, 0.0)
    assert sim.state.speed_m_per_s == res.speed_m_per_s[-1]
    assert sim.state.tractive_force_n == res.tractive_force_n[-1]
    first = sim.state
    sim.reset()                                  # the actuators start released again
    sim.advance(300, 0.0, 0.0, 1, 0.0)
    sim.advance(700, 0.7, 0.0, 1, 0.0)
    assert sim.state == first


def test_dead_time_longer_than_the_delay_line_is_refused_in_one_line():
    c = cfg('ev', motor__torque_dead_time=0.5)
    Simulator(c, 1000.0)                         # 500 steps: held
    limit = (DELAY_CAPACITY - 1) / 10000.0
    for call in (lambda: Simulator(c, 10000.0),
                 lambda: simulate(c, step_cycle(0.1, 0.2), physics_rate_hz=10000.0)):
        with pytest.raises(ParameterError) as info:
            call()
        msg = str(info.value)
        assert '\n' not in msg
        assert msg.startswith('motor.torque_dead_time = 0.5 is invalid: allowed <= ')
        assert f'{limit:g} s at physics_rate_hz = 10000' in msg
    with pytest.raises(ValueError) as info:
        cfg('sedan', brakes__dead_time=1.5)
    assert str(info.value).startswith('brakes.dead_time = 1.5 is invalid: allowed >= 0 and <= 1')
