"""Kernel fuzz, the CI slice (issue 14 item 4); the big run is ``make soak``.

The rules and the bounds are in ``test/kernel_fuzz.py``. Here: every range tightened by what
the fuzz found refuses the value that broke the kernel with one line, the new bounds and the
textbook idealisations run clean over random inputs, and an axle never carries more than
the weight.
"""

import dataclasses
import math
import os
import sys

from hypothesis import given, settings
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import kernel_fuzz as KF  # noqa: E402
from vehicle_longdyn.api import load_config  # noqa: E402
from vehicle_longdyn.physics import params as P  # noqa: E402
from vehicle_longdyn.physics.model import Simulator  # noqa: E402

# (group, field, tightened lower bound): a subnormal at the old open "> 0" bound broke the step
TIGHTENED = [('vehicle', 'mass', 1.0), ('road', 'friction_scale', 0.01),
             ('motor', 'max_power', 1.0), ('driveline', 'efficiency_gearbox', 0.01),
             ('driveline', 'efficiency_final_drive', 0.01),
             ('driveline', 'efficiency_other', 0.01),
             ('driveline', 'efficiency_reverse', 0.01), ('tyre', 'mf_c', 0.1)]


def _with(base, group, name, value):
    grp = getattr(base, group)
    name = type(grp).field_name(f'{group}.{name}')          # vehicle.mass -> mass_kg
    if isinstance(getattr(grp, name), tuple):
        value = (value,) * len(getattr(grp, name))
    return dataclasses.replace(base, **{group: dataclasses.replace(grp, **{name: value})})


@pytest.mark.parametrize('group,name,lo', TIGHTENED)
def test_a_subnormal_at_a_tightened_bound_is_refused_in_one_line(group, name, lo):
    base = load_config('ev' if group == 'motor' else 'sedan')
    with pytest.raises(P.ParameterError) as info:
        _with(base, group, name, KF.TINY)
    msg = str(info.value)
    assert '\n' not in msg and msg.startswith(f'{group}.{name} = ')
    assert f'allowed >= {lo:g}' in msg


def _fuzz_inputs(config, rate, n_steps=1500, examples=4):
    @settings(max_examples=examples, derandomize=True, **KF.FUZZ_SETTINGS)
    @given(KF.cycles(config.n_gears, rate, n_steps))
    def run(cycle):
        KF.check_run(config, cycle, rate)
    run()


RUN_AT_BOUND = [t for t in TIGHTENED if t[:2] != ('motor', 'max_power')]


@pytest.mark.parametrize('group,name,lo', RUN_AT_BOUND)
def test_the_tightened_bounds_run_clean(group, name, lo):
    _fuzz_inputs(_with(load_config('sedan'), group, name, lo), 1000.0)


def test_the_textbook_idealisations_run_clean():
    """Zero inertias, unit efficiencies, idle 0 and a rigid tyre: the textbook's vehicle (no
    fuel map: the sedan's BSFC map starts at 800 rpm and must cover idle..max)."""
    c = load_config('sedan')
    c = dataclasses.replace(
        c,
        engine=dataclasses.replace(c.engine, inertia_kg_m2=0.0, idle_rpm=0.0, fuel_model='none'),
        gearbox=dataclasses.replace(c.gearbox, output_inertia_kg_m2=0.0),
        wheels=P.Wheels(front_axle_inertia_kg_m2=0.0, rear_axle_inertia_kg_m2=0.0),
        driveline=dataclasses.replace(
            c.driveline, efficiency_gearbox=(1.0,), efficiency_final_drive=1.0,
            efficiency_other=1.0, efficiency_reverse=1.0),
        tyre=dataclasses.replace(c.tyre, model='rigid'))
    for rate in (100.0, 1000.0):
        _fuzz_inputs(c, rate)


