"""Fuel and battery in the simulator: the energy balance extended to the tank and the battery,
closed forms through the kernel, the battery's limits, road load from target coefficients."""

import numpy as np
import pytest

from conftest import config_path
from vehicle_longdyn.io.config import config_from_flat, load_config
from vehicle_longdyn.physics.fuel import FUELS
from vehicle_longdyn.physics.model import road_load_n, simulate, Simulator
from vehicle_longdyn.physics.records import PedalCycle

LOSSES = ('driveline', 'clutch', 'tyre', 'brake', 'rolling', 'aero', 'stop')
# relative to the sum of the terms' magnitudes: the tank and battery identities are booked per
# step from the same numbers (round-off of 3e5 additions); the mechanical chain to the stored
# energy closes to about 2e-9 (the kernel's own balance on these inputs)
TANK_ROUND_OFF = 1e-12
CHAIN_ROUND_OFF = 1e-8


def magnitude(e):
    return sum(abs(v) for v in e.values())


def random_pedals(seed, duration_s=300.0, hold_s=2.0, gear=1):
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s, hold_s)
    n = t.size
    throttle = np.clip(rng.normal(0.35, 0.3, n), 0.0, 1.0)
    throttle[rng.uniform(size=n) < 0.2] = 0.0
    brake = np.where(rng.uniform(size=n) < 0.2, rng.uniform(0.05, 0.6, n), 0.0)
    throttle[brake > 0] = 0.0
    grade = np.clip(np.cumsum(rng.normal(0.0, 0.01, n)), -0.06, 0.06)
    return PedalCycle(time_s=t, throttle=throttle, brake=brake, gear=np.full(n, gear),
                      road_grade=grade)


def sedan_auto(**flat):
    return config_from_flat(dict({'gearbox.mode': 'auto'}, **flat),
                            load_config(config_path('sedan.yaml')))


def ev(**flat):
    return config_from_flat(flat, load_config(config_path('ev.yaml')))


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_tank_balance_closes_on_random_pedal_cycles(seed):
    cfg = sedan_auto()
    res = simulate(cfg, random_pedals(seed))
    e = res.energy
    scale = magnitude(e)
    assert e['fuel'] > 1e6                               # it burnt fuel
    # the tank: fuel chemical energy = engine work + accessories + engine losses
    assert e['fuel'] == pytest.approx(e['source'] + e['aux'] + e['engine'],
                                      abs=TANK_ROUND_OFF * scale)
    # the whole chain from the tank to the stored energy
    chain = e['fuel'] - e['engine'] - e['aux'] - sum(e[k] for k in LOSSES)
    assert chain == pytest.approx(e['stored'], abs=CHAIN_ROUND_OFF * scale)
    # the fuel mass is the chemical energy over the heating value
    lhv = FUELS['petrol'].lhv_j_per_kg
    assert res.fuel_g[-1] * lhv * 1e-3 == pytest.approx(e['fuel'], rel=1e-12)
    assert np.all(np.diff(res.fuel_g) >= 0.0) and np.all(res.fuel_rate_g_per_s >= 0.0)
    assert e['engine'] > 0.0 and e['aux'] > 0.0


@pytest.mark.parametrize('seed', [4, 5])
def test_battery_balance_closes_on_random_pedal_cycles(seed):
    cfg = ev()
    res = simulate(cfg, random_pedals(seed))
    e = res.energy
    scale = magnitude(e)
    cap_j = cfg.battery.capacity_kwh * 3.6e6
    # the battery: chemical energy drawn = SOC drop x capacity (SOC is energy-based; the SOC
    # is one sum of 3e5 small steps from 0.9, so its round-off is relative to the capacity)
    assert e['battery'] == pytest.approx((cfg.battery.initial_soc - res.battery_soc[-1])
                                         * cap_j, abs=1e-11 * cap_j)
    # = electrical work at the motor + motor/inverter loss + resistive loss + accessories
    assert e['battery'] == pytest.approx(e['source'] + e['motor'] + e['battery_resistive']
                                         + e['aux'], abs=TANK_ROUND_OFF * scale)
    chain = e['battery'] - e['motor'] - e['battery_resistive'] - e['aux'] \
        - sum(e[k] for k in LOSSES)
    assert chain == pytest.approx(e['stored'], abs=CHAIN_ROUND_OFF * scale)
    assert e['regen'] > 0.0 and e['motor'] > 0.0 and e['battery_resistive'] > 0.0
    assert e['fuel'] == 0.0


