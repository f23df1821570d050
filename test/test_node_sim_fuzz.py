"""The installed ``sim`` under hostile inputs and parameter requests (issue 14 item 4).

Every test starts the colcon-installed executable in its own ROS domain (conftest) and probes
it from outside, as a user's nodes would:

* **bad inputs in random order** (lockstep, so every tick is known): batches of NaN, +-inf,
  +-1e308, subnormals, -0.0, out-of-range and valid values on all four inputs; after each
  batch (every message taken: the sim's ``inputs_received`` on /diagnostics) a few ticks are
  stepped, and every published state equals the physics core run offline with the inputs the
  documented contract says the sim holds (test/node_fuzz.py ``held_after``: drop a non-finite
  value, clamp an out-of-range one, refuse a gear outside 0..n); the diagnostics counters equal
  the oracle's exactly.
* **a flood** (test/node_fuzz.py ``flood`` in child processes, on all four inputs, values that
  leave the vehicle as it is, the sim paced to real time on its own clock): no tick lost
  (every output stamp on the tick grid, none missing or doubled), every output finite, the
  sim's memory flat (< 5 MB growth while flooded), the probe's own throttle steps
  (republished every 10 ms, as a controller does) still reach the tractive force. The rate,
  gap p99, sim CPU and latency are printed (``make soak`` floods 60 s at 10 kHz:
  test/soak_inputs.py).
* **random SetParameters** (names, types, values, arrays, read-only and foreign names, one by one
  and atomically): the node never dies, every refusal has a one-line reason naming the
  parameter, a refused change leaves every value as it was, an accepted one is a valid
  run-time parameter, the parameter list never changes, and the states stay equal to the
  physics core run offline with the accepted changes applied at the same ticks.
"""

from __future__ import annotations

import json
import math
import os
import random
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import (GetParameters, ListParameters, SetParameters,
                                SetParametersAtomically)
from rclpy.parameter import parameter_value_to_python
from std_msgs.msg import Float64, Int8
from std_srvs.srv import Trigger

from conftest import config_path, START_TIMEOUT_S
from node_fuzz import FLOAT_POOL, held_after, random_value, TOPICS
from vehicle_longdyn.io.config import config_from_flat, read_params_file
from vehicle_longdyn.nodes.settings import SIM_PARAMETERS
from vehicle_longdyn.physics.model import Simulator

HERE = os.path.dirname(os.path.abspath(__file__))
SEDAN = config_path('sedan.yaml')
N_GEARS = 5                      # config/sedan.yaml
REL_TOL = 1e-9                   # same code, same inputs: round-off
RATE_HZ = 100.0
PERIOD_NS = 10_000_000
COUNTERS = ('inputs_dropped', 'inputs_clamped', 'inputs_refused')
RSS_FLAT_MB = 5.0                # the soak's goal for memory growth, also under a flood


def close(a, b, rel=REL_TOL, abs_=1e-9):
    return abs(a - b) <= abs_ + rel * max(abs(a), abs(b))