def test_an_axle_never_carries_more_than_the_weight():
    """A tall car on a tiny wheelbase (h / L ~ 1e132): the rear takes the weight, no more."""
    c = load_config('sedan')
    c = dataclasses.replace(c, vehicle=dataclasses.replace(c.vehicle, wheelbase_m=1e-132,
                                                           cg_height_m=3.7))
    sim = Simulator(c, 1000.0)
    weight = c.vehicle.mass_kg * c.environment.gravity_m_per_s2
    for _ in range(200):
        sim.advance(5, 1.0, 0.0, 1, 0.0)
        s = sim.state
        assert 0.0 <= s.front_normal_load_n <= weight and 0.0 <= s.rear_normal_load_n <= weight
        assert s.front_normal_load_n + s.rear_normal_load_n == pytest.approx(weight, rel=1e-12)
        assert math.isfinite(s.speed_m_per_s) and math.isfinite(s.tractive_force_n)
    assert s.speed_m_per_s > 0.0 and s.front_normal_load_n == 0.0     # the front axle lifted


def test_a_subnormal_wheelbase_on_a_grade_keeps_the_loads_finite():
    """h / L = 0.55 / 5e-324 overflows: the grade's transfer is at most the weight (the kernel
    fuzz: NaN loads, every output NaN): the loads stay finite, within 0 and the weight."""
    c = load_config('sedan')
    c = dataclasses.replace(c, vehicle=dataclasses.replace(c.vehicle, wheelbase_m=KF.TINY))
    sim = Simulator(c, 1000.0)
    weight = c.vehicle.mass_kg * c.environment.gravity_m_per_s2
    sim.advance(50, 0.3, 0.0, 1, 0.1)
    s = sim.state
    assert math.isfinite(s.speed_m_per_s)
    for fz in (s.front_normal_load_n, s.rear_normal_load_n):
        assert 0.0 <= fz <= weight
    assert s.front_normal_load_n + s.rear_normal_load_n == pytest.approx(
        weight / math.sqrt(1.01), rel=1e-12)                          # m g cos(theta)


@settings(max_examples=5, derandomize=True, **KF.FUZZ_SETTINGS)
@given(KF.configs())
def test_a_failure_report_describes_any_drawn_config(raw):
    """The soak's one-line summary of a failing config names fields that exist."""
    line = KF.describe(raw)
    assert '\n' not in line and line.startswith('type=') and 'vehicle.mass_kg=' in line


# (flat parameters, the start of the one-line refusal): what the fuzz of the road-load
# coefficients, battery and motor map groups broke (subnormal capacity or OCV: SOC and current
# inf; an efficiency of 5e-324: loss inf; F0 of 17 m g: the car reversed within a step)
REFUSED = [
    ('ev', {'battery.capacity_kwh': KF.TINY}, 'battery.capacity_kwh = 5e-324 is invalid'),
    ('ev', {'battery.ocv_v': [KF.TINY, 400.0]}, 'battery.ocv_v = 5e-324 is invalid: allowed >= 1'),
    ('sedan', {'road_load.mode': 'coefficients', 'road_load.f0_n': 1e5},
     'road_load.f0_n = 100000.0 is invalid: allowed <= 0.5 m g = 6867 N'),
    ('sedan', {'road_load.mode': 'coefficients', 'road_load.f0_n': 150.0,
               'road_load.f1_n_per_m_per_s': -20.0, 'road_load.f2_n_per_m2_per_s2': 0.4},
     'road_load.f1_n_per_m_per_s = -20.0 is invalid: allowed >= -2 sqrt(F0 F2) = -15.4919'),
]


@pytest.mark.parametrize('name,flat,start', REFUSED)
def test_what_the_new_groups_broke_is_refused_in_one_line(name, flat, start):
    from vehicle_longdyn.io.config import config_from_flat, ConfigError
    with pytest.raises(ConfigError) as info:
        config_from_flat(flat, load_config(name))
    assert '\n' not in str(info.value) and str(info.value).startswith(start), str(info.value)


def test_a_motor_map_efficiency_of_a_subnormal_is_refused():
    from vehicle_longdyn.physics import maps
    with pytest.raises(P.ParameterError) as info:
        maps.check_efficiency_map((0.0, 12000.0), (-250.0, 250.0), (0.9, KF.TINY, 0.9, 0.9),
                                  250.0, 12000.0, True)
    assert str(info.value).startswith('motor.efficiency = 4.94066e-324 at [0][1] is out of '
                                      'range: allowed >= 0.01')


