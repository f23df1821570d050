"""``coastdown_fit`` on bags: the sim's own outputs under any namespace, the coastdown node's run
markers, flags over metadata, and bad bags (one line on stderr, exit 2, no traceback)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

import vehicle_longdyn
from vehicle_longdyn.cli.coastdown_fit import main
from vehicle_longdyn.interfaces import INT8
from vehicle_longdyn.io.bags import BagWriter, write_result_bag
from vehicle_longdyn.io.config import config_from_flat, load_config
from vehicle_longdyn.physics.model import simulate
from vehicle_longdyn.physics.records import PedalCycle

from conftest import config_path, installed_executable

KEYS = {'f0', 'f1', 'c', 'rotating_inertia', 'method', 'ci95', 'runs', 'ci95_conditional_on',
        'ci95_incl_m_eq', 'corrected', 'validity'}
PNG_MAGIC = b'\x89PNG\r\n\x1a\n'
META_TOPIC = '/coastdown/metadata'


def sedan(**flat):
    base = config_from_flat({'gearbox.mode': 'auto', 'tyre.model': 'rigid'},
                            load_config(config_path('sedan.yaml')))
    return config_from_flat(flat, base) if flat else base


def truth(cfg):
    g, m = cfg.environment.gravity_m_per_s2, cfg.vehicle.mass_kg
    return dict(f0=cfg.rolling_resistance.f0 * m * g, c=cfg.aero_coefficient,
                inertia=cfg.wheels.front_axle_inertia_kg_m2 + cfg.wheels.rear_axle_inertia_kg_m2
                + cfg.gearbox.output_inertia_kg_m2 * cfg.gearbox.final_drive ** 2)


def drive_and_coast(cfg, n_runs, coast_s=100.0, drive_s=40.0, coast=True):
    """The sim's outputs for ``n_runs`` of (full throttle in drive, then neutral)."""
    times, throttle, gear = [], [], []
    t = 0.0
    for _ in range(n_runs):
        for dur, th, g in ((drive_s, 1.0, 1), (coast_s, 0.0, 0 if coast else 1)):
            times += [t, t + dur - 1e-3]
            throttle += [th, th if coast else 0.2]
            gear += [g, g]
            t += dur
    cycle = PedalCycle(time_s=times, throttle=throttle, brake=[0.0] * len(times), gear=gear,
                       road_grade=[0.0] * len(times))
    return simulate(cfg, cycle, physics_rate_hz=1000.0, output_rate_hz=10.0)


def rel_err(value, ref):
    return abs(value - ref) / abs(ref)


def run_main(argv):
    with pytest.raises(SystemExit) as exc:
        main([str(a) for a in argv])
    return exc.value.code


