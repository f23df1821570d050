"""Cycle and phase consumption figures against hand calculations on known series."""

import numpy as np
import pytest

from vehicle_longdyn.analysis.consumption import consumption, format_consumption, phases_of


def test_fuel_figures_per_phase_by_hand():
    t = np.arange(0.0, 1800.01, 0.5)
    v = np.where(t < 589.0, 5.0, 20.0)                       # m/s, two speeds
    d = np.concatenate([[0.0], np.cumsum(0.5 * v[:-1])])       # speed held over each 0.5 s
    f = 0.5 * t                                                # 0.5 g/s throughout
    rows = consumption(t, d, fuel_g=f, fuel_type='diesel',
                       phases=phases_of('wltc_class3b', 1800.0))
    assert [r.name for r in rows] == ['cycle', 'low', 'medium', 'high', 'extra_high']
    low = rows[1]
    km = 589.0 * 5.0 / 1000.0
    litres = 0.5 * 589.0 / 832.5                               # density 0.8325 kg/L
    assert low.distance_km == pytest.approx(km)
    assert low.l_per_100km == pytest.approx(100.0 * litres / km)
    assert low.co2_g_per_km == pytest.approx(litres * 0.8325 * 43.0 * 74.1 / km)
    whole = rows[0]
    assert whole.fuel_g == pytest.approx(900.0)
    assert whole.distance_km == pytest.approx(sum(r.distance_km for r in rows[1:]))
    assert whole.battery_wh is None


def test_battery_figures_at_the_battery_and_the_plug():
    t = np.linspace(0.0, 1369.0, 13691)
    d = 10.0 * t
    e = 1500.0 * t                                             # 1.5 kW net from the battery
    rows = consumption(t, d, battery_energy_j=e, charger_efficiency=0.88,
                       phases=phases_of('udds', 1369.0))
    assert [r.name for r in rows] == ['cycle', 'cold_transient', 'stabilized']
    for r in rows:
        assert r.battery_wh_per_km == pytest.approx(1500.0 / 10.0 / 3.6)   # Wh per km
        assert r.plug_wh_per_km == pytest.approx(1500.0 / 10.0 / 3.6 / 0.88)
        assert r.l_per_100km is None
    assert rows[2].start_s == 505.0 and rows[2].end_s == 1369.0
    text = format_consumption(rows)
    assert '41.7 Wh/km at the battery' in text and 'stabilized 505-1369 s' in text


def test_us06_city_is_its_two_spans_and_highway_the_middle():
    # EPA's US06 bags: city 0-130 s and 495 s to the end, highway 130-495 s; a car at
    # 10 m/s in the city and 30 m/s on the highway burning 1 g/s and 3 g/s
    t = np.arange(0.0, 600.01, 0.25)
    on_highway = (t >= 130.0) & (t < 495.0)
    v = np.where(on_highway, 30.0, 10.0)
    rate = np.where(on_highway, 3.0, 1.0)
    d = np.concatenate([[0.0], np.cumsum(0.25 * v[:-1])])
    f = np.concatenate([[0.0], np.cumsum(0.25 * rate[:-1])])
    rows = consumption(t, d, fuel_g=f, phases=phases_of('us06', 600.0))
    assert [r.name for r in rows] == ['cycle', 'city', 'highway']
    cycle, city, highway = rows
    city_s, highway_s = 130.0 + 105.0, 365.0
    assert city.spans == ((0.0, 130.0), (495.0, 600.0))
    assert (city.start_s, city.end_s) == (0.0, 600.0)
    assert city.distance_km == pytest.approx(10.0 * city_s / 1000.0)
    assert city.fuel_g == pytest.approx(city_s)
    assert highway.distance_km == pytest.approx(30.0 * highway_s / 1000.0)
    assert highway.fuel_g == pytest.approx(3.0 * highway_s)
    # petrol 0.7475 kg/L: g per km / 747.5 g/L x 100
    assert city.l_per_100km == pytest.approx(1.0 / 10.0 * 1000.0 / 747.5 * 100.0)
    assert highway.l_per_100km == pytest.approx(3.0 / 30.0 * 1000.0 / 747.5 * 100.0)
    assert cycle.fuel_g == pytest.approx(city.fuel_g + highway.fuel_g)
    assert 'city 0-130+495-600 s 2.350 km' in format_consumption(rows)
    assert city.as_dict()['spans'] == [[0.0, 130.0], [495.0, 600.0]]


