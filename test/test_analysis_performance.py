"""WOT performance analyses of vehicle_longdyn.analysis against closed forms and the model."""

import dataclasses
import math
import os

import numpy as np
import pytest
from scipy.optimize import brentq

from vehicle_longdyn.analysis import (adhesion_grade, balance_point, balance_point_quadratic,
                                      balance_points,
                                      cpp_time_distance, ctp_gear_ends, driveline_efficiency,
                                      equivalent_mass, equivalent_masses, gradeability,
                                      kinematic_speed_m_per_s, max_grade, optimal_shift_points,
                                      performance_report, power_split, resistance_n,
                                      tractive_force_n, wot_run)
from vehicle_longdyn.analysis.wot_forces import WotCurves
from vehicle_longdyn.io.config import config_from_flat, load_config
from vehicle_longdyn.physics.kernel import LIMITER_START
from vehicle_longdyn.physics.model import road_load_n, Simulator, tyre_force_n, wot_torque_nm

CONFIG_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'config')
RPM = 2 * math.pi / 60
KMH = 1 / 3.6


def cfg(name):
    return load_config(os.path.join(CONFIG_DIR, name))


def rel_err(value, reference):
    return abs(value - reference) / abs(reference)


def replace(config, group, **kw):
    new_group = dataclasses.replace(getattr(config, group), **kw)
    return dataclasses.replace(config, **{group: new_group})


def quadratic_wot_config(**extra):
    """Return a petrol car with the quadratic WOT curve T = -4e-6 N^2 + 0.03 N + 130.

    N in rpm: peak 186.25 N m at 3750 rpm; a long top gear so that gears 4-5 end at
    balance points.
    """
    flat = {
        'powertrain.type': 'ice', 'vehicle.mass': 1300.0, 'vehicle.wheel_radius': 0.3,
        'vehicle.drag_coefficient': 0.32, 'vehicle.frontal_area': 2.1,
        'rolling_resistance.f0': 0.013, 'rolling_resistance.f1': 0.0001,
        'engine.wot_torque_poly': [-4e-6, 0.03, 130.0], 'engine.part_throttle': 'linear',
        'engine.idle_rpm': 800.0, 'engine.launch_rpm': 1200.0, 'engine.max_rpm': 6500.0,
        'gearbox.ratios': [3.6, 2.1, 1.4, 1.0, 0.7], 'gearbox.final_drive': 3.9,
        'gearbox.shift_time': [0.0],
        'driveline.efficiency_gearbox': [0.95, 0.96, 0.97, 0.98, 0.97],
    }
    flat.update(extra)
    return config_from_flat(flat)


# ------------------------------------------------------------------ forces and road load
@pytest.mark.parametrize('name', ['sedan.yaml', 'diesel_van.yaml', 'ev.yaml'])
def test_tractive_force_is_the_models_wot_torque_through_the_driveline(name):
    config = cfg(name)
    r = config.vehicle.wheel_radius_m
    w_launch = 0.0 if config.powertrain_type == 'electric' else \
        config.engine.launch_rpm * RPM
    for gear in range(1, config.n_gears + 1):
        n = config.overall_ratio(gear)
        v = np.linspace(0.5, 0.98 * kinematic_speed_m_per_s(config, gear), 50)
        w = np.maximum(n * v / r, w_launch)
        expected = config.gear_efficiency(gear) * n * wot_torque_nm(config, w) / r   # (3.196)
        assert np.allclose(tractive_force_n(config, gear, v), expected, rtol=1e-14, atol=0)
        # the integration table reproduces it to far better than 1e-4
        curves = WotCurves(config)
        fast = np.array([curves.force(gear, x) for x in v])
        assert np.max(np.abs(fast - expected) / expected) < 1e-5


def test_road_load_coefficients_match_the_model_with_wind_and_grade():
    config = replace(cfg('sedan.yaml'), 'environment', wind_speed_m_per_s=8.0,
                     wind_direction_deg=150.0)
    for grade in (0.0, 0.08, -0.05):
        curves = WotCurves(config, grade)
        for v in (0.0, 1.0, 17.0, 45.0):
            assert abs(curves.road_load(v) - road_load_n(config, v, grade)) < 1e-9
            assert resistance_n(config, v, grade) == road_load_n(config, v, grade)


