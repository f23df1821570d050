"""Study files (grid, samples, validation), the Pareto front and restart, without a cluster.

Oracles: grids and Latin hypercube strata counted by hand, a Pareto front picked by hand,
and an uninterrupted serial run for the restarted one.
"""

from __future__ import annotations

import math
import os
import subprocess

import numpy as np
import pyarrow.parquet as pq
import pytest
from scipy.integrate import trapezoid

from vehicle_longdyn.sweeps.plots import pareto_front
from vehicle_longdyn.sweeps.runner import sweep
from vehicle_longdyn.sweeps.store import StoreError
from vehicle_longdyn.sweeps.study import load_study, StudyError

from conftest import CONFIG_DIR, installed_executable

PERF = {'performance': {}}


def study(**keys):
    return dict({'base': 'sedan', 'tasks': PERF}, **keys)


def test_grid_order_values_and_extra_points():
    s = load_study(study(factors={'vehicle': {'mass': [1200, 1400, 1600]},
                                  'gearbox.final_drive': [3.6, 4.1]},
                         points=[{'vehicle.mass': 1500.0, 'initial.gear': 2}]))
    assert s.factors == ('vehicle.mass', 'gearbox.final_drive', 'initial.gear')
    assert len(s.points) == 3 * 2 + 1
    got = [s.factor_values(p) for p in s.points]
    assert [(g['vehicle.mass'], g['gearbox.final_drive']) for g in got[:6]] == [
        (1200.0, 3.6), (1200.0, 4.1), (1400.0, 3.6), (1400.0, 4.1), (1600.0, 3.6), (1600.0, 4.1)]
    assert all(isinstance(g['vehicle.mass'], float) for g in got)        # ints coerced
    assert got[6] == {'vehicle.mass': 1500.0, 'gearbox.final_drive': 4.1, 'initial.gear': 2}
    assert got[0]['initial.gear'] == 0                        # the base value where not set
    assert [p.point_id for p in s.points] == list(range(7))


def test_several_bases_cross_the_grid():
    s = load_study(study(base=['sedan', 'ev'], factors={'vehicle.mass': [1300.0, 1700.0]}))
    assert [(p.base, dict(p.values)['vehicle.mass']) for p in s.points] == [
        ('sedan', 1300.0), ('sedan', 1700.0), ('ev', 1300.0), ('ev', 1700.0)]


def test_latin_hypercube_has_one_sample_per_stratum_and_is_seeded():
    n = 40
    spec = {'n': n, 'seed': 5, 'ranges': {'vehicle.mass': [1000.0, 2000.0],
                                          'vehicle.drag_coefficient': {'uniform': [0.2, 0.4]}}}
    s = load_study(study(samples=spec))
    mass = np.array([dict(p.values)['vehicle.mass'] for p in s.points])
    cd = np.array([dict(p.values)['vehicle.drag_coefficient'] for p in s.points])
    # each of the n equal strata of each range holds exactly one sample
    assert sorted(np.floor((mass - 1000.0) / 1000.0 * n).astype(int)) == list(range(n))
    assert sorted(np.floor((cd - 0.2) / 0.2 * n + 1e-9).astype(int)) == list(range(n))
    again = load_study(study(samples=spec))
    assert [p.values for p in again.points] == [p.values for p in s.points]
    other = load_study(study(samples=dict(spec, seed=6)))
    assert [p.values for p in other.points] != [p.values for p in s.points]
    assert again.signature == s.signature != other.signature


def test_sample_distributions():
    s = load_study(study(samples={'n': 200, 'seed': 1, 'method': 'random', 'ranges': {
        'vehicle.mass': {'normal': [1500.0, 50.0]},
        'vehicle.frontal_area': {'loguniform': [1.5, 3.0]},
        'initial.gear': {'integer': [1, 3]},
        'vehicle.driven_axle': {'choice': ['front', 'rear']}}}))
    vals = [dict(p.values) for p in s.points]
    mass = np.array([v['vehicle.mass'] for v in vals])
    assert abs(mass.mean() - 1500.0) < 4 * 50.0 / math.sqrt(200)           # 4 sigma of a mean
    assert all(1.5 <= v['vehicle.frontal_area'] <= 3.0 for v in vals)
    assert {v['initial.gear'] for v in vals} == {1, 2, 3}
    assert all(isinstance(v['initial.gear'], int) for v in vals)
    assert {v['vehicle.driven_axle'] for v in vals} == {'front', 'rear'}


