"""Energy components on their own: fuel (BSFC map, Willans line, cut-off, idle), motor losses,
battery; and the map readers' one-line errors.

Oracles are independent of the package's map code: closed forms evaluated here, scipy's
RegularGridInterpolator on grids built here from the same breakpoints, numpy.roots for the
battery quadratic.
"""

import math

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

from vehicle_longdyn.physics import battery as B
from vehicle_longdyn.physics import fuel as F
from vehicle_longdyn.physics import maps as MP
from vehicle_longdyn.physics import motor_loss as M
from vehicle_longdyn.physics.params import ParameterError

RPM = 2.0 * math.pi / 60.0
RTOL = 1e-12          # same arithmetic in a different order: round-off only

SPEEDS_RPM = (800.0, 1500.0, 2500.0, 3500.0, 4500.0, 6500.0)
TORQUES_NM = (10.0, 40.0, 80.0, 120.0, 160.0, 210.0)
# a plausible bowl: best 240 g/kWh near 2500 rpm / 160 N m, high at light load
BSFC = tuple(float(240.0 + 0.2 * (s / 100.0 - 25.0) ** 2 + 3000.0 / t)
             for s in SPEEDS_RPM for t in TORQUES_NM)


def _points(n, seed=1):
    rng = np.random.default_rng(seed)
    w = rng.uniform(SPEEDS_RPM[0], SPEEDS_RPM[-1], n) * RPM
    t = rng.uniform(0.0, TORQUES_NM[-1], n)
    return w, t


def test_fuel_properties_follow_from_the_cited_factors():
    # IPCC 2006 vol. 2 t1.2 / t1.4: 44.3 MJ/kg and 69.3 g CO2/MJ (petrol),
    # 43.0 MJ/kg and 74.1 g/MJ (diesel); EN 228 / EN 590 mid-range densities
    petrol, diesel = F.FUELS['petrol'], F.FUELS['diesel']
    assert petrol.co2_g_per_l == pytest.approx(0.7475 * 44.3 * 69.3, rel=1e-12)
    assert diesel.co2_g_per_l == pytest.approx(0.8325 * 43.0 * 74.1, rel=1e-12)
    assert petrol.lhv_j_per_kg == 44.3e6 and diesel.lhv_j_per_kg == 43.0e6
    # the well-known per-litre figures: about 2.3 kg/L petrol, 2.65 kg/L diesel
    assert 2250.0 < petrol.co2_g_per_l < 2400.0 and 2600.0 < diesel.co2_g_per_l < 2700.0
    # carbon: 12.011 / 44.009 of the CO2; the IPCC factors imply 84 % (petrol), 87 % (diesel)
    for fuel in (petrol, diesel):
        assert 0.83 < fuel.co2_g_per_g * 12.011 / 44.009 < 0.88


def test_constant_bsfc_gives_bsfc_times_power_exactly():
    bsfc = 250.0
    tab = F.pack_fuel_table(SPEEDS_RPM, TORQUES_NM, [bsfc] * 36)
    w, t = _points(500)
    got = np.array([F.bsfc_fuel_rate(tab, 0, wi, ti) for wi, ti in zip(w, t)])
    np.testing.assert_allclose(got, bsfc * t * w / 3.6e6, rtol=1e-12, atol=1e-15)


def test_bsfc_map_is_bilinear_in_fuel_flow_as_scipy_on_the_same_breakpoints():
    ws = np.asarray(SPEEDS_RPM) * RPM
    ts = np.asarray(TORQUES_NM)
    flow = np.asarray(BSFC).reshape(6, 6) * ts[None, :] * ws[:, None] / 3.6e6   # g/s
    zero = flow[:, 0] - (flow[:, 1] - flow[:, 0]) / (ts[1] - ts[0]) * ts[0]     # to T = 0
    grid = np.column_stack([np.maximum(zero, 0.0), flow])
    oracle = RegularGridInterpolator((ws, np.concatenate([[0.0], ts])), grid, method='linear')
    tab = F.pack_fuel_table(SPEEDS_RPM, TORQUES_NM, BSFC)
    w, t = _points(500, seed=2)
    got = np.array([F.bsfc_fuel_rate(tab, 0, wi, ti) for wi, ti in zip(w, t)])
    np.testing.assert_allclose(got, oracle(np.column_stack([w, t])), rtol=RTOL, atol=1e-15)
    # at the breakpoints the flow is the map's BSFC times power
    k = 4
    assert F.bsfc_fuel_rate(tab, 0, ws[2], ts[k]) == pytest.approx(
        BSFC[2 * 6 + k] * ts[k] * ws[2] / 3.6e6, rel=1e-12)
    # negative torque with the throttle open: the zero-load flow
    assert F.bsfc_fuel_rate(tab, 0, ws[1], -30.0) == pytest.approx(max(zero[1], 0.0))


