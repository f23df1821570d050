"""Dissipative torques and tyre forces that the kernel fuzz (issue 14 item 4) broke, against
hand calculations written out here.

* Dry friction stops, never reverses: the driveline's speed-independent drag ``D`` at the
  wheels decelerates a coasting car by ``D / (r m_eq)`` until it stops, and a drag that would
  stop it within one step stops it exactly (the explicit step reversed a 1 kg car from
  10 m/s to -23 m/s: energy from nowhere).
* The viscous drag ``K w`` is implicit: coasting, ``v_{k+1} = v_k / (1 + dt K / (r^2 m))``
  (the explicit step's factor ``1 - dt K / (r^2 m)`` goes negative at 100 Hz here), and it
  converges to ``v0 exp(-K t / (r^2 m))``.
* Engine braking is dry friction too: a light car in gear with a huge closed-throttle torque
  stops and never rolls backwards; with brush tyres it slides and then creeps exactly as the
  closed forms say, and no tyre pushes against its own slip.
* A tyre never pushes harder than its peak ``n D(Fz / n)``, whatever the torque step.
* The brush tyre at the smallest friction the ranges allow gives finite forces.
"""

import math
import pathlib

import numpy as np
import pytest

from vehicle_longdyn.io.config import config_from_flat, ConfigError, load_config
from vehicle_longdyn.physics.model import constant_inputs, simulate

ROOT = pathlib.Path(__file__).resolve().parents[1]
# an EV with no road load, no rotating inertia, no regeneration: only the driveline drags
BARE_EV = {'vehicle.mass': 1.0, 'rolling_resistance.f0': 0.0, 'rolling_resistance.f1': 0.0,
           'vehicle.drag_coefficient': 0.0, 'wheels.front_axle_inertia': 0.0,
           'wheels.rear_axle_inertia': 0.0, 'gearbox.output_inertia': 0.0,
           'motor.inertia': 0.0, 'motor.regen': False, 'tyre.model': 'rigid',
           'initial.speed': 10.0, 'initial.gear': 1}


def cfg(name, **flat):
    return config_from_flat(flat, load_config(str(ROOT / 'config' / f'{name}.yaml')))


def coast(c, rate, seconds=0.5):
    return simulate(c, constant_inputs(seconds, throttle=0.0, gear=1), physics_rate_hz=rate,
                    output_rate_hz=rate)


def energy_residual(e):
    losses = sum(e[k] for k in ('driveline', 'clutch', 'tyre', 'brake', 'rolling', 'aero',
                                'stop'))
    return abs(e['stored'] - (e['source'] - losses))


@pytest.mark.parametrize('rate', (100.0, 1000.0))
@pytest.mark.parametrize('drag_nm', (0.5, 1000.0))
def test_dry_driveline_drag_decelerates_uniformly_and_stops_without_reversing(rate, drag_nm):
    c = cfg('ev', **BARE_EV, **{'driveline.other_drag_torque': drag_nm})
    r, m, v0 = c.vehicle.wheel_radius_m, c.vehicle.mass_kg, 10.0
    decel = drag_nm / (r * m)                    # D / (r m_eq), m_eq = m (no inertia)
    res = coast(c, rate)
    assert np.all(res.speed_m_per_s >= 0.0) and np.all(np.diff(res.speed_m_per_s) <= 0.0)
    t_stop = v0 / decel
    moving = res.time_s < t_stop - 1.5 / rate
    np.testing.assert_allclose(res.speed_m_per_s[moving], v0 - decel * res.time_s[moving],
                               rtol=1e-9,
                               atol=1e-9)
    assert np.all(res.speed_m_per_s[res.time_s >= t_stop + 1.0 / rate] == 0.0)
    # what the drag dissipated is the kinetic energy lost, booked as driveline loss
    lost = 0.5 * m * (v0 ** 2 - res.speed_m_per_s[-1] ** 2)
    assert res.energy['driveline'] + res.energy['stop'] == pytest.approx(lost, rel=1e-9)
    assert energy_residual(res.energy) < 1e-9 * 0.5 * m * v0 ** 2