def test_a_fitted_negative_f1_that_keeps_the_road_load_positive_runs():
    """F0 150 N, F1 -15 N/(m/s), F2 0.4 N/(m/s)^2 (F1 >= -2 sqrt(F0 F2) = -15.49): loads and
    runs clean over random inputs."""
    from vehicle_longdyn.io.config import config_from_flat
    c = config_from_flat({'road_load.mode': 'coefficients', 'road_load.f0_n': 150.0,
                          'road_load.f1_n_per_m_per_s': -15.0,
                          'road_load.f2_n_per_m2_per_s2': 0.4}, load_config('sedan'))
    _fuzz_inputs(c, 1000.0, n_steps=1000, examples=3)


def test_ci_slice_of_random_configs_runs_clean():
    """The CI slice of the soak: 40 drawn configs (every group, the bsfc, motor-efficiency and
    OCV maps, road-load coefficients) x 400 steps, derandomised; figures printed."""
    tally = KF.soak(40, 400)
    print(f'kernel fuzz slice: {tally.drawn} drawn, {tally.refused} refused at load, '
          f'{tally.run} ran clean, {tally.steps} steps, failures {tally.failures}')
    assert not tally.failures, tally.examples
    assert tally.run >= 10


# ---- dry friction at a zero crossing (the soak's fuzz: "speed above the power bound") --------
def _crossing_car(tyre, f0, gravity=30.0, v0=0.1):
    """The sedan in neutral at ``v0`` forward, no pedals: only gravity, the road load and the
    tyres act (30 m/s^2 so that one 10 ms step turns it round faster than the stop's 0.05 m/s
    band: the fuzz found it at any gravity with a slower physics step or a bigger push)."""
    c = load_config('sedan')
    return dataclasses.replace(
        c, rolling_resistance=dataclasses.replace(c.rolling_resistance, f0=f0, f1_s_per_m=0.0),
        environment=dataclasses.replace(c.environment, gravity_m_per_s2=gravity),
        tyre=dataclasses.replace(c.tyre, model=tyre),
        initial=dataclasses.replace(c.initial, speed_m_per_s=v0, gear=0))


def _rolled_back_m_per_s(c, grade, coulomb_n, dt=0.01):
    """By hand: the speed after one step of a car at v0 up a grade under a dry friction of
    ``coulomb_n`` (against the motion: against v0 up to the stop, then against rolling back;
    or holding it). m_eq = m + (J_front + J_rear + J_output i_f^2) / r^2 in neutral."""
    m, r = c.vehicle.mass_kg, c.vehicle.wheel_radius_m
    m_eq = m + (c.wheels.front_axle_inertia_kg_m2 + c.wheels.rear_axle_inertia_kg_m2
                + c.gearbox.output_inertia_kg_m2 * c.gearbox.final_drive ** 2) / r ** 2
    f_grade = m * c.environment.gravity_m_per_s2 * grade / math.sqrt(1.0 + grade * grade)
    if f_grade <= coulomb_n:
        return 0.0
    t_stop = c.initial.speed_m_per_s * m_eq / (f_grade + coulomb_n)
    return -(f_grade - coulomb_n) / m_eq * (dt - t_stop)


@pytest.mark.parametrize('tyre', ['rigid', 'magic_formula', 'brush'])
def test_rolling_resistance_turns_with_the_car_at_a_crossing(tyre):
    """Up a 100 % grade with f0 0.5: the static rolling resistance A = f0 m g cos(theta) acts
    against v0 up to the stop and against the roll-back after it (it pushed the car back with
    the sign of v0 for the whole step: -0.209 m/s instead of -0.0696 m/s)."""
    c = _crossing_car(tyre, 0.5)
    a = 0.5 * c.vehicle.mass_kg * 30.0 / math.sqrt(2.0)
    want = _rolled_back_m_per_s(c, 1.0, a)
    assert want < -0.05                          # beyond the stop band: the case at issue
    sim = Simulator(c, 100.0)
    sim.advance(1, 0.0, 0.0, 0, 1.0)
    rel = 1e-6 if tyre == 'rigid' else 1e-3      # slip tyres: wheels a little off r w = v
    assert sim.state.speed_m_per_s == pytest.approx(want, rel=rel)


