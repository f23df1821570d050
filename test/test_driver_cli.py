"""The ``cycle`` CLI (bad input -> one line and exit 2; CSV and bag outputs readable by the I/O
layer) and the shipped pedal-cycle bags (present for the five cycles, 10 Hz, and replaying
them on the sedan follows the speed cycle within the goal)."""

import json
import os

import numpy as np
import pytest

import vehicle_longdyn
from vehicle_longdyn.cli.cycle import main
from vehicle_longdyn.driver import trace_report
from vehicle_longdyn.io.bags import read_metadata, read_pedal_bag
from vehicle_longdyn.io.config import load_config, resolve_config_path
from vehicle_longdyn.io.csvio import read_pedal_csv
from vehicle_longdyn.io.cycles import load_speed_cycle
from vehicle_longdyn.physics.model import simulate

CYCLES = ('wltc_class3b', 'nedc', 'udds', 'hwfet', 'us06')
PEDAL_DIR = os.path.join(os.path.dirname(vehicle_longdyn.__file__), 'data', 'pedal_cycles')


@pytest.fixture
def short_cycle(tmp_path):
    """A 40 s speed cycle: 5 s at rest, up to 50 km/h, cruise, stop."""
    path = tmp_path / 'short.csv'
    t = np.arange(0.0, 41.0)
    v = np.interp(t, [0, 5, 17, 27, 35, 40], [0, 0, 13.9, 13.9, 0, 0])
    path.write_text('time_s,speed_m_per_s\n' + ''.join(f'{a:g},{b:.4f}\n' for a, b in zip(t, v)))
    return str(path)


def one_line_error(capsys):
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith('cycle: error: ')
    return lines[0]


def test_unknown_cycle_name_exits_2_with_one_line(tmp_path, capsys):
    rc = main(['--cycle', 'wltc_class9', '--params', 'sedan', '--output',
               str(tmp_path / 'out.csv')])
    assert rc == 2
    line = one_line_error(capsys)
    assert 'wltc_class9' in line and 'wltc_class3b' in line and 'nedc' in line
    assert not (tmp_path / 'out.csv').exists()


@pytest.mark.parametrize('body, expect', [
    ('time_s,speed_m_per_s\n0,0\n1,abc\n', ':3: '),
    ('time_s,velocity\n0,0\n1,1\n', 'speed_m_per_s'),
    ('time_s,speed_m_per_s\n0,0\n0,1\n', ':3: '),
    ('time_s,speed_m_per_s\n0,0\n1,-1\n', 'speed_m_per_s = -1'),
])
def test_bad_csv_exits_2_with_one_line(tmp_path, capsys, body, expect):
    bad = tmp_path / 'bad.csv'
    bad.write_text(body)
    rc = main(['--cycle', str(bad), '--params', 'sedan', '--output', str(tmp_path / 'o.csv')])
    assert rc == 2
    line = one_line_error(capsys)
    assert 'bad.csv' in line and expect in line


def test_missing_csv_and_bad_rate_exit_2(tmp_path, capsys):
    assert main(['--cycle', str(tmp_path / 'none.csv'), '--params', 'sedan', '--output',
                 str(tmp_path / 'o.csv')]) == 2
    assert 'none.csv' in one_line_error(capsys)
    assert main(['--cycle', 'nedc', '--params', 'sedan', '--output', str(tmp_path / 'o.csv'),
                 '--control-rate', '3']) == 2
    assert '--control-rate' in one_line_error(capsys)


def test_csv_output_and_json_report(tmp_path, capsys, short_cycle):
    out = tmp_path / 'pedals.csv'
    rep_path = tmp_path / 'report.json'
    rc = main(['--cycle', short_cycle, '--params', 'sedan', '--output', str(out), '--json',
               str(rep_path)])
    assert rc == 0
    printed = capsys.readouterr().out
    assert 'RMS error' in printed and 'trace violations' in printed
    cycle = read_pedal_csv(str(out))
    assert cycle.time_s[0] == 0.0 and cycle.duration_s == pytest.approx(40.0)
    assert np.allclose(np.diff(cycle.time_s), 0.1)
    rep = json.loads(rep_path.read_text())
    assert rep['violation_count'] == 0 and rep['rms_error_km_per_h'] < 1.0
    # the CSV replays to the reported figures
    t, v = load_speed_cycle(short_cycle)
    res = simulate(load_config(resolve_config_path('sedan')), cycle, output_rate_hz=10.0)
    again = trace_report(t, v, res.time_s, res.speed_m_per_s)
    assert again.rms_error_m_per_s == pytest.approx(rep['rms_error_m_per_s'], rel=1e-9)