@pytest.mark.parametrize('rate', (100.0, 1000.0))
def test_viscous_driveline_drag_is_implicit(rate):
    k = 10.0                                      # N m s/rad at the wheels
    c = cfg('ev', **BARE_EV, **{'driveline.other_viscous_coefficient': k})
    r, m, v0, dt = c.vehicle.wheel_radius_m, c.vehicle.mass_kg, 10.0, 1.0 / rate
    res = coast(c, rate, seconds=0.05)
    factor = 1.0 / (1.0 + dt * k / (r * r * m))  # implicit Euler of m v' = -K v / r^2
    expected = v0 * factor ** np.arange(len(res.time_s))
    np.testing.assert_allclose(res.speed_m_per_s, expected, rtol=1e-9)
    assert np.all(res.speed_m_per_s > 0.0)
    assert energy_residual(res.energy) < 1e-9 * 0.5 * m * v0 ** 2


def test_viscous_drag_converges_to_the_exponential():
    k = 10.0
    c = cfg('ev', **BARE_EV, **{'driveline.other_viscous_coefficient': k})
    r, m = c.vehicle.wheel_radius_m, c.vehicle.mass_kg
    res = coast(c, 100000.0, seconds=0.02)
    exact = 10.0 * np.exp(-k * res.time_s / (r * r * m))
    assert np.max(np.abs(res.speed_m_per_s - exact)) < 2e-3 * 10.0


@pytest.mark.parametrize('tyre', ('rigid', 'magic_formula'))
@pytest.mark.parametrize('rate', (100.0, 1000.0))
def test_engine_braking_on_a_light_car_stops_it_and_never_rolls_it_back(tyre, rate):
    """5 kg sedan in first gear, closed throttle, motoring torque 1e4 N m: the dry friction of
    the engine stops the wheels, the car then slides towards rest; |v| never grows."""
    c = cfg('sedan', **{'vehicle.mass': 5.0, 'engine.friction_k0': 1e4, 'tyre.model': tyre,
                        'initial.speed': 10.0, 'initial.gear': 1, 'engine.idle_rpm': 0.0,
                        'engine.launch_rpm': 0.0, 'engine.fuel_model': 'none'})
    res = coast(c, rate, seconds=2.0)
    assert np.all(np.isfinite(res.speed_m_per_s)) and np.all(res.speed_m_per_s >= 0.0)
    assert np.all(np.diff(res.speed_m_per_s) <= 1e-12)
    if tyre == 'rigid':
        assert res.speed_m_per_s[-1] == 0.0
    else:
        # the engine holds nothing at rest (no static motoring torque): the road spins the
        # wheels up again and the car creeps to rest on the regularised slip
        assert res.speed_m_per_s[-1] < 0.2
    scale = 0.5 * c.vehicle.mass_kg * 10.0 ** 2 + abs(res.energy['source'])
    assert energy_residual(res.energy) < 1e-9 * scale


def _brush_force_n(mu, c, fz, sigma):
    """One brush tyre, parabolic pressure (Pacejka ch. 3), written out here: theta = c / 3 mu,
    F = c Fz sigma (1 - theta |sigma| + theta^2 sigma^2 / 3) up to sliding, mu Fz beyond."""
    theta = c / (3.0 * mu)
    a = abs(sigma)
    if theta * a >= 1.0:
        return math.copysign(mu * fz, sigma)
    return c * fz * sigma * (1.0 - theta * a + theta * theta * a * a / 3.0)


