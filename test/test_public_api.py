"""The public Python API of ``vehicle_longdyn``: names, cheap import, and each function against
an independent oracle (closed forms, a peer tool's numbers, the README's own example)."""

import math
import os
import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest

import vehicle_longdyn as vl
from vehicle_longdyn.coastdown.synthetic import coast_runs, CoastTruth
from vehicle_longdyn.io.bags import write_pedal_bag, write_result_bag
from vehicle_longdyn.io.csvio import write_pedal_csv

ROOT = pathlib.Path(__file__).resolve().parents[1]
PUBLIC = ['CycleRun', 'ConfigError', 'PedalCycle', 'SimResult', 'Simulator', 'VehicleConfig',
          'config_from_flat', 'drive_cycle', 'fit_coastdown', 'load_config', 'performance',
          'simulate', 'simulate_many', 'drive_cycles', 'sweep']
HEAVY = ('rclpy', 'rosbags', 'matplotlib', 'mcap', 'numpy', 'scipy', 'numba', 'yaml')


def run_python(code, cwd):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(ROOT)] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))
    return subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          cwd=str(cwd), env=env, timeout=600)


def test_the_public_names_are_exactly_the_promised_ones():
    assert sorted(vl.__all__) == sorted(PUBLIC)
    for name in PUBLIC:
        assert getattr(vl, name) is not None
        assert name in dir(vl)
    with pytest.raises(AttributeError, match='no attribute'):
        vl.load_configuration   # a misspelt name is an AttributeError


def test_import_is_cheap_and_the_api_needs_no_ros(tmp_path):
    code = ('import sys, vehicle_longdyn as vl\n'
            f'heavy = {HEAVY!r}\n'
            'loaded = lambda: sorted({m.split(".")[0] for m in sys.modules} & set(heavy))\n'
            'print(loaded())\n'
            'r = vl.simulate("textbook_cpp", {"time_s": [0.0, 1.0], "throttle": [1.0, 1.0],'
            ' "gear": [1, 1]})\n'
            'print(loaded())\n')
    proc = run_python(code, tmp_path)
    assert proc.returncode == 0, proc.stderr
    at_import, after_simulate = proc.stdout.splitlines()
    assert at_import == '[]'
    assert 'rclpy' not in after_simulate and 'matplotlib' not in after_simulate


def test_load_config_by_shipped_name_or_path():
    by_name = vl.load_config('sedan')
    assert by_name == vl.load_config('sedan.yaml') == vl.load_config(ROOT / 'config/sedan.yaml')
    assert isinstance(by_name, vl.VehicleConfig)
    assert by_name.vehicle.mass_kg == 1400.0   # the README's table: a 1400 kg sedan


def test_load_config_unknown_name_lists_the_shipped_ones():
    with pytest.raises(vl.ConfigError) as info:
        vl.load_config('sedn')
    message = str(info.value)
    assert message.startswith('sedn: no such params file or shipped config')
    assert 'sedan' in message and 'ev' in message and '\n' not in message


def test_config_from_flat_validates_like_a_params_file():
    base = vl.load_config('sedan')
    heavier = vl.config_from_flat({'vehicle.mass': 1800.0}, base=base)
    assert heavier.vehicle.mass_kg == 1800.0 and heavier.gearbox == base.gearbox
    assert vl.config_from_flat({}).vehicle.mass_kg == 1500.0   # the package default
    with pytest.raises(vl.ConfigError, match=r'vehicle.mass = -1.0 is invalid: allowed >= 1'):
        vl.config_from_flat({'vehicle.mass': -1.0})


def coast_config(v0_m_per_s=30.0):
    """The textbook car (rigid tyre, no rotating inertia) rolling in neutral from v0."""
    return vl.config_from_flat({'initial.speed': v0_m_per_s, 'initial.gear': 0},
                               base=vl.load_config('textbook_cpp'))


def tan_law_speed(t, *, v0, mass, f0, c):
    """Closed-form coast m v' = -(F0 + c v^2) (3.158-3.167), written out here as the oracle."""
    e, f = f0 / mass, c / mass
    return np.sqrt(e / f) * np.tan(np.arctan(v0 * np.sqrt(f / e)) - np.sqrt(e * f) * t)


