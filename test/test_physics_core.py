"""The physics core against closed forms, published checks and the numerics requirements.

Tolerances are named and normalised (relative to the quantity's scale); each one says why it
is what it is. Every numerics requirement of docs/model.md#numerics runs at 1 ms and 10 ms.
"""

import ast
import dataclasses
import math
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vehicle_longdyn.io.config import ConfigError, config_from_flat, load_config
from vehicle_longdyn.physics import kernel as K
from vehicle_longdyn.physics.model import (Simulator, constant_inputs, road_load_n, simulate,
                                           source_torque_nm, tyre_force_n, wot_torque_nm)
from vehicle_longdyn.interfaces import RPM_TO_RAD_PER_S
from vehicle_longdyn.physics.params import Environment, ParameterError
from vehicle_longdyn.physics.records import PedalCycle

ROOT = pathlib.Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config'
STEP_RATES_HZ = (1000.0, 100.0)   # docs/model.md#numerics: 1 ms and 10 ms
SLIP_TYRES = ('magic_formula', 'brush')   # every slip tyre model passes the same numerics


def rel_err(actual, expected):
    return abs(actual - expected) / max(abs(expected), 1e-12)


def cfg(name, **overrides):
    """A shipped config with dotted-name overrides (validated like a file)."""
    base = load_config(str(CONFIG / f'{name}.yaml'))
    if not overrides:
        return base
    return config_from_flat({k.replace('__', '.'): v for k, v in overrides.items()}, base)


# ---- layering --------------------------------------------------------------------------
FORBIDDEN = ('rclpy', 'rosbags', 'matplotlib', 'mcap', 'std_msgs', 'yaml')


@pytest.mark.parametrize('package', ['physics', 'analysis', 'driver', 'coastdown'])
def test_pure_layers_import_no_ros_io_or_plotting(package):
    folder = ROOT / 'vehicle_longdyn' / package
    if not folder.is_dir():
        pytest.fail(f'{folder} is missing')
    for path in folder.rglob('*.py'):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for name in names:
                assert name.split('.')[0] not in FORBIDDEN, f'{path} imports {name}'
                assert not name.startswith(('vehicle_longdyn.io', 'vehicle_longdyn.nodes',
                                            'vehicle_longdyn.cli')), f'{path} imports {name}'


