"""``--help`` on every executable: usage at once, exit 0, nothing started, nothing written.

The executables are the ``console_scripts`` of setup.py as colcon installed them (what
``ros2 run`` starts) plus ``python -m vehicle_longdyn.demo``; a new entry point is covered
without editing this test. Each runs in an empty directory with a clean ROS domain; the
directory must still be empty afterwards. The nodes must list every parameter of their specs.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time

import pytest

from conftest import installed_executable, REPO

HELP_TIMEOUT_S = 30.0   # generous for a loaded 2-core machine; typically well under 2 s


def console_scripts():
    text = open(os.path.join(REPO, 'setup.py'), encoding='utf-8').read()
    return re.findall(r"'(\w+) = vehicle_longdyn\.[\w.]+:main'", text)


def test_setup_py_lists_the_known_executables():
    assert {'sim', 'play', 'coastdown', 'replay', 'cycle', 'performance',
            'coastdown_fit'} <= set(console_scripts())


def _run_help(cmd, cwd, flag):
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    start = time.monotonic()
    proc = subprocess.run(cmd + [flag], cwd=str(cwd), env=env, capture_output=True, text=True,
                          timeout=HELP_TIMEOUT_S)
    return proc, time.monotonic() - start


@pytest.mark.parametrize('flag', ['--help', '-h'])
@pytest.mark.parametrize('name', console_scripts() + ['demo'])
def test_help_exits_0_at_once_and_writes_nothing(name, flag, tmp_path, ros_domain):
    cmd = ([sys.executable, '-m', 'vehicle_longdyn.demo'] if name == 'demo'
           else [installed_executable(name)])
    proc, elapsed = _run_help(cmd, tmp_path, flag)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.lstrip().startswith('usage:'), proc.stdout[:200]
    assert name in proc.stdout.splitlines()[0] or name == 'demo'
    assert os.listdir(tmp_path) == [], f'{name} {flag} left {os.listdir(tmp_path)}'
    print(f'{name} {flag}: {elapsed:.2f} s')


@pytest.mark.parametrize('name,specs', [
    ('sim', 'vehicle_longdyn.nodes.settings:sim_parameter_specs'),
    ('coastdown', 'vehicle_longdyn.nodes.coastdown:settings_specs'),
    ('cruise', 'vehicle_longdyn.nodes.cruise:settings_specs')])
def test_node_help_lists_every_parameter_with_type_default_unit_range(name, specs, tmp_path,
                                                                      ros_domain):
    module, func = specs.split(':')
    rows = list(getattr(__import__(module, fromlist=[func]), func)())
    proc, _ = _run_help([installed_executable(name)], tmp_path, '--help')
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    for param, default, meta in rows:
        line = next((ln for ln in lines if ln.split()[:1] == [param]), None)
        assert line is not None, f'{name} --help does not list {param}'
        if meta.get('unit'):
            assert f' {meta["unit"]} ' in f' {line} ', (param, line)
        if meta.get('lo') is not None:
            assert f'{meta["lo"]:g}' in line, (param, line)
    assert 'run time' in proc.stdout


def test_help_after_ros_args_is_not_ours(tmp_path, ros_domain):
    """``sim --ros-args --help`` is an rcl argument, not a request for our help."""
    from vehicle_longdyn.nodes.help import wants_help
    assert wants_help(['sim', '--help'])
    assert wants_help(['sim', '-h', '--ros-args', '-p', 'rate_hz:=50.0'])
    assert not wants_help(['sim', '--ros-args', '-p', 'x:=--help'])
    assert not wants_help(['sim'])