def test_simulate_matches_the_closed_form_coast_and_names_channels_by_unit():
    config = coast_config()
    result = vl.simulate(config, {'time_s': [0.0, 30.0]}, 1000.0, output_rate_hz=10.0)
    f0 = 0.02 * 1000.0 * 9.81
    expected = tan_law_speed(result['time_s'], v0=30.0, mass=1000.0, f0=f0, c=0.4)
    # explicit first-order step of 1 ms on a smooth decay: errors ~1e-5 of the speed
    assert np.max(np.abs(result['speed_m_per_s'] - expected)) < 1e-3
    assert result['speed_m_per_s'] is result.speed_m_per_s
    assert list(result.keys()) == ['time_s', 'speed_m_per_s', 'wheel_speed_rad_per_s',
                                   'tractive_force_n', 'slip', 'engine_speed_rad_per_s',
                                   'gear', 'distance_m', 'acceleration_m_per_s2']
    # energy: the rolling and aero losses account for the lost kinetic energy
    v_end = result['speed_m_per_s'][-1]
    lost = 0.5 * 1000.0 * (30.0 ** 2 - v_end ** 2)
    assert result.energy['rolling'] + result.energy['aero'] == pytest.approx(lost, rel=1e-6)
    assert result.energy['stored'] == pytest.approx(-lost, rel=1e-6)
    with pytest.raises(KeyError, match="'speed' is not a result channel"):
        result['speed']


def test_simulate_takes_a_pedal_cycle_a_csv_a_bag_or_arrays(tmp_path):
    config = vl.load_config('sedan')
    t = np.arange(0.0, 20.0, 0.5)
    cycle = vl.PedalCycle(time_s=t, throttle=np.where(t < 12.0, 0.6, 0.0),
                          brake=np.where(t >= 15.0, 0.4, 0.0),
                          gear=np.where(t < 1.0, 0, 1), road_grade=np.full(t.size, 0.02))
    write_pedal_csv(str(tmp_path / 'pedals.csv'), cycle)
    write_pedal_bag(tmp_path / 'pedals_bag', cycle)
    runs = [vl.simulate(config, cycle), vl.simulate('sedan', tmp_path / 'pedals.csv'),
            vl.simulate(config, str(tmp_path / 'pedals_bag')),
            vl.simulate(config, cycle.as_dict())]
    assert runs[0]['speed_m_per_s'].max() > 5.0   # it did drive off
    for other in runs[1:]:
        for channel in runs[0].keys():
            np.testing.assert_array_equal(other[channel], runs[0][channel])
    with pytest.raises(TypeError, match='inputs = int is invalid'):
        vl.simulate(config, 3)


def test_drive_cycle_follows_a_trace_and_its_pedals_reproduce_the_run():
    t = np.arange(0.0, 61.0)
    target = np.interp(t, [0.0, 5.0, 20.0, 40.0, 52.0, 60.0], [0.0, 0.0, 15.0, 15.0, 0.0, 0.0])
    run = vl.drive_cycle('sedan', (t, target))
    assert isinstance(run, vl.CycleRun) and isinstance(run.pedals, vl.PedalCycle)
    speed = np.interp(t, run.result['time_s'], run.result['speed_m_per_s'])
    assert np.max(np.abs(speed - target)) < 2.0 / 3.6   # inside the WLTP +-2 km/h band
    assert run.trace.violation_count == 0
    again = vl.simulate('sedan', run.pedals)
    np.testing.assert_array_equal(again['speed_m_per_s'], run.result['speed_m_per_s'])
    control = np.interp(run.drive.time_s, run.result['time_s'], run.result['speed_m_per_s'])
    np.testing.assert_allclose(control, run.drive.speed_m_per_s, atol=1e-9)


def test_drive_cycle_rates_are_checked_on_every_call():
    """The driver's tuning of each pair of rates is built once per process: an invalid rate
    is refused on every call (its error is not kept); 5, 5.0 and a numpy 5 drive alike."""
    t = np.arange(0.0, 4.0)
    v = np.array([0.0, 1.0, 2.0, 2.0])
    for _ in range(2):
        with pytest.raises(ValueError, match=r'^driver\.control_rate_hz = -5 is invalid'):
            vl.drive_cycle('ev', (t, v), control_rate_hz=-5)
    five = vl.drive_cycle('ev', (t, v), control_rate_hz=5)
    five_f = vl.drive_cycle('ev', (t, v), control_rate_hz=5.0)
    assert np.array_equal(five.pedals.time_s, np.arange(16) * 0.2)
    assert np.array_equal(five.pedals.throttle, five_f.pedals.throttle)
    fixed = vl.drive_cycle('ev', (t, v), physics_rate_hz=500.0, control_rate_hz=np.float64(5))
    assert sum(fixed.drive.kernel_steps.values()) == fixed.drive.kernel_steps['fine'] == 1500


