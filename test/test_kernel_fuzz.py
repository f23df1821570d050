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
