"""The coastdown node's pure helpers, parameters, and in-process runs (the probe is the car).

The in-process runs use the wall clock and no sim.

Oracles are closed forms (the upshift speed is ``n r / (i_g i_0)``, 3.4x) and the messages the
probe itself published: the bag must hold them at their publication times.
"""

from __future__ import annotations

import math
import subprocess
import time

import numpy as np
import pytest
from rclpy.parameter import Parameter
from std_msgs.msg import Float64, Int8

from conftest import installed_executable
from bag_checks import check_bag
from vehicle_longdyn.io.bags import read_bag, read_metadata
from vehicle_longdyn.io.config import ConfigError
from vehicle_longdyn.io.node_settings import CoastdownSettings
from vehicle_longdyn.nodes.coastdown import CoastdownNode
from vehicle_longdyn.physics.params import ParameterError


@pytest.mark.parametrize('values, words', [
    ({'end_speed_m_per_s': 30.0, 'start_speed_m_per_s': 25.0}, ['end_speed', '30', 'start_speed']),
    ({'runs': 0}, ['runs = 0 is invalid: allowed >= 1 and <= 1000']),
    ({'grade': 0.5}, ['grade = 0.5 is invalid: allowed >= -0.3 and <= 0.3 rise/run']),
    ({'shift_speeds_m_per_s': (20.0, 10.0)}, ['shift_speeds', 'increasing']),
    ({'ambient_air_temperature_k': -1.0}, ['ambient.air_temperature', '-1']),
])
def test_bad_settings_name_the_parameter_value_and_range(values, words):
    with pytest.raises(ParameterError) as info:
        CoastdownSettings(**values)
    text = str(info.value)
    assert '\n' not in text
    for word in words:
        assert word in text, text