def test_performance_of_the_constant_power_car_is_the_textbook_top_speed():
    report = vl.performance('textbook_cpp')
    # top speed: the real root of c v^3 + F0 v - P = 0 (3.80), with F0 = fR m g
    roots = np.roots([0.4, 0.0, 0.02 * 1000.0 * 9.81, -60000.0])
    v_max = float(roots[np.abs(roots.imag) < 1e-9].real.max())
    assert report.top_speed_m_per_s == pytest.approx(v_max, rel=1e-3)
    assert set(report.to_json()) >= {'top_speed_m_per_s', 'time_0_100_s', 'distance_0_100_m',
                                     'gears'}


def test_fit_coastdown_from_runs_and_from_a_bag(tmp_path):
    truth = CoastTruth()
    fit = vl.fit_coastdown(coast_runs(truth, 4), wheel_radius_m=truth.wheel_radius_m)
    assert fit.f0_n == pytest.approx(truth.f0_n, rel=1e-3)
    assert fit.c_n_s2_per_m2 == pytest.approx(truth.c_n_s2_per_m2, rel=1e-3)
    assert fit.rotating_inertia_kg_m2 == pytest.approx(truth.rotating_inertia_kg_m2, rel=1e-2)

    # a bag of the simulator's own coast in neutral (rigid tyre): truth from the config
    config = vl.config_from_flat({'tyre.model': 'rigid', 'gearbox.mode': 'auto'},
                                 base=vl.load_config('sedan'))
    times, throttle, gear = [], [], []
    for k in range(2):
        t0 = 140.0 * k
        times += [t0, t0 + 40.0, t0 + 139.9]
        throttle += [1.0, 0.0, 0.0]
        gear += [1, 0, 0]
    pedals = {'time_s': times, 'throttle': throttle, 'gear': gear}
    bag = tmp_path / 'coast_bag'
    write_result_bag(bag, vl.simulate(config, pedals, output_rate_hz=10.0),
                     metadata={'mass_kg': config.vehicle.mass_kg,
                               'wheel_radius_m': config.vehicle.wheel_radius_m},
                     metadata_topic='/coastdown/metadata')
    fit = vl.fit_coastdown(bag)
    f0 = config.rolling_resistance.f0 * config.vehicle.mass_kg \
        * config.environment.gravity_m_per_s2
    assert fit.runs == 2
    assert fit.f0_n == pytest.approx(f0, rel=0.01)
    assert fit.c_n_s2_per_m2 == pytest.approx(config.aero_coefficient, rel=0.01)


def test_simulator_steps_like_simulate():
    config = coast_config()
    sim = vl.Simulator(config, 1000.0)
    sim.advance(5000, 0.0, 0.0, 0, 0.0)
    result = vl.simulate(config, {'time_s': [0.0, 5.0]}, 1000.0, output_rate_hz=10.0)
    assert sim.state.speed_m_per_s == result['speed_m_per_s'][-1]
    assert math.isclose(sim.time_s, 5.0)


def test_the_readme_python_example_runs(tmp_path):
    text = (ROOT / 'README.md').read_text()
    match = re.search(r'^## Python API\n.*?```python\n(.*?)```', text, re.S | re.M)
    assert match, 'README.md has no Python API section with a python code block'
    proc = run_python(match.group(1), tmp_path)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert re.fullmatch(r'NEDC: RMS speed error 0\.\d\d km/h, 0 trace violations', lines[0])
    assert re.fullmatch(r'11\.0\d km, top 120 km/h, \d+ kJ into the brakes', lines[1])
    assert re.fullmatch(r'1400 kg: 0-100 km/h in \d+\.\d s, top speed \d+ km/h', lines[2])
    assert re.fullmatch(r'1800 kg: 0-100 km/h in \d+\.\d s, top speed \d+ km/h', lines[3])
    t_light = float(re.search(r'in (\d+\.\d) s', lines[2]).group(1))
    t_heavy = float(re.search(r'in (\d+\.\d) s', lines[3]).group(1))
    assert t_heavy > t_light * 1800.0 / 1400.0 * 0.95   # mass dominates the sprint
    # the example writes its plot and nothing else
    assert [f.name for f in tmp_path.iterdir()] == ['nedc.png']
    assert (tmp_path / 'nedc.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
