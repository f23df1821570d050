"""The installed ``coastdown`` executable against the installed ``sim``, as a user runs them.

Every test has its own ROS_DOMAIN_ID (conftest fixtures), starts
``lib/vehicle_longdyn/sim --ros-args --params-file config/sedan.yaml --params-file <fast>``
with ``publish_clock`` and a high ``real_time_factor`` under a namespace, then
``lib/vehicle_longdyn/coastdown --ros-args -r __ns:=/car1 -p use_sim_time:=true ...``, and
waits in bounded loops. The bag is read back with ``rosbags`` (bags.py) and ``mcap``.

What is proved
--------------
* A 2-run coast-down (25 -> 15 m/s, +-1 % grade, 3 m/s wind flipped on the sim) ends with
  exit 0 and a bag whose every speed sample sits exactly on the sim's tick grid (no sample
  lost, none mis-stamped), whose metadata carries mass, wheel radius, directions and ambient,
  and which ``coastdown_fit`` (installed, no flags) fits to the sim config's truth.
* SIGINT or SIGTERM mid-run leaves a readable bag (rosbags and mcap agree) with the run
  marked partial.
* ``watch_only`` records a run driven by someone else and never publishes a command.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import time

from mcap.reader import make_reader
import numpy as np
import pytest
from rcl_interfaces.srv import GetParameters
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64, Int8, String

from conftest import config_path, installed_executable, START_TIMEOUT_S
from bag_checks import check_bag
from vehicle_longdyn.io.bags import read_bag, read_metadata
from vehicle_longdyn.io.config import config_from_flat, read_params_file

NS = '/car1'
SEDAN = config_path('sedan.yaml')
RATE_HZ = 50.0
TICK_NS = int(round(1e9 / RATE_HZ))
#: how long the recorder is stopped in the stall case: 400 ticks at real_time_factor 8 and
#: 50 Hz (the sim's writer history keeps 1000; with 10 and 1 before, 1 s lost about 390 samples)
STALL_S = 1.0
WIND_M_PER_S = 3.0
GRADE = 0.01
RUN_TIMEOUT_S = 300.0          # wall-time bound of one whole coast-down (about 20 s here)
# Tolerance on F0 and c. The sim's outputs are noise-free, and the same protocol run offline
# through the physics (no ROS) is fitted by coastdown_fit to 1e-4; the fitter's own goal for
# noise-free data is 1 % (issue 5). So whatever exceeds that is the recording's fault: with
# arrival-time stamps F0 came out at -500 N instead of 155 N, and with the run starting at
# the neutral *command* (2 ticks of throttle and shift transient inside the run) at 1.5 %
# off. Measured with publication-time stamps and settle_time_s = 1 s: 3e-5. 0.5 % is half
# the fitter's noise-free goal and fails for a single lost or doubled tick near the start.
FIT_REL_TOL = 0.005
LATCHED = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)   # the node's markers


def fast_sim_params(params_file, **extra):
    return params_file({'publish_clock': True, 'real_time_factor': 8.0, 'rate_hz': RATE_HZ,
                        'environment.wind_speed': WIND_M_PER_S, **extra})


def coastdown_args(output, **params):
    args = ['-r', f'__ns:={NS}', '-p', 'use_sim_time:=true', '-p', f'output:={output}']
    for name, value in params.items():
        text = str(value).lower() if isinstance(value, bool) else str(value)
        args += ['-p', f'{name}:={text}']
    return args


def truth(sim_params):
    """F0 and c the pair-averaged runs see: F0 + c w^2 and c (3.28: (v-w)^2 + (v+w)^2)."""
    flat = read_params_file(SEDAN)
    flat.update(read_params_file(sim_params))
    cfg = config_from_flat(flat)
    m, g = cfg.vehicle.mass_kg, cfg.environment.gravity_m_per_s2
    rho = cfg.environment.air_pressure_pa / (287.05 * cfg.environment.air_temperature_k)
    c = 0.5 * rho * cfg.vehicle.drag_coefficient * cfg.vehicle.frontal_area_m2
    f0 = cfg.rolling_resistance.f0 * m * g
    return f0 + c * WIND_M_PER_S ** 2, c, cfg


def wait_exit(proc, timeout_s=RUN_TIMEOUT_S):
    rc = proc.wait(timeout_s)
    assert rc is not None, f'coastdown still running after {timeout_s:g} s:\n{proc.output()}'
    return rc


def mcap_messages(bag_dir):
    """(topic, log_time_ns, data bytes) of the bag by the independent ``mcap`` reader."""
    files = [f for f in os.listdir(bag_dir) if f.endswith('.mcap')]
    assert len(files) == 1, files
    with open(os.path.join(bag_dir, files[0]), 'rb') as stream:
        return [(ch.topic, msg.log_time, msg.data)
                for _, ch, msg in make_reader(stream).iter_messages()]


def sim_parameter(ros, name):
    client = ros.node.create_client(GetParameters, f'{NS}/sim/get_parameters')
    request = GetParameters.Request(names=[name])
    return ros.call(client, request).values[0].double_value


def test_two_runs_fit_the_sim_truth(ros, launch_exe, params_file, tmp_path):
    sim_params = fast_sim_params(params_file)
    sim = launch_exe('sim', params_files=[SEDAN, sim_params], ros_args=['-r', f'__ns:={NS}'])
    bag = tmp_path / 'cd'
    cd = launch_exe('coastdown', ros_args=coastdown_args(
        bag, runs=2, start_speed=25.0, end_speed=15.0, grade=GRADE, recover_speed=14.0))
    rc = wait_exit(cd)
    assert rc == 0, cd.output()
    assert sim.running(), sim.output()

    meta = read_metadata(bag, f'{NS}/coastdown/metadata')
    assert meta['complete'] and meta['ended_by'] == 'done' and meta['runs_completed'] == 2
    assert [r['direction'] for r in meta['runs']] == [1, -1]
    assert [r['status'] for r in meta['runs']] == ['complete', 'complete']
    assert meta['mass_kg'] == 1400.0 and meta['wheel_radius_m'] == 0.31
    assert meta['vehicle_source'] == {'mass': 'sim', 'wheel_radius': 'sim'}
    assert meta['ambient']['wind_speed_m_per_s'] == WIND_M_PER_S
    assert meta['ambient']['air_temperature_k'] == 288.15
    assert meta['topics']['speed'] == f'{NS}/speed'
    assert meta['recording']['gaps'] == 0 and meta['recording']['doubled_stamps'] == 0
    check_bag(str(bag))        # sim time: one timeline, counts agree

    data = read_bag(bag, [f'{NS}/speed', f'{NS}/road_grade', f'{NS}/coastdown/run_marker',
                          f'{NS}/current_gear'])
    speed = data[f'{NS}/speed']
    # Publication-time stamps: every sample on the sim's tick grid, none lost or doubled.
    steps = np.diff(speed.times_ns)
    bad = np.flatnonzero(steps != TICK_NS)
    assert bad.size == 0, [(int(speed.times_ns[i]), int(steps[i])) for i in bad[:20]]
    assert np.all(speed.times_ns % TICK_NS == 0)
    for run in meta['runs']:
        inside = (speed.times_ns >= run['start_ns']) & (speed.times_ns <= run['end_ns'])
        v = speed.values[inside]
        assert v[0] >= 25.0 and 15.0 - 0.1 < v[-1] <= 15.0
        # the commanded grade of the run (what the track would give in that direction)
        grade = data[f'{NS}/road_grade']
        g_in = grade.values[(grade.times_ns >= run['start_ns'])
                            & (grade.times_ns <= run['end_ns'])]
        assert np.all(g_in == run['direction'] * GRADE)
        gear = data[f'{NS}/current_gear']
        late = (gear.times_ns >= run['start_ns'] + 2_000_000_000) & (
            gear.times_ns <= run['end_ns'])
        assert np.all(gear.values[late] == 0)
    events = [json.loads(text)['event'] for text in data[f'{NS}/coastdown/run_marker'].values]
    assert events == ['start', 'end', 'start', 'end']
    # The sim's wind was turned for run 2 and is restored afterwards.
    assert sim_parameter(ros, 'environment.wind_direction_deg') == 0.0
    assert 'wind_direction_deg = 180.0' in sim.output()

    out_json = tmp_path / 'fit.json'
    fit = subprocess.run([installed_executable('coastdown_fit'), str(bag), '--json',
                          str(out_json)], capture_output=True, text=True, timeout=300)
    assert fit.returncode == 0, fit.stderr
    result = json.loads(out_json.read_text())
    f0_true, c_true, _ = truth(sim_params)
    print(f'fit F0 {result["f0"]:.2f} N (truth {f0_true:.2f}), c {result["c"]:.5f} '
          f'(truth {c_true:.5f}), f1 {result["f1"]:.4f}, I {result["rotating_inertia"]}')
    assert result['runs'] == 2
    assert abs(result['f0'] - f0_true) <= FIT_REL_TOL * f0_true, result
    assert abs(result['c'] - c_true) <= FIT_REL_TOL * c_true, result


@pytest.mark.parametrize('sig, stall_s', [(signal.SIGINT, 0.0), (signal.SIGTERM, 0.0),
                                          (signal.SIGINT, STALL_S)],
                         ids=['SIGINT', 'SIGTERM', 'SIGINT-after-a-stall'])
def test_signal_mid_run_leaves_a_readable_bag_with_a_partial_run(
        ros, launch_exe, params_file, tmp_path, sig, stall_s):
    sim = launch_exe('sim', params_files=[SEDAN, fast_sim_params(params_file)],
                     ros_args=['-r', f'__ns:={NS}'])
    markers = ros.record(String, f'{NS}/coastdown/run_marker', LATCHED)
    speed = ros.record(Float64, f'{NS}/speed', 1000)
    bag = tmp_path / 'cd'
    cd = launch_exe('coastdown', ros_args=coastdown_args(
        bag, runs=2, start_speed=25.0, end_speed=15.0, recover_speed=14.0))
    assert ros.spin_until(lambda: markers.messages, START_TIMEOUT_S), cd.output()
    start = json.loads(markers.messages[0].data)
    assert start['event'] == 'start' and start['run'] == 1
    interrupt_below = 21.0
    if stall_s:
        # The recorder stops for a while (a loaded machine) while the sim goes on: every
        # sample it missed is re-sent (the sim's deep writer history), none lost or doubled.
        # It stops once the coast is under way (what the checks below need is recorded by
        # then, however slowly the backlog drains) and is interrupted well before end_speed.
        assert ros.spin_until(lambda: speed.last is not None and speed.last.data < 23.0,
                              RUN_TIMEOUT_S), cd.output()
        cd.proc.send_signal(signal.SIGSTOP)
        time.sleep(stall_s)
        cd.proc.send_signal(signal.SIGCONT)
        interrupt_below = 19.0
    # Interrupt in the middle of the coast (the speed has dropped, not yet to end_speed).
    assert ros.spin_until(lambda: speed.last is not None and speed.last.data < interrupt_below,
                          RUN_TIMEOUT_S), cd.output()
    assert cd.interrupt(sig) == 0, cd.output()
    assert sim.running()

    meta = read_metadata(bag, f'{NS}/coastdown/metadata')
    assert meta['ended_by'] == 'interrupted' and not meta['complete']
    assert meta['runs_completed'] == 0
    (run,) = meta['runs']
    assert run['partial'] and run['status'] == 'partial'
    assert run['start_ns'] == start['time_ns'] and run['end_ns'] > run['start_ns']
    data = read_bag(bag, [f'{NS}/speed', f'{NS}/coastdown/run_marker'])
    events = [json.loads(t)['event'] for t in data[f'{NS}/coastdown/run_marker'].values]
    assert events == ['start', 'partial']
    times = data[f'{NS}/speed'].times_ns
    assert times[-1] >= run['end_ns'] - TICK_NS
    # Every speed sample up to the interrupt: the grid is complete, and the recording goes
    # on past the start of the coast.
    steps = np.diff(times)
    bad = np.flatnonzero(steps != TICK_NS)
    assert bad.size == 0, (len(times), [(int(i), int(times[i]), int(steps[i])) for i in bad[:20]])
    assert data[f'{NS}/speed'].values[-1] < start['speed_m_per_s'] - 1.0
    # The independent mcap reader sees the same messages.
    by_mcap = [m for m in mcap_messages(bag) if m[0] == f'{NS}/speed']
    assert [m[1] for m in by_mcap] == times.tolist()
    # And the fitter says clearly that there is nothing to fit (exit 2, one line).
    fit = subprocess.run([installed_executable('coastdown_fit'), str(bag)],
                         capture_output=True, text=True, timeout=300)
    assert fit.returncode == 2 and 'Traceback' not in fit.stderr
    assert len(fit.stderr.strip().splitlines()) == 1, fit.stderr


def test_watch_only_records_without_commanding(ros, launch_exe, params_file, tmp_path):
    sim = launch_exe('sim', params_files=[SEDAN, fast_sim_params(
        params_file, **{'gearbox.mode': 'auto'})], ros_args=['-r', f'__ns:={NS}'])
    bag = tmp_path / 'watch'
    cd = launch_exe('coastdown', ros_args=coastdown_args(
        bag, runs=1, start_speed=20.0, end_speed=15.0, watch_only=True,
        alternate_direction=False))
    speed = ros.record(Float64, f'{NS}/speed', 1000)
    throttle = ros.publisher(Float64, f'{NS}/throttle')
    gear = ros.publisher(Int8, f'{NS}/gear')
    inputs = [f'{NS}/{name}' for name in ('throttle', 'brake', 'gear', 'road_grade')]

    def coastdown_subscribed():
        return all(any(info.node_name == 'coastdown'
                       for info in ros.node.get_subscriptions_info_by_topic(topic))
                   for topic in inputs)

    assert ros.spin_until(coastdown_subscribed, START_TIMEOUT_S), cd.output()
    assert ros.spin_until(lambda: speed.messages, START_TIMEOUT_S), sim.output()
    # The probe is the driver: accelerate in drive, then neutral at 21 m/s, coast.
    sent, coasting = 0, False
    while cd.running() and sent < 100000:
        coasting = coasting or speed.last.data >= 21.0
        throttle.publish(Float64(data=0.0 if coasting else 1.0))
        gear.publish(Int8(data=0 if coasting else 1))
        sent += 1
        ros.spin_for(0.02)
        for topic in inputs:
            writers = ros.node.get_publishers_info_by_topic(topic)
            assert not any(info.node_name == 'coastdown' for info in writers), topic
    assert wait_exit(cd) == 0, cd.output()

    meta = read_metadata(bag, f'{NS}/coastdown/metadata')
    assert meta['watch_only'] and meta['complete'] and meta['ended_by'] == 'done'
    (run,) = meta['runs']
    assert run['status'] == 'complete' and run['direction'] == 1
    data = read_bag(bag, [f'{NS}/throttle', f'{NS}/gear', f'{NS}/speed'])
    # It recorded the driver's inputs (the probe's), and nobody else's.
    assert 0 < len(data[f'{NS}/throttle'].times_ns) <= sent
    assert set(data[f'{NS}/gear'].values.tolist()) <= {0, 1}
    assert 'parameters changed' not in sim.output()
    assert math.isclose(sim_parameter(ros, 'environment.wind_direction_deg'), 0.0)
    spd = data[f'{NS}/speed']
    inside = (spd.times_ns >= run['start_ns']) & (spd.times_ns <= run['end_ns'])
    assert spd.values[inside][0] >= 19.0 and spd.values[inside][-1] <= 15.0