def test_bad_parameter_on_the_command_line_exits_2_with_one_line(tmp_path, ros_domain):
    exe = installed_executable('coastdown')
    proc = subprocess.run([exe, '--ros-args', '-p', 'start_speed:=10.0', '-p',
                           'end_speed:=20.0', '-p', f'output:={tmp_path / "x"}'],
                          capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and 'end_speed = 20' in lines[0], proc.stderr
    assert not (tmp_path / 'x').exists()
    (tmp_path / 'bag').mkdir()
    (tmp_path / 'bag' / 'notes.txt').write_text('not a bag')
    proc = subprocess.run([exe, '--ros-args', '-p', f'output:={tmp_path / "bag"}'],
                          capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert proc.returncode == 2 and 'exists' in proc.stderr, proc.stderr
    assert (tmp_path / 'bag' / 'notes.txt').read_text() == 'not a bag'


def test_a_misspelt_parameter_fails_and_a_shared_sim_params_file_does_not(ros, tmp_path):
    with pytest.raises(ConfigError) as info:
        CoastdownNode(context=ros.context, parameter_overrides=[
            Parameter('start_sped', value=25.0), Parameter('output', value=str(tmp_path / 'a'))])
    assert 'start_sped' in str(info.value) and "did you mean 'start_speed'?" in str(info.value)
    assert not (tmp_path / 'a').exists()
    node = CoastdownNode(context=ros.context, parameter_overrides=[
        Parameter('vehicle.mass', value=1400.0), Parameter('rate_hz', value=100.0),
        Parameter('sim_node', value=''), Parameter('output', value=str(tmp_path / 'b'))])
    node.destroy_node()
    assert (tmp_path / 'b' / 'metadata.yaml').exists()


def test_parameters_are_declared_with_descriptors(ros, tmp_path):
    node = CoastdownNode(context=ros.context, parameter_overrides=[
        Parameter('output', value=str(tmp_path / 'bag')), Parameter('sim_node', value=''),
        Parameter('runs', value=3), Parameter('start_speed', value=20)])
    try:
        assert node.get_parameter('runs').value == 3
        assert node.get_parameter('start_speed').value == 20.0   # int accepted for a double
        desc = node.describe_parameter('end_speed')
        assert desc.read_only and '[m/s]' in desc.description
        assert desc.floating_point_range[0].from_value == 0.1
        assert node.describe_parameter('runs').integer_range[0].to_value == 1000
        assert node.has_parameter('ambient.air_pressure')
    finally:
        node.destroy_node()
    meta = read_metadata(tmp_path / 'bag', '/coastdown/metadata')
    assert meta['ended_by'] == 'interrupted' and meta['runs'] == []


def test_watch_only_in_process_on_the_wall_clock(ros, tmp_path):
    """No sim, no sim time: the probe publishes a coast; the bag keeps publication times."""
    bag = tmp_path / 'bag'
    node = CoastdownNode(context=ros.context, parameter_overrides=[
        Parameter('output', value=str(bag)), Parameter('sim_node', value=''),
        Parameter('watch_only', value=True), Parameter('runs', value=1),
        Parameter('start_speed', value=20.0), Parameter('end_speed', value=15.0),
        Parameter('mass', value=1500.0), Parameter('wheel_radius', value=0.3),
        Parameter('ambient.air_temperature', value=293.15),
        Parameter('ambient.air_pressure', value=100000.0)])
    ros.add_node(node)
    try:
        speed_pub = ros.publisher(Float64, '/speed', 1000)
        gear_pub = ros.publisher(Int8, '/current_gear', 1000)
        assert ros.spin_until(lambda: speed_pub.get_subscription_count() > 0
                              and gear_pub.get_subscription_count() > 0, 30.0)
        published = []
        # 22 m/s in 3rd, neutral, then -0.5 m/s per sample down to the end speed, 15 m/s: the
        # sample that ends the test is the last one (the node closes its bag at the end).
        speeds = [22.0, 22.0] + list(np.arange(21.5, 14.9, -0.5))
        for k, v in enumerate(speeds):
            gear = 3 if k < 2 else 0
            gear_pub.publish(Int8(data=gear))
            assert ros.spin_until(lambda: node.procedure.gear == gear, 10.0)
            t0 = time.time_ns()
            speed_pub.publish(Float64(data=float(v)))
            published.append((t0, time.time_ns()))
            ros.spin_for(0.01)
        assert ros.spin_until(node.finished.done, 30.0)
        assert node.finished.result() == 0
        # every sample published is in the bag before it closes (a loaded machine delivers late)
        assert ros.spin_until(lambda: node._grid['speed_samples'] == len(speeds), 30.0)
        assert not any(pub for pub in node.publishers
                       if pub.topic_name in ('/throttle', '/brake', '/gear', '/road_grade'))
    finally:
        ros.executor.remove_node(node)
        ros.nodes.remove(node)
        node.destroy_node()
    meta = read_metadata(bag, '/coastdown/metadata')
    assert meta['mass_kg'] == 1500.0 and meta['wheel_radius_m'] == 0.3
    assert meta['vehicle_source'] == {'mass': 'parameter', 'wheel_radius': 'parameter'}
    assert math.isclose(meta['ambient']['air_density_kg_per_m3'],
                        100000.0 / (287.05 * 293.15), rel_tol=1e-12)
    assert meta['sim_node'] is None and meta['complete']
    (run,) = meta['runs']
    speed = read_bag(bag, ['/speed'])['/speed']
    assert speed.values.tolist() == [float(v) for v in speeds]
    # Log time = publication time: inside the probe's [before, after] publish() window.
    for t_ns, (before, after) in zip(speed.times_ns.tolist(), published):
        assert before <= t_ns <= after
    start = speeds.index(21.5)          # first sample after neutral at >= 20 - 1 m/s
    end = next(k for k, v in enumerate(speeds) if v <= 15.0)
    assert run['start_ns'] == speed.times_ns[start] and run['end_ns'] == speed.times_ns[end]
    # one wall-clock timeline: the metadata is stamped at the first recorded time, not 0
    check_bag(str(bag), max_span_s=(published[-1][1] - published[0][0]) / 1e9 + 1.0)


def test_interrupt_while_accelerating_marks_the_run_partial(ros, tmp_path):
    """Interrupting the drive of a vehicle that is not the sim leaves a partial run.

    With ``sim_node ''`` commands go out on the input topics; destroying the node in the
    middle of the acceleration (what Ctrl-C does) marks the run partial.
    """
    bag = tmp_path / 'bag'
    node = CoastdownNode(context=ros.context, parameter_overrides=[
        Parameter('output', value=str(bag)), Parameter('sim_node', value=''),
        Parameter('runs', value=2), Parameter('start_speed', value=25.0),
        Parameter('end_speed', value=15.0), Parameter('grade', value=0.02),
        Parameter('throttle', value=0.8), Parameter('mass', value=1400.0)])
    ros.add_node(node)
    throttle = ros.record(Float64, '/throttle', 100)
    gear = ros.record(Int8, '/gear', 100)
    grade = ros.record(Float64, '/road_grade', 100)
    try:
        speed_pub = ros.publisher(Float64, '/speed', 100)
        assert ros.spin_until(lambda: speed_pub.get_subscription_count() > 0, 30.0)
        speed_pub.publish(Float64(data=5.0))
        # Run 1 (direction +1): throttle, drive (no shift script, no sim: gear 1), +grade.
        assert ros.spin_until(lambda: throttle.last is not None and throttle.last.data == 0.8
                              and gear.last is not None and gear.last.data == 1
                              and grade.last is not None, 30.0)
        assert grade.last.data == 0.02
        assert all(m.data == 0.02 for m in grade.messages)
    finally:
        ros.executor.remove_node(node)
        ros.nodes.remove(node)
        node.destroy_node()
    meta = read_metadata(bag, '/coastdown/metadata')
    assert meta['ended_by'] == 'interrupted' and meta['runs_completed'] == 0
    (run,) = meta['runs']
    assert run['status'] == 'partial' and run['partial'] and run['start_ns'] is None
    markers = read_bag(bag, ['/coastdown/run_marker'])['/coastdown/run_marker']
    assert [m for m in markers.values if '"partial"' in m]


def test_no_sim_fails_the_test_with_exit_status_1(ros, tmp_path):
    bag = tmp_path / 'bag'
    node = CoastdownNode(context=ros.context, parameter_overrides=[
        Parameter('output', value=str(bag)), Parameter('sim_node', value='nosuch_sim'),
        Parameter('sim_timeout_s', value=0.5)])
    ros.add_node(node)
    try:
        assert ros.spin_until(node.finished.done, 30.0)
        assert node.finished.result() == 1
    finally:
        ros.executor.remove_node(node)
        ros.nodes.remove(node)
        node.destroy_node()
    meta = read_metadata(bag, '/coastdown/metadata')
    assert meta['ended_by'].startswith('error: sim node /nosuch_sim not found')
    assert meta['runs'] == [] and not meta['complete']


def test_a_sigint_while_a_sample_is_being_recorded_loses_no_sample(ros, tmp_path):
    """Ctrl-C arriving while the node writes a sample it took (the handler of run_node,
    InterruptOnce, called from inside the bag write) waits for the callback's end: the sample
    is in the bag, then the KeyboardInterrupt ends the spin and the interrupt closes the bag.
    Before, the KeyboardInterrupt cut the write short and the sample was lost (a fresh
    clone's suite at load 5 had one speed sample missing before the last)."""
    import signal
    from vehicle_longdyn.nodes import common
    bag = tmp_path / 'bag'
    node = CoastdownNode(context=ros.context, parameter_overrides=[
        Parameter('output', value=str(bag)), Parameter('sim_node', value=''),
        Parameter('watch_only', value=True), Parameter('runs', value=1),
        Parameter('start_speed', value=20.0), Parameter('end_speed', value=15.0)])
    handler = common.InterruptOnce()
    record = node._rec.record
    signalled = []

    def record_then_signal(topic, stamp_ns, value):
        if topic == '/speed' and not signalled:
            signalled.append(stamp_ns)
            handler(signal.SIGINT, None)          # the signal comes in the middle of a write
        return record(topic, stamp_ns, value)

    node._rec.record = record_then_signal
    speed = node._recorder('speed')
    stamps = [time.time_ns() + k * 10_000_000 for k in range(3)]
    try:
        speed(Float64(data=22.0), {'source_timestamp': stamps[0]})   # recorded, interrupted
        pytest.fail('no KeyboardInterrupt after the callback')
    except KeyboardInterrupt:
        pass
    finally:
        common._DEFERRAL.depth, common._DEFERRAL.pending = 0, False
    with pytest.raises(KeyboardInterrupt):                # outside a callback: at once
        common.InterruptOnce()(signal.SIGINT, None)
    assert node.interrupted() == 0
    node.destroy_node()
    got = read_bag(bag, ['/speed'])['/speed']
    assert got.times_ns.tolist() == stamps[:1] and got.values.tolist() == [22.0]
    assert read_metadata(bag, '/coastdown/metadata')['ended_by'] == 'interrupted'