@pytest.mark.parametrize('tyre', ['rigid', 'magic_formula', 'brush'])
def test_rolling_resistance_that_can_hold_the_car_stops_it_at_the_crossing(tyre):
    """Up a 30 % grade with f0 0.5 the static rolling resistance (0.48 m g) holds against
    gravity (0.29 m g): the car stops and stays (it was turned round at -0.123 m/s)."""
    c = _crossing_car(tyre, 0.5)
    assert _rolled_back_m_per_s(c, 0.3, 0.5 * c.vehicle.mass_kg * 30.0 / math.sqrt(1.09)) == 0.0
    sim = Simulator(c, 100.0)
    for _ in range(20):
        sim.advance(1, 0.0, 0.0, 0, 0.3)
        assert sim.state.speed_m_per_s == 0.0


def test_the_brakes_turn_with_the_car_at_a_crossing():
    """Rigid tyre, f0 0: half brake pedal (3500 N m at the wheels) is too weak to hold the car
    on a 100 % grade at 30 m/s^2: it acts against v0 to the stop, then against the roll-back
    (it pushed the car back for the whole step)."""
    c = _crossing_car('rigid', 0.0)
    brake_n = 0.5 * c.brakes.max_torque_nm / c.vehicle.wheel_radius_m
    want = _rolled_back_m_per_s(c, 1.0, brake_n)
    assert want < -0.05
    sim = Simulator(c, 100.0)
    sim.advance(1, 0.0, 0.5, 0, 1.0)
    assert sim.state.speed_m_per_s == pytest.approx(want, rel=1e-6)


def test_a_crossing_without_dry_friction_keeps_the_force_finite():
    """The textbook car (no rotating inertia, no drag, unit efficiencies) in neutral, f0 0 and
    f1 0.01 (a purely viscous rolling resistance), no brake, turned round by a 100 % grade at
    30 m/s^2: no dry friction acts at the crossing, so the tyres carry no force (nothing drives
    or brakes a wheel without inertia) and the step is the free one. The turn-round's share of
    the brake force divided 0 by 0 and the tractive force came out NaN."""
    c = load_config('textbook_cpp')
    c = dataclasses.replace(
        c, rolling_resistance=dataclasses.replace(c.rolling_resistance, f0=0.0, f1_s_per_m=0.01),
        environment=dataclasses.replace(c.environment, gravity_m_per_s2=30.0),
        initial=dataclasses.replace(c.initial, speed_m_per_s=0.1, gear=0))
    sim = Simulator(c, 100.0)
    sim.advance(1, 0.0, 0.0, 0, 1.0)
    assert sim.state.speed_m_per_s < -0.05           # turned round beyond the stop band
    # by hand: gravity alone, 0.1 - 30 sin(45 deg) 0.01, give or take the viscous part
    # (f1 g |v| dt <= 0.01 30 0.12 0.01 = 3.6e-4 m/s)
    assert abs(sim.state.speed_m_per_s - (0.1 - 30.0 / math.sqrt(2.0) * 0.01)) <= 3.6e-4
    assert sim.state.tractive_force_n == pytest.approx(0.0, abs=1e-9)