def test_willans_line_closed_form_on_a_constant_power_run():
    e, tf, p0 = 0.38, 12.0, 400.0
    lhv = F.FUELS['diesel'].lhv_j_per_kg
    w, p_brake, duration = 2000.0 * RPM, 30e3, 600.0
    rate = F.fuel_rate(F.FUEL_MODEL_CODE['willans'], np.zeros(1), 0, e, tf, p0, lhv, 0.0,
                       0.0, 0.5, w, p_brake / w)
    fuel_g = rate * duration
    assert fuel_g == pytest.approx((p_brake + tf * w + p0) / e * duration / lhv * 1e3,
                                   rel=1e-12)


def test_overrun_cut_off_and_idle_fuel():
    tab = F.pack_fuel_table(SPEEDS_RPM, TORQUES_NM, BSFC)
    code = F.FUEL_MODEL_CODE['bsfc_map']
    cut_w, idle = 1500.0 * RPM, 0.21

    def rate(throttle, w, t, cutoff=cut_w):
        return F.fuel_rate(code, tab, 0, 0.0, 0.0, 0.0, 1.0, cutoff, idle, throttle, w, t)

    assert rate(0.0, 3000.0 * RPM, -20.0) == 0.0           # overrun above the cut-off speed
    assert rate(0.0, 1500.0 * RPM, -20.0) == 0.0           # at the cut-off speed
    assert rate(0.0, 1400.0 * RPM, -20.0) == idle          # below it: idle flow
    assert rate(0.0, 800.0 * RPM, -15.0) == idle           # idling
    assert rate(0.0, 3000.0 * RPM, -20.0, cutoff=0.0) == idle   # cut-off disabled
    assert rate(0.01, 3000.0 * RPM, 50.0) == F.bsfc_fuel_rate(tab, 0, 3000.0 * RPM, 50.0)
    assert F.fuel_rate(0.0, tab, 0, 0, 0, 0, 1, 0, idle, 1.0, 300.0, 100.0) == 0.0  # none


def _wot(rpm):
    return np.interp(rpm, [800.0, 4000.0, 6500.0], [150.0, 205.0, 170.0])