# ------------------------------------------------------------------ equivalent mass
def test_equivalent_mass_sedan_by_hand():
    c = cfg('sedan.yaml')
    r, nf = 0.31, 4.1
    base = 1400.0 + (1.7 + 1.5) / r ** 2 + 0.05 * nf ** 2 / r ** 2           # (3.131)
    first = base + 0.16 * (3.45 * nf) ** 2 / r ** 2                          # (3.132)
    assert rel_err(equivalent_mass(c, 1).equivalent_mass_kg, first) < 1e-14
    assert rel_err(equivalent_mass(c, 0).equivalent_mass_kg, base) < 1e-14   # neutral (3.172)
    ratios = [m.ratio for m in equivalent_masses(c)]
    assert ratios[1] == max(ratios) and all(a > b for a, b in zip(ratios[1:], ratios[2:]))


def test_one_neutral_equivalent_mass_for_the_analyses_the_driver_and_the_sweeps():
    # issue 9: the neutral m_eq (3.172) is one physics helper; the driver model's constant and
    # the sweeps' coast-down bound use it, so all agree with the hand value to the last bit
    from vehicle_longdyn.driver.controller import Driver
    from vehicle_longdyn.physics.vehicle import (neutral_equivalent_mass_kg,
                                                 neutral_rotating_inertia_kg_m2)
    c = cfg('sedan.yaml')
    r, nf = 0.31, 4.1
    assert rel_err(neutral_rotating_inertia_kg_m2(c), 1.7 + 1.5 + 0.05 * nf ** 2) < 1e-15
    hand = 1400.0 + (1.7 + 1.5 + 0.05 * nf ** 2) / r ** 2                  # (3.172)
    m_eq = neutral_equivalent_mass_kg(c)
    assert rel_err(m_eq, hand) < 1e-15
    assert Driver(c).m_neutral == m_eq == Driver(c).m_eq(0)
    assert equivalent_mass(c, 0).equivalent_mass_kg == m_eq


def test_equivalent_mass_ev_uses_the_rotor_and_textbook_has_none():
    ev = cfg('ev.yaml')
    r = ev.vehicle.wheel_radius_m
    expected = 1850.0 + (1.6 + 1.8) / r ** 2 + 0.03 * 81 / r ** 2 + 0.06 * 81 / r ** 2
    assert rel_err(equivalent_mass(ev, 1).equivalent_mass_kg, expected) < 1e-14
    assert equivalent_mass(cfg('textbook_ctp.yaml'), 3).ratio == 1.0
    with pytest.raises(ValueError, match='gear = 2 is invalid: allowed 1..1'):
        equivalent_mass(ev, 2)


# ------------------------------------------------------------------ balance points
@pytest.mark.parametrize('grade', [0.0, 0.04])
def test_quadratic_wot_balance_point_closed_form_equals_numeric(grade):
    config = quadratic_wot_config()
    limits = []
    for gear in range(1, config.n_gears + 1):
        closed = balance_point_quadratic(config, gear, grade)
        numeric = balance_point(config, gear, grade)
        assert closed.limit == numeric.limit
        assert rel_err(numeric.max_speed_m_per_s, closed.max_speed_m_per_s) < 1e-9
        limits.append(closed.limit)
    assert 'balance' in limits and 'kinematic' in limits      # both branches exercised


def test_quadratic_balance_point_by_hand():
    # top gear on the level: solve eta n T(kappa v) / r = F_R(v) independently
    config = quadratic_wot_config()
    n, r, eta = 0.7 * 3.9, 0.3, 0.97 * 0.97   # gearbox 5th x final drive (default 0.97)
    m, g = 1300.0, 9.81
    c_aero = 0.5 * 101325.0 / (287.05 * 288.15) * 0.32 * 2.1   # rho = p / (R T) (3.30)

    def surplus(v):
        rpm = n * v / r / RPM
        torque = -4e-6 * rpm ** 2 + 0.03 * rpm + 130.0
        return eta * n * torque / r - (0.013 + 0.0001 * v) * m * g - c_aero * v * v
    v_ref = brentq(surplus, 30.0, 80.0, xtol=1e-13)
    lim = balance_point_quadratic(config, 5)
    assert lim.limit == 'balance' and rel_err(lim.max_speed_m_per_s, v_ref) < 1e-11


def test_balance_point_quadratic_refuses_other_engines():
    with pytest.raises(ValueError, match='wot_torque_poly of degree <= 2'):
        balance_point_quadratic(cfg('sedan.yaml'), 5)
    with pytest.raises(ValueError, match='wot_torque_poly of degree <= 2'):
        balance_point_quadratic(quadratic_wot_config(**{'engine.part_throttle': 'mt'}), 5)


