"""Launch the irst_ros stack with ``ros2 launch irst_ros irst.launch.py scenario:=scan``.

Starts the same nodes with the same parameter files as ``irst up`` (defaults, then the
scenario). On machines without ROS 2 launch, use ``irst up`` instead. Lockstep needs the
plant to know who answers it: this file sets ``lockstep.wait_for`` from the nodes it
starts, as the runner does.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

AXES = ('azimuth', 'pitch', 'roll')


def _nodes(context, *args, **kwargs):
    share = get_package_share_directory('irst_ros')
    scenario = LaunchConfiguration('scenario').perform(context)
    namespace = LaunchConfiguration('namespace').perform(context)
    with_disturbance = LaunchConfiguration('disturbance').perform(context) == 'true'
    files = [os.path.join(share, 'config', 'gimbal.yaml'),
             os.path.join(share, 'config', 'scenarios', f'{scenario}.yaml')]
    wait_for = [f'{a}/torque_cmd' for a in AXES]
    if with_disturbance:
        wait_for += [f'{a}/disturbance' for a in AXES]
    sim = {'use_sim_time': True}
    nodes = [Node(package='irst_ros', executable='plant', name='plant', namespace=namespace,
                  parameters=[*files, {'lockstep.wait_for': wait_for}])]
    for axis in AXES:
        nodes.append(Node(package='irst_ros', executable='controller',
                          name=f'{axis}_controller', namespace=namespace,
                          parameters=[*files, sim]))
    if with_disturbance:
        nodes.append(Node(package='irst_ros', executable='disturbance', name='disturbance',
                          namespace=namespace, parameters=[*files, sim]))
    nodes.append(Node(package='irst_ros', executable='stability_monitor',
                      name='stability_monitor', namespace=namespace, parameters=[*files, sim]))
    return nodes


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('scenario', default_value='scan',
                              description='a file of config/scenarios, without .yaml'),
        DeclareLaunchArgument('namespace', default_value='/irst'),
        DeclareLaunchArgument('disturbance', default_value='true',
                              description='start the disturbance node'),
        OpaqueFunction(function=_nodes),
    ])
