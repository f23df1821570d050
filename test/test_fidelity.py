"""Vehicle-dynamics fidelity checks (issue 10) against hand calculations written out here.

Per-tyre Magic Formula at vehicle level (locked-wheel stop, adhesion-limited grades, a launch
on ice), dynamic load transfer, clean low-speed slip on the shipped pedal cycles, the implicit
rev limiter, the minimum physics rate and bad numbers through the Python API.
"""

import math
import pathlib

import numpy as np
import pytest
from scipy.optimize import brentq

from vehicle_longdyn.analysis import adhesion_grade
from vehicle_longdyn.io.bags import read_pedal_bag
from vehicle_longdyn.io.config import ConfigError, config_from_flat, load_config
from vehicle_longdyn.physics.model import constant_inputs, simulate, Simulator
from vehicle_longdyn.physics.records import PedalCycle

ROOT = pathlib.Path(__file__).resolve().parents[1]
PEDALS = ROOT / 'vehicle_longdyn' / 'data' / 'pedal_cycles'
RATES_HZ = (1000.0, 100.0)


def cfg(name='sedan', **flat):
    base = load_config(str(ROOT / 'config' / f'{name}.yaml'))
    return config_from_flat(flat, base) if flat else base


def mf(t, slip, fz_n, mu=1.0):
    """One tyre's Magic Formula force (Bakker, Nyborg & Pacejka 1987), by hand."""
    fz = fz_n / 1000.0
    d = (t.mf_a1 * fz ** 2 + t.mf_a2 * fz) * mu
    b = (t.mf_a3 * fz ** 2 + t.mf_a4 * fz) * math.exp(-t.mf_a5 * fz) / (t.mf_c * d)
    e = t.mf_a6 * fz ** 2 + t.mf_a7 * fz + t.mf_a8
    x = 100.0 * slip
    return d * math.sin(t.mf_c * math.atan(b * ((1 - e) * x + e / b * math.atan(b * x))))


def mf_peak(t, fz_n, mu=1.0):
    fz = fz_n / 1000.0
    return (t.mf_a1 * fz ** 2 + t.mf_a2 * fz) * mu


# ---- 1. the tyre acts per tyre: vehicle-level oracles ---------------------------------------
@pytest.mark.parametrize('rate', RATES_HZ)
def test_locked_wheel_stop_decelerates_as_the_sliding_tyres_say(rate):
    c = cfg(**{'brakes.max_torque': 60000.0, 'initial.speed': 30.0})
    v, t = c.vehicle, c.tyre
    m, g, h, wb = v.mass_kg, c.environment.gravity_m_per_s2, v.cg_height_m, v.wheelbase_m
    cyc = PedalCycle(time_s=[0.0, 5.0], throttle=[0.0, 0.0], brake=[1.0, 1.0], gear=[0, 0],
                     road_grade=[0.0, 0.0])
    res = simulate(c, cyc, physics_rate_hz=rate, output_rate_hz=rate)
    k = int(np.argmin(np.abs(res.speed_m_per_s - 20.0)))
    assert np.all(res.front_wheel_speed_rad_per_s[k - 5:k + 5] == 0.0)          # both axles locked
    assert np.all(res.rear_wheel_speed_rad_per_s[k - 5:k + 5] == 0.0)
    speed = res.speed_m_per_s[k]
    road = (c.rolling_resistance.f0 + c.rolling_resistance.f1_s_per_m * speed) * m * g \
        + c.aero_coefficient * speed ** 2

    def balance(decel):       # m a = 2 F(-1, Fz_f / 2) + 2 F(-1, Fz_r / 2) - F_R; a = -decel
        front = m * g * v.front_axle_load_fraction + m * decel * h / wb
        rear = m * g - front
        return m * decel + 2 * mf(t, -1.0, front / 2) + 2 * mf(t, -1.0, rear / 2) - road
    decel = brentq(balance, 1.0, 15.0, xtol=1e-12)
    assert abs(-res.acceleration_m_per_s2[k] - decel) / decel < 2e-3    # load transfer lags a step


