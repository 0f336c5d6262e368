"""The ``ros2 launch`` front end: the same plan as ``irst up``, as launch actions.

``launch/irst.launch.py`` is a thin reader of this module, which is a thin reader of
:func:`irst_ros.scenario.plan`: both front ends start the same node processes with the
same parameter files, so they cannot drift. Imports ``launch`` and ``launch_ros``,
which a ROS 2 install (or ``../shared/ros2-jazzy-cli``) provides; nothing else in the
package needs them.

Its arguments and the plan they ask for are in :mod:`irst_ros.launch_args`
(``ros2 launch irst_ros irst.launch.py --show-args`` lists them). The launch ends by
itself when the plant has run its duration; if any node exits with an error, it ends
the rest.
"""

from __future__ import annotations

from typing import Any

from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from irst_ros.launch_args import ARGUMENTS, stack_from_arguments
from irst_ros.procs import container_arguments, ros_args
from irst_ros.names import PLANT

PACKAGE = 'irst_ros'


def _actions(context: LaunchContext) -> list[Any]:
    args = {name: LaunchConfiguration(name).perform(context) for name, _, _ in ARGUMENTS}
    stack, directory = stack_from_arguments(args)
    directory.mkdir(parents=True, exist_ok=True)
    actions: list[Any] = []
    for label, nodes in stack.processes():
        if len(nodes) == 1:
            (node,) = nodes
            action = Node(package=PACKAGE, executable=node.exe, name=node.label,
                          namespace=stack.namespace, output='screen',
                          parameters=[str(f) for f in stack.parameter_files(node, directory)])
        else:  # one process, several nodes: the same arguments, in a container
            action = Node(package=PACKAGE, executable='container', output='screen',
                          arguments=container_arguments([(n.exe, ros_args(
                              name=n.label, namespace=stack.namespace,
                              params_files=stack.parameter_files(n, directory)))
                              for n in nodes]))
        actions.append(action)
        plant = any(n.label == PLANT for n in nodes)
        actions.append(RegisterEventHandler(OnProcessExit(
            target_action=action, on_exit=_ender(label, plant))))
    return actions


def _ender(label: str, plant: bool):  # type: ignore[no-untyped-def]
    def on_exit(event: Any, _context: LaunchContext) -> list[Any]:
        if plant and event.returncode == 0:
            return [EmitEvent(event=Shutdown(reason='the plant ran its duration'))]
        if event.returncode != 0:
            return [EmitEvent(event=Shutdown(
                reason=f'node {label} exited with status {event.returncode}'))]
        return []
    return on_exit


def launch_description() -> LaunchDescription:
    """Return the launch description of ``irst.launch.py``."""
    return LaunchDescription([
        *(DeclareLaunchArgument(name, default_value=default, description=text)
          for name, default, text in ARGUMENTS),
        OpaqueFunction(function=_actions),
    ])