def stamp_ns(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def merged_flat(*files):
    flat = {}
    for path in files:
        flat.update(read_params_file(path))
    return flat


def sim_report_values(diag):
    """The newest /sim DiagnosticStatus values, or None."""
    for msg in reversed(diag.messages):
        for status in msg.status:
            if status.name == '/sim':
                return {kv.key: kv.value for kv in status.values}
    return None


def finite_state(odom):
    return all(math.isfinite(v) for v in (odom.twist.twist.linear.x, odom.pose.pose.position.x))


class Lockstep:
    """A lockstep sim process, the probe's publishers, and an offline twin of its physics."""

    def __init__(self, ros, launch_exe, params_file, **overrides):
        values = {'publish_clock': True, 'lockstep': True, 'input_timeout_s': 0.0,
                  'rate_hz': RATE_HZ, **overrides}
        self.params = params_file(values)
        self.flat = merged_flat(SEDAN, self.params)
        self.ros = ros
        self.proc = launch_exe('sim', params_files=[SEDAN, self.params])
        self.odom = ros.record(Odometry, '/odom', 1000)
        self.diag = ros.record(DiagnosticArray, '/diagnostics', 100)
        self.step_client = ros.node.create_client(Trigger, '/sim/step')
        cfg = config_from_flat(self.flat)
        self.steps = round(cfg.simulation.physics_rate_hz / RATE_HZ)
        self.twin = Simulator(cfg, physics_rate_hz=cfg.simulation.physics_rate_hz)
        self.held = {'throttle': 0.0, 'brake': 0.0, 'road_grade': 0.0,
                     'gear': int(cfg.initial.gear)}
        assert ros.spin_until(lambda: self.step_client.service_is_ready()
                              or not self.proc.running(), START_TIMEOUT_S), self.proc.output()
        assert self.proc.running(), self.proc.output()

    def step(self, n=1):
        """Step the sim n ticks and the twin with the held inputs; compare every state."""
        for _ in range(n):
            before = len(self.odom.messages)
            response = self.ros.call(self.step_client, Trigger.Request())
            assert response.success, response.message
            assert self.ros.spin_until(lambda: len(self.odom.messages) > before, 30.0), \
                self.proc.output()
            assert len(self.odom.messages) == before + 1, 'one tick, one odom message'
            h = self.held
            self.twin.advance(self.steps, h['throttle'], h['brake'], h['gear'], h['road_grade'])
            got, want = self.odom.messages[-1], self.twin.state
            assert finite_state(got)
            assert close(got.twist.twist.linear.x, want.speed_m_per_s), (got.twist.twist.linear.x,
                                                                         want.speed_m_per_s)
            assert close(got.pose.pose.position.x, want.distance_m)


def test_bad_inputs_in_random_order_hold_what_the_contract_says(ros, launch_exe, params_file,
                                                                n_batches=12, seed=14):
    sim = Lockstep(ros, launch_exe, params_file, **{'initial.speed': 12.0, 'initial.gear': 3})
    pubs = {t: ros.publisher(Int8 if t == 'gear' else Float64, '/' + t) for t in TOPICS}
    assert ros.spin_until(lambda: all(p.get_subscription_count() for p in pubs.values()), 30.0)
    assert ros.spin_until(lambda: sim_report_values(sim.diag) is not None, 30.0)
    rng = random.Random(seed)
    expected = dict.fromkeys(COUNTERS, 0)
    sent = 0
    sim.step(2)
    for _ in range(n_batches):
        # At most 8 messages per topic per batch: within the input queue depth (10), so none
        # is replaced before the sim takes it, and the held value is exactly the oracle's.
        batch = [(t, random_value(rng, t, N_GEARS)) for t in TOPICS
                 for _ in range(rng.randint(0, 8))]
        rng.shuffle(batch)
        for topic, value in batch:
            msg = Int8(data=value) if topic == 'gear' else Float64(data=value)
            pubs[topic].publish(msg)
            sim.held[topic], counter = held_after(topic, value, sim.held[topic], N_GEARS)
            if counter:
                expected[counter] += 1
        sent += len(batch)
        assert ros.spin_until(lambda: int(sim_report_values(sim.diag)['inputs_received'])
                              == sent, 60.0), (sim_report_values(sim.diag), sent)
        sim.step(rng.randint(1, 3))
    report = sim_report_values(sim.diag)
    assert {k: int(report[k]) for k in COUNTERS} == expected
    assert sum(expected.values()) > 0 and sent > 4 * n_batches
    assert sim.proc.interrupt() == 0
    assert 'Traceback' not in sim.proc.output()


# ---------------------------------------------------------------------------- flood
def flood_and_measure(ros, launch_exe, params_file, rate_hz, duration_s, steps=5,
                      processes=1):
    """Flood a 100 Hz sim paced to real time; return the figures (asserts the invariants).

    The sim owns time (``publish_clock`` at ``real_time_factor`` 1): every tick is run and
    published whatever the load, and a machine too loaded to keep the pace shows as a lower
    rate (printed). Following the wall clock instead, a sim starved for over a second drops
    that backlog by design (``MAX_BACKLOG_S``), flood or not, and no tick count could be
    asserted on a loaded machine.
    """
    params = params_file({'rate_hz': RATE_HZ, 'input_timeout_s': 0.0, 'initial.speed': 15.0,
                          'initial.gear': 3, 'publish_clock': True, 'real_time_factor': 1.0})
    sim = launch_exe('sim', params_files=[SEDAN, params])
    odom, forces = [], []
    ros.node.create_subscription(Odometry, '/odom',
                                 lambda m, info: odom.append((info['source_timestamp'], m)),
                                 1000)
    ros.node.create_subscription(Float64, '/tractive_force',
                                 lambda m, info: forces.append((info['source_timestamp'],
                                                                m.data)), 1000)
    diag = ros.record(DiagnosticArray, '/diagnostics', 100)
    throttle = ros.publisher(Float64, '/throttle')
    gear = ros.publisher(Int8, '/gear')
    assert ros.spin_until(lambda: len(odom) > 20 and throttle.get_subscription_count() > 0,
                          START_TIMEOUT_S), sim.output()
    gear.publish(Int8(data=3))
    throttle.publish(Float64(data=0.2))
    ros.spin_for(0.5)
    log = open(os.path.join(ros_tmp(sim), 'flooder.log'), 'w')
    flooder = subprocess.Popen([sys.executable, os.path.join(HERE, 'node_fuzz.py'), 'flood',
                                '--rate', repr(rate_hz), '--duration', repr(duration_s),
                                '--processes', str(processes)],
                               stdout=subprocess.PIPE, stderr=log, text=True,
                               env=dict(os.environ, PYTHONUNBUFFERED='1'))
    try:
        assert ros.spin_until(lambda: sim_received(diag) > 1000 or flooder.poll() is not None,
                              60.0), 'the flood did not reach the sim'
        first = len(odom)
        rss_start = rss_bytes(sim.proc.pid)
        cpu_start, wall_start = cpu_seconds(sim.proc.pid), time.monotonic()
        latencies, level = [], 0.2
        for _ in range(steps):
            level = 0.8 if level == 0.2 else 0.2
            before = forces[-1][1]
            n0 = len(forces)
            sent_ns = time.time_ns()
            changed = None
            deadline = time.monotonic() + 30.0
            while changed is None and time.monotonic() < deadline:
                # A controller publishes at its own rate (here every 10 ms of wall time): a
                # message the flood pushed out of the sim's input queue is followed by the next.
                throttle.publish(Float64(data=level))
                ros.spin_for(0.01)
                changed = next((t for t, f in forces[n0:] if abs(f - before) > 300.0), None)
            assert changed is not None, \
                'a throttle step did not reach the tractive force through the flood'
            latencies.append((changed - sent_ns) / 1e6)
            ros.spin_for(0.3)
        # Keep taking the outputs until the flood ends: every tick of it is checked.
        deadline = time.monotonic() + duration_s + 60.0
        while flooder.poll() is None and time.monotonic() < deadline:
            ros.spin_once(0.01)
        last = len(odom)
        rss_end = rss_bytes(sim.proc.pid)
        cpu_pct = 100 * (cpu_seconds(sim.proc.pid) - cpu_start) / (time.monotonic() - wall_start)
        out, _ = flooder.communicate(timeout=60.0)
    finally:
        if flooder.poll() is None:
            flooder.kill()
            flooder.wait()
        log.close()
    sent = json.loads(out.strip().splitlines()[-1])
    assert flooder.returncode == 0, out
    received = sim_received(diag)
    assert sim.running(), sim.output()
    assert sim.interrupt() == 0
    assert 'Traceback' not in sim.output()
    window = odom[first:last]
    stamps = [stamp_ns(m) for _, m in odom]
    steps_ns = [b - a for a, b in zip(stamps, stamps[1:])]
    assert steps_ns and all(s == PERIOD_NS for s in steps_ns), \
        ('ticks lost or doubled under the flood', sorted(set(steps_ns))[:10])
    assert all(finite_state(m) for _, m in odom)
    pub_ns = [t for t, _ in window]
    gaps = sorted(b - a for a, b in zip(pub_ns, pub_ns[1:]))
    span_s = (pub_ns[-1] - pub_ns[0]) / 1e9
    figures = {
        'flood_per_topic_hz': sent['rate_per_topic_hz'], 'flood_sent': sent['sent'],
        'taken_by_sim': received, 'rate_hz': (len(window) - 1) / span_s,
        'gap_p99_periods': gaps[int(0.99 * (len(gaps) - 1))] / PERIOD_NS,
        'gap_max_periods': gaps[-1] / PERIOD_NS,
        'latency_ms': sorted(latencies), 'ticks': len(odom), 'sim_cpu_pct': cpu_pct,
        'rss_growth_mb': (rss_end - rss_start) / 1e6}
    print('flood figures: ' + json.dumps(figures))
    return figures


def rss_bytes(pid):
    with open(f'/proc/{pid}/statm') as stream:
        return int(stream.read().split()[1]) * os.sysconf('SC_PAGE_SIZE')


def cpu_seconds(pid):
    with open(f'/proc/{pid}/stat') as stream:
        fields = stream.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')   # utime + stime


def ros_tmp(node_process):
    return os.path.dirname(node_process.log_path)


def sim_received(diag):
    values = sim_report_values(diag)
    return int(values['inputs_received']) if values else 0


def test_flood_on_all_four_inputs_loses_no_tick(ros, launch_exe, params_file):
    figures = flood_and_measure(ros, launch_exe, params_file, rate_hz=2000.0, duration_s=8.0,
                                steps=4)
    assert figures['taken_by_sim'] > 1000
    assert len(figures['latency_ms']) == 4
    assert figures['rss_growth_mb'] < RSS_FLAT_MB, figures


# ---------------------------------------------------------------------------- parameters
def spec_table():
    return {name: (default, meta) for s in SIM_PARAMETERS for name, default, meta in s.specs()}


FOREIGN = ('use_sim_time', 'start_type_description_service',
           'qos_overrides./odom.publisher.depth')
GARBAGE = ('', 'x', 'vehicle.mas', 'environment.', '.', 'environment..wind_speed', 'a' * 300,
           'välue', 'road/friction_scale', '~', ' road.friction_scale')
TYPES = tuple(range(1, 10))
BAD_TYPES = (0, 10, 99, 255)


def random_parameter_value(rng, type_):
    v = ParameterValue(type=type_)
    if type_ == ParameterType.PARAMETER_BOOL:
        v.bool_value = rng.random() < 0.5
    elif type_ == ParameterType.PARAMETER_INTEGER:
        v.integer_value = rng.choice((0, -1, 3, 2**63 - 1, -2**63))
    elif type_ == ParameterType.PARAMETER_DOUBLE:
        v.double_value = rng.choice(FLOAT_POOL + (rng.uniform(-400, 400),))
    elif type_ == ParameterType.PARAMETER_STRING:
        v.string_value = rng.choice(('', 'x', 'nan', '1.0', 'auto'))
    elif type_ == ParameterType.PARAMETER_BYTE_ARRAY:
        v.byte_array_value = [bytes([rng.randrange(256)]) for _ in range(rng.randint(0, 3))]
    elif type_ == ParameterType.PARAMETER_BOOL_ARRAY:
        v.bool_array_value = [rng.random() < 0.5 for _ in range(rng.randint(0, 3))]
    elif type_ == ParameterType.PARAMETER_INTEGER_ARRAY:
        v.integer_array_value = [rng.randint(-5, 5) for _ in range(rng.randint(0, 3))]
    elif type_ == ParameterType.PARAMETER_DOUBLE_ARRAY:
        v.double_array_value = [rng.choice(FLOAT_POOL) for _ in range(rng.randint(0, 4))]
    elif type_ == ParameterType.PARAMETER_STRING_ARRAY:
        v.string_array_value = ['x'] * rng.randint(0, 2)
    return v


def valid_runtime_change(rng, specs, runtime):
    """A change the documented range allows: a double strictly inside the spec's bounds."""
    name = rng.choice(sorted(runtime - {'real_time_factor'}))
    _, meta = specs[name]
    lo, hi = meta['lo'], meta['hi']
    value = rng.uniform(lo + 1e-6 * (hi - lo), hi - 1e-6 * (hi - lo))
    if name == 'environment.air_density':
        value = rng.choice((0.0, value))       # 0: from temperature and pressure
    return ParameterMsg(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                        double_value=value))