# ---- a negative source torque at zero wheel speed (the soak's fuzz: "speed above the power
# bound": an engaged engine at 0 rpm drove a 10.9 kg car to -107,409 m/s in one step) -------
def _dead_engine_car(tyre, torque_nm):
    """The sedan engaged in first at rest, its engine at 0 rpm (idle and launch 0) with a
    full-load curve of ``torque_nm`` everywhere (a negative one: an engine that only brakes),
    no rolling resistance, no brake."""
    c = load_config('sedan')
    return dataclasses.replace(
        c, engine=dataclasses.replace(c.engine, idle_rpm=0.0, launch_rpm=0.0, fuel_model='none',
                                      part_throttle='linear', wot_torque_poly=(),
                                      wot_speeds_rpm=(0.0, 6000.0),
                                      wot_torques_nm=(torque_nm, torque_nm)),
        rolling_resistance=dataclasses.replace(c.rolling_resistance, f0=0.0),
        tyre=dataclasses.replace(c.tyre, model=tyre),
        initial=dataclasses.replace(c.initial, speed_m_per_s=0.0, gear=1))


def _first_gear_m_eq(c):
    """m_eq = m + (J_front + J_rear + J_output i_f^2 + J_engine n^2) / r^2, n = i_1 i_f."""
    n = c.gearbox.ratios[0] * c.gearbox.final_drive
    return c.vehicle.mass_kg + (c.wheels.front_axle_inertia_kg_m2
                                + c.wheels.rear_axle_inertia_kg_m2
                                + c.gearbox.output_inertia_kg_m2 * c.gearbox.final_drive ** 2
                                + c.engine.inertia_kg_m2 * n * n) / c.vehicle.wheel_radius_m ** 2


@pytest.mark.parametrize('tyre', ['rigid', 'magic_formula', 'brush'])
@pytest.mark.parametrize('grade', [0.0, -0.01, 0.05])
def test_a_braking_engine_at_rest_holds_the_car(tyre, grade):
    """Full throttle on an engine whose torque is -100 N m at 0 rpm: reverse flow through first
    gear gives n T / eta' = 14.145 x 100 / 0.88 = 1607 N m at the wheels, 5185 N at the road,
    against at most 1400 x 9.81 x 0.05 = 687 N of gravity: the car stays at rest, the engine
    holding it with no more than its 100 N m (it drove backward at -0.029 m/s after one 10 ms
    step, on the flat)."""
    c = _dead_engine_car(tyre, -100.0)
    sim = Simulator(c, 100.0)
    for _ in range(50):
        sim.advance(1, 1.0, 0.0, 1, grade)
        s = sim.state
        # slip tyres: the body creeps on the locked driven wheels' slip, as on a friction brake
        creep = 0.0 if tyre == 'rigid' else 0.05
        assert abs(s.speed_m_per_s) <= creep
        assert abs(s.engine_torque_nm) <= 100.0 * (1.0 + 1e-12)   # within its capacity
        assert s.speed_m_per_s * grade <= 0.0          # never against gravity's pull
        assert s.front_wheel_speed_rad_per_s == 0.0 or c.vehicle.driven_axle != 'front'
    if tyre == 'rigid':
        assert s.speed_m_per_s == 0.0 and s.distance_m == 0.0


def test_a_braking_engine_too_weak_to_hold_opposes_the_roll_back():
    """Rigid tyre, -10 N m at 0 rpm (n T / eta' / r = 518.5 N at the road) up a 30 % grade:
    gravity m g sin(theta) = 1400 x 9.81 x 0.3 / sqrt(1.09) = 3946 N rolls the car back, and
    the engine's torque acts against that motion as dry friction: by hand
    v1 = -dt (m g sin(theta) - 518.5 N) / m_eq after one 10 ms step (it pushed the car back:
    -dt (3946 + 518.5) / m_eq)."""
    c = _dead_engine_car('rigid', -10.0)
    n = c.gearbox.ratios[0] * c.gearbox.final_drive
    r = c.vehicle.wheel_radius_m
    cap_n = n * 10.0 / c.driveline.efficiency_reverse / r
    pull_n = c.vehicle.mass_kg * 9.81 * 0.3 / math.sqrt(1.09)
    assert cap_n == pytest.approx(518.5, abs=0.1) and pull_n == pytest.approx(3946.4, abs=0.1)
    sim = Simulator(c, 100.0)
    sim.advance(1, 1.0, 0.0, 1, 0.3)
    assert sim.state.speed_m_per_s == pytest.approx(-0.01 * (pull_n - cap_n) / _first_gear_m_eq(c),
                                                    rel=1e-9)
    assert sim.state.engine_torque_nm == pytest.approx(10.0, rel=1e-9)   # against the roll-back


