"""Every rosdep key of package.xml resolves on Ubuntu: a ROS package, a key of the ROS
rosdistro database, or a key of the package's own rosdep file (rosdep/vehicle_longdyn.yaml).

The rosdistro keys below were looked up in ros/rosdistro ``rosdep/python.yaml`` (commit
8468e88ccd, 2026-08): ``python3-dask``, ``python3-distributed``, ``python3-pyarrow*`` and
``python3-mcap-pip`` are not there, so the package's own file defines them; the pip
packages it names must be the ones requirements.txt pins. ``python3-numba`` is there but names
the apt package ``python3-numba``, which Ubuntu 24.04 (noble) does not ship
(packages.ubuntu.com: jammy, then 25.10 on), so ``rosdep install`` would fail on it: the own
key ``python3-numba-pip`` installs numba from pip instead. A pip rule may carry a version
specifier (``pyarrow<26``: pyarrow 26 refuses noble's NumPy 1.26); the versions
``make test-stock`` installs (constraints-stock.txt) must satisfy it.
"""

import pathlib
import re

from packaging.requirements import Requirement
from packaging.version import Version
import yaml

ROOT = pathlib.Path(__file__).resolve().parents[1]
#: Keys of ros/rosdistro rosdep/python.yaml (and base.yaml) this package relies on.
ROSDISTRO_KEYS = {'python3-numpy', 'python3-scipy', 'python3-yaml', 'python3-matplotlib',
                  'python3-rosbags-pip', 'python3-pytest', 'python3-flake8',
                  'python3-flake8-quotes', 'python3-hypothesis', 'mcap-ros2-support'}
#: ROS 2 packages (the Jazzy install provides them).
ROS_PACKAGES = {'rclpy', 'std_msgs', 'std_srvs', 'sensor_msgs', 'nav_msgs', 'geometry_msgs',
                'rosgraph_msgs', 'diagnostic_msgs', 'rcl_interfaces', 'ament_index_python',
                'launch', 'launch_ros'}


def package_keys():
    text = (ROOT / 'package.xml').read_text()
    return set(re.findall(r'<(?:exec_|test_|build_)?depend>([^<]+)</', text))


def own_rules():
    with open(ROOT / 'rosdep' / 'vehicle_longdyn.yaml', encoding='utf-8') as stream:
        return yaml.safe_load(stream)


def pinned_requirements():
    names = set()
    for line in (ROOT / 'requirements.txt').read_text().splitlines():
        line = line.split('#')[0].strip()
        if line:
            names.add(re.split(r'[\[=<>]', line)[0].lower())
    return names


def test_every_key_resolves_from_ros_rosdistro_or_the_own_file():
    own = own_rules()
    unresolved = package_keys() - ROS_PACKAGES - ROSDISTRO_KEYS - set(own)
    assert not unresolved, f'keys nobody defines: {sorted(unresolved)}'
    assert not set(own) & ROSDISTRO_KEYS, 'the own file must not shadow rosdistro keys'
    assert set(own) <= package_keys(), 'the own file defines only keys package.xml uses'


def test_own_rules_resolve_on_ubuntu_to_apt_or_to_the_pinned_pip_packages():
    pins = pinned_requirements()
    for key, rule in own_rules().items():
        ubuntu = rule['ubuntu']
        if isinstance(ubuntu, list):
            assert ubuntu == [key], key                 # an apt package of the key's name
            assert not key.endswith('-pip'), key
        else:
            assert key.endswith('-pip'), key
            for spec in ubuntu['pip']['packages']:
                assert Requirement(spec).name.lower() in pins, (key, spec)
        assert rule['debian'] == ubuntu, key


def stock_pins():
    """name -> version of what ``make test-stock`` installs (constraints-stock.txt wins)."""
    pins = {}
    for name in ('constraints.txt', 'constraints-stock.txt'):
        for line in (ROOT / name).read_text().splitlines():
            line = line.split('#')[0].strip()
            if line:
                package, version = line.split('==')
                pins[package.lower()] = Version(version)
    return pins


def test_stock_pins_satisfy_the_pip_rules_a_stock_install_gets():
    pins = stock_pins()
    specified = 0
    for key, rule in own_rules().items():
        if isinstance(rule['ubuntu'], dict):
            for spec in rule['ubuntu']['pip']['packages']:
                req = Requirement(spec)
                assert pins[req.name.lower()] in req.specifier, (key, spec, pins[req.name])
                specified += bool(req.specifier)
    assert specified, 'the pyarrow rule carries its specifier'
    assert Version('26.0.1') not in Requirement('pyarrow<26').specifier   # the parse itself


def test_numba_comes_from_pip_on_noble_not_from_the_rosdistro_apt_key():
    keys = package_keys()
    assert 'python3-numba-pip' in keys and 'python3-numba' not in keys
    assert own_rules()['python3-numba-pip']['ubuntu'] == {'pip': {'packages': ['numba']}}