@pytest.mark.parametrize('keys, words', [
    (dict(factors={'vehicle.mas': [1.0]}), ["'vehicle.mas'"]),
    (dict(factors={'vehicle.mass': [1400.0, -5.0]}), ['vehicle.mass = -5.0', '>= 1']),
    (dict(factors={'gearbox.mode': ['manual', 'cvt']}), ['gearbox.mode', 'cvt', 'manual']),
    (dict(set={'tyre.mf_c': 7.0}), ['tyre.mf_c = 7.0', '<= 2']),
    (dict(samples={'n': 3, 'ranges': {'vehicle.mass': [1000.0, 2e6]}}),
     ['vehicle.mass = 2000000.0', '<= 1e+06']),
    (dict(samples={'n': 0, 'ranges': {'vehicle.mass': [1.0, 2.0]}}), ['samples.n = 0']),
    (dict(samples={'n': 3, 'ranges': {'vehicle.mass': {'gauss': [1.0, 2.0]}}}),
     ['gauss', 'normal']),
    (dict(factors={'vehicle.mass': [1.0]}, samples={'n': 1, 'ranges': {}}), ['not both']),
    (dict(tasks={'launch': {}}), ['tasks.launch: unknown task', 'performance']),
    (dict(tasks={'coastdown': {'runs': 1}}), ['tasks.coastdown.runs = 1', '>= 2']),
    (dict(tasks={'coastdown': {'start_speed_m_per_s': 10.0, 'end_speed_m_per_s': 12.0}}),
     ['end_speed_m_per_s = 12', '< start_speed_m_per_s']),
    (dict(tasks={'drive_cycle': {'cycles': ['nosuchcycle']}}), ['nosuchcycle']),
    (dict(tasks={'drive_cycle': {'cycles': ['udds'], 'rate': 5}}), ['tasks.drive_cycle.rate']),
    (dict(pareto=['performance.time_0_200_s', 'performance.top_speed_m_per_s']),
     ['time_0_200_s']),
    (dict(pareto=['drive_cycle:udds.source_energy_j', 'performance.max_grade']),
     ["'drive_cycle:udds'"]),
    (dict(base='no_such_car'), ['no_such_car']),
    (dict(colour='red'), ["'colour'", 'factors']),
])
def test_bad_study_is_one_line_naming_the_thing(keys, words):
    with pytest.raises(StudyError) as err:
        load_study(study(**keys))
    text = str(err.value)
    assert '\n' not in text
    for word in words:
        assert word in text, (word, text)


def test_pareto_front_by_hand():
    #          0    1    2    3    4    5     6
    x = [1.0, 2.0, 3.0, 2.0, 4.0, 1.0, np.nan]
    y = [5.0, 3.0, 1.0, 4.0, 1.0, 5.0, 0.0]
    # 3 is dominated by 1, 4 by 2, 5 is a copy of 0, 6 has no x
    assert list(np.flatnonzero(pareto_front(x, y))) == [0, 1, 2]
    assert list(np.flatnonzero(pareto_front(x, y, ('max', 'min')))) == [4]   # 4 beats 2


def test_interrupted_study_restarts_where_it_stopped(tmp_path):
    spec = study(factors={'vehicle.mass': [1200.0, 1500.0, 1800.0, 2100.0]})
    whole = sweep(spec, str(tmp_path / 'whole'), scheduler='none', progress=False, plots=False)

    def stop_after_two(done, total, failed):
        if done == 2:
            raise KeyboardInterrupt
    out = str(tmp_path / 'restarted')
    with pytest.raises(KeyboardInterrupt):
        sweep(spec, out, scheduler='none', progress=False, plots=False,
              callback=stop_after_two)
    assert not os.path.exists(os.path.join(out, 'results.parquet'))
    seen = []
    table = sweep(spec, out, scheduler='none', progress=False,
                  callback=lambda done, total, failed: seen.append(done))
    assert seen == [3, 4]                      # two points were done already
    assert table.drop_columns(['worker']).equals(whole.drop_columns(['worker']))
    assert pq.read_table(os.path.join(out, 'results.parquet')).equals(table)
    assert os.path.isfile(os.path.join(out, 'results.csv'))
    assert os.path.isfile(os.path.join(out, 'plots', 'kpis_performance.png'))
    # a different study in the same directory is refused, then replaced with overwrite
    other = study(factors={'vehicle.mass': [1300.0]})
    with pytest.raises(StoreError, match='another study'):
        sweep(other, out, scheduler='none', progress=False, plots=False)
    assert sweep(other, out, scheduler='none', progress=False, plots=False,
                 overwrite=True).num_rows == 1