def _adhesion_grade_by_hand(c, speed=0.0):
    """The steepest grade the driven axle's two tyres can climb at a steady ``speed``: their
    peak 2 D(Fz / 2) (static load on the grade, no acceleration) against the grade, the
    rolling resistance and the drag at that speed."""
    v, t = c.vehicle, c.tyre
    m, g, ff, tr = v.mass_kg, c.environment.gravity_m_per_s2, v.front_axle_load_fraction, \
        v.cg_height_m / v.wheelbase_m
    rr = c.rolling_resistance.f0 + c.rolling_resistance.f1_s_per_m * speed
    mu = c.road.friction_scale
    drag = c.aero_coefficient * speed ** 2

    def margin(theta):
        front = m * g * (math.cos(theta) * ff - math.sin(theta) * tr)
        rear = m * g * math.cos(theta) - front
        load = front if v.driven_axle == 'front' else rear
        return 2 * mf_peak(t, load / 2, mu) - m * g * (math.sin(theta) + rr * math.cos(theta)) \
            - drag
    return math.tan(brentq(margin, 0.0, 1.2, xtol=1e-14))


@pytest.mark.parametrize('axle', ['front', 'rear'])
def test_adhesion_limited_gradeability_of_fwd_and_rwd(axle):
    c = cfg(**{'vehicle.driven_axle': axle})
    limit = _adhesion_grade_by_hand(c)
    assert adhesion_grade(c) == pytest.approx(limit, rel=1e-9)
    # with an even static split, rear drive climbs steeper: the grade moves load rearwards
    even = {'vehicle.front_axle_load_fraction': 0.5}
    rwd = _adhesion_grade_by_hand(cfg(**even, **{'vehicle.driven_axle': 'rear'}))
    fwd = _adhesion_grade_by_hand(cfg(**even, **{'vehicle.driven_axle': 'front'}))
    assert rwd > fwd


@pytest.mark.parametrize('axle', ['front', 'rear'])
def test_adhesion_limited_gradeability_in_the_simulator(axle):
    """The simulator climbs at 97 % of the hand-computed adhesion grade with some throttle and
    at 103 % with none (the driven wheels spin past the MF peak): FWD and RWD, mu 0.5."""
    v0 = 3.0
    c = cfg(**{'vehicle.driven_axle': axle, 'road.friction_scale': 0.5,
               'initial.speed': v0, 'initial.gear': 1, 'gearbox.mode': 'manual'})
    limit = _adhesion_grade_by_hand(c, v0)
    assert 0.1 < limit < 0.4                          # adhesion-, not torque-limited here

    # throttles over the whole pedal, finely where the wheel torque is near r 2 D
    throttles = np.union1d(np.linspace(0.05, 1.0, 20), np.linspace(0.3, 0.6, 101))

    def best_gain(grade):
        gains = []
        for throttle in throttles:
            sim = Simulator(c)
            sim.advance(3000, throttle, 0.0, 1, grade)       # 3 s
            gains.append(sim.state.speed_m_per_s - v0)
        return max(gains)
    assert best_gain(0.97 * limit) > 0.0
    assert best_gain(1.03 * limit) < 0.0


@pytest.mark.parametrize('grade', [0.01, 0.05])
def test_full_throttle_launch_on_ice_creeps_or_rolls_back_as_the_closed_form_says(grade):
    mu = 0.1
    c = cfg(**{'road.friction_scale': mu})
    v, t = c.vehicle, c.tyre
    m, g = v.mass_kg, c.environment.gravity_m_per_s2
    theta = math.atan(grade)
    cyc = PedalCycle(time_s=[0.0, 1.0, 1.5, 8.0], throttle=[0.0, 0.0, 1.0, 1.0],
                     brake=[1.0, 1.0, 0.0, 0.0], gear=[0, 1, 1, 1], road_grade=[grade] * 4)
    res = simulate(c, cyc, output_rate_hz=100.0)
    k = np.flatnonzero(res.time_s >= 6.0)[0]
    assert res.slip[k] > 0.9                                    # the front wheels spin
    # closed form: spinning tyres (S ~ 1) push with 2 F(1, Fz_f / 2) against the grade and the
    # rolling resistance (which opposes the motion, so its sign follows the speed)
    front = res.front_normal_load_n[k]
    push = 2 * mf(t, res.slip[k], front / 2, mu)
    sgn = math.copysign(1.0, res.speed_m_per_s[k])
    a = (push - m * g * (math.sin(theta) + sgn * c.rolling_resistance.f0 * math.cos(theta))) / m
    assert res.acceleration_m_per_s2[k] == pytest.approx(a, rel=0.02, abs=2e-3)
    assert (res.speed_m_per_s[-1] > 0.0) == (a > 0.0)                  # creeps up or rolls back