def test_physics_import_loads_no_rclpy_at_run_time():
    code = ('import sys, vehicle_longdyn.physics.model, vehicle_longdyn.analysis; '
            'bad = [m for m in sys.modules if m.split(".")[0] in '
            '("rclpy", "rosbags", "matplotlib", "mcap")]; print(bad); sys.exit(bool(bad))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr


# ---- config ----------------------------------------------------------------------------
def test_shipped_configs_load_and_textbook_idealisations_are_valid():
    for path in sorted(CONFIG.glob('*.yaml')):
        load_config(str(path))
    ctp = cfg('textbook_ctp')
    assert ctp.engine.idle_rpm == 0.0 and ctp.engine.launch_rpm == 0.0
    assert ctp.engine.inertia_kg_m2 == 0.0 and ctp.gear_efficiency(1) == 1.0
    assert ctp.gearbox.shift_time_s == (0.0,)


@pytest.mark.parametrize('name, value, fragment', [
    ('vehicle.mass', -5.0, 'vehicle.mass = -5.0 is invalid: allowed >= 1'),
    ('road.friction_scale', 3.0, 'road.friction_scale = 3.0 is invalid: allowed >= 0.01 and <= 2'),
    ('vehicle.driven_axle', 'middle', 'one of front | rear | all'),
    ('engine.launch_rpm', 100.0, 'engine.launch_rpm = 100.0'),
    ('gearbox.shift_time', [0.1, 0.2], 'one value or 4 values'),
    ('vehicle.mas', 1.0, "unknown parameter 'vehicle.mas'"),
    ('vehicle.mass', 'heavy', 'expected a number'),
])
def test_bad_parameter_is_one_line_naming_it(name, value, fragment):
    with pytest.raises((ConfigError, ParameterError)) as info:
        config_from_flat({name: value}, cfg('sedan'))
    message = str(info.value)
    assert fragment in message
    assert '\n' not in message


def test_air_density_from_pressure_and_temperature():
    env = Environment()
    assert rel_err(env.rho_kg_per_m3, 1.225) < 1e-3   # (3.30) at 101325 Pa, 288.15 K


# ---- resistive forces (docs/model.md#resistive-forces) -------------------------------------
def test_head_wind_adds_to_air_speed():
    # head wind 30 km/h at 100 km/h -> v_A = 130 km/h (3.31)
    base = cfg('sedan', rolling_resistance__f0=0.0, rolling_resistance__f1=0.0)
    windy = config_from_flat({'environment.wind_speed': 30 / 3.6,
                              'environment.wind_direction_deg': 180.0}, base)
    c = base.aero_coefficient
    assert rel_err(road_load_n(windy, 100 / 3.6), c * (130 / 3.6) ** 2) < 1e-12
    tail = config_from_flat({'environment.wind_speed': 30 / 3.6}, base)
    assert rel_err(road_load_n(tail, 100 / 3.6), c * (70 / 3.6) ** 2) < 1e-12


def test_rolling_resistance_and_grade():
    c = cfg('sedan', vehicle__drag_coefficient=0.0)
    m, g = c.vehicle.mass_kg, c.environment.gravity_m_per_s2
    f0, f1 = c.rolling_resistance.f0, c.rolling_resistance.f1_s_per_m
    th = math.atan(0.1)
    expected = (f0 + f1 * 20.0) * m * g * math.cos(th) + m * g * math.sin(th)   # (3.34-3.37)
    assert rel_err(road_load_n(c, 20.0, 0.1), expected) < 1e-12
    assert road_load_n(c, 0.0) == 0.0          # no rolling resistance pushing a parked car


@pytest.mark.parametrize('grade', [0.0, -0.0, 1e-300, -0.05, 0.3, 2e150])
def test_grade_cos_sin_is_the_algebraic_form_to_the_bit(grade):
    """(cos, sin) of atan(grade) as 1 / sqrt(1 + g^2), g / sqrt(1 + g^2), numpy's figures
    (beyond 1e150, where g^2 overflows, 1 / |g| and the sign); a flat road (its own branch,
    issue 13) has exactly (1, grade), the sign of a zero kept."""
    from vehicle_longdyn.physics.road_load import grade_cos_sin
    g = np.float64(grade)
    if abs(grade) > 1e150:
        expected = (1.0 / abs(g), math.copysign(1.0, grade))
    else:
        q = 1.0 / np.sqrt(1.0 + g * g)
        expected = (q, g * q)
    got = grade_cos_sin(grade)
    assert np.float64(got[0]).tobytes() == np.float64(expected[0]).tobytes()
    assert np.float64(got[1]).tobytes() == np.float64(expected[1]).tobytes()
    assert abs(got[0] - math.cos(math.atan(grade))) <= 1e-15
    assert abs(got[1] - math.sin(math.atan(grade))) <= 1e-15 * max(1.0, abs(got[1]))


# ---- torque sources (docs/model.md#torque-sources) -----------------------------------------
def test_part_throttle_models_and_rev_limiter():
    sedan = cfg('sedan')
    lin = config_from_flat({'engine.part_throttle': 'linear'}, sedan)
    w = 3000 * RPM_TO_RAD_PER_S
    wot = wot_torque_nm(lin, w)
    assert rel_err(wot, 195.0) < 1e-9                      # table point, PCHIP exact there
    closed = -(sedan.engine.friction_k0_nm + sedan.engine.friction_k1_nm_s_per_rad * w)
    assert rel_err(source_torque_nm(lin, 0.0, w), closed) < 1e-9
    assert rel_err(source_torque_nm(lin, 0.4, w), 0.4 * wot + 0.6 * closed) < 1e-12
    # mt: T_mt = T_WOT [1 + exp(A - B th%)]^((C - rpm)/D), shifted so that closed throttle
    # is the motoring torque: T = T_mt(th) - (1 - th) (T_mt(0) - T_closed)
    e = sedan.engine
    expo = (e.mt_c_rpm - 3000.0) / e.mt_d_rpm
    mt50 = wot * (1 + math.exp(e.mt_a - e.mt_b_per_percent * 50.0)) ** expo
    mt0 = wot * (1 + math.exp(e.mt_a)) ** expo
    assert rel_err(source_torque_nm(sedan, 0.5, w), mt50 - 0.5 * (mt0 - closed)) < 1e-12
    assert rel_err(source_torque_nm(sedan, 0.0, w), closed) < 1e-12
    for rpm in (800.0, 1500.0, 4000.0):   # more pedal, more torque, at every speed
        torques = source_torque_nm(sedan, np.linspace(0, 1, 21), rpm * RPM_TO_RAD_PER_S)
        assert np.all(np.diff(torques) > 0.0)
    # no positive torque above max rpm, motoring remains
    above = sedan.engine.max_rpm * RPM_TO_RAD_PER_S * 1.001
    assert source_torque_nm(sedan, 1.0, above) < 0.0
    # PCHIP: no overshoot between table points
    speeds = np.linspace(1000, 6500, 500) * RPM_TO_RAD_PER_S
    assert np.max(wot_torque_nm(lin, speeds)) <= max(sedan.engine.wot_torques_nm) + 1e-9
    # with mt, full pedal is the formula at 100 % (within 1 % of WOT for the shipped values)
    assert 0.98 < wot_torque_nm(sedan, w) / wot <= 1.0


def test_map_part_throttle_is_bilinear():
    c = config_from_flat({'engine.part_throttle': 'map', 'engine.map_throttles': [0.0, 1.0],
                          'engine.map_speeds_rpm': [1000.0, 3000.0],
                          'engine.map_torques': [-20.0, -30.0, 150.0, 190.0]}, cfg('sedan'))
    w = 2000 * RPM_TO_RAD_PER_S
    assert rel_err(source_torque_nm(c, 0.5, w), 0.5 * (-25.0) + 0.5 * 170.0) < 1e-12


def test_motor_constant_torque_then_constant_power():
    ev = cfg('ev')
    base = ev.motor.max_power_w / ev.motor.max_torque_nm
    assert wot_torque_nm(ev, 0.0) == ev.motor.max_torque_nm           # torque at zero speed
    assert wot_torque_nm(ev, 0.5 * base) == ev.motor.max_torque_nm
    assert rel_err(wot_torque_nm(ev, 2 * base), ev.motor.max_power_w / (2 * base)) < 1e-12
    assert wot_torque_nm(ev, ev.motor.max_rpm * RPM_TO_RAD_PER_S) == 0.0


# ---- tyre (docs/model.md#tyre-and-wheel, Examples 3.3.1-3.3.3) -----------------------------
def test_magic_formula_published_checks():
    c = cfg('sedan')
    slips = np.linspace(0.0, 1.0, 100001)
    force = tyre_force_n(c, slips, 3531.6)
    i = int(np.argmax(force))
    assert abs(force[i] - 3774.4) < 1.0                 # peak 3774.4 N
    assert 0.09 <= slips[i] <= 0.12                      # near 10-11 % slip
    drop = 1.0 - force[-1] / force[i]
    assert 0.25 <= drop <= 0.35                          # ~30 % below the peak at 100 %
    mu = [tyre_force_n(c, slips, fz).max() / fz for fz in (2000.0, 4000.0, 6000.0)]
    assert mu[0] > mu[1] > mu[2] > 1.0                   # mu slightly above 1, falling with load
    assert rel_err(tyre_force_n(c, -0.1, 3531.6), -tyre_force_n(c, 0.1, 3531.6)) < 1e-12


# ---- closed forms reproduced by the simulator in textbook mode ---------------------------
def test_constant_power_matches_closed_form():
    from vehicle_longdyn.analysis import cpp_time_distance
    c = cfg('textbook_cpp')
    res = simulate(c, constant_inputs(15.0, throttle=1.0, gear=1), physics_rate_hz=1000.0,
                   output_rate_hz=1000.0)
    v_target = 100 / 3.6
    k = int(np.searchsorted(res.speed_m_per_s, v_target))
    frac = (v_target - res.speed_m_per_s[k - 1]) \
        / (res.speed_m_per_s[k] - res.speed_m_per_s[k - 1])
    t_sim = res.time_s[k - 1] + frac * (res.time_s[k] - res.time_s[k - 1])
    s_sim = res.distance_m[k - 1] + frac * (res.distance_m[k] - res.distance_m[k - 1])
    t_cf, s_cf = cpp_time_distance(v_target, mass=1000.0, power=60000.0,
                                   f0=c.road_load_f0_n, c=c.aero_coefficient)
    # the motor is torque-limited below 0.2 m/s (a few ms), and explicit resistances: 0.2 %
    assert rel_err(t_sim, t_cf) < 2e-3
    assert rel_err(s_sim, s_cf) < 2e-3


def test_constant_torque_gear_ends_match_closed_form():
    from vehicle_longdyn.analysis import ctp_gear_ends
    c = cfg('textbook_ctp')
    res = simulate(c, constant_inputs(60.0, throttle=1.0, gear=1), output_rate_hz=1000.0)
    ratios = [c.overall_ratio(g) for g in range(1, c.n_gears + 1)]
    ends = ctp_gear_ends(torque=150.0, ratios=ratios, wheel_radius=c.vehicle.wheel_radius_m,
                         mass=c.vehicle.mass_kg, f0=c.road_load_f0_n, c=c.aero_coefficient,
                         max_rpm=c.engine.max_rpm)
    for gear, end in enumerate(ends[:-1], start=1):
        t_end, v_end = end[0], end[1]
        k = int(np.flatnonzero(res.gear == gear)[-1])
        # the auto box upshifts at 0.999 max rpm (the limiter's fade band): 0.1 % early
        assert rel_err(res.speed_m_per_s[k], v_end) < 2e-3, gear
        assert rel_err(res.time_s[k], t_end) < 5e-3, gear


def test_fixed_throttle_matches_independent_ode_solution():
    c = cfg('sedan', tyre__model='rigid', initial__speed=12.0, initial__gear=3,
            vehicle__wheelbase=0.0)
    r, m = c.vehicle.wheel_radius_m, c.vehicle.mass_kg
    n, eta = c.overall_ratio(3), c.gear_efficiency(3)
    inertia = (c.wheels.front_axle_inertia_kg_m2 + c.wheels.rear_axle_inertia_kg_m2
               + c.gearbox.output_inertia_kg_m2 * c.gearbox.final_drive ** 2
               + c.engine.inertia_kg_m2 * n ** 2)
    m_eq = m + inertia / r ** 2                                    # (3.130-3.132)

    def rhs(_t, y):
        te = source_torque_nm(c, 0.6, n * y[0] / r)
        return [(eta * n * te / r - road_load_n(c, y[0])) / m_eq]

    ref = solve_ivp(rhs, (0.0, 20.0), [12.0], rtol=1e-10, atol=1e-10, dense_output=True)
    for rate in STEP_RATES_HZ:
        res = simulate(c, constant_inputs(20.0, throttle=0.6, gear=3), physics_rate_hz=rate,
                       output_rate_hz=10.0)
        err = np.max(np.abs(res.speed_m_per_s - ref.sol(res.time_s)[0])) \
            / np.max(res.speed_m_per_s)
        assert err < (2e-4 if rate == 1000.0 else 2e-3), (rate, err)   # first-order in dt


@pytest.mark.parametrize('tyre', ['rigid', 'magic_formula', 'brush'])
def test_neutral_coast_down_follows_tan_law(tyre):
    c = cfg('sedan', tyre__model=tyre, rolling_resistance__f1=0.0, initial__speed=30.0,
            vehicle__wheelbase=0.0)
    r, m = c.vehicle.wheel_radius_m, c.vehicle.mass_kg
    i_rot = (c.wheels.front_axle_inertia_kg_m2 + c.wheels.rear_axle_inertia_kg_m2
             + c.gearbox.output_inertia_kg_m2 * c.gearbox.final_drive ** 2)   # (3.172)
    m_eq = m + i_rot / r ** 2
    e, f = c.road_load_f0_n / m_eq, c.aero_coefficient / m_eq
    res = simulate(c, constant_inputs(60.0, gear=0), output_rate_hz=10.0)
    v_tan = np.sqrt(e / f) * np.tan(np.arctan(30.0 * np.sqrt(f / e)) - np.sqrt(e * f) * res.time_s)
    # tan law (3.158-3.167); with the slip tyre, rolling resistance acts at the ground and
    # the wheels slip a little: 0.3 % of the initial speed
    tol = 1e-3 if tyre == 'rigid' else 3e-3
    assert np.max(np.abs(res.speed_m_per_s - v_tan)) / 30.0 < tol


def test_driveline_efficiency_in_both_flow_directions():
    c = cfg('sedan', tyre__model='rigid', initial__speed=15.0, initial__gear=2,
            vehicle__wheelbase=0.0, engine__part_throttle='linear')
    r, m = c.vehicle.wheel_radius_m, c.vehicle.mass_kg
    n = c.overall_ratio(2)
    m_eq = m + (c.wheels.front_axle_inertia_kg_m2 + c.wheels.rear_axle_inertia_kg_m2
                + c.gearbox.output_inertia_kg_m2 * c.gearbox.final_drive ** 2
                + c.engine.inertia_kg_m2 * n ** 2) / r ** 2
    w_e = n * 15.0 / r
    for throttle in (1.0, 0.0):
        sim = Simulator(c, physics_rate_hz=1000.0)
        sim.advance(1, throttle, 0.0, 2, 0.0)
        te = source_torque_nm(c, throttle, w_e)
        tw = c.gear_efficiency(2) * n * te if te > 0 else n * te / c.driveline.efficiency_reverse
        expected = (tw / r - road_load_n(c, 15.0)) / m_eq           # (3.195-3.199)
        assert rel_err(sim.state.acceleration_m_per_s2, expected) < 1e-3, throttle


def test_shift_interrupts_drive_while_resistances_act():
    c = cfg('sedan', tyre__model='rigid', gearbox__mode='auto', vehicle__wheelbase=0.0)
    res = simulate(c, constant_inputs(12.0, throttle=1.0, gear=1), output_rate_hz=1000.0)
    in_gear = res.gear > 0
    first_shift = np.flatnonzero(np.diff(in_gear.astype(int)) == -1)[0] + 1
    end = first_shift + np.flatnonzero(in_gear[first_shift:])[0]
    duration = res.time_s[end] - res.time_s[first_shift]
    assert abs(duration - c.shift_time_s(1, 2)) <= 2e-3
    k = first_shift + 5
    m_eq = c.vehicle.mass_kg + (c.wheels.front_axle_inertia_kg_m2
                                + c.wheels.rear_axle_inertia_kg_m2
                                + c.gearbox.output_inertia_kg_m2 * c.gearbox.final_drive ** 2) \
        / c.vehicle.wheel_radius_m ** 2
    assert rel_err(res.acceleration_m_per_s2[k],
                   -road_load_n(c, res.speed_m_per_s[k]) / m_eq) < 1e-2


def test_equivalent_mass_is_largest_in_first_gear():
    c = cfg('sedan', tyre__model='rigid', vehicle__wheelbase=0.0, initial__speed=12.0,
            engine__part_throttle='linear')
    r = c.vehicle.wheel_radius_m
    m_sim = []
    for gear in (1, 2, 3):
        c_g = config_from_flat({'initial.gear': gear}, c)
        n = c.overall_ratio(gear)
        m_eq = c.vehicle.mass_kg + (c.wheels.front_axle_inertia_kg_m2
                                    + c.wheels.rear_axle_inertia_kg_m2
                                    + c.gearbox.output_inertia_kg_m2 * c.gearbox.final_drive ** 2
                                    + c.engine.inertia_kg_m2 * n ** 2) / r ** 2     # (3.130-3.132)
        sim = Simulator(c_g)
        sim.advance(1, 0.0, 0.3, gear, 0.0)
        te = source_torque_nm(c, 0.0, n * 12.0 / r)
        force = (n * te / c.driveline.efficiency_reverse - 0.3 * c.brakes.max_torque_nm) / r \
            - road_load_n(c, 12.0)
        assert rel_err(sim.state.acceleration_m_per_s2, force / m_eq) < 1e-3, gear
        m_sim.append(force / sim.state.acceleration_m_per_s2)      # the mass the simulator moved
    assert m_sim[0] > m_sim[1] > m_sim[2]


def test_load_transfer_static_grade_and_acceleration():
    c = cfg('sedan')
    m, g = c.vehicle.mass_kg, c.environment.gravity_m_per_s2
    h, L, ff = c.vehicle.cg_height_m, c.vehicle.wheelbase_m, c.vehicle.front_axle_load_fraction
    sim = Simulator(c)
    sim.advance(10, 0.0, 1.0, 0, 0.2)
    th = math.atan(0.2)
    expected = m * g * (math.cos(th) * ff - math.sin(th) * h / L)
    assert rel_err(sim.state.front_normal_load_n, expected) < 1e-9
    assert rel_err(sim.state.front_normal_load_n + sim.state.rear_normal_load_n,
                   m * g * math.cos(th)) < 1e-9


# ---- numerics requirements (docs/model.md#numerics), at 1 ms and 10 ms ---------------------
@pytest.mark.parametrize('rate', STEP_RATES_HZ)
@pytest.mark.parametrize('tyre', SLIP_TYRES)
def test_standstill_without_inputs_does_not_drift(rate, tyre):
    res = simulate(cfg('sedan', tyre__model=tyre), constant_inputs(30.0, gear=1),
                   physics_rate_hz=rate, output_rate_hz=10.0)
    assert np.all(res.speed_m_per_s == 0.0) and np.all(res.distance_m == 0.0)
    assert np.all(res.wheel_speed_rad_per_s == 0.0)


@pytest.mark.parametrize('rate', STEP_RATES_HZ)
@pytest.mark.parametrize('brake', [0.3, 1.0])
@pytest.mark.parametrize('tyre', SLIP_TYRES)
def test_braking_to_a_stop_never_reverses(rate, brake, tyre):
    c = cfg('sedan', initial__speed=25.0, tyre__model=tyre)
    cycle = PedalCycle(time_s=[0.0, 30.0], throttle=[0.0, 0.0], brake=[brake, brake],
                       gear=[0, 0], road_grade=[0.0, 0.0])
    res = simulate(c, cycle, physics_rate_hz=rate, output_rate_hz=rate)
    assert np.all(res.speed_m_per_s >= 0.0)
    assert np.all(res.front_wheel_speed_rad_per_s >= 0.0)
    assert np.all(res.rear_wheel_speed_rad_per_s >= 0.0)
    assert np.all(np.diff(res.distance_m) >= 0.0)
    assert res.speed_m_per_s[-1] == 0.0 and res.front_wheel_speed_rad_per_s[-1] == 0.0
    stopped = np.flatnonzero(res.speed_m_per_s == 0.0)[0]
    assert np.all(res.speed_m_per_s[stopped:] == 0.0)          # and it stays stopped
    assert np.all(np.abs(res.slip) <= 1.0)


@pytest.mark.parametrize('rate', STEP_RATES_HZ)
@pytest.mark.parametrize('tyre', SLIP_TYRES)
def test_held_brake_holds_on_20_percent(rate, tyre):
    for initial in (0.0, 3.0):     # parked, and braking to a stop on the slope
        c = cfg('sedan', initial__speed=initial, tyre__model=tyre)
        cycle = PedalCycle(time_s=[0.0, 20.0], throttle=[0.0, 0.0], brake=[1.0, 1.0],
                           gear=[0, 0], road_grade=[0.2, 0.2])
        res = simulate(c, cycle, physics_rate_hz=rate, output_rate_hz=rate)
        assert np.all(res.speed_m_per_s >= 0.0)
        stopped = np.flatnonzero(res.speed_m_per_s == 0.0)[0]
        assert np.all(res.speed_m_per_s[stopped:] == 0.0)
        assert np.ptp(res.distance_m[stopped:]) == 0.0


@pytest.mark.parametrize('rate', STEP_RATES_HZ)
@pytest.mark.parametrize('tyre', SLIP_TYRES)
def test_launch_on_15_percent(rate, tyre):
    c = cfg('sedan', tyre__model=tyre)
    # hold the brake, select first, release the brake and press the throttle
    cycle = PedalCycle(time_s=[0.0, 1.0, 1.5, 15.0], throttle=[0.0, 0.0, 0.8, 0.8],
                       brake=[1.0, 1.0, 0.0, 0.0], gear=[0, 1, 1, 1],
                       road_grade=[0.15] * 4)
    res = simulate(c, cycle, physics_rate_hz=rate, output_rate_hz=rate)
    assert np.all(np.isfinite(res.speed_m_per_s)) and np.all(np.abs(res.slip) <= 1.0)
    assert np.all(res.speed_m_per_s[res.time_s <= 1.5] == 0.0)       # held until released
    assert res.speed_m_per_s.min() > -0.2                           # at most a brief settle
    assert res.speed_m_per_s[-1] > 10.0 and res.distance_m[-1] > 50.0


@pytest.mark.parametrize('rate', STEP_RATES_HZ)
def test_wheel_spin_on_low_friction_stays_bounded(rate):
    c = cfg('sedan', road__friction_scale=0.3)
    res = simulate(c, constant_inputs(8.0, throttle=1.0, gear=1), physics_rate_hz=rate,
                   output_rate_hz=rate)
    for arr in (res.speed_m_per_s, res.wheel_speed_rad_per_s, res.slip, res.tractive_force_n):
        assert np.all(np.isfinite(arr))
    assert np.all(np.abs(res.slip) <= 1.0)
    assert res.slip.max() > 0.3                     # the driven wheels really spin
    # acceleration limited by friction: at most the two front tyres' scaled peak force D
    # (Bakker-Nyborg-Pacejka, by hand) at the static front load, which the transfer only lowers
    t, m, g = c.tyre, c.vehicle.mass_kg, c.environment.gravity_m_per_s2
    fz = m * g * c.vehicle.front_axle_load_fraction / 2 / 1000.0        # kN per tyre
    peak = 2 * 0.3 * (t.mf_a1 * fz ** 2 + t.mf_a2 * fz)
    assert res.acceleration_m_per_s2[10:].max() < peak / m                    # about 0.19 g


# ---- energy balance (hypothesis property) ---------------------------------------------------
def _energy_residual(res):
    e = res.energy
    losses = sum(e[k] for k in ('driveline', 'clutch', 'tyre', 'brake', 'rolling', 'aero',
                                'stop'))
    scale = abs(e['source']) + sum(abs(e[k]) for k in e if k != 'stored') + abs(e['stored'])
    return abs(e['stored'] - (e['source'] - losses)) / max(scale, 1.0)


def _random_cycle(seed, n=12, span=3.0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * span
    throttle = np.clip(rng.uniform(-0.3, 1.0, n), 0.0, 1.0)
    brake = np.where(rng.uniform(size=n) < 0.25, rng.uniform(0.1, 1.0, n), 0.0)
    throttle[brake > 0] = 0.0
    gear = rng.integers(0, 6, n)
    grade = rng.uniform(-0.12, 0.12, n)
    return PedalCycle(time_s=t, throttle=throttle, brake=brake, gear=gear, road_grade=grade)


def test_energy_balance_closes_over_random_inputs():
    from hypothesis import example, given, settings, strategies as st

    @settings(max_examples=25, deadline=None, derandomize=True)
    @given(seed=st.integers(0, 2 ** 31), name=st.sampled_from(['sedan', 'diesel_van', 'ev']),
           rate=st.sampled_from(STEP_RATES_HZ), tyre=st.sampled_from(SLIP_TYRES))
    @example(seed=1, name='sedan', rate=1000.0, tyre='magic_formula')
    @example(seed=7, name='ev', rate=100.0, tyre='magic_formula')
    @example(seed=3, name='sedan', rate=100.0, tyre='brush')
    def prop(seed, name, rate, tyre):
        res = simulate(cfg(name, tyre__model=tyre), _random_cycle(seed), physics_rate_hz=rate,
                       output_rate_hz=10.0)
        assert np.all(np.isfinite(res.speed_m_per_s))
        assert _energy_residual(res) < 1e-7          # round-off (measured <= 5e-8)

    prop()


def test_energy_terms_are_physical_on_a_drive():
    res = simulate(cfg('sedan'), _random_cycle(3, n=20))
    e = res.energy
    for k in ('driveline', 'clutch', 'tyre', 'brake', 'rolling', 'stop'):
        assert e[k] >= 0.0, k
    assert e['source'] > 0.0


# ---- convergence and the two code paths -----------------------------------------------------
def test_step_halving_converges_at_first_order():
    c = cfg('sedan', gearbox__mode='auto')
    cycle = PedalCycle(time_s=[0.0, 12.0, 16.0], throttle=[1.0, 0.3, 0.3], brake=[0.0] * 3,
                       gear=[1, 1, 1], road_grade=[0.0, 0.05, 0.05])
    speeds = {}
    for rate in (250.0, 500.0, 1000.0, 2000.0):
        res = simulate(c, cycle, physics_rate_hz=rate, output_rate_hz=10.0)
        speeds[rate] = res.speed_m_per_s
    d1 = np.max(np.abs(speeds[250.0] - speeds[500.0]))
    d2 = np.max(np.abs(speeds[500.0] - speeds[1000.0]))
    d3 = np.max(np.abs(speeds[1000.0] - speeds[2000.0]))
    assert d3 < d2 < d1                               # converges
    # first order: halving the step halves the error (ratio 2); gear shifts and the clutch
    # landing on step boundaries pull the measured ratios to about 1.65-1.7
    assert 1.5 < d1 / d2 < 2.5 and 1.5 < d2 / d3 < 2.5
    assert d3 / np.max(speeds[2000.0]) < 2e-3         # 1 ms is within 0.2 % of the limit


def test_pure_python_path_gives_the_same_numbers():
    code = ('import numpy as np, sys; from vehicle_longdyn.physics import kernel; '
            'from vehicle_longdyn.physics.model import simulate; '
            'from vehicle_longdyn.io.config import load_config; '
            'from test_physics_core import _random_cycle; '
            f'c = load_config({str(CONFIG / "sedan.yaml")!r}); '
            'r = simulate(c, _random_cycle(5, n=4, span=1.0)); '
            'np.save(sys.argv[1], np.vstack([r.speed, r.wheel_speed, r.engine_speed, '
            'r.tractive_force])); print(kernel.JIT_ENABLED)')
    out = {}
    for flag in ('0', '1'):
        target = f'/tmp/vld_path_{os.getpid()}_{flag}.npy'
        env = dict(os.environ, VEHICLE_LONGDYN_JIT=flag,
                   PYTHONPATH=os.pathsep.join([str(ROOT / 'test'), str(ROOT),
                                               os.environ.get('PYTHONPATH', '')]))
        proc = subprocess.run([sys.executable, '-c', code, target], capture_output=True,
                              text=True, env=env, timeout=600)
        assert proc.returncode == 0, proc.stderr
        assert proc.stdout.strip() == ('True' if flag == '1' else 'False')
        out[flag] = np.load(target)
        os.unlink(target)
    np.testing.assert_allclose(out['0'], out['1'], rtol=1e-9, atol=1e-9)


def test_reset_restores_initial_state_and_runtime_update_keeps_state():
    c = cfg('sedan')
    sim = Simulator(c)
    sim.advance(3000, 1.0, 0.0, 1, 0.0)
    moving = sim.state
    assert moving.speed_m_per_s > 1.0
    wet = dataclasses.replace(c, road=dataclasses.replace(c.road, friction_scale=0.5))
    sim.update_runtime(wet)
    assert sim.state.speed_m_per_s == moving.speed_m_per_s
    sim.reset()
    st = sim.state
    assert st.speed_m_per_s == 0.0 and st.time_s == 0.0 and st.distance_m == 0.0


def test_slots_are_allocated_once_each_by_their_component():
    from vehicle_longdyn.physics import layout, vehicle
    from vehicle_longdyn.physics.model import pack
    p, _ = pack(cfg('sedan'))
    assert len(p) == layout.PARAMS.size == len(set(layout.PARAMS.names))
    assert len(K.empty_state()) == layout.STATE.size == len(set(layout.STATE.names))
    assert layout.PARAMS.names[vehicle.MASS] == 'vehicle.mass' and p[vehicle.MASS] == 1400.0
    with pytest.raises(ValueError, match="slot 'vehicle.mass' is allocated twice"):
        layout.PARAMS.allocate('vehicle', 'mass')


@pytest.mark.parametrize('rate', STEP_RATES_HZ)
@pytest.mark.parametrize('axle', ['front', 'rear', 'all'])
@pytest.mark.parametrize('friction', [1.0, 0.3])
@pytest.mark.parametrize('tyre', SLIP_TYRES)
def test_every_drive_layout_launches_stops_and_holds(rate, axle, friction, tyre):
    c = cfg('sedan', vehicle__driven_axle=axle, road__friction_scale=friction,
            tyre__model=tyre)
    # held on 5 %, launch at full throttle, brake to a stop and hold
    cycle = PedalCycle(time_s=[0.0, 1.0, 1.5, 10.0, 12.0, 30.0],
                       throttle=[0.0, 0.0, 1.0, 1.0, 0.0, 0.0],
                       brake=[1.0, 1.0, 0.0, 0.0, 0.8, 0.8], gear=[0, 1, 1, 1, 0, 0],
                       road_grade=[0.05] * 6)
    res = simulate(c, cycle, physics_rate_hz=rate, output_rate_hz=rate)
    assert np.all(np.isfinite(res.speed_m_per_s)) and np.all(np.abs(res.slip) <= 1.0)
    assert res.speed_m_per_s.max() > 0.5                       # it climbs, even spinning on ice
    assert res.speed_m_per_s.min() > -0.01                 # at most a millimetre-per-second settle
    stopped = np.flatnonzero((res.time_s > 12.0) & (res.speed_m_per_s == 0.0))[0]
    assert np.all(res.speed_m_per_s[stopped:] == 0.0)        # braked to rest and held on the grade
    assert _energy_residual(res) < 1e-9                # the balance closes to round-off
