"""The interfaces module: the one place of topics, types, QoS, frames, units and channel names.

Checked: it imports nothing (the physics layer may use it); nothing else in the package defines
a unit or time constant again; the channel names follow the ``<name>_<unit>`` grammar; and the
sim node publishes and subscribes exactly the topics and types the module names.
"""

from __future__ import annotations

import ast
import math
import pathlib
import re
import subprocess
import sys

from vehicle_longdyn import interfaces as itf

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = ROOT / 'vehicle_longdyn'
UNIT_CONSTANTS = ('NS_PER_S', 'RPM_TO_RAD_PER_S', 'RAD_PER_S_TO_RPM', 'M_PER_S_TO_KM_PER_H',
                  'KM_PER_H_TO_M_PER_S', 'KM_PER_H', 'KMH', 'KPH', 'KMH_TO_M_PER_S')


def test_interfaces_imports_no_package_module_and_no_ros():
    tree = ast.parse((PACKAGE / 'interfaces.py').read_text())
    top = [n for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))]
    modules = [a.name for n in top if isinstance(n, ast.Import) for a in n.names]
    modules += [n.module for n in top if isinstance(n, ast.ImportFrom)]
    assert set(modules) <= {'__future__', 'math', 'typing'}, modules
    code = ('import sys, vehicle_longdyn.interfaces; '
            'bad = [m for m in sys.modules if m.split(".")[0] in ("rclpy", "rosbags", "numpy")]; '
            'print(bad); sys.exit(bool(bad))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         cwd=ROOT, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr


def test_unit_constants_are_exact():
    assert itf.NS_PER_S == 10**9 and isinstance(itf.NS_PER_S, int)
    assert itf.RPM_TO_RAD_PER_S * itf.RAD_PER_S_TO_RPM == 1.0
    assert 3000 * itf.RPM_TO_RAD_PER_S == 100 * math.pi
    assert itf.M_PER_S_TO_KM_PER_H * itf.KM_PER_H_TO_M_PER_S == 1.0
    assert 100 * itf.KM_PER_H_TO_M_PER_S == 100 / 3.6


def _constant_definitions(path: pathlib.Path):
    """``(line, text)`` of unit constants and of products or quotients with a bare 1e9 or 3.6."""
    tree = ast.parse(path.read_text())
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign):
            for target in node.targets:
                name = getattr(target, 'id', None) or getattr(target, 'attr', None)
                if name and name.lstrip('_') in UNIT_CONSTANTS:
                    found.append((node.lineno, f'{name} = ...'))
        elif isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Mult, ast.Div)):
            for side in (node.left, node.right):
                if isinstance(side, ast.Constant) and type(side.value) in (int, float) \
                        and side.value in (1e9, 3.6):     # 1e9 == 1_000_000_000
                    found.append((node.lineno, f'* or / {side.value!r}'))
    return found


def test_no_second_definition_of_a_unit_or_time_constant():
    offenders = []
    for path in sorted(PACKAGE.rglob('*.py')):
        if path.name == 'interfaces.py':
            continue
        offenders += [f'{path.relative_to(ROOT)}:{line}: {text}'
                      for line, text in _constant_definitions(path)]
    assert not offenders, 'defined again (use vehicle_longdyn.interfaces):\n' + \
        '\n'.join(offenders)


def test_channel_names_follow_the_grammar():
    grammar = re.compile(r'^[a-z][a-z0-9]*(_[a-z0-9]+)*$')
    unitless = {'slip', 'gear', 'throttle', 'brake', 'road_grade', 'battery_soc'}
    units = ('_s', '_m_per_s', '_rad_per_s', '_n', '_m', '_m_per_s2', '_g_per_s', '_g', '_w')
    channels = itf.INPUT_CHANNELS + itf.RESULT_CHANNELS + itf.ENERGY_CHANNELS
    for name in channels:
        assert grammar.match(name), name
        assert name in unitless or name.endswith(units), name
    assert itf.RESULT_CHANNELS[0] == itf.INPUT_CHANNELS[0] == 'time_s'
    assert len(set(itf.RESULT_CHANNELS)) == len(itf.RESULT_CHANNELS)
    for old, new in itf.DEPRECATED_CHANNELS.items():
        assert new in channels and old not in channels and itf.channel_for(old) == new
    assert itf.channel_for('speed_m_per_s') == 'speed_m_per_s'


def test_qos_specs_build_rclpy_profiles():
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
    assert itf.rclpy_qos(itf.CLOCK_SUB_QOS).reliability == ReliabilityPolicy.BEST_EFFORT
    profile = itf.rclpy_qos(itf.MARKER_QOS)
    assert profile.durability == DurabilityPolicy.TRANSIENT_LOCAL and profile.depth == 100
    assert itf.METADATA_QOS.transient_local and not itf.RECORD_QOS.transient_local


def test_sim_node_offers_exactly_the_named_topics(ros):
    from conftest import config_path
    from rclpy.parameter import Parameter

    from vehicle_longdyn.io.config import read_params_file
    from vehicle_longdyn.nodes.sim import SimNode
    overrides = []
    for name, value in read_params_file(config_path('sedan.yaml')).items():
        if isinstance(value, list):
            overrides.append(Parameter(name, Parameter.Type.DOUBLE_ARRAY,
                                       [float(v) for v in value]))
        else:
            overrides.append(Parameter(name, value=value))
    overrides.append(Parameter('publish_clock', value=True))
    overrides.append(Parameter('real_time_factor', value=0.0))
    node = ros.add_node(SimNode(context=ros.context, parameter_overrides=overrides))

    infra = ('/rosout', '/parameter_events')

    def graph():
        pubs = {n: t for n, t in node.get_publisher_names_and_types_by_node('sim', '/')
                if n not in infra}
        subs = {n: t for n, t in node.get_subscriber_names_and_types_by_node('sim', '/')
                if n not in infra}
        return pubs, subs

    expected_pubs = {'/' + n: [t] for n, t in itf.OUTPUT_TOPICS.items()}
    expected_pubs.update({'/' + n: [t] for n, t in itf.STAMPED_OUTPUT_TOPICS.items()})
    expected_pubs.update({n.replace('~', '/sim'): [t]
                          for n, t in itf.GROUND_TRUTH_TOPICS.items()})
    expected_pubs[itf.CLOCK_TOPIC] = [itf.CLOCK]
    expected_pubs[itf.DIAGNOSTICS_TOPIC] = [itf.DIAGNOSTIC_ARRAY]
    expected_subs = {'/' + n: [t] for n, t in itf.INPUT_TOPICS.items()}
    ros.spin_until(lambda: graph() == (expected_pubs, expected_subs), timeout_s=20.0)
    assert graph() == (expected_pubs, expected_subs)