@pytest.mark.parametrize('throttle, brake', [(1.0, 0.0), (0.0, 0.6)])
def test_dynamic_load_transfer_while_accelerating_and_braking(throttle, brake):
    c = cfg(**{'initial.speed': 15.0, 'initial.gear': 2})
    v = c.vehicle
    m, g = v.mass_kg, c.environment.gravity_m_per_s2
    sim = Simulator(c)
    sim.advance(300, throttle, brake, 2, 0.0)
    a_prev = sim.state.acceleration_m_per_s2
    sim.advance(1, throttle, brake, 2, 0.0)
    st = sim.state
    transfer = m * a_prev * v.cg_height_m / v.wheelbase_m                # m a h / L
    assert abs(transfer) > 0.04 * m * g                               # a real transfer
    assert st.front_normal_load_n == pytest.approx(m * g * v.front_axle_load_fraction - transfer,
                                                   rel=1e-9)
    assert st.rear_normal_load_n == pytest.approx(m * g * (1 - v.front_axle_load_fraction)
                                                  + transfer, rel=1e-9)


def test_a_tyre_load_beyond_the_coefficients_range_is_refused_at_load_time():
    with pytest.raises(ConfigError) as info:
        cfg(**{'vehicle.mass': 40000.0, 'vehicle.tyres_per_axle': [2, 4]})
    msg = str(info.value)
    assert 'front-axle tyre load' in msg and '0..53709 N' in msg and '196200 N' in msg
    assert '\n' not in msg
    cfg(**{'vehicle.mass': 9000.0})                                  # 44 kN a tyre: valid


@pytest.mark.parametrize('flat, fragment', [
    ({'tyre.mf_a3': 0.0, 'tyre.mf_a4': 0.0}, 'tyre.mf_a4 = 0.0 is invalid: allowed BCD'),
    ({'tyre.mf_a8': 1.0, 'tyre.mf_a7': 0.5}, 'tyre.mf_a8 = 1.0 is invalid: allowed E'),
    ({'tyre.mf_a2': -10.0}, 'valid range none (a2 <= 0)'),
    # exp(-a5 Fz) = exp(190) at 19 kN: C_x / Fz ~ 1e83 (the kernel fuzz's division by zero)
    ({'tyre.mf_a5': -10.0, 'vehicle.mass': 4000.0},
     'tyre.mf_a5 = -10.0 is invalid: allowed a slip stiffness 100 BCD / Fz <= 1000'),
    ({'tyre.mf_a4': 12000.0}, 'tyre.mf_a4 = 12000.0 is invalid: allowed a slip stiffness'),
    ({'engine.mt_c': 30000.0, 'engine.mt_d': 1.0}, 'engine.mt_a = 4.0 is invalid'),
])
def test_parameter_combinations_that_break_the_model_are_refused(flat, fragment):
    with pytest.raises(ConfigError) as info:
        cfg(**flat)
    assert fragment in str(info.value) and '\n' not in str(info.value)


# ---- 2. slip at low speed and at the stop ----------------------------------------------------
@pytest.mark.parametrize('cycle', ['wltc_class3b', 'nedc', 'udds', 'hwfet', 'us06'])
def test_shipped_cycles_show_clean_low_speed_slip_consistent_with_the_force(cycle):
    c = cfg()
    t = c.tyre
    pedals = read_pedal_bag(str(PEDALS / f'{cycle}_sedan'), config=c)
    res = simulate(c, pedals, output_rate_hz=100.0)
    n = c.vehicle.tyres_per_axle[0]                 # front-wheel drive: the published axle
    assert np.array_equal(res.slip, res.front_slip)
    slow = res.speed_m_per_s < 2.0                          # launches and stops
    assert np.max(np.abs(res.slip[slow])) < 0.05
    peak = np.array([n * mf_peak(t, fz / n) for fz in res.front_normal_load_n])
    high = np.abs(res.slip) > 0.2
    assert np.all(np.abs(res.front_tyre_force_n[high]) >= 0.95 * peak[high])
    rest = res.speed_m_per_s == 0.0
    assert np.all(res.slip[rest] == 0.0)
    # the published slip and force agree, F = n F(S, Fz / n), above the regularisation speed
    moving = res.speed_m_per_s > 0.5
    expected = np.array([n * mf(t, s, fz / n) for s, fz in
                         zip(res.front_slip[moving], res.front_normal_load_n[moving])])
    force = res.front_tyre_force_n[moving]
    assert np.all(np.abs(force - expected) <= 0.01 * np.maximum(np.abs(force), 100.0))