def test_engine_speed_check_and_textbook_ctp():
    # textbook CTP: gears 1-4 kinematic (6000 rpm reached), 5th ends at beta (3.95, 3.112)
    config = cfg('textbook_ctp.yaml')
    limits = balance_points(config)
    assert [lim.limit for lim in limits] == ['kinematic'] * 4 + ['balance']
    for lim in limits[:4]:
        assert rel_err(lim.max_speed_m_per_s, 0.3 * 6000 * RPM / config.overall_ratio(lim.gear)) \
            < 1e-14
    beta = math.sqrt((150 * 2.975 / 0.3 - 196.2) / 0.4)
    assert rel_err(limits[4].max_speed_m_per_s, beta) < 1e-12
    # a steep grade: no speed can be held in top gear
    assert balance_point(config, 5, grade=0.5).max_speed_m_per_s == 0.0


def test_textbook_cpp_top_speed_is_the_cubic_root():
    from vehicle_longdyn.analysis import cpp_max_speed
    lim = balance_point(cfg('textbook_cpp.yaml'), 1)
    assert lim.limit == 'balance'
    assert rel_err(lim.max_speed_m_per_s, cpp_max_speed(power=60e3, f0=196.2, c=0.4)) < 1e-9


# ------------------------------------------------------------------ gradeability
def test_max_grade_constant_torque_by_hand():
    config = cfg('textbook_ctp.yaml')
    m, g, f0 = 1000.0, 9.81, 0.02
    for gear, v in ((1, 5.0), (3, 20.0)):
        f_excess = 150 * config.overall_ratio(gear) / 0.3 - 0.4 * v * v
        theta = brentq(lambda th: m * g * (math.sin(th) + f0 * math.cos(th)) - f_excess,
                       -0.5, 1.5, xtol=1e-15)                            # (3.141)
        assert rel_err(max_grade(config, gear, v), math.tan(theta)) < 1e-12
    # constant torque: the steepest grade is at the lowest speed (least drag)
    best = gradeability(config, 1)
    assert best.speed_m_per_s < 1e-6
    assert rel_err(best.max_grade, max_grade(config, 1, 0.0)) < 1e-12


def test_max_grade_holds_speed_in_the_simulator():
    # textbook CTP (rigid tyre): on the computed max grade, WOT holds the speed
    config = cfg('textbook_ctp.yaml')
    gear, v = 2, 15.0
    grade = max_grade(config, gear, v)
    sim_cfg = replace(replace(config, 'initial', speed_m_per_s=v, gear=gear), 'gearbox',
                      mode='manual')
    sim = Simulator(sim_cfg, 1000.0)
    sim.advance(2000, 1.0, 0.0, gear, grade)
    assert abs(sim.state.speed_m_per_s - v) < 1e-6


def test_balance_point_on_the_max_grade_is_the_speed():
    config = quadratic_wot_config()
    best = gradeability(config, 3)
    lim = balance_point(config, 3, grade=best.max_grade * 0.999)
    assert lim.limit == 'balance' and lim.max_speed_m_per_s > best.speed_m_per_s


# ------------------------------------------------------------------ WOT run and shifts
def test_wot_run_matches_the_ctp_closed_form():
    config = cfg('textbook_ctp.yaml')
    # the model fades torque over the last (1 - LIMITER_START) of the speed range, so the
    # closed form is taken with max_rpm = LIMITER_START * 6000 and the shifts there
    ends = ctp_gear_ends(torque=150.0, ratios=[config.overall_ratio(g) for g in range(1, 6)],
                         wheel_radius=0.3, mass=1000.0, f0=196.2, c=0.4,
                         max_rpm=LIMITER_START * 6000.0)
    shifts = optimal_shift_points(config)
    assert [s.limit for s in shifts] == ['rev_limit'] * 4
    for s, end in zip(shifts, ends):
        assert rel_err(s.speed_m_per_s, end.v) < 1e-12
    run = wot_run(config, duration_s=60.0)
    for (t_shift, g_from, g_to), end in zip(run.shifts, ends):
        assert rel_err(t_shift, end.t) < 1e-6
    assert len(run.shifts) == 4


def test_wot_run_matches_the_cpp_closed_form():
    # the motor holds constant torque below 0.2 m/s: at most m v_b^2 / (2 P) = 0.33 ms slower
    run = wot_run(cfg('textbook_cpp.yaml'))
    t, s = cpp_time_distance(100 * KMH, mass=1000.0, power=60e3, f0=196.2, c=0.4)
    assert 0.0 <= run.time_to_target_s - t < 0.5e-3
    assert abs(run.distance_to_target_m - s) < 0.5e-3 * 100 * KMH


