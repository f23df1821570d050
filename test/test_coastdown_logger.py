"""``coastdown_fit`` on data-logger CSVs (issue 17): corrections, validity, report, snippet.

Truth: :mod:`coast_truth` (an independent ``solve_ivp``) at the *test* conditions, i.e. the
reference-condition road load scaled by hand with the standard's factors, computed here:
``c_test = c_ref rho_test / rho_ref`` (ideal gas) and ``F0_test = F0_ref / (1 + K0 (T - 20))``.
The fitter must undo that from the logged temperature and pressure.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import yaml

from vehicle_longdyn.cli.coastdown_fit import main
from vehicle_longdyn.coastdown.logger import RunAmbient
from vehicle_longdyn.coastdown.validity import run_rules

from coast_truth import generate, Truth

T_TEST_K, P_TEST_PA = 303.15, 95.0e3          # 30 degC, 950 hPa: not the reference
K0 = 8.6e-3                                   # GTR 15's tyre factor, per K
REF = dict(f0=151.0, f1=0.69, c=0.404)


def truth_at_test_conditions(**kw):
    """The vehicle at the test conditions, from the reference-condition road load."""
    rho_ratio = (P_TEST_PA / T_TEST_K) / (100.0e3 / 293.15)
    rolling = 1.0 + K0 * (T_TEST_K - 293.15)
    return Truth(f0_n=REF['f0'] / rolling, f1_n_s_per_m=REF['f1'] / rolling,
                 c_n_s2_per_m2=REF['c'] * rho_ratio, **kw)


def write_log(path, truth, *, n_pairs=3, seed=0, anemometer=False, units='si', dropouts=0.0,
              gap=None, temperature_k=T_TEST_K, extra=None):
    """One logger CSV: the runs back to back, 20 s of driving (speed rising) between them."""
    runs = generate(truth, 1, 2 * n_pairs, seed=seed)[0]
    rng = np.random.default_rng(seed + 100)
    rows, t0 = [], 0.0
    for k, r in enumerate(runs):
        t_drive = np.arange(0.0, 20.0, 0.1)
        v_drive = r['v'][-1] + (truth.v0_m_per_s - r['v'][-1]) * t_drive / 20.0
        for tt, vv in zip(t_drive, v_drive):
            rows.append([t0 + tt, vv, 0.0, 0.0, r['direction']])
        t0 += 20.0
        for tt, vv, hw in zip(r['t'], r['v'], r['head_wind']):
            rows.append([t0 + tt, vv, hw, 0.0, r['direction']])
        t0 += r['t'][-1] + 0.1
    rows = np.array(rows)
    keep = rng.random(len(rows)) >= dropouts
    if gap is not None:
        keep &= ~((rows[:, 0] > gap[0]) & (rows[:, 0] < gap[1]))
    rows = rows[keep]
    names = ['time_s', 'speed_m_per_s', 'air_temperature_k', 'air_pressure_pa', 'direction']
    temp = np.full(len(rows), temperature_k) + 0.3 * np.sin(rows[:, 0] / 300.0)
    cols = [rows[:, 0], rows[:, 1], temp, np.full(len(rows), P_TEST_PA), rows[:, 4]]
    if anemometer:
        names += ['wind_speed_m_per_s', 'wind_direction_deg']
        cols += [np.abs(rows[:, 2]), np.where(rows[:, 2] >= 0.0, 0.0, 180.0)]
    if units == 'kmh':
        names = ['t', 'v_kmh', 'T_degC', 'p_hPa', 'dir']
        names += ['w_kmh', 'w_dir'] if anemometer else []
        cols[1] = cols[1] * 3.6
        cols[2] = cols[2] - 273.15
        cols[3] = cols[3] / 100.0
        if anemometer:
            cols[5] = cols[5] * 3.6
    for name, values in (extra or {}).items():
        names.append(name)
        cols.append(values(rows))
    with open(path, 'w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for row in zip(*cols):
            w.writerow([repr(float(x)) for x in row])
    return path


KMH_MAP = ('time_s=t,speed_m_per_s=v_kmh:km/h,air_temperature_k=T_degC:degC,'
           'air_pressure_pa=p_hPa:hPa,direction=dir')


def fit(tmp_path, files, *extra, name='fit.json', capsys=None):
    out = tmp_path / name
    with pytest.raises(SystemExit) as exc:
        main([str(f) for f in files] + ['--mass', '1400', '--json', str(out)]
             + [str(e) for e in extra])
    assert exc.value.code == 0
    return json.loads(out.read_text())


def inside(ci, value):
    return ci[0] <= value <= ci[1]


def scaled_ci(doc, key):
    """The measured interval carried through the same correction factors (they are exact)."""
    lo, hi = doc['ci95'][key]
    factor = doc['corrected'][key] / doc[key]
    return lo * factor, hi * factor


@pytest.fixture(scope='module')
def si_log(tmp_path_factory):
    path = tmp_path_factory.mktemp('log') / 'track.csv'
    return write_log(path, truth_at_test_conditions(wind_mean_m_per_s=1.0))


def test_corrections_recover_the_reference_road_load(si_log, tmp_path):
    doc = fit(tmp_path, [si_log])
    assert {'f0', 'f1', 'c', 'rotating_inertia', 'method', 'ci95', 'runs', 'corrected',
            'validity'} <= set(doc)
    cond = doc['corrected']['conditions']
    assert cond['air_temperature_k'] == pytest.approx(T_TEST_K, abs=0.3)
    assert cond['k2_air_density'] == pytest.approx((T_TEST_K / 293.15) * (100e3 / P_TEST_PA),
                                                   rel=1e-3)
    # Without an anemometer the pairs average the wind; c <w^2> (1 m^2/s^2) stays in F0.
    # The rolling factor multiplies it with F0: c_test <w^2> (1 + K0 (T - 20)).
    c_test = REF['c'] * (P_TEST_PA / T_TEST_K) / (100e3 / 293.15)
    ref_f0 = REF['f0'] + c_test * 1.0 ** 2 * (1.0 + K0 * (T_TEST_K - 293.15))
    assert inside(scaled_ci(doc, 'f0'), ref_f0)
    assert inside(scaled_ci(doc, 'c'), REF['c'])
    assert inside(scaled_ci(doc, 'f1'), REF['f1'])
    # The measured (uncorrected) c is the test-condition value, not the reference one.
    assert not inside(doc['ci95']['c'], REF['c'])
    rules = {v['rule']: v for v in doc['validity']}
    print(rules)
    for name in ('direction pairs', 'road grade', 'statistical precision', 'test temperature',
                 'more pairs needed'):
        assert rules[name]['passed'] is True, rules[name]


def test_anemometer_takes_the_wind_out(tmp_path):
    truth = truth_at_test_conditions(wind_mean_m_per_s=3.0, wind_gust_m_per_s=1.0)
    path = write_log(tmp_path / 'wind.csv', truth, anemometer=True)
    doc = fit(tmp_path, [path])
    assert 'anemometer' in doc['corrected']['conditions']['wind']
    assert inside(scaled_ci(doc, 'f0'), REF['f0'])      # no c <w^2> left in F0
    assert inside(scaled_ci(doc, 'c'), REF['c'])
    winds = [v for v in doc['validity'] if v['rule'].endswith(': mean wind')]
    assert len(winds) == 6 and all(v['passed'] for v in winds)


def test_kmh_and_degc_through_the_mapping_equal_si(tmp_path, si_log):
    truth = truth_at_test_conditions(wind_mean_m_per_s=1.0)
    kmh = write_log(tmp_path / 'kmh.csv', truth, units='kmh')
    a = fit(tmp_path, [si_log], name='si.json')
    b = fit(tmp_path, [kmh], '--columns', KMH_MAP, name='kmh.json')
    # Equal to the rounding of x 3.6 and / 3.6 in the file (an ulp per sample, ~1e-14 after
    # the fit, which ends at the least-squares stationary point, not where an optimiser's
    # cost tolerance stopped: 1.3e-6 in f1 on scipy 1.11 before), far inside the intervals
    # (~1e-2).
    for key in ('f0', 'f1', 'c'):
        assert b[key] == pytest.approx(a[key], rel=1e-10)
        assert b['corrected'][key] == pytest.approx(a['corrected'][key], rel=1e-10)
    setup = tmp_path / 'test.yaml'
    setup.write_text(yaml.safe_dump({'mass_kg': 1400.0, 'columns': dict(
        part.split('=') for part in KMH_MAP.split(','))}))
    c = fit(tmp_path, [kmh], '--test', setup, name='yaml.json')
    assert c['f0'] == pytest.approx(b['f0'], rel=1e-12)


def test_gnss_noise_and_dropouts_fit_within_the_interval(tmp_path):
    """GNSS-like: 0.1 km/h noise at 10 Hz, 5 % of the samples lost; the still-air truth."""
    truth = truth_at_test_conditions(speed_sigma_m_per_s=0.1 / 3.6)
    path = write_log(tmp_path / 'gnss.csv', truth, dropouts=0.05)
    doc = fit(tmp_path, [path])
    assert doc['runs'] == 6
    assert inside(doc['ci95']['f0'], truth.f0_n)
    assert inside(doc['ci95']['c'], truth.c_n_s2_per_m2)


def test_bad_input_one_line_each_good_runs_fitted(tmp_path, capsys):
    truth = truth_at_test_conditions()
    good = write_log(tmp_path / 'good.csv', truth)
    gap = write_log(tmp_path / 'gap.csv', truth, gap=(60.0, 62.5))     # inside run 1
    missing = tmp_path / 'missing.csv'
    missing.write_text('time_s,velocity\n0,1\n0.1,2\n')
    backwards = tmp_path / 'backwards.csv'
    backwards.write_text('time_s,speed_m_per_s\n0,30\n0.1,29.9\n0.05,29.8\n')
    never = tmp_path / 'never.csv'
    t = np.arange(0.0, 60.0, 0.1)
    never.write_text('time_s,speed_m_per_s,run\n' + ''.join(
        f'{float(tt)!r},20.0,1\n' for tt in t))
    doc = fit(tmp_path, [good, gap, missing, backwards, never])
    err = capsys.readouterr().err.strip().splitlines()
    assert all(line.startswith('coastdown_fit: warning: ') for line in err), err
    text = '\n'.join(err)
    assert 'missing column' in text and 'speed_m_per_s' in text
    assert 'backwards.csv:4: time 0.1 -> 0.05 is not increasing' in text
    assert 'never coast' in text
    assert '2.60 s gap' in text or 'gap' in text and 'allowed <= 1 s' in text
    assert doc['runs'] == 6 + 5           # good.csv's six, gap.csv's five good ones
    assert sum('never' in line for line in err) == 1


def test_each_validity_rule_fails_a_run_built_to_break_it():
    n = 600
    calm = RunAmbient(air_temperature_k=np.full(n, 293.0), air_pressure_pa=np.full(n, 1e5),
                      head_wind_m_per_s=np.full(n, 1.0), cross_wind_m_per_s=np.full(n, 0.5))
    assert all(r['passed'] for r in run_rules('calm', calm))
    cases = {
        'mean wind': RunAmbient(head_wind_m_per_s=np.full(n, 6.0),
                                cross_wind_m_per_s=np.zeros(n)),
        'wind gust': RunAmbient(head_wind_m_per_s=np.where(np.arange(n) == 5, 9.0, 1.0),
                                cross_wind_m_per_s=np.zeros(n)),
        'crosswind': RunAmbient(head_wind_m_per_s=np.zeros(n),
                                cross_wind_m_per_s=np.full(n, 2.5)),
        'air temperature': RunAmbient(air_temperature_k=np.full(n, 273.15 + 42.0)),
    }
    for name, amb in cases.items():
        rules = {r['rule'].split(': ', 1)[1]: r for r in run_rules('x', amb)}
        assert rules[name]['passed'] is False, (name, rules[name])
        assert 'allowed' in rules[name]['detail']


def test_grade_pairs_and_precision_rules_end_to_end(tmp_path):
    steep = write_log(tmp_path / 'steep.csv',
                      truth_at_test_conditions(grade_mean=0.012, v_end_m_per_s=10.0), n_pairs=2)
    doc = fit(tmp_path, [steep], name='steep.json')
    rules = {v['rule']: v for v in doc['validity']}
    assert rules['road grade']['passed'] is False and '1.2' in rules['road grade']['detail']
    assert rules['direction pairs']['passed'] is False          # 2 pairs < 3
    assert rules['more pairs needed']['passed'] is False
    assert 'yes' in rules['more pairs needed']['detail']
    # Gusts of 2.5 m/s that differ from run to run: the pairs disagree, p_j > 3 %.
    noisy = write_log(tmp_path / 'noisy.csv', truth_at_test_conditions(wind_gust_m_per_s=2.5),
                      seed=4)
    doc = fit(tmp_path, [noisy], name='noisy.json')
    rules = {v['rule']: v for v in doc['validity']}
    print(rules['statistical precision'])
    assert rules['direction pairs']['passed'] is True
    assert rules['statistical precision']['passed'] is False
    assert rules['more pairs needed']['passed'] is False


def test_report_and_params_snippet(si_log, tmp_path):
    report, snippet = tmp_path / 'report.html', tmp_path / 'road_load.yaml'
    doc = fit(tmp_path, [si_log], '--report', report, '--params-out', snippet,
              '--reference-mass', 1450)
    html = report.read_text()
    assert 'GTR 15' in html and 'J2263' in html and 'vehicle_longdyn' in html
    assert 'data:image/png;base64,' in html and 'Validity' in html
    params = yaml.safe_load(snippet.read_text())['/**']['ros__parameters']['road_load']
    assert params['mode'] == 'coefficients'
    assert set(params) == {'mode', 'f0_n', 'f1_n_per_m_per_s', 'f2_n_per_m2_per_s2'}
    mc = doc['corrected']['conditions']['mass_corrected']
    assert params['f0_n'] == pytest.approx(doc['corrected']['f0'] * 1450 / 1400, rel=1e-12)
    assert params['f0_n'] == pytest.approx(mc['f0'], rel=1e-12)
    assert params['f2_n_per_m2_per_s2'] == pytest.approx(doc['corrected']['c'], rel=1e-12)


def test_mapping_units_and_sensor_dropouts(tmp_path):
    """Each unit of the mapping against a hand conversion; a sensor's empty cell is held."""
    from vehicle_longdyn.io.coastdown_log import parse_mapping, read_logger_csv
    path = tmp_path / 'units.csv'
    path.write_text('ms,mph,F,mbar,slope,wdir\n'
                    '0,50,68,1013.25,1.5,0\n'
                    '100,49.9,,1013.0,,3.14159265358979\n')
    mapping = parse_mapping('time_s=ms:ms,speed_m_per_s=mph:mph,air_temperature_k=F:degF,'
                            'air_pressure_pa=mbar:mbar,road_grade=slope:%,'
                            'wind_direction_deg=wdir:rad')
    ch = read_logger_csv(path, mapping)
    np.testing.assert_allclose(ch['time_s'], [0.0, 0.1])
    np.testing.assert_allclose(ch['speed_m_per_s'], [50 * 0.44704, 49.9 * 0.44704])
    np.testing.assert_allclose(ch['air_temperature_k'], [293.15, 293.15])   # 68 degF, held
    np.testing.assert_allclose(ch['air_pressure_pa'], [101325.0, 101300.0])
    np.testing.assert_allclose(ch['road_grade'], [0.015, 0.015])
    np.testing.assert_allclose(ch['wind_direction_deg'], [0.0, 180.0])
    with pytest.raises(ValueError, match=r"unit 'furlong' for speed_m_per_s is invalid"):
        parse_mapping('speed_m_per_s=v:furlong')
    with pytest.raises(ValueError, match="'sped' is not a coast-down column"):
        parse_mapping('sped=v')