def run_process(argv, tmp_path):
    """As a user would: a fresh interpreter, so a traceback would show on stderr."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(vehicle_longdyn.__file__)))
    env = dict(os.environ, PYTHONPATH=root + os.pathsep + os.environ.get('PYTHONPATH', ''))
    return subprocess.run([sys.executable, '-m', 'vehicle_longdyn.cli.coastdown_fit',
                           *map(str, argv)], capture_output=True, text=True, env=env,
                          cwd=str(tmp_path), timeout=300)


def assert_one_line_error(proc, *words):
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert 'Traceback' not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('coastdown_fit: error:'), proc.stderr
    for word in words:
        assert word in lines[0], lines[0]


@pytest.fixture(scope='module')
def sim_bag(tmp_path_factory):
    cfg = sedan()
    path = tmp_path_factory.mktemp('cd') / 'car1_coastdown'
    write_result_bag(path, drive_and_coast(cfg, 2), namespace='/car1',
                     metadata={'mass_kg': cfg.vehicle.mass_kg,
                               'wheel_radius_m': cfg.vehicle.wheel_radius_m},
                     metadata_topic=META_TOPIC)
    return path, truth(cfg)


def test_fits_the_sims_own_bag_under_a_namespace(sim_bag, tmp_path, capsys):
    path, tr = sim_bag
    out_json, out_png = tmp_path / 'fit.json', tmp_path / 'fit.png'
    assert run_main([path, '--json', out_json, '--plot', out_png]) == 0
    report = capsys.readouterr().out
    assert 'trace_fit' in report and 'two_point' in report and 'rotating inertia' in report
    result = json.loads(out_json.read_text())
    assert set(result) == KEYS
    assert result['method'] == 'tractive_force' and result['runs'] == 2
    assert rel_err(result['f0'], tr['f0']) < 0.01
    assert rel_err(result['c'], tr['c']) < 0.01
    assert rel_err(result['rotating_inertia'], tr['inertia']) < 0.05
    assert set(result['ci95']) == {'f0', 'f1', 'c', 'rotating_inertia'}
    assert out_png.read_bytes()[:8] == PNG_MAGIC


def test_installed_executable(sim_bag, tmp_path):
    """``ros2 run vehicle_longdyn coastdown_fit`` runs this file (colcon-installed)."""
    path, tr = sim_bag
    out = tmp_path / 'installed.json'
    proc = subprocess.run([installed_executable('coastdown_fit'), str(path), '--json', str(out)],
                          capture_output=True, text=True, cwd=str(tmp_path), timeout=300)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(out.read_text())
    assert set(result) == KEYS and rel_err(result['c'], tr['c']) < 0.01


def test_flags_override_the_metadata(sim_bag, tmp_path):
    path, tr = sim_bag
    base, heavier = tmp_path / 'a.json', tmp_path / 'b.json'
    assert run_main([path, '--json', base]) == 0
    assert run_main([path, '--json', heavier, '--mass', 1500, '--wheel-radius', 0.31]) == 0
    a, b = json.loads(base.read_text()), json.loads(heavier.read_text())
    j_kg = a['rotating_inertia'] / 0.31 ** 2
    # Same deceleration, same inertia, 100 kg more: the forces scale with m_eq (3.168).
    assert b['f0'] / a['f0'] == pytest.approx((1500 + j_kg) / (1400 + j_kg), rel=1e-6)


def write_speed_only_bag(path, res, *, metadata, namespace='/veh', gear=True):
    with BagWriter(path) as bag:
        bag.write_metadata(metadata, META_TOPIC)
        for t, v, g in zip(res.time_s, res.speed_m_per_s, res.gear):
            t_ns = int(round(t * 1e9))
            bag.write(f'{namespace}/speed', t_ns, float(v))
            if gear:
                bag.write(f'{namespace}/current_gear', t_ns, int(g), INT8)


def test_speed_only_bag_reports_null_inertia(tmp_path, capsys):
    cfg = sedan()
    res = drive_and_coast(cfg, 2)
    path = tmp_path / 'speed_only'
    write_speed_only_bag(path, res, metadata={'mass_kg': 1400.0, 'wheel_radius_m': 0.31})
    out = tmp_path / 'so.json'
    assert run_main([path, '--json', out]) == 0
    report = capsys.readouterr().out
    assert 'not identifiable' in report and 'CONDITIONAL' in report
    result = json.loads(out.read_text())
    assert result['rotating_inertia'] is None and result['method'] == 'speed_only'
    assert result['ci95']['rotating_inertia'] is None
    assert '1.03 m' in result['ci95_conditional_on']
    for k in ('f0', 'c'):
        (lo, hi), (ilo, ihi) = result['ci95'][k], result['ci95_incl_m_eq'][k]
        assert ilo < lo < hi < ihi
    assert run_main([path, '--json', out, '--rotating-inertia', truth(cfg)['inertia']]) == 2
    assert 'exists already; pass --overwrite' in capsys.readouterr().err   # nothing is lost
    assert run_main([path, '--json', out, '--rotating-inertia', truth(cfg)['inertia'],
                     '--overwrite']) == 0
    given = json.loads(out.read_text())
    assert given['method'] == 'given_inertia'
    assert rel_err(given['f0'], truth(cfg)['f0']) < 0.01
    assert rel_err(given['c'], truth(cfg)['c']) < 0.01


def test_run_markers_of_the_coastdown_node(tmp_path):
    """Markers as ``nodes/coastdown`` writes them; the partial third run is left out."""
    cfg = sedan()
    res = drive_and_coast(cfg, 3)
    runs = []
    for k in range(3):
        start = 40.0 + 140.0 * k
        end = start + (100.0 if k < 2 else 30.0)
        runs.append({'run': k + 1, 'direction': 1 if k % 2 == 0 else -1,
                     'start_ns': int(start * 1e9), 'end_ns': int(end * 1e9),
                     'start_s': start, 'end_s': end, 'partial': k == 2,
                     'status': 'partial' if k == 2 else 'complete'})
    path = tmp_path / 'marked'
    write_speed_only_bag(path, res, gear=False,
                         metadata={'tool': 'coastdown', 'mass_kg': 1400.0,
                                   'wheel_radius_m': 0.31, 'runs': runs})
    out = tmp_path / 'm.json'
    assert run_main([path, '--json', out, '--rotating-inertia', truth(cfg)['inertia']]) == 0
    result = json.loads(out.read_text())
    assert result['runs'] == 2
    assert rel_err(result['f0'], truth(cfg)['f0']) < 0.01


def test_no_coast_segment(tmp_path):
    path = tmp_path / 'driving'
    write_result_bag(path, drive_and_coast(sedan(), 1, coast=False), namespace='/car1',
                     metadata={'mass_kg': 1400.0, 'wheel_radius_m': 0.31},
                     metadata_topic=META_TOPIC)
    assert_one_line_error(run_process([path], tmp_path), 'no coast segment')


def test_single_run(tmp_path):
    path = tmp_path / 'one'
    write_result_bag(path, drive_and_coast(sedan(), 1), metadata={'mass_kg': 1400.0},
                     metadata_topic=META_TOPIC)
    assert_one_line_error(run_process([path], tmp_path), 'only 1 coast run', 'at least 2')


def test_truncated_bag(sim_bag, tmp_path):
    src, _ = sim_bag
    path = tmp_path / 'truncated'
    path.mkdir()
    for name in os.listdir(src):
        data = (src / name).read_bytes()
        (path / name).write_bytes(data[:len(data) // 2] if name.endswith('.mcap') else data)
    # read as far as it is complete, with one warning naming bag_repair; half a bag here
    # holds one whole run, too few for a fit
    proc = run_process([path], tmp_path)
    assert proc.returncode == 2 and 'Traceback' not in proc.stderr, proc.stderr
    warning, error = proc.stderr.strip().splitlines()
    assert warning.startswith('coastdown_fit: warning: ') and 'truncated' in warning
    assert 'bag_repair' in warning
    assert error.startswith('coastdown_fit: error: ') and 'only 1 coast run' in error


def test_missing_bag_and_bad_flags(tmp_path):
    assert_one_line_error(run_process([tmp_path / 'nope'], tmp_path), 'nope')
    proc = run_process([tmp_path / 'nope', '--mass', '-5'], tmp_path)
    assert proc.returncode == 2 and 'Traceback' not in proc.stderr and '--mass' in proc.stderr


def test_speed_only_needs_a_mass(tmp_path):
    res = drive_and_coast(sedan(), 2)
    path = tmp_path / 'nomass'
    write_speed_only_bag(path, res, metadata={'wheel_radius_m': 0.31})
    assert_one_line_error(run_process([path], tmp_path), '--mass')
