"""Start-up of the offline tools (issue 13): ``replay`` of a CSV loads what it runs and nothing
more (no scipy fitting, interpolation or statistics, no coast-down fit, no performance
analysis, no ROS), the lazy packages still give every public name, and the numpy PCHIP that
replaced scipy's on the config path equals scipy's (the oracle) to the bit."""

import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator

from vehicle_longdyn.physics.maps import pchip_curve, pchip_slopes

ROOT = pathlib.Path(__file__).resolve().parents[1]
NOT_ON_THE_REPLAY_PATH = ('scipy.interpolate', 'scipy.optimize', 'scipy.stats',
                          'scipy.integrate', 'vehicle_longdyn.coastdown.fit',
                          'vehicle_longdyn.coastdown.methods',
                          'vehicle_longdyn.analysis.performance',
                          'vehicle_longdyn.analysis.grades', 'rosbags', 'matplotlib', 'rclpy',
                          'mcap')


def tables(seed, n_tables):
    """Seeded breakpoint tables: rough, monotone, with repeated values and flat runs."""
    rng = np.random.default_rng(seed)
    for k in range(n_tables):
        n = int(rng.integers(2, 12))
        x = np.cumsum(rng.uniform(0.01, 500.0, n))
        kind = k % 4
        if kind == 0:
            y = rng.normal(0.0, 100.0, n)
        elif kind == 1:
            y = np.cumsum(rng.uniform(0.0, 50.0, n))
        elif kind == 2:
            y = np.round(rng.normal(0.0, 3.0, n))
        else:
            y = np.where(rng.uniform(size=n) < 0.5, 5.0, rng.normal(0.0, 10.0, n))
        yield x, y


def test_pchip_slopes_are_scipys_to_the_bit():
    for x, y in tables(20261216, 4000):
        np.testing.assert_array_equal(pchip_slopes(x, y),
                                      PchipInterpolator(x, y).derivative()(x))


def test_pchip_curve_is_scipys_to_round_off_and_held_at_the_ends():
    rng = np.random.default_rng(7)
    for x, y in tables(11, 1000):
        at = rng.uniform(x[0] - 100.0, x[-1] + 100.0, 300)
        want = PchipInterpolator(x, y)(np.clip(at, x[0], x[-1]))
        got = pchip_curve(x, y, at)
        assert np.max(np.abs(got - want)) <= 1e-13 * max(1.0, np.max(np.abs(y)))
        np.testing.assert_array_equal(pchip_curve(x, y, x), y)
        assert pchip_curve(x, y, [x[0] - 1.0, x[-1] + 1.0]).tolist() == [y[0], y[-1]]


def test_replay_of_a_csv_loads_no_fitting_analysis_or_ros(tmp_path):
    inputs = tmp_path / 'two_rows.csv'
    inputs.write_text('time_s,throttle,brake,gear,road_grade\n0.0,0.3,0.0,1,0.0\n'
                      '1.0,0.3,0.0,1,0.0\n')
    output = tmp_path / 'out.csv'
    code = ('import sys\n'
            'from vehicle_longdyn.cli.replay import main\n'
            f'code = main(["--params", "sedan", "--inputs", {str(inputs)!r}, "--output", '
            f'{str(output)!r}])\n'
            f'print(code, sorted(m for m in {NOT_ON_THE_REPLAY_PATH!r} if m in sys.modules))\n')
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(ROOT)] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          cwd=str(tmp_path), env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == '0 []'
    rows = output.read_text().splitlines()
    assert len(rows) == 1 + 101            # header + 1 s at 100 Hz, t = 0 included
    assert 'Consumption' in proc.stdout     # the whole summary, as before


@pytest.mark.parametrize('package, name, module', [
    ('vehicle_longdyn.coastdown', 'fit_coastdown', 'vehicle_longdyn.coastdown.fit'),
    ('vehicle_longdyn.coastdown', 'CoastRun', 'vehicle_longdyn.coastdown.segments'),
    ('vehicle_longdyn.analysis', 'performance_report', 'vehicle_longdyn.analysis.performance'),
    ('vehicle_longdyn.analysis', 'equivalent_mass', 'vehicle_longdyn.analysis.wot_forces'),
])
def test_lazy_packages_give_every_public_name(package, name, module):
    import importlib
    pkg = importlib.import_module(package)
    value = getattr(pkg, name)
    assert value is getattr(importlib.import_module(module), name)
    assert name in pkg.__all__ and name in dir(pkg)
    for public in pkg.__all__:
        assert getattr(pkg, public) is not None
    with pytest.raises(AttributeError, match=f"module '{package}' has no attribute 'nope'"):
        getattr(pkg, 'nope')