def test_cli_bad_input_is_one_line_and_exit_2(tmp_path):
    exe = installed_executable('sweep')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('base: sedan\nfactors:\n  vehicle.mass: [0.0]\ntasks: {performance: {}}\n')
    res = subprocess.run([exe, str(bad), '--output', str(tmp_path / 'out')],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    assert res.stderr.strip().count('\n') == 0
    assert 'vehicle.mass = 0.0 is invalid' in res.stderr
    assert not (tmp_path / 'out').exists()              # nothing ran
    example = os.path.join(CONFIG_DIR, 'studies', 'example.yaml')
    res = subprocess.run([exe, example, '--output', str(tmp_path / 'out'),
                          '--scheduler', 'udp:/nowhere'], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 2 and 'udp:/nowhere' in res.stderr
    assert res.stderr.strip().count('\n') == 0


def test_coastdown_and_replay_tasks_against_hand_numbers(tmp_path):
    """The virtual coast-down fits the sedan's road load (hand: F0 = f0 m g, c = rho Cd A / 2)
    within the fitter's noisy goal (3 %); the replayed NEDC pedal bag covers the distance of
    the NEDC speed trace (its integral) within 1 %."""
    from vehicle_longdyn.io.cycles import load_speed_cycle
    bag = os.path.join(os.path.dirname(CONFIG_DIR), 'vehicle_longdyn', 'data', 'pedal_cycles',
                       'nedc_sedan')
    table = sweep(study(tasks={'coastdown': {'runs': 4, 'seed': 2}, 'replay': {'inputs': [bag]}}),
                  str(tmp_path / 'out'), scheduler='none', progress=False, plots=False)
    cd, rp = table.to_pylist()
    assert (cd['task'], rp['task']) == ('coastdown', 'replay:nedc_sedan')
    f0 = 0.011 * 1400.0 * 9.81                          # sedan.yaml: f0, mass, gravity
    c = 0.5 * 101325.0 / (287.05 * 288.15) * 0.30 * 2.2  # rho from p / (R T), Cd, A
    assert cd['true_f0_n'] == pytest.approx(f0, rel=1e-12)
    assert cd['true_c_n_s2_per_m2'] == pytest.approx(c, rel=1e-3)
    assert abs(cd['f0_n'] / f0 - 1.0) < 0.03 and abs(cd['c_n_s2_per_m2'] / c - 1.0) < 0.03
    assert cd['f0_rel_error'] == pytest.approx(cd['f0_n'] / cd['true_f0_n'] - 1.0)
    assert cd['run_count'] == 4 and cd['error'] is None
    t, v = load_speed_cycle('nedc')
    assert rp['distance_m'] == pytest.approx(float(trapezoid(v, t)), rel=0.01)
    assert rp['duration_s'] == pytest.approx(float(t[-1] - t[0]), abs=1.0)
    assert rp['source_energy_j'] > rp['aero_energy_j'] + rp['rolling_energy_j'] > 0


def test_drive_cycle_and_replay_kpis_carry_what_the_cycle_costs(tmp_path):
    """Fuel and battery KPIs from the run's energy terms, by hand: petrol 44.3 MJ/kg and
    0.7475 kg/L, CO2 2295.4 g/L (IPCC 2006, EN 228); ev.yaml 75 kWh from SOC 0.9, charger
    90 %. An engine car has no battery figures, an electric one no fuel figures."""
    cycle = tmp_path / 'hop.csv'
    cycle.write_text('time_s,speed_m_per_s\n0,0\n5,0\n25,15\n45,15\n60,0\n70,0\n')
    table = sweep(study(base=['sedan', 'ev'], tasks={'drive_cycle': {'cycles': [str(cycle)]}}),
                  str(tmp_path / 'out'), scheduler='none', progress=False, plots=False)
    sedan, ev = table.to_pylist()
    assert sedan['error'] is None and ev['error'] is None
    km = sedan['distance_m'] / 1000.0
    fuel_g = sedan['fuel_energy_j'] / 44.3e6 * 1000.0
    litres = fuel_g / 747.5
    assert sedan['fuel_g'] == pytest.approx(fuel_g, rel=1e-12)
    assert sedan['fuel_l_per_100km'] == pytest.approx(100.0 * litres / km, rel=1e-12)
    assert sedan['co2_g_per_km'] == pytest.approx(litres * 0.7475 * 44.3 * 69.3 / km, rel=1e-12)
    assert 5.0 < sedan['fuel_l_per_100km'] < 25.0        # a 2 L car on a stop-and-go hop
    assert all(sedan[k] is None for k in ('battery_wh', 'battery_wh_per_km', 'plug_wh_per_km',
                                          'regen_wh', 'final_battery_soc'))
    km = ev['distance_m'] / 1000.0
    wh = ev['battery_energy_j'] / 3600.0
    assert ev['battery_wh'] == pytest.approx(wh, rel=1e-12)
    assert ev['battery_wh_per_km'] == pytest.approx(wh / km, rel=1e-12)
    assert ev['plug_wh_per_km'] == pytest.approx(wh / km / 0.9, rel=1e-12)
    assert ev['regen_wh'] == pytest.approx(ev['regen_energy_j'] / 3600.0, rel=1e-12)
    assert 0.0 < ev['regen_wh'] < wh, 'the stop from 15 m/s regenerates'
    assert ev['final_battery_soc'] == pytest.approx(0.9 - wh / 75e3, rel=1e-12)
    assert 80.0 < ev['battery_wh_per_km'] < 400.0
    assert all(ev[k] is None for k in ('fuel_g', 'fuel_l_per_100km', 'co2_g_per_km'))