def test_bag_output_refuses_to_overwrite(tmp_path, capsys, short_cycle):
    out = tmp_path / 'pedals_bag'
    args = ['--cycle', short_cycle, '--params', 'sedan', '--output', str(out)]
    assert main(args) == 0
    capsys.readouterr()
    cycle = read_pedal_bag(str(out))
    assert np.allclose(np.diff(cycle.time_s), 0.1)
    assert read_metadata(str(out), '/cycle/metadata')['cycle'] == 'short'
    assert main(args) == 2
    assert 'exists' in one_line_error(capsys)
    assert main(args + ['--overwrite']) == 0


def test_result_output_carries_the_energy_channels(tmp_path, capsys, short_cycle):
    from vehicle_longdyn.io.csvio import read_result_csv
    out, res_path, rep_path = (tmp_path / 'pedals.csv', tmp_path / 'run.csv',
                               tmp_path / 'rep.json')
    assert main(['--cycle', short_cycle, '--params', 'sedan', '--output', str(out),
                 '--result', str(res_path), '--json', str(rep_path)]) == 0
    assert f'Result: {res_path} at 100 Hz' in capsys.readouterr().out
    run = read_result_csv(str(res_path))
    assert np.allclose(np.diff(run.time_s), 0.01)               # sedan.yaml rate_hz 100
    # what replay of the written pedal cycle gives, bit for bit
    again = simulate(load_config(resolve_config_path('sedan')), read_pedal_csv(str(out)),
                     output_rate_hz=100.0)
    assert np.array_equal(run.speed_m_per_s, again.speed_m_per_s) and np.array_equal(run.fuel_g,
                                                                                     again.fuel_g)
    # the cumulative fuel is the integral of the fuel rate (trapezoids at 100 Hz) and the
    # reported cycle figure
    integral = float(np.sum(0.5 * (run.fuel_rate_g_per_s[1:] + run.fuel_rate_g_per_s[:-1])
                            * np.diff(run.time_s)))
    assert run.fuel_g[-1] == pytest.approx(integral, rel=0.01)
    cycle_row = json.loads(rep_path.read_text())['consumption'][0]
    assert cycle_row['fuel_g'] == pytest.approx(run.fuel_g[-1], rel=1e-12)
    assert np.all(run.battery_soc == 0.0) and np.all(run.battery_power_w == 0.0)
    assert main(['--cycle', short_cycle, '--params', 'sedan', '--output', str(out),
                 '--result', str(out), '--overwrite']) == 2
    assert '--result' in one_line_error(capsys)


@pytest.mark.parametrize('name', CYCLES)
def test_shipped_pedal_bag_replays_within_the_goal(name):
    path = os.path.join(PEDAL_DIR, f'{name}_sedan')
    config = load_config(resolve_config_path('sedan'))
    pedals = read_pedal_bag(path, config=config)
    t, v = load_speed_cycle(name)
    assert np.allclose(np.diff(pedals.time_s), 0.1)
    assert pedals.duration_s == pytest.approx(t[-1] - t[0])
    assert not np.any((pedals.throttle > 0) & (pedals.brake > 0))
    meta = read_metadata(path, '/cycle/metadata')
    assert meta['cycle'] == name and meta['params'] == 'sedan.yaml'
    res = simulate(config, pedals, physics_rate_hz=meta['physics_rate_hz'],
                   output_rate_hz=10.0)
    rep = trace_report(t, v, res.time_s, res.speed_m_per_s)
    assert rep.rms_error_m_per_s == pytest.approx(meta['rms_error_m_per_s'], rel=1e-6)
    assert rep.violation_count == meta['violation_count']
    assert rep.rms_error_m_per_s < 1.0 / 3.6