# ---- the static rolling resistance of a step from rest (the soak's fuzz: a 1e6 kg car in a
# 100 m/s tail wind started at 1.7 m/s^2 instead of 1.6: sgn(0) = 0 gave no F0) ---------------
def _wind_car(tyre, wind_m_per_s):
    """The sedan at rest in neutral, no brake, f0 0.015, f1 0, air 1.2 kg/m^3 and a tail
    wind: it is pushed by c w^2 = 1/2 rho Cd A w^2 against the static rolling resistance
    A = f0 m g."""
    c = load_config('sedan')
    return dataclasses.replace(
        c, rolling_resistance=dataclasses.replace(c.rolling_resistance, f0=0.015, f1_s_per_m=0.0),
        environment=dataclasses.replace(c.environment, air_density_kg_per_m3=1.2,
                                        wind_speed_m_per_s=wind_m_per_s),
        tyre=dataclasses.replace(c.tyre, model=tyre),
        initial=dataclasses.replace(c.initial, speed_m_per_s=0.0, gear=0))


@pytest.mark.parametrize('tyre', ['rigid', 'magic_formula', 'brush'])
def test_a_car_pushed_off_from_rest_meets_its_rolling_resistance(tyre):
    """A 30 m/s tail wind pushes c w^2 = 0.5 x 1.2 x 0.3 x 2.2 x 900 = 356.4 N, beyond
    A = 0.015 x 1400 x 9.81 = 206.0 N: by hand v1 = dt (c w^2 - A) / m_eq after one 10 ms step
    (without the rolling resistance in that first step: dt c w^2 / m_eq, 2.4x as fast), and
    the rolling loss A v1 / 2 dt booked."""
    c = _wind_car(tyre, 30.0)
    push, a = 0.5 * 1.2 * 0.3 * 2.2 * 900.0, 0.015 * 1400.0 * 9.81
    assert push == pytest.approx(356.4) and a == pytest.approx(206.0, abs=0.1)
    r = c.vehicle.wheel_radius_m
    m_eq = c.vehicle.mass_kg + (c.wheels.front_axle_inertia_kg_m2
                                + c.wheels.rear_axle_inertia_kg_m2
                                + c.gearbox.output_inertia_kg_m2 * c.gearbox.final_drive ** 2
                                ) / r ** 2
    sim = Simulator(c, 100.0)
    sim.advance(1, 0.0, 0.0, 0, 0.0)
    rel = 1e-9 if tyre == 'rigid' else 1e-3      # slip tyres: wheels a little off r w = v
    assert sim.state.speed_m_per_s == pytest.approx(0.01 * (push - a) / m_eq, rel=rel)
    if tyre == 'rigid':     # the loss booked: A at the step's mid-point speed, A v1 / 2 dt
        v1 = sim.state.speed_m_per_s
        assert sim.energy()['rolling'] == pytest.approx(a * 0.5 * v1 * 0.01, rel=1e-9)


@pytest.mark.parametrize('tyre', ['rigid', 'magic_formula', 'brush'])
def test_a_push_within_the_rolling_resistance_does_not_start_the_car(tyre):
    """The EV at rest in gear, throttle 0.009: 0.98 x 0.98 x 9 x 310 x 0.009 / 0.334 =
    72.2 N at the road, half the static rolling resistance f0 m g = 0.008 x 1850 x 9.81 =
    145.2 N. The car stays at rest (the hold test refuses any drive torque above the brakes,
    and the step from rest then took no rolling resistance: it crept off at 72 N)."""
    c = load_config('ev')
    c = dataclasses.replace(c, tyre=dataclasses.replace(c.tyre, model=tyre))
    drive = 0.98 * 0.98 * 9.0 * 310.0 * 0.009 / 0.334
    assert drive == pytest.approx(72.2, abs=0.1) and drive < 0.5 * 145.3
    sim = Simulator(c, 1000.0)
    for _ in range(100):
        sim.advance(10, 0.009, 0.0, 1, 0.0)
        if tyre == 'rigid':
            assert sim.state.speed_m_per_s == 0.0
        else:                  # the body held; the driven wheels creep on the tyre's slip
            assert abs(sim.state.speed_m_per_s) <= 1e-12
    if tyre == 'rigid':
        assert sim.state.distance_m == 0.0


