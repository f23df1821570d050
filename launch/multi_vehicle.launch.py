"""Launch two namespaced sims and a ``cruise`` speed controller for each.

ros2 launch vehicle_longdyn multi_vehicle.launch.py
ros2 launch vehicle_longdyn multi_vehicle.launch.py leader_config:=sedan.yaml \
    follower_config:=diesel_van.yaml clock:=leader real_time_factor:=1.0
ros2 launch vehicle_longdyn multi_vehicle.launch.py clock:=none      # wall time, no /clock

Vehicles ``/leader`` and ``/follower`` (their topics under ``/leader/...`` and
``/follower/...``); a config is a file of ``share/vehicle_longdyn/config`` or a full path.
With ``clock:=leader`` (default) the leader's sim owns ``/clock`` and every other node follows
it; ``clock:=none`` runs everything on wall time. Drive them with
``ros2 topic pub -r 10 /leader/cmd_speed std_msgs/msg/Float64 "{data: 20.0}"``. The list of
processes is :func:`vehicle_longdyn.nodes.multi_vehicle.multi_vehicle_processes`, the one the
test starts too.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from vehicle_longdyn.nodes.multi_vehicle import multi_vehicle_processes


def _config(context, name):
    value = LaunchConfiguration(name).perform(context)
    if os.path.isabs(value):
        return value
    return os.path.join(get_package_share_directory('vehicle_longdyn'), 'config', value)


def _nodes(context):
    clock = LaunchConfiguration('clock').perform(context)
    specs = multi_vehicle_processes(
        (('leader', _config(context, 'leader_config')),
         ('follower', _config(context, 'follower_config'))),
        clock_owner='' if clock == 'none' else clock,
        real_time_factor=float(LaunchConfiguration('real_time_factor').perform(context)))
    return [Node(package='vehicle_longdyn', executable=spec.executable, name=spec.name,
                 namespace=spec.namespace,
                 parameters=[*spec.params_files, dict(spec.parameters)],
                 output='screen', emulate_tty=True)
            for spec in specs]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('leader_config', default_value='sedan.yaml',
                              description='config of /leader (shipped name or full path)'),
        DeclareLaunchArgument('follower_config', default_value='ev.yaml',
                              description='config of /follower (shipped name or full path)'),
        DeclareLaunchArgument('clock', default_value='leader',
                              description='the vehicle whose sim owns /clock: leader, '
                                          'follower or none (wall time)'),
        DeclareLaunchArgument('real_time_factor', default_value='1.0',
                              description='pace of the clock owner (0 = as fast as possible)'),
        OpaqueFunction(function=_nodes),
    ])