@pytest.mark.parametrize('rate', (100.0, 1000.0))
def test_brush_engine_braking_on_a_light_car_stops_it_without_rolling_back(rate):
    """5 kg FWD sedan, brush tyres, first gear, closed throttle, motoring torque 1e4 N m, no
    road load: the engine locks the front wheels, the rear wheels (1.5 kg m^2, heavier than
    the car at the rim) keep spinning and push. By hand, with phi the static front share,
    mu the brush friction, h / L the load transfer:

    * both axles sliding: ``m a = mu (Fz_r - Fz_f)``, ``Fz_f = m g phi - m a h / L``, so
      ``a = mu g (1 - 2 phi) / (1 - 2 mu h / L)``; the rear wheel ``J w' = -r mu Fz_r``;
    * then the locked front tyre holds against the rear's ``mu m g (1 - phi)`` on its
      regularised slip ``S = (r w - v) / V_EPS`` (V_EPS = 0.5 m/s, docs/model.md): the car
      creeps at the speed where the brush force at ``sigma = S / (1 + S)`` equals that;
    * the car never rolls back, and no tyre pushes against its own slip
      (``F (r w - v) >= 0``: the relaxed slip lagging through zero did, 0.05 m/s backwards).
    """
    c = cfg('sedan', **{'vehicle.mass': 5.0, 'engine.friction_k0': 1e4, 'tyre.model': 'brush',
                        'initial.speed': 10.0, 'initial.gear': 1, 'engine.idle_rpm': 0.0,
                        'engine.launch_rpm': 0.0, 'engine.fuel_model': 'none',
                        'rolling_resistance.f0': 0.0, 'rolling_resistance.f1': 0.0,
                        'vehicle.drag_coefficient': 0.0})
    res = coast(c, rate, seconds=3.0)
    veh, g, r = c.vehicle, c.environment.gravity_m_per_s2, c.vehicle.wheel_radius_m
    m, phi, hl = veh.mass_kg, veh.front_axle_load_fraction, veh.cg_height_m / veh.wheelbase_m
    mu, stiff = c.tyre.brush_mu, c.tyre.brush_slip_stiffness
    assert np.all(res.speed_m_per_s >= 0.0), res.speed_m_per_s.min()
    a = mu * g * (1.0 - 2.0 * phi) / (1.0 - 2.0 * mu * hl)
    sliding = (res.speed_m_per_s > 1.0) & (res.time_s > 0.5)   # the rear slides from ~0.3 s on
    assert sliding.sum() > 1.5 * rate
    np.testing.assert_allclose(res.acceleration_m_per_s2[sliding], a, rtol=1e-6)
    fz_r = m * g * (1.0 - phi) + m * a * hl
    w_dot = -r * mu * fz_r / c.wheels.rear_axle_inertia_kg_m2
    np.testing.assert_allclose(np.diff(res.rear_wheel_speed_rad_per_s)[sliding[1:]] * rate, w_dot,
                               rtol=1e-6)
    # the creep: front brush force at the regularised slip = the rear's sliding force
    push = mu * m * g * (1.0 - phi)
    lo, hi = 0.0, 1.0                       # |S| by bisection
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if _brush_force_n(mu, stiff, m * g * phi, mid / (1.0 - mid)) < push:
            lo = mid
        else:
            hi = mid
    # v = r w - V_EPS S; the engine's dry friction lets the front wheel tick (0 and a few
    # 1e-4 rad/s on alternate steps): its mean over the last 0.1 s
    v_creep = 0.5 * lo + r * np.mean(res.front_wheel_speed_rad_per_s[-int(rate) // 10:])
    assert res.speed_m_per_s[-1] == pytest.approx(v_creep, rel=1e-2)
    # the rear still slides
    assert res.rear_wheel_speed_rad_per_s[-1] * r > 10.0 * res.speed_m_per_s[-1]
    for f, w in ((res.front_tyre_force_n, res.front_wheel_speed_rad_per_s),
                 (res.rear_tyre_force_n, res.rear_wheel_speed_rad_per_s)):
        assert np.all(f * (r * w - res.speed_m_per_s) >= -1e-9)
    scale = 0.5 * m * 10.0 ** 2 + abs(res.energy['source'])
    assert energy_residual(res.energy) < 1e-9 * scale


def _mf_peak_n(t, fz_n, n):
    """n D(Fz / n), D = (a1 Fz^2 + a2 Fz) with Fz in kN per tyre (Bakker et al. 1987)."""
    fz = fz_n / n / 1000.0
    return n * max(t.mf_a1 * fz * fz + t.mf_a2 * fz, 0.0)


@pytest.mark.parametrize('rate', (100.0, 1000.0))
@pytest.mark.parametrize('mass', (5.0, 40.0))
def test_a_torque_step_never_pushes_a_tyre_past_its_peak(rate, mass):
    """Full throttle in first gear from rest and a full brake at speed on a light car: the
    tangent of the slip curve at the step start would carry the force far past the peak."""
    c = cfg('sedan', **{'vehicle.mass': mass, 'brakes.max_torque': 1e6, 'initial.speed': 20.0,
                        'initial.gear': 1})
    n_f, n_r = c.vehicle.tyres_per_axle
    for throttle, brake in ((1.0, 0.0), (0.0, 1.0)):
        res = simulate(c, constant_inputs(1.0, throttle=throttle, brake=brake, gear=1),
                       physics_rate_hz=rate, output_rate_hz=rate)
        peak_f = np.array([_mf_peak_n(c.tyre, fz, n_f) for fz in res.front_normal_load_n])
        peak_r = np.array([_mf_peak_n(c.tyre, fz, n_r) for fz in res.rear_normal_load_n])
        moving = res.speed_m_per_s > 0.0
        assert np.all(np.abs(res.front_tyre_force_n[moving]) <= peak_f[moving] * (1 + 1e-9))
        assert np.all(np.abs(res.rear_tyre_force_n[moving]) <= peak_r[moving] * (1 + 1e-9))
        assert np.all(np.isfinite(res.speed_m_per_s))


def test_brush_tyre_at_the_smallest_friction_gives_finite_forces():
    from vehicle_longdyn.physics.tyres import brush
    tiny = 5e-324 * 0.01                            # brush_mu > 0 times friction_scale 0.01
    for sigma in (0.0, 1e-300, 0.1, -0.1, 1.0):
        f, k = brush.force_sigma(tiny, 30.0, sigma, 4000.0)
        assert math.isfinite(f) and math.isfinite(k) and abs(f) <= tiny * 4000.0 + 1e-300
    f, k = brush.force_sigma(1.0, 30.0, 0.0, 4000.0)
    assert f == 0.0 and k == 30.0 * 4000.0             # slope C_x = c Fz at zero slip
    c = cfg('sedan', **{'tyre.model': 'brush', 'tyre.brush_mu': 5e-324,
                        'road.friction_scale': 0.01, 'initial.speed': 10.0, 'initial.gear': 2})
    res = simulate(c, constant_inputs(2.0, throttle=1.0, gear=2), physics_rate_hz=1000.0,
                   output_rate_hz=100.0)
    assert np.all(np.isfinite(res.speed_m_per_s)) and np.all(np.isfinite(res.tractive_force_n))


@pytest.mark.parametrize('speeds', [(1000.0, 1000.5, 6000.0), (0.0, 1e-281, 6000.0)])
def test_full_load_table_speeds_closer_than_one_rpm_are_refused_in_one_line(speeds):
    base = load_config(str(ROOT / 'config' / 'sedan.yaml'))
    with pytest.raises(ConfigError) as info:
        config_from_flat({'engine.wot_speeds_rpm': list(speeds),
                          'engine.wot_torques': [150.0, 200.0, 160.0]}, base)
    msg = str(info.value)
    assert '\n' not in msg and 'engine.wot_speeds_rpm' in msg and 'at least 1 rpm apart' in msg


def test_a_step_of_exactly_one_rpm_in_the_full_load_table_runs():
    c = cfg('sedan', **{'engine.wot_speeds_rpm': [0.0, 1.0, 6000.0],
                        'engine.wot_torques': [-1e5, 1e5, 160.0], 'engine.fuel_model': 'none'})
    res = simulate(c, constant_inputs(2.0, throttle=1.0, gear=1), physics_rate_hz=1000.0,
                   output_rate_hz=100.0)
    assert np.all(np.isfinite(res.speed_m_per_s)) and res.speed_m_per_s[-1] > 0.0