@pytest.mark.parametrize('speeds, torques, bsfc, needle', [
    ((800.0, 3000.0, 2500.0, 6500.0), (50.0, 210.0), [250.0] * 8,
     'engine.bsfc_speeds_rpm = 2500 at index 2 is invalid: allowed strictly increasing'),
    ((800.0, 6500.0), (50.0, 40.0, 210.0), [250.0] * 6,
     'engine.bsfc_torques_nm = 40 at index 1 is invalid: allowed strictly increasing'),
    ((-100.0, 6500.0), (50.0, 210.0), [250.0] * 4,
     'engine.bsfc_speeds_rpm = -100 at index 0 is out of range: allowed >= 0'),
    ((800.0, 40000.0), (50.0, 210.0), [250.0] * 4,
     'engine.bsfc_speeds_rpm = 40000 at index 1 is out of range: allowed >= 0 and <= 30000'),
    ((800.0, 6500.0), (0.0, 210.0), [250.0] * 4,
     'engine.bsfc_torques_nm = 0 at index 0 is out of range: allowed > 0'),
    ((800.0, 6500.0), (50.0, 210.0), [250.0, -1.0, 250.0, 250.0],
     'engine.bsfc_g_per_kwh = -1 at [0][1] is out of range: allowed > 0'),
    ((800.0, 6500.0), (50.0, 210.0), [250.0] * 3,
     'engine.bsfc_g_per_kwh has 3 values: allowed 2 x 2 = 4'),
    ((800.0, 6500.0), (50.0, 200.0), [250.0] * 4,
     "engine.bsfc_torques_nm = 'max 200' is invalid: allowed a range up to the full-load "
     'torque (205.0 N·m at 4000 rpm)'),
    ((1000.0, 6500.0), (50.0, 210.0), [250.0] * 4,
     "engine.bsfc_speeds_rpm = '1000..6500' is invalid: allowed a range covering "
     'engine.idle_rpm..engine.max_rpm (800..6500) rpm'),
    ((800.0, 6000.0), (50.0, 210.0), [250.0] * 4, 'engine.idle_rpm..engine.max_rpm'),
    ((800.0, float('nan')), (50.0, 210.0), [250.0] * 4,
     'engine.bsfc_speeds_rpm = nan at index 1 is invalid: allowed finite numbers'),
])
def test_bsfc_map_reader_errors_are_one_line(speeds, torques, bsfc, needle):
    with pytest.raises(ParameterError) as err:
        MP.check_bsfc_map(speeds, torques, bsfc, _wot, 800.0, 6500.0)
    msg = str(err.value)
    assert needle in msg and '\n' not in msg


def test_a_valid_bsfc_map_passes():
    MP.check_bsfc_map(SPEEDS_RPM, TORQUES_NM, BSFC, _wot, 800.0, 6500.0)


# ---- motor + inverter -----------------------------------------------------------------
M_SPEEDS = (0.0, 2000.0, 5000.0, 8000.0, 12000.0)
M_TORQUES = (-250.0, -100.0, -20.0, 0.0, 20.0, 100.0, 250.0)
M_ETA = tuple(float(0.97 - 0.05 * abs(t) / 250.0 - 0.10 * math.exp(-s / 1500.0)
                    - 0.06 * math.exp(-abs(t) / 30.0)) for s in M_SPEEDS for t in M_TORQUES)


def test_loss_polynomial():
    kc, ki, kw, c = 0.02, 0.8, 0.002, 150.0
    for t, w in ((100.0, 300.0), (-80.0, 500.0), (0.0, 0.0), (40.0, -200.0)):
        loss = M.motor_loss(0.0, np.zeros(1), 0, kc, ki, kw, c, t, w)
        assert loss == pytest.approx(kc * t * t + ki * abs(w) + kw * w * w + c, rel=1e-14)
        assert M.electrical_power(0.0, np.zeros(1), 0, kc, ki, kw, c, t, w) == \
            pytest.approx(t * w + loss, rel=1e-14)


def test_efficiency_map_losses_as_scipy_on_the_same_breakpoints():
    ws = np.asarray(M_SPEEDS) * RPM
    ts = np.asarray(M_TORQUES)
    eta = np.asarray(M_ETA).reshape(len(ws), len(ts))
    pm = np.abs(ts[None, :] * ws[:, None])
    loss = np.where(ts[None, :] >= 0, pm / eta - pm, pm - pm * eta)
    oracle = RegularGridInterpolator((ws, ts), loss, method='linear')
    tab = M.pack_loss_table(M_SPEEDS, M_TORQUES, M_ETA)
    rng = np.random.default_rng(3)
    w = rng.uniform(0.0, ws[-1], 400)
    t = rng.uniform(-250.0, 250.0, 400)
    got = np.array([M.motor_loss(1.0, tab, 0, 0, 0, 0, 0, ti, wi) for wi, ti in zip(w, t)])
    np.testing.assert_allclose(got, oracle(np.column_stack([w, t])), rtol=RTOL, atol=1e-9)
    # at a breakpoint: motoring P_e = P / eta, generating P_e = P * eta
    i, j_m, j_g = 2, 5, 1
    p_e = M.electrical_power(1.0, tab, 0, 0, 0, 0, 0, ts[j_m], ws[i])
    assert p_e == pytest.approx(ts[j_m] * ws[i] / eta[i, j_m], rel=1e-12)
    p_e = M.electrical_power(1.0, tab, 0, 0, 0, 0, 0, ts[j_g], ws[i])
    assert p_e == pytest.approx(ts[j_g] * ws[i] * eta[i, j_g], rel=1e-12)
    # reverse: the mirror of the forward quadrants
    assert M.motor_loss(1.0, tab, 0, 0, 0, 0, 0, 60.0, -400.0) == \
        M.motor_loss(1.0, tab, 0, 0, 0, 0, 0, -60.0, 400.0)