def test_optimal_shifts_minimise_the_time_without_shift_losses():
    # greedy maximal acceleration at every speed minimises t = int dv / a(v) when a shift
    # costs nothing, so any other shift speeds are slower
    config = replace(cfg('diesel_van.yaml'), 'gearbox', shift_time_s=(0.0,))
    shifts = optimal_shift_points(config)
    assert any(s.limit == 'crossing' for s in shifts)
    best = [s.speed_m_per_s for s in shifts]
    t_best = wot_run(config, shift_speeds_m_per_s=best).time_to_target_s
    for scale in (0.9, 0.97, 1.02):
        other = [min(v * scale, LIMITER_START * kinematic_speed_m_per_s(config, g + 1))
                 if math.isfinite(v) else v for g, v in enumerate(best)]
        assert wot_run(config, shift_speeds_m_per_s=other).time_to_target_s > t_best
    # at a crossing the two gears accelerate alike (m_eq by hand, 3.130-3.132)
    curves = WotCurves(config)
    r = config.vehicle.wheel_radius_m

    def m_eq(g):
        return config.vehicle.mass_kg + (config.wheels.front_axle_inertia_kg_m2
                                         + config.wheels.rear_axle_inertia_kg_m2
                                         + config.gearbox.output_inertia_kg_m2
                                         * config.gearbox.final_drive ** 2
                                         + config.engine.inertia_kg_m2
                                         * config.overall_ratio(g) ** 2) \
            / r ** 2
    for s in shifts:
        if s.limit == 'crossing':
            v = s.speed_m_per_s
            a = [(curves.force(g, v) - curves.road_load(v)) / m_eq(g)
                 for g in (s.from_gear, s.to_gear)]
            assert abs(a[0] - a[1]) < 1e-9