# ---- the motor's power limit over a step (the soak's fuzz: a 100 W, 1e5 N m motor of
# 100 kg m^2 spun to 10 rad/s in neutral in one 10 ms step, 5,000 J from 100 W) ---------------
def _free_motor_ev(max_torque_nm, max_power_w, inertia_kg_m2):
    c = load_config('ev')
    return dataclasses.replace(c, motor=dataclasses.replace(
        c.motor, max_torque_nm=max_torque_nm, max_power_w=max_power_w,
        inertia_kg_m2=inertia_kg_m2))


@pytest.mark.parametrize('throttle', [1.0, 0.5])
def test_a_free_motor_spins_up_on_its_power_limit(throttle):
    """In neutral the rotor alone takes the motor's torque: J w' = th min(T_max, P / w). By
    hand, from rest: th T_max up to the base speed w_b = P / T_max = 1e-3 rad/s, reached at
    t_b = J w_b / (th T_max), then constant power, w(t)^2 = w_b^2 + 2 th P (t - t_b) / J: after
    one 10 ms step 0.1414 rad/s at full throttle (it was 10 rad/s), and on that curve after
    every step; the energy the source gave is the rotor's 1/2 J w^2, within th P t."""
    c = _free_motor_ev(1e5, 100.0, 100.0)
    j, p_w, t_max = 100.0, 100.0 * throttle, 1e5 * throttle
    w_b = 100.0 / 1e5
    t_b = j * w_b / t_max
    sim = Simulator(c, 100.0)
    for k in range(1, 101):
        sim.advance(1, throttle, 0.0, 0, 0.0)
        t = 0.01 * k
        want = math.sqrt(w_b ** 2 + 2.0 * p_w * (t - t_b) / j)
        assert sim.state.engine_speed_rad_per_s == pytest.approx(want, rel=1e-12), k
        assert sim.energy()['source'] == pytest.approx(0.5 * j * want ** 2, rel=1e-12)
        assert sim.energy()['source'] <= p_w * t
    if throttle == 1.0:
        assert want == pytest.approx(math.sqrt(2.0), rel=1e-5)     # 1 s of 100 W into 100 kg m^2


def test_a_free_motor_below_its_base_speed_keeps_its_torque():
    """The EV's motor (310 N m, 150 kW: base speed 483.9 rad/s) on a 0.06 kg m^2 rotor: the
    constant torque for 0.0937 s, w = T t / J (51.67 rad/s a step), then the power curve
    w^2 = w_b^2 + 2 P (t - t_b) / J: the step that crosses the base speed splits there."""
    c = _free_motor_ev(310.0, 150000.0, 0.06)
    w_b = 150000.0 / 310.0
    t_b = 0.06 * w_b / 310.0
    sim = Simulator(c, 100.0)
    for k in range(1, 16):
        sim.advance(1, 1.0, 0.0, 0, 0.0)
        t = 0.01 * k
        want = 310.0 * t / 0.06 if t <= t_b else math.sqrt(w_b ** 2 + 2.0 * 150000.0 * (t - t_b)
                                                           / 0.06)
        assert sim.state.engine_speed_rad_per_s == pytest.approx(want, rel=1e-12), k
    assert want > w_b      # the last steps ran on the power curve