@pytest.mark.parametrize('rate', RATES_HZ)
def test_the_stop_sample_reports_no_slip_and_the_holding_force(rate):
    c = cfg(**{'initial.speed': 10.0})
    grade = 0.1
    cyc = PedalCycle(time_s=[0.0, 10.0], throttle=[0.0, 0.0], brake=[1.0, 1.0], gear=[0, 0],
                     road_grade=[grade, grade])
    res = simulate(c, cyc, physics_rate_hz=rate, output_rate_hz=rate)
    k = np.flatnonzero(res.speed_m_per_s == 0.0)[0]           # the sample where it stops
    assert res.slip[k] == 0.0 and res.front_slip[k] == 0.0 and res.rear_slip[k] == 0.0
    hold = c.vehicle.mass_kg * c.environment.gravity_m_per_s2 * math.sin(math.atan(grade))
    assert res.tractive_force_n[k] == pytest.approx(hold, rel=1e-9)  # the brakes hold m g sin
    assert np.all(np.diff(res.distance_m) >= 0.0)


# ---- 3. the rev limiter and the minimum physics rate -----------------------------------------
@pytest.mark.parametrize('rate', (100.0, 250.0, 1000.0))
@pytest.mark.parametrize('tyre, mu', [('rigid', 1.0), ('magic_formula', 1.0),
                                      ('magic_formula', 0.3), ('brush', 0.3)])
def test_the_engine_never_passes_max_rpm_by_more_than_half_a_percent(rate, tyre, mu):
    c = cfg(**{'tyre.model': tyre, 'road.friction_scale': mu})
    res = simulate(c, constant_inputs(10.0, throttle=1.0, gear=1), physics_rate_hz=rate,
                   output_rate_hz=rate)
    w_max = c.engine.max_rpm * 2 * math.pi / 60
    assert res.engine_speed_rad_per_s.max() <= 1.005 * w_max
    assert res.engine_speed_rad_per_s.max() >= 0.995 * w_max            # it does reach the limiter


@pytest.mark.parametrize('rate', [99.0, 10.0, 2.0, 0.0, -5.0, math.nan, math.inf])
def test_physics_rate_below_the_minimum_is_refused_everywhere(rate):
    c = cfg()
    with pytest.raises(ValueError, match=r'physics_rate_hz = .* is invalid: allowed >= 100'):
        Simulator(c, physics_rate_hz=rate)
    with pytest.raises(ValueError, match=r'physics_rate_hz = .* is invalid: allowed >= 100'):
        simulate(c, constant_inputs(1.0), physics_rate_hz=rate, output_rate_hz=1.0)
    if math.isfinite(rate):
        with pytest.raises(ConfigError, match='physics_rate_hz'):
            cfg(physics_rate_hz=rate)


# ---- 4. bad numbers through the Python API ---------------------------------------------------
@pytest.mark.parametrize('args, fragment', [
    ((1, math.nan, 0.0, 1, 0.0), 'throttle = nan is invalid: allowed 0..1'),
    ((1, 1.5, 0.0, 1, 0.0), 'throttle = 1.5 is invalid: allowed 0..1'),
    ((1, 0.0, math.inf, 1, 0.0), 'brake = inf is invalid: allowed 0..1'),
    ((1, 0.0, 0.0, 1, math.nan), 'road_grade = nan is invalid: allowed -1..1'),
    ((1, 0.0, 0.0, 9, 0.0), 'gear = 9 is invalid: allowed 0..5'),
    ((1, 0.0, 0.0, -1, 0.0), 'gear = -1 is invalid'),
    ((-3, 0.0, 0.0, 1, 0.0), 'n_steps = -3 is invalid'),
    ((1.5, 0.0, 0.0, 1, 0.0), 'n_steps = 1.5 is invalid'),
])
def test_simulator_advance_refuses_bad_inputs_and_keeps_its_state(args, fragment):
    sim = Simulator(cfg())
    sim.advance(500, 0.5, 0.0, 1, 0.0)
    before = sim.state
    with pytest.raises(ValueError) as info:
        sim.advance(*args)
    assert fragment in str(info.value) and '\n' not in str(info.value)
    assert sim.state == before
    sim.advance(10, 0.5, 0.0, 1, 0.0)
    assert np.isfinite(sim.state.speed_m_per_s)