def test_torque_limits_from_battery_power_solve_the_loss_quadratic():
    kc, ki, kw, c = 0.03, 0.5, 0.001, 200.0
    w, t_env = 600.0, 250.0
    p_max, p_regen = 40e3, 25e3
    t_max, t_min = M.torque_limits(0.0, np.zeros(1), 0, kc, ki, kw, c, w, t_env, p_max,
                                   p_regen)
    const = ki * w + kw * w * w + c
    # k_c T^2 + w T + const = P: the positive root (drive), the root above -w/(2 k_c) (regen)
    roots = np.roots([kc, w, const - p_max])
    assert t_max == pytest.approx(max(roots.real), rel=1e-9)
    roots = np.roots([kc, w, const + p_regen])
    assert t_min == pytest.approx(max(roots.real), rel=1e-9)
    # nothing binds: the envelope
    assert M.torque_limits(0.0, np.zeros(1), 0, kc, ki, kw, c, w, 20.0, 1e9, 1e9) == \
        (20.0, -20.0)
    # no battery power: drive torque 0 (losses are not covered either)
    t_max, t_min = M.torque_limits(0.0, np.zeros(1), 0, kc, ki, kw, c, w, t_env, 0.0, 0.0)
    assert t_max == 0.0 and t_min < 0.0


@pytest.mark.parametrize('speeds, torques, eta, needle', [
    ((0.0, 12000.0), (-250.0, 250.0), [0.9, 0.9, 1.2, 0.9],
     'motor.efficiency = 1.2 at [1][0] is out of range: allowed >= 0.01 and <= 1'),
    ((0.0, 12000.0), (-250.0, 250.0), [0.9, 0.0, 0.9, 0.9],
     'motor.efficiency = 0 at [0][1] is out of range: allowed >= 0.01 and <= 1'),
    ((0.0, 10000.0), (-250.0, 250.0), [0.9] * 4,
     "motor.efficiency_speeds_rpm = '0..10000' is invalid: allowed a range covering "
     '0..motor.max_rpm (12000) rpm'),
    ((0.0, 12000.0), (0.0, 250.0), [0.9] * 4,
     "motor.efficiency_torques_nm = '0..250' is invalid: allowed a range covering "
     '-250..250 N·m (the motor envelope, both quadrants with motor.regen)'),
    ((0.0, 12000.0, 9000.0), (-250.0, 250.0), [0.9] * 6,
     'motor.efficiency_speeds_rpm = 9000 at index 2 is invalid: allowed strictly increasing'),
])
def test_efficiency_map_reader_errors_are_one_line(speeds, torques, eta, needle):
    with pytest.raises(ParameterError) as err:
        MP.check_efficiency_map(speeds, torques, eta, 250.0, 12000.0, True)
    assert needle in str(err.value) and '\n' not in str(err.value)


# ---- battery --------------------------------------------------------------------------
OCV_SOC = (0.0, 0.1, 0.5, 0.9, 1.0)
OCV_V = (300.0, 340.0, 360.0, 385.0, 400.0)


def test_current_solves_the_terminal_power_quadratic():
    for p, v, r in ((20e3, 360.0, 0.1), (-15e3, 350.0, 0.08), (5e3, 300.0, 0.0),
                    (-40e3, 390.0, 0.2)):
        i = B.current_for_power(p, v, r)
        if r > 0.0:
            # R I^2 - V I + P = 0; the physical root is the smaller one in magnitude
            roots = np.roots([r, -v, p]).real
            assert i == pytest.approx(roots[np.argmin(np.abs(roots))], rel=1e-12)
        else:
            assert i == pytest.approx(p / v, rel=1e-15)
        assert (v - i * r) * i == pytest.approx(p, rel=1e-12)
    # beyond the maximum power: the current of maximum power V / (2 R)
    assert B.current_for_power(1e6, 360.0, 0.1) == pytest.approx(1800.0)