def steady_third_gear(**flat):
    base = {'gearbox.mode': 'manual', 'initial.speed': 15.0, 'initial.gear': 3,
            'tyre.model': 'rigid', 'engine.fuel_cutoff_rpm': 0.0,
            'engine.idle_fuel_g_per_s': 0.0, 'electrical.aux_power_w': 0.0}
    base.update(flat)
    cfg = config_from_flat(base, load_config(config_path('sedan.yaml')))
    pedals = PedalCycle(time_s=[0.0, 20.0], throttle=[0.3, 0.3], brake=[0.0, 0.0],
                        gear=[3, 3], road_grade=[0.0, 0.0])
    return cfg, pedals


def test_constant_bsfc_through_the_simulator_is_bsfc_times_engine_work():
    bsfc = 260.0
    speeds = [800.0, 3000.0, 6500.0]
    torques = [20.0, 100.0, 220.0]
    cfg, pedals = steady_third_gear(**{'engine.bsfc_speeds_rpm': speeds,
                                       'engine.bsfc_torques_nm': torques,
                                       'engine.bsfc_g_per_kwh': [bsfc] * 9})
    res = simulate(cfg, pedals)
    work = res.energy['source']
    assert work > 0.0
    assert res.fuel_g[-1] == pytest.approx(bsfc * work / 3.6e6, rel=1e-12)


def test_willans_line_through_the_simulator():
    e, tf, p0 = 0.36, 9.0, 350.0
    cfg, pedals = steady_third_gear(**{'engine.fuel_model': 'willans',
                                       'engine.fuel_willans_efficiency': e,
                                       'engine.fuel_willans_friction_nm': tf,
                                       'engine.fuel_willans_offset_w': p0})
    sim = Simulator(cfg)
    sim.advance(20000, 0.3, 0.0, 3, 0.0)
    st = sim.state
    lhv = FUELS['petrol'].lhv_j_per_kg
    # (work + T_f x engine angle + P_0 t) / (e LHV): the closed form of the line
    oracle = (sim.energy()['source'] + tf * st.engine_angle_rad + p0 * 20.0) / (e * lhv) * 1e3
    assert st.fuel_g == pytest.approx(oracle, rel=1e-9)


def test_empty_battery_gives_no_drive_torque_and_full_battery_no_regeneration():
    empty = ev(**{'battery.soc_min': 0.1, 'battery.initial_soc': 0.1,
                  'electrical.aux_power_w': 0.0})
    res = simulate(empty, PedalCycle(time_s=[0.0, 5.0], throttle=[1.0, 1.0],
                                     brake=[0.0, 0.0], gear=[1, 1], road_grade=[0.0, 0.0]))
    assert res.speed_m_per_s.max() < 1e-6                 # nothing to drive with
    full = ev(**{'battery.soc_max': 0.9, 'battery.initial_soc': 0.9, 'initial.speed': 20.0,
                 'initial.gear': 1, 'electrical.aux_power_w': 0.0,
                 'motor.loss_c_w': 0.0, 'motor.loss_ki_w_per_rad_per_s': 0.0,
                 'motor.loss_kw_w_per_rad2_per_s2': 0.0})
    res = simulate(full, PedalCycle(time_s=[0.0, 8.0], throttle=[0.0, 0.0], brake=[0.4, 0.4],
                                    gear=[1, 1], road_grade=[0.0, 0.0]))
    assert res.speed_m_per_s[-1] < 0.5 < res.speed_m_per_s[0]
    assert res.energy['regen'] == 0.0             # a full battery takes nothing
    assert res.battery_soc[-1] == pytest.approx(0.9, abs=1e-12)


