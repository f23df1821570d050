"""Every rosdep key of package.xml resolves on Ubuntu: a ROS package, a key of the ROS
rosdistro database, or a key of the package's own rosdep file (rosdep/vehicle_longdyn.yaml).

The rosdistro keys below were looked up in ros/rosdistro ``rosdep/python.yaml`` (commit
8468e88ccd, 2026-08): ``python3-dask``, ``python3-distributed``, ``python3-pyarrow*`` and
``python3-mcap-pip`` are not there, so the package's own file defines them; the pip
packages it names must be the ones requirements.txt pins.
"""

import pathlib
import re

import yaml

ROOT = pathlib.Path(__file__).resolve().parents[1]
#: Keys of ros/rosdistro rosdep/python.yaml (and base.yaml) this package relies on.
ROSDISTRO_KEYS = {'python3-numpy', 'python3-scipy', 'python3-yaml', 'python3-matplotlib',
                  'python3-numba', 'python3-rosbags-pip', 'python3-pytest', 'python3-flake8',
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
            for name in ubuntu['pip']['packages']:
                assert name.lower() in pins, (key, name)
        assert rule['debian'] == ubuntu, key