# ---- the Magic Formula at a vanishing tyre load (the soak's fuzz: NaN in every state) --------
def test_the_magic_formula_at_a_vanishing_load_stays_finite():
    """A tyre with D = a2 Fz (a2 6e-206) and BCD = a3 Fz^2 (a3 1e3) under 7.9e-25 N (gravity
    1e-30 m/s^2): B = BCD / (C D) = 1.3e181, so (B X)^2 overflowed and the slope came out
    inf / inf = NaN. By hand, the limit B -> inf: F = D sin(C pi / 2) sgn(S) at any slip, the
    slope 100 BCD at S = 0 and 0 (to below 1e-300) elsewhere."""
    from vehicle_longdyn.io.config import config_from_flat
    from vehicle_longdyn.physics import tyres
    from vehicle_longdyn.physics.model import pack
    c = config_from_flat({'tyre.mf_a1': 0.0, 'tyre.mf_a2': 6.051440589684095e-206,
                          'tyre.mf_a3': 1e3, 'tyre.mf_a4': 0.0, 'tyre.mf_a5': 0.0,
                          'tyre.mf_a6': 0.0, 'tyre.mf_a7': 0.0, 'tyre.mf_a8': 0.0,
                          'tyre.mf_c': 1.0}, load_config('sedan'))
    p, _ = pack(c)
    fz = 7.933643955295076e-25
    fzk = fz / 1000.0
    d, bcd = 6.051440589684095e-206 * fzk, 1e3 * fzk * fzk
    assert bcd / d > 1e180
    for slip in (-1.0, -0.2, -1e-9, 1e-9, 0.05, 1.0):
        f, k = tyres.tyre_force_slope(p, slip, fz)
        assert f == pytest.approx(math.copysign(d, slip), rel=1e-12)      # sin(pi / 2) = 1
        assert 0.0 <= k <= 1e-300
    f, k = tyres.tyre_force_slope(p, 0.0, fz)
    assert f == 0.0 and k == pytest.approx(100.0 * bcd, rel=1e-12)


def test_an_engaged_motor_drives_on_its_power_limit_from_rest():
    """The EV on rigid tyres with a lossless 1 kW, 1e5 N m motor (base speed 0.01 rad/s), no
    road load, full throttle from rest: every step gets eta P dt into the car, so by hand
    v(t) = sqrt(2 eta P t / m_eq), eta = 0.98 x 0.98, m_eq = m + (J_f + J_r + J_out i_f^2 +
    J_motor n^2) / r^2, from the first step on (it gave the motor's full torque for the first
    step: 13.3 m/s after 10 ms instead of 0.099 m/s)."""
    c = load_config('ev')
    c = dataclasses.replace(
        c, motor=dataclasses.replace(c.motor, max_torque_nm=1e5, max_power_w=1000.0,
                                     loss_kc_w_per_nm2=0.0, loss_ki_w_per_rad_per_s=0.0,
                                     loss_kw_w_per_rad2_per_s2=0.0, loss_c_w=0.0),
        rolling_resistance=dataclasses.replace(c.rolling_resistance, f0=0.0, f1_s_per_m=0.0),
        vehicle=dataclasses.replace(c.vehicle, drag_coefficient=0.0),
        tyre=dataclasses.replace(c.tyre, model='rigid'))
    n, r = 9.0, c.vehicle.wheel_radius_m
    m_eq = c.vehicle.mass_kg + (c.wheels.front_axle_inertia_kg_m2
                                + c.wheels.rear_axle_inertia_kg_m2
                                + c.gearbox.output_inertia_kg_m2 * 9.0 ** 2
                                + c.motor.inertia_kg_m2 * n * n) / r ** 2
    eta = 0.98 * 0.98
    sim = Simulator(c, 100.0)
    for k in range(1, 201):
        sim.advance(1, 1.0, 0.0, 1, 0.0)
        want = math.sqrt(2.0 * eta * 1000.0 * 0.01 * k / m_eq)
        assert sim.state.speed_m_per_s == pytest.approx(want, rel=1e-9), k
        assert sim.energy()['source'] <= 1000.0 * 0.01 * k * (1.0 + 1e-12)
    assert sim.state.speed_m_per_s == pytest.approx(1.4051, abs=1e-4)    # after 2 s