def test_discharge_current_limit_caps_battery_power():
    i_max, r = 120.0, 0.08
    cfg = ev(**{'battery.max_discharge_current_a': i_max})
    res = simulate(cfg, PedalCycle(time_s=[0.0, 10.0], throttle=[1.0, 1.0], brake=[0.0, 0.0],
                                   gear=[1, 1], road_grade=[0.0, 0.0]))
    free = simulate(ev(), PedalCycle(time_s=[0.0, 10.0], throttle=[1.0, 1.0],
                                     brake=[0.0, 0.0], gear=[1, 1], road_grade=[0.0, 0.0]))
    v_max = max(cfg.battery.ocv_v)
    assert res.battery_power_w.max() <= v_max * i_max - i_max ** 2 * r + 1e-6
    assert res.speed_m_per_s[-1] < 0.8 * free.speed_m_per_s[-1]


def test_target_coefficients_give_f0_f1_f2_on_a_level_road():
    f0, f1, f2 = 140.0, 1.2, 0.41
    cfg = config_from_flat({'road_load.mode': 'coefficients', 'road_load.f0_n': f0,
                            'road_load.f1_n_per_m_per_s': f1, 'road_load.f2_n_per_m2_per_s2': f2},
                           load_config(config_path('sedan.yaml')))
    v = np.array([0.5, 5.0, 13.9, 27.8, 40.0])
    np.testing.assert_allclose(road_load_n(cfg, v), f0 + f1 * v + f2 * v * v, rtol=1e-14)
    # grade still applies: m g sin(theta)
    g = cfg.environment.gravity_m_per_s2
    grade = 0.05
    th = np.arctan(grade)
    np.testing.assert_allclose(road_load_n(cfg, 20.0, grade),
                               (f0 + f1 * 20.0) * np.cos(th) + f2 * 400.0
                               + cfg.vehicle.mass_kg * g * np.sin(th), rtol=1e-14)


@pytest.mark.parametrize('k', [1, 4, 13])
def test_a_launch_caught_by_the_stop_books_the_motor_at_its_own_speed(k):
    # The EV on the UDDS, error-controlled, its mass changed in the 12th digit (each k a run
    # whose launch at 510 s or 959 s a macro step catches as coming to rest: the wheels spun
    # up inside the step, then the stop zeroed the locked motor). Before the fix, the battery's
    # booking took the motor's mean speed as half its start speed: a mean torque of 1e6 N m,
    # 31.6 GW at the battery, motor loss +48.6 % (k = 1), +13.3 % (4), +35757 % (13).
    # Oracles: the battery can never draw more than the motor's rated power plus its loss
    # polynomial at the rated torque and the top speed, plus the accessories (config numbers,
    # by hand); and the motor loss of the run is the fixed 1 kHz run's within the 0.1 %
    # (that run steps every 1 ms, so no stop swallows a launch's spin-up).
    from vehicle_longdyn.api import drive_cycle
    base = load_config(config_path('ev.yaml'))
    cfg = config_from_flat({'vehicle.mass': base.vehicle.mass_kg * (1.0 + 1e-12 * k)}, base)
    m = cfg.motor
    w_top = m.max_rpm * 2.0 * np.pi / 60.0
    loss_top = (m.loss_kc_w_per_nm2 * m.max_torque_nm ** 2 + m.loss_ki_w_per_rad_per_s * w_top
                + m.loss_kw_w_per_rad2_per_s2 * w_top ** 2 + m.loss_c_w)
    bound_w = m.max_power_w + loss_top + cfg.electrical.aux_power_w
    run = drive_cycle(cfg, 'udds')
    assert np.max(np.abs(run.result['battery_power_w'])) <= bound_w
    ref = drive_cycle(cfg, 'udds', physics_rate_hz=1000.0).result.energy['motor']
    assert run.result.energy['motor'] == pytest.approx(ref, rel=1e-3)