def test_simulate_refuses_a_bad_duration_and_output_rate():
    c = cfg()
    with pytest.raises(ValueError, match='duration_s = nan is invalid'):
        simulate(c, constant_inputs(1.0), duration_s=math.nan)
    with pytest.raises(ValueError, match='output_rate_hz = 0.0 is invalid'):
        simulate(c, constant_inputs(1.0), output_rate_hz=0.0)


# ---- 5. driveline losses that depend on load and speed (3.13.1, 3.194) -----------------------
LOSSES = {'driveline.gearbox_drag_torque': [2.0], 'driveline.gearbox_viscous_coefficient': [0.004],
          'driveline.final_drive_drag_torque': 3.0,
          'driveline.final_drive_viscous_coefficient': 0.02,
          'driveline.other_drag_torque': 4.0, 'driveline.other_viscous_coefficient': 0.1}


@pytest.mark.parametrize('eta', [0.97, 0.94, 0.90])
def test_constant_efficiency_on_the_fixed_throttle_car_matches_the_closed_form(eta):
    from vehicle_longdyn.analysis import ctp_gear_ends
    c = cfg('textbook_ctp', **{'driveline.efficiency_gearbox': [eta]})
    res = simulate(c, constant_inputs(60.0, throttle=1.0, gear=1), output_rate_hz=1000.0)
    ratios = [c.overall_ratio(g) for g in range(1, c.n_gears + 1)]
    # T_w = eta n T (3.196): the closed form of the constant-torque car with torque eta T
    ends = ctp_gear_ends(torque=eta * 150.0, ratios=ratios, wheel_radius=c.vehicle.wheel_radius_m,
                         mass=c.vehicle.mass_kg, f0=c.road_load_f0_n, c=c.aero_coefficient,
                         max_rpm=c.engine.max_rpm)
    for gear, end in enumerate(ends[:-1], start=1):
        k = int(np.flatnonzero(res.gear == gear)[-1])
        assert abs(res.speed_m_per_s[k] - end[1]) / end[1] < 2e-3, (eta, gear)
        assert abs(res.time_s[k] - end[0]) / end[0] < 5e-3, (eta, gear)


def _loss_torque_at_wheels(c, gear, t_source, w_wheel):
    """n T_c - T_w from a one-step simulation, the energy book: L_DL / (w_mid dt)."""
    r = c.vehicle.wheel_radius_m
    c = config_from_flat({'tyre.model': 'rigid', 'vehicle.wheelbase': 0.0,
                          'initial.speed': w_wheel * r, 'initial.gear': gear,
                          'engine.part_throttle': 'map', 'engine.map_throttles': [0.0, 1.0],
                          'engine.map_speeds_rpm': [0.0, 30000.0],
                          'engine.map_torques': [t_source] * 4}, c)
    sim = Simulator(c)
    sim.advance(1, 1.0, 0.0, gear, 0.0)
    w_mid = 0.5 * (w_wheel + sim.state.wheel_speed_rad_per_s)
    return sim.energy()['driveline'] / (w_mid * sim.dt)


def test_dry_loss_grows_with_torque_only_and_viscous_loss_with_speed_only():
    n = cfg().overall_ratio(3)
    n_f = cfg().gearbox.final_drive
    eta = cfg().gear_efficiency(3)
    # dry (load-dependent) only: the efficiency; the loss torque is (1 - eta) n T, any speed
    dry = cfg()
    for t_source in (40.0, 80.0, 160.0):
        for w in (20.0, 60.0):
            assert _loss_torque_at_wheels(dry, 3, t_source, w) == pytest.approx(
                (1 - eta) * n * t_source, rel=1e-6)
    # viscous only (unit efficiencies): the loss torque is K w, whatever the torque
    visc = cfg(**{'driveline.efficiency_gearbox': [1.0], 'driveline.efficiency_final_drive': 1.0,
                  'driveline.efficiency_other': 1.0,
                  'driveline.gearbox_viscous_coefficient': [0.004],
                  'driveline.final_drive_viscous_coefficient': 0.02,
                  'driveline.other_viscous_coefficient': 0.1})
    k_wheel = n * n * 0.004 + n_f * n_f * 0.02 + 0.1            # reflected to the wheels
    for t_source in (40.0, 160.0):
        for w in (20.0, 60.0):
            assert _loss_torque_at_wheels(visc, 3, t_source, w) == pytest.approx(
                k_wheel * w, rel=2e-3)       # w at the step's mid-point: within its change
    # a speed-independent drag T_0 is one constant loss torque
    drag = cfg(**{'driveline.efficiency_gearbox': [1.0], 'driveline.efficiency_final_drive': 1.0,
                  'driveline.efficiency_other': 1.0, 'driveline.gearbox_drag_torque': [2.0],
                  'driveline.final_drive_drag_torque': 3.0, 'driveline.other_drag_torque': 4.0})
    for t_source, w in ((40.0, 20.0), (160.0, 60.0)):
        assert _loss_torque_at_wheels(drag, 3, t_source, w) == pytest.approx(
            n * 2.0 + n_f * 3.0 + 4.0, rel=1e-9)