def test_power_split_adds_up():
    config = cfg('sedan.yaml')
    split = power_split(config, 3)
    assert np.allclose(split.tractive_power_w,
                       split.accelerating_power_w + split.resisting_power_w, rtol=0, atol=1e-9)
    assert split.accelerating_power_w[len(split.speed_m_per_s) // 2] > 0.0


# ------------------------------------------------------------------ driveline efficiency
def test_driveline_efficiency_without_rolling_resistance():
    # hub torque 1620 N m from 150 N m through n = 12: eta = 0.9 (3.196)
    res = driveline_efficiency(engine_torque_nm=150.0, wheel_torque_nm=1620.0,
                               overall_ratio=12.0, engine_speed_rad_per_s=300.0)
    assert rel_err(res.efficiency, 0.9) < 1e-15
    assert res.efficiency == res.efficiency_ignoring_rolling_resistance
    assert rel_err(res.loss_power_w, 0.1 * 150.0 * 300.0) < 1e-12


def test_driveline_efficiency_with_rolling_resistance():
    # on a roller the tyre's rolling resistance (here 150 N at r = 0.3 m: 45 N m) is already
    # out of the measured torque; the driveline itself still delivers 0.9 n T_e
    res = driveline_efficiency(engine_torque_nm=150.0, wheel_torque_nm=1620.0 - 45.0,
                               overall_ratio=12.0, rolling_resistance_n=150.0,
                               wheel_radius_m=0.3)
    assert rel_err(res.efficiency, 0.9) < 1e-14
    assert rel_err(res.efficiency_ignoring_rolling_resistance, 1575.0 / 1800.0) < 1e-14
    with pytest.raises(ValueError, match='wheel_radius_m'):
        driveline_efficiency(engine_torque_nm=150.0, wheel_torque_nm=1500.0,
                             overall_ratio=12.0, rolling_resistance_n=150.0)
    with pytest.raises(ValueError, match='allowed 0 < eta <= 1'):
        driveline_efficiency(engine_torque_nm=150.0, wheel_torque_nm=2000.0,
                             overall_ratio=12.0)


def test_driveline_efficiency_recovered_from_a_simulated_test():
    # textbook CTP with eta = 0.9 in 3rd gear, held at its balance point on a 6 % grade
    # (steady): hub torque r F_x against the engine torque, and the same "on a roller"
    config = replace(cfg('textbook_ctp.yaml'), 'driveline', efficiency_gearbox=(0.9,))
    gear, grade = 3, 0.06
    v = balance_point(config, gear, grade).max_speed_m_per_s
    sim = Simulator(replace(replace(config, 'initial', speed_m_per_s=v, gear=gear), 'gearbox',
                            mode='manual'), 1000.0)
    sim.advance(3000, 1.0, 0.0, gear, grade)
    st = sim.state
    assert abs(st.acceleration_m_per_s2) < 1e-6
    n, r = config.overall_ratio(gear), 0.3
    hub = driveline_efficiency(engine_torque_nm=st.engine_torque_nm,
                               wheel_torque_nm=r * st.tractive_force_n, overall_ratio=n)
    assert rel_err(hub.efficiency, 0.9) < 1e-6
    f_rr = 0.02 * 1000.0 * 9.81 * math.cos(math.atan(grade))
    roller = driveline_efficiency(engine_torque_nm=st.engine_torque_nm,
                                  wheel_torque_nm=r * (st.tractive_force_n - f_rr),
                                  overall_ratio=n, rolling_resistance_n=f_rr, wheel_radius_m=r)
    assert rel_err(roller.efficiency, 0.9) < 1e-6
    assert roller.efficiency_ignoring_rolling_resistance < 0.88


# ------------------------------------------------------------------ report
def test_report_json_shape_and_values():
    config = cfg('sedan.yaml')
    rep = performance_report(config)
    data = rep.to_json()
    assert set(data) == {'mass_kg', 'top_speed_m_per_s', 'top_speed_gear', 'time_0_100_s',
                         'distance_0_100_m', 'gears', 'model', 'steady_consumption'}
    assert [g['gear'] for g in data['gears']] == [1, 2, 3, 4, 5]
    assert all(set(g) == {'gear', 'max_speed_m_per_s', 'limit', 'max_grade', 'max_grade_limit',
                          'max_grade_speed_m_per_s', 'equivalent_mass_kg',
                          'equivalent_mass_ratio', 'best_upshift'} for g in data['gears'])
    assert data['mass_kg'] == 1400.0 and data['top_speed_gear'] == 5
    assert data['gears'][-1]['best_upshift'] is None          # no gear above the top one
    assert data['top_speed_m_per_s'] == max(g['max_speed_m_per_s'] for g in data['gears'])
    assert all(a['max_grade'] > b['max_grade'] for a, b in zip(data['gears'],
                                                               data['gears'][1:]))
    assert 5.0 < data['time_0_100_s'] < 20.0


def test_gear_argument_is_checked():
    with pytest.raises(ValueError, match='gear = 6 is invalid: allowed 1..5'):
        balance_point(cfg('sedan.yaml'), 6)
    with pytest.raises(ValueError, match='gear = 0 is invalid'):
        tractive_force_n(cfg('sedan.yaml'), 0, 10.0)


# ------------------------------------------------------------------ adhesion on grades
def test_adhesion_caps_the_first_gear_grade_of_the_sedan():
    config = cfg('sedan.yaml')
    best = gradeability(config, 1)
    assert best.limit == 'adhesion' and best.max_grade < best.tractive_grade
    # at that grade the two front tyres' Magic Formula peak just carries the road load
    theta = math.atan(best.max_grade)
    m, g = 1400.0, 9.81
    front = m * g * (math.cos(theta) * 0.61 - math.sin(theta) * 0.55 / 2.7)
    peak = 2.0 * np.max(tyre_force_n(config, np.linspace(0.0, 0.4, 40001), front / 2.0))
    need = m * g * (math.sin(theta) + (0.011 + 0.00005 * best.speed_m_per_s) * math.cos(theta)) \
        + float(road_load_n(config, best.speed_m_per_s)) \
        - (0.011 + 0.00005 * best.speed_m_per_s) * m * g
    assert abs(peak - need) / need < 1e-4
    # higher gears are limited by their tractive force
    assert all(gradeability(config, k).limit == 'tractive' for k in (3, 4, 5))


def test_adhesion_grade_rigid_wet_and_driven_axle():
    assert adhesion_grade(cfg('textbook_ctp.yaml')) == math.inf
    sedan = cfg('sedan.yaml')
    wet = replace(sedan, 'road', friction_scale=0.3)
    assert adhesion_grade(wet) < 0.3 * adhesion_grade(sedan) + 0.05
    assert all(gradeability(wet, k).limit == 'adhesion' for k in (1, 2, 3))
    # uphill the load moves to the rear axle: rear drive climbs steeper than front drive
    rwd = replace(sedan, 'vehicle', driven_axle='rear', front_axle_load_fraction=0.5)
    fwd = replace(sedan, 'vehicle', driven_axle='front', front_axle_load_fraction=0.5)
    awd = replace(sedan, 'vehicle', driven_axle='all', front_axle_load_fraction=0.5)
    assert adhesion_grade(fwd) < adhesion_grade(rwd) < adhesion_grade(awd)