def random_request(rng, specs, runtime):
    msgs = []
    for _ in range(rng.randint(1, 3)):
        pick = rng.random()
        if pick < 0.25:
            msgs.append(valid_runtime_change(rng, specs, runtime))
            continue
        if pick < 0.55:
            name = rng.choice(sorted(runtime))
        elif pick < 0.75:
            name = rng.choice(sorted(set(specs) - runtime))
        elif pick < 0.85:
            name = rng.choice(FOREIGN)
        else:
            name = rng.choice(GARBAGE)
        type_ = rng.choice(TYPES + BAD_TYPES) if rng.random() < 0.2 else rng.choice(TYPES)
        msgs.append(ParameterMsg(name=name, value=random_parameter_value(rng, type_)))
    return msgs


def python_value(value: ParameterValue):
    got = parameter_value_to_python(value)
    return list(got) if isinstance(got, (list, tuple)) else got


def test_random_set_parameters_never_kill_and_refusals_change_nothing(
        ros, launch_exe, params_file, n_requests=120, seed=14):
    sim = Lockstep(ros, launch_exe, params_file, **{'initial.speed': 25.0, 'initial.gear': 0})
    specs = spec_table()
    runtime = frozenset(n for n, (_, meta) in specs.items() if meta.get('runtime'))
    set_client = ros.node.create_client(SetParameters, '/sim/set_parameters')
    atomic_client = ros.node.create_client(SetParametersAtomically,
                                           '/sim/set_parameters_atomically')
    get_client = ros.node.create_client(GetParameters, '/sim/get_parameters')
    list_client = ros.node.create_client(ListParameters, '/sim/list_parameters')
    names = sorted(ros.call(list_client, ListParameters.Request()).result.names)
    assert set(specs) <= set(names)
    values = dict(zip(names, (python_value(v) for v in ros.call(
        get_client, GetParameters.Request(names=names)).values)))
    rng = random.Random(seed)
    accepted = refused = 0
    sim.step(2)
    for k in range(n_requests):
        msgs = random_request(rng, specs, runtime)
        atomic = len(msgs) > 1 and rng.random() < 0.4
        if atomic:
            result = ros.call(atomic_client,
                              SetParametersAtomically.Request(parameters=msgs)).result
            results, groups = [result], [msgs]
        else:
            results = ros.call(set_client, SetParameters.Request(parameters=msgs)).results
            groups = [[m] for m in msgs]
        assert len(results) == len(groups)
        for result, group in zip(results, groups):
            if not result.successful:
                refused += 1
                reason = result.reason
                assert reason and '\n' not in reason, (group, reason)
                # the reason names a parameter of the request, or the empty name it holds (an
                # atomic request with one empty name is refused for that one)
                assert any(m.name and m.name in reason for m in group) or \
                    (any(not m.name for m in group) and 'empty name' in reason), \
                    (group[0].name, reason)
                continue
            accepted += 1
            for m in group:
                if m.name == 'use_sim_time':
                    # rclpy's own, settable at run time: this sim owns /clock, so it takes
                    # only false (its value: nothing changes); true is refused with a reason
                    assert python_value(m.value) is False, (m.name, python_value(m.value))
                    continue
                assert m.name in runtime, (m.name, 'accepted but not a run-time parameter')
                new = python_value(m.value)
                trial = dict(sim.flat, **{m.name: new})
                config_from_flat(trial)          # what was accepted is a config that loads
                sim.flat[m.name] = new
                values[m.name] = new
            sim.twin.update_runtime(config_from_flat(sim.flat))
        assert sim.proc.running(), sim.proc.output()
        got = ros.call(get_client, GetParameters.Request(names=names)).values
        now = dict(zip(names, (python_value(v) for v in got)))
        assert now == values, {n: (values[n], now[n]) for n in names if now[n] != values[n]}
        if k % 10 == 9:
            sim.step(3)
    assert sorted(ros.call(list_client, ListParameters.Request()).result.names) == names
    print(f'set_parameters: {n_requests} requests, {accepted} changes accepted, {refused} '
          'refused with a one-line reason; the node alive, every value unchanged by a refusal')
    assert accepted >= 20 and refused >= 60, (accepted, refused)
    sim.step(5)
    assert sim.proc.interrupt() == 0
    assert 'Traceback' not in sim.proc.output()
