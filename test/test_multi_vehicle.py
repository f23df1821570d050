"""Two namespaced vehicles, each a sim and a cruise node: nothing crosses between them.

The set of processes is the one ``launch/multi_vehicle.launch.py`` starts, built by the same
function (:func:`vehicle_longdyn.nodes.multi_vehicle.multi_vehicle_processes`); here each is
started as the installed executable with that process's ``--ros-args``. Oracles: the ROS graph
(every endpoint of a namespaced topic belongs to a node of that namespace; ``/clock`` has one
publisher, the leader's sim), each cruise node reading its own sim's vehicle (the masses of the
two shipped configs), and each vehicle tracking its own command.
"""

from __future__ import annotations

import os
import py_compile

from diagnostic_msgs.msg import DiagnosticArray
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64
import pytest

from conftest import config_path, REPO, START_TIMEOUT_S
from vehicle_longdyn.io.config import load_config
from vehicle_longdyn.nodes.multi_vehicle import multi_vehicle_processes

GLOBAL_TOPICS = {'/clock', '/diagnostics', '/rosout', '/parameter_events'}
VEHICLES = (('leader', config_path('sedan.yaml')), ('follower', config_path('ev.yaml')))
COMMANDS = {'leader': 8.0, 'follower': 4.0}


def test_the_process_list():
    specs = multi_vehicle_processes(VEHICLES, clock_owner='follower', real_time_factor=2.0)
    assert [(s.executable, s.full_name) for s in specs] == [
        ('sim', '/follower/sim'), ('sim', '/leader/sim'),
        ('cruise', '/leader/cruise'), ('cruise', '/follower/cruise')]
    owner, follower = specs[0], specs[1]
    assert owner.parameters == {'publish_clock': True, 'real_time_factor': 2.0}
    assert follower.parameters == {'use_sim_time': True}
    assert all(s.parameters['use_sim_time'] for s in specs[2:])
    assert owner.ros_args()[:4] == ['-r', '__ns:=/follower', '-r', '__node:=sim']
    assert '-p' in owner.ros_args() and 'publish_clock:=true' in owner.ros_args()
    wall = multi_vehicle_processes(VEHICLES, clock_owner='')
    assert all(s.parameters.get('use_sim_time') is False for s in wall)
    assert not any(s.parameters.get('publish_clock') for s in wall)
    with pytest.raises(ValueError, match="clock_owner = 'x' is invalid"):
        multi_vehicle_processes(VEHICLES, clock_owner='x')
    with pytest.raises(ValueError, match='every vehicle needs its own name'):
        multi_vehicle_processes((('a', 'x.yaml'), ('a', 'y.yaml')), clock_owner='a')
    with pytest.raises(ValueError, match="vehicle name 'car 1' is invalid"):
        multi_vehicle_processes((('car 1', 'x.yaml'),), clock_owner='')


def test_launch_file_uses_the_process_list_and_is_installed(tmp_path):
    path = os.path.join(REPO, 'launch', 'multi_vehicle.launch.py')
    py_compile.compile(path, cfile=str(tmp_path / 'multi.pyc'), doraise=True)
    source = open(path).read()
    assert 'multi_vehicle_processes(' in source and 'spec.ros_args' not in source
    from ament_index_python.packages import get_package_share_directory
    share = get_package_share_directory('vehicle_longdyn')
    assert os.path.isfile(os.path.join(share, 'launch', 'multi_vehicle.launch.py'))


def endpoints(node, topic):
    return ([(i.node_namespace, i.node_name) for i in node.get_publishers_info_by_topic(topic)]
            + [(i.node_namespace, i.node_name)
               for i in node.get_subscriptions_info_by_topic(topic)])


def test_two_vehicles_do_not_cross(ros, launch_exe):
    specs = multi_vehicle_processes(
        VEHICLES, clock_owner='leader', real_time_factor=1.0,
        cruise_parameters={'sim_timeout_s': 2 * START_TIMEOUT_S})
    procs = {spec.full_name: launch_exe(spec.executable, ros_args=spec.ros_args())
             for spec in specs}
    clock = ros.record(ClockMsg, '/clock', 10)
    diag = ros.record(DiagnosticArray, '/diagnostics', 100)
    truth = {name: ros.record(Float64, f'/{name}/sim/ground_truth/speed', 1000)
             for name in COMMANDS}
    throttle = {name: ros.record(Float64, f'/{name}/throttle', 100) for name in COMMANDS}
    cmd = {name: ros.publisher(Float64, f'/{name}/cmd_speed') for name in COMMANDS}

    def output():
        return '\n'.join(f'--- {name}\n{p.output()}' for name, p in procs.items())
    # two sims may compile the kernel at once (a first start after a build): twice the time
    for ready, timeout_s in ((lambda: clock.messages, 2 * START_TIMEOUT_S),
                             (lambda: all(r.messages for r in throttle.values()),
                              START_TIMEOUT_S)):
        assert ros.spin_until(lambda: ready() or not all(p.running() for p in procs.values()),
                              timeout_s), output()
    t0 = clock.last.clock.sec
    last = [None]

    def drive():
        now = clock.last.clock.sec + clock.last.clock.nanosec * 1e-9
        if last[0] is None or now - last[0] >= 0.1:
            for name, value in COMMANDS.items():
                cmd[name].publish(Float64(data=value))
            last[0] = now
        return now >= t0 + 9.0
    assert ros.spin_until(drive, 120.0), output()
    assert all(p.running() for p in procs.values()), output()

    speeds = {name: truth[name].last.data for name in COMMANDS}
    print(f'multi-vehicle: leader {speeds["leader"]:.2f} m/s (command 8), follower '
          f'{speeds["follower"]:.2f} m/s (command 4)')
    for name, value in COMMANDS.items():
        assert abs(speeds[name] - value) < 0.3, (name, speeds)

    # each cruise node read its own sim's vehicle
    for name, path in VEHICLES:
        mass = load_config(path).vehicle.mass_kg
        assert f'vehicle of /{name}/sim: ' in procs[f'/{name}/cruise'].output()
        assert f'{mass:g} kg' in procs[f'/{name}/cruise'].output(), (name, mass)

    # the graph: namespaced topics only between the nodes of their namespace
    node = ros.node
    ours = {'/leader', '/follower'}
    for topic, _ in node.get_topic_names_and_types():
        users = [(ns, n) for ns, n in endpoints(node, topic) if ns in ours]
        if topic in GLOBAL_TOPICS:
            continue
        space = '/' + topic.split('/')[1]
        assert space in ours, f'{topic}: a topic of ours outside the namespaces: {users}'
        assert all(ns == space for ns, _ in users), f'{topic} crosses: {users}'
    clock_pubs = [(i.node_namespace, i.node_name)
                  for i in node.get_publishers_info_by_topic('/clock')]
    assert clock_pubs == [('/leader', 'sim')]
    names = {s.name for m in diag.messages for s in m.status}
    assert {'/leader/sim', '/leader/cruise', '/follower/sim', '/follower/cruise'} <= names
