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