def _loss_power_w(c, t_source, w_wheel, gear=3):
    """Driveline loss power over one step, W: the energy book's L_DL / dt."""
    r = c.vehicle.wheel_radius_m
    c = config_from_flat({'tyre.model': 'rigid', 'vehicle.wheelbase': 0.0,
                          'initial.speed': w_wheel * r, 'initial.gear': gear,
                          'engine.part_throttle': 'map', 'engine.map_throttles': [0.0, 1.0],
                          'engine.map_speeds_rpm': [0.0, 30000.0],
                          'engine.map_torques': [t_source] * 4}, c)
    sim = Simulator(c, 100000.0)         # a short step: the speed barely moves within it
    sim.advance(1, 1.0, 0.0, gear, 0.0)
    return sim.energy()['driveline'] / sim.dt


def test_figure_3_89_loss_power_against_speed_and_torque():
    """Figure 3.89's behaviour as power: a dry (load-dependent) loss (1 - eta) n T w grows
    in proportion to the torque and, at a given torque, to the speed; a viscous loss K w^2
    does not depend on the torque and grows with the square of the speed."""
    n = cfg().overall_ratio(3)
    n_f = cfg().gearbox.final_drive
    eta = cfg().gear_efficiency(3)
    dry = cfg()
    unit = {'driveline.efficiency_gearbox': [1.0], 'driveline.efficiency_final_drive': 1.0,
            'driveline.efficiency_other': 1.0}
    visc = cfg(**unit, **{'driveline.gearbox_viscous_coefficient': [0.004],
                          'driveline.final_drive_viscous_coefficient': 0.02,
                          'driveline.other_viscous_coefficient': 0.1})
    k_wheel = n * n * 0.004 + n_f * n_f * 0.02 + 0.1
    for w in (20.0, 40.0, 80.0):
        for t in (40.0, 80.0, 160.0):
            assert _loss_power_w(dry, t, w) == pytest.approx((1 - eta) * n * t * w, rel=1e-4)
            assert _loss_power_w(visc, t, w) == pytest.approx(k_wheel * w * w, rel=1e-4)
    # the shapes, by ratios: doubling the torque doubles the dry loss, leaves the viscous one
    assert _loss_power_w(dry, 160.0, 40.0) / _loss_power_w(dry, 80.0, 40.0) == \
        pytest.approx(2.0, rel=1e-4)
    assert _loss_power_w(visc, 160.0, 40.0) / _loss_power_w(visc, 80.0, 40.0) == \
        pytest.approx(1.0, rel=1e-4)
    # doubling the speed doubles the dry loss at a given torque, quadruples the viscous one
    assert _loss_power_w(dry, 80.0, 80.0) / _loss_power_w(dry, 80.0, 40.0) == \
        pytest.approx(2.0, rel=1e-4)
    assert _loss_power_w(visc, 80.0, 80.0) / _loss_power_w(visc, 80.0, 40.0) == \
        pytest.approx(4.0, rel=1e-4)


@pytest.mark.parametrize('rate', RATES_HZ)
def test_energy_balance_closes_with_load_and_speed_dependent_losses(rate):
    from test_physics_core import _energy_residual, _random_cycle
    for name in ('sedan', 'diesel_van', 'ev'):
        res = simulate(cfg(name, **LOSSES), _random_cycle(11, n=20), physics_rate_hz=rate,
                       output_rate_hz=10.0)
        assert res.energy['driveline'] > simulate(cfg(name), _random_cycle(11, n=20),
                                                  physics_rate_hz=rate,
                                                  output_rate_hz=10.0).energy['driveline']
        assert _energy_residual(res) < 1e-7