def test_phases_of_clips_and_knows_only_shipped_cycles():
    assert phases_of('hwfet', 765.0) == ()
    assert phases_of('mine', 100.0) == ()
    assert phases_of('nedc', 900.0) == (('urban', 0.0, 780.0), ('extra_urban', 780.0, 900.0))


def test_no_distance_gives_no_per_km_figure_and_bad_charger_efficiency_is_one_line():
    rows = consumption([0.0, 10.0], [0.0, 0.0], fuel_g=[0.0, 2.0])
    assert rows[0].l_per_100km is None and rows[0].fuel_g == 2.0
    with pytest.raises(ValueError, match='charger_efficiency = 0 is invalid: allowed > 0'):
        consumption([0.0, 1.0], [0.0, 1.0], battery_energy_j=[0.0, 1.0],
                    charger_efficiency=0)


def _steady_config(name, **flat):
    from conftest import config_path
    from vehicle_longdyn.io.config import config_from_flat, load_config
    return config_from_flat(flat, load_config(config_path(name)))


def test_steady_speed_consumption_closed_forms():
    from vehicle_longdyn.analysis.consumption import steady_speed_consumption
    bsfc, eta = 250.0, 0.93
    cfg = _steady_config('sedan.yaml', **{
        'engine.bsfc_speeds_rpm': [800.0, 6500.0], 'engine.bsfc_torques_nm': [10.0, 220.0],
        'engine.bsfc_g_per_kwh': [bsfc] * 4, 'electrical.aux_power_w': 0.0,
        'driveline.efficiency_gearbox': [eta], 'driveline.efficiency_final_drive': 1.0,
        'driveline.efficiency_other': 1.0})
    m, g = cfg.vehicle.mass_kg, cfg.environment.gravity_m_per_s2
    rho = 101325.0 / (287.05 * 288.15)                        # p / (R T), the sedan's air
    c = 0.5 * rho * cfg.vehicle.drag_coefficient * cfg.vehicle.frontal_area_m2
    for row in steady_speed_consumption(cfg):
        v = row.speed_km_per_h / 3.6
        f_r = (cfg.rolling_resistance.f0 + cfg.rolling_resistance.f1_s_per_m * v) * m * g \
            + c * v * v
        assert row.road_load_n == pytest.approx(f_r, rel=1e-12)
        fuel_g_per_s = bsfc * f_r * v / eta / 3.6e6          # BSFC x engine power
        litres_per_km = fuel_g_per_s / 747.5 / v * 1000.0    # 0.7475 kg/L
        assert row.l_per_100km == pytest.approx(100.0 * litres_per_km, rel=1e-9)
        assert row.co2_g_per_km == pytest.approx(litres_per_km * 0.7475 * 44.3 * 69.3,
                                                 rel=1e-9)


def test_steady_speed_consumption_of_a_lossless_electric_drive():
    from vehicle_longdyn.analysis.consumption import steady_speed_consumption
    cfg = _steady_config('ev.yaml', **{
        'motor.loss_kc_w_per_nm2': 0.0, 'motor.loss_ki_w_per_rad_per_s': 0.0,
        'motor.loss_kw_w_per_rad2_per_s2': 0.0, 'motor.loss_c_w': 0.0,
        'battery.resistance_ohm': 0.0, 'electrical.aux_power_w': 500.0,
        'electrical.charger_efficiency': 0.85})
    eta = cfg.gear_efficiency(1)
    for row in steady_speed_consumption(cfg, (30.0, 100.0)):
        v = row.speed_km_per_h / 3.6
        watts = row.road_load_n * v / eta + 500.0            # wheels / driveline + accessories
        assert row.battery_w == pytest.approx(watts, rel=1e-12)
        assert row.battery_wh_per_km == pytest.approx(watts / v / 3.6, rel=1e-12)
        assert row.plug_wh_per_km == pytest.approx(watts / v / 3.6 / 0.85, rel=1e-12)