def test_ocv_is_linear_between_breakpoints_and_held_outside():
    tab = B.pack_ocv_table(OCV_SOC, OCV_V)
    for soc in (0.0, 0.05, 0.3, 0.77, 0.95, 1.0):
        assert B.open_circuit_voltage(tab, 0, soc) == pytest.approx(
            np.interp(soc, OCV_SOC, OCV_V), rel=1e-14)
    assert B.open_circuit_voltage(tab, 0, -0.1) == 300.0
    assert B.open_circuit_voltage(tab, 0, 1.2) == 400.0


def test_constant_power_without_resistance_drops_soc_by_energy_over_capacity():
    tab = B.pack_ocv_table(OCV_SOC, OCV_V)
    cap_j = 50.0 * B.J_PER_KWH
    soc, p, dt, n = 0.9, 30e3, 0.01, 60000      # 600 s at 30 kW = 5 kWh
    for _ in range(n):
        soc, _, _, _ = B.battery_step(tab, 0, cap_j, 0.0, soc, p, dt)
    assert 0.9 - soc == pytest.approx(p * dt * n / cap_j, rel=1e-9)


def test_resistive_battery_books_chemical_energy_as_terminal_plus_loss():
    tab = B.pack_ocv_table(OCV_SOC, OCV_V)
    cap_j, r = 50.0 * B.J_PER_KWH, 0.12
    soc0 = soc = 0.8
    rng = np.random.default_rng(4)
    e_term = e_loss = 0.0
    for p in rng.uniform(-40e3, 60e3, 5000):
        soc, i, p_chem, loss = B.battery_step(tab, 0, cap_j, r, soc, p, 0.1)
        v = np.interp(soc + p_chem * 0.1 / cap_j, OCV_SOC, OCV_V)   # V_oc at step start
        assert (v - i * r) * i == pytest.approx(p, rel=1e-9, abs=1e-6)
        e_term += p * 0.1
        e_loss += loss * 0.1
    assert (soc0 - soc) * cap_j == pytest.approx(e_term + e_loss, rel=1e-9)
    assert e_loss > 0.0


def test_power_limits_cap_at_the_soc_and_current_limits():
    v, r = 360.0, 0.1
    out, inp = B.power_limits(0.5, v, r, 300.0, 150.0, 0.05, 0.95)
    assert out == pytest.approx(v * 300.0 - 300.0 ** 2 * r)
    assert inp == pytest.approx(v * 150.0 + 150.0 ** 2 * r)
    assert B.power_limits(0.05, v, r, 300.0, 150.0, 0.05, 0.95)[0] == 0.0   # empty
    assert B.power_limits(0.95, v, r, 300.0, 150.0, 0.05, 0.95)[1] == 0.0   # full
    # a current limit above the max-power current: the battery's maximum V^2 / (4 R)
    assert B.power_limits(0.5, v, r, 5000.0, 1.0, 0.0, 1.0)[0] == pytest.approx(v * v / (4 * r))


@pytest.mark.parametrize('soc, ocv, needle', [
    ((0.0, 0.6, 0.5, 1.0), (300.0, 350.0, 360.0, 400.0),
     'battery.ocv_soc = 0.5 at index 2 is invalid: allowed strictly increasing'),
    ((0.0, 1.2), (300.0, 400.0), 'battery.ocv_soc = 1.2 at index 1 is out of range'),
    ((0.0, 1.0), (300.0, -4.0), 'battery.ocv_v = -4 at index 1 is out of range: allowed >= 1'),
    ((0.0, 1.0), (300.0,), 'battery.ocv_v has 1 values: allowed 1 x 2 = 2'),
])
def test_ocv_reader_errors_are_one_line(soc, ocv, needle):
    with pytest.raises(ParameterError) as err:
        MP.check_ocv_curve(soc, ocv)
    assert needle in str(err.value) and '\n' not in str(err.value)
