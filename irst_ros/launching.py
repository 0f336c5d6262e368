"""The ``ros2 launch`` front end: the same plan as ``irst up``, as launch actions.

``launch/irst.launch.py`` is a thin reader of this module, which is a thin reader of
:func:`irst_ros.scenario.plan`: both front ends start the same node processes with the
same parameter files, so they cannot drift. Imports ``launch`` and ``launch_ros``,
which a ROS 2 install (or ``../shared/ros2-jazzy-cli``) provides; nothing else in the
package needs them.

Arguments (``name:=value``): ``scenario`` (default ``scan``), ``namespace`` (``/irst``),
``mode`` (``lockstep`` | ``realtime``), ``duration`` (simulated s; default the
scenario's), ``run`` (which run of a scenario with several, from 0), ``leave_out``
(comma-separated node labels), ``disturbance`` (``false`` leaves that node out),
``record`` (``true`` | ``false``), ``output`` (the run directory; default
``runs/<scenario>-<time>``, the bag in ``bag/``), ``sync_monitor``. The launch ends
by itself when the plant has run ``duration``; if any node exits with an error, it
ends the rest.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from irst_ros.errors import ConfigError
from irst_ros.scenario import MODES, NAMESPACE, NODE_LABELS, Scenario, available, plan

PACKAGE = 'irst_ros'

ARGUMENTS = (
    ('scenario', 'scan', 'a scenario of config/scenarios (irst scenarios lists them)'),
    ('namespace', NAMESPACE, 'namespace of every node of the stack'),
    ('mode', 'lockstep', f'time mode: {" | ".join(MODES)}'),
    ('duration', '', "simulated seconds to run (default: the scenario's)"),
    ('run', '0', 'which run of a scenario that has several (fig2: 0, 1, 2)'),
    ('leave_out', '', f'comma-separated nodes not to start, among {", ".join(NODE_LABELS)}'),
    ('disturbance', 'true', 'false leaves the disturbance node out'),
    ('record', 'true', 'record a bag (true | false)'),
    ('output', '', 'run directory for the bag and parameter files '
                   '(default runs/<scenario>-<time>)'),
    ('sync_monitor', 'false', 'lockstep: the plant waits for the monitor at every step'),
)


def _flag(value: str, name: str) -> bool:
    if value.lower() in ('true', '1', 'yes'):
        return True
    if value.lower() in ('false', '0', 'no'):
        return False
    raise ConfigError(f'{name}:={value!r} must be true or false')


def stack_from_arguments(args: dict[str, str]) -> tuple[Any, Path]:
    """Return the plan and the run directory the launch arguments ``args`` ask for.

    Raises
    ------
    ConfigError
        For an unknown scenario (listing the known ones) or a malformed argument.
    """
    try:
        scenario = Scenario.load(args['scenario'])
    except ConfigError as exc:
        raise ConfigError(f'{exc} (scenarios: {", ".join(available())})') from None
    leave_out = [n for n in args['leave_out'].split(',') if n.strip()]
    if not _flag(args['disturbance'], 'disturbance') and 'disturbance' in scenario.nodes:
        leave_out.append('disturbance')
    overrides: dict[str, dict[str, Any]] = {}
    if args['duration']:
        try:
            overrides['plant'] = {'stop_after': float(args['duration'])}
        except ValueError:
            raise ConfigError(f'duration:={args["duration"]!r} is not a number of '
                              f'seconds') from None
    try:
        run = scenario.runs[int(args['run'])]
    except (ValueError, IndexError):
        raise ConfigError(f'run:={args["run"]!r}: scenario {scenario.name} has runs 0 to '
                          f'{len(scenario.runs) - 1}') from None
    record = _flag(args['record'], 'record')
    if args['output']:
        directory = Path(args['output']).resolve()
    elif record:
        directory = Path('runs', f'{scenario.name}-{time.strftime("%Y%m%d-%H%M%S")}').resolve()
    else:
        directory = Path(tempfile.mkdtemp(prefix='irst_launch_'))
    bag = directory / 'bag' if record else None
    if bag is not None and bag.exists():
        raise ConfigError(f'{bag} exists; a bag is never overwritten: choose another output:=')
    stack = plan(scenario, mode=args['mode'], leave_out=leave_out, overrides=overrides,
                 run=run, sync_monitor=_flag(args['sync_monitor'], 'sync_monitor'),
                 namespace=args['namespace'], bag=bag)
    return stack, directory


def _actions(context: LaunchContext) -> list[Any]:
    args = {name: LaunchConfiguration(name).perform(context) for name, _, _ in ARGUMENTS}
    stack, directory = stack_from_arguments(args)
    directory.mkdir(parents=True, exist_ok=True)
    actions: list[Any] = []
    for node in stack.nodes:
        action = Node(package=PACKAGE, executable=node.exe, name=node.label,
                      namespace=stack.namespace, output='screen',
                      parameters=[str(f) for f in stack.parameter_files(node, directory)])
        actions.append(action)
        actions.append(RegisterEventHandler(OnProcessExit(
            target_action=action, on_exit=_ender(node.label))))
    return actions


def _ender(label: str):  # type: ignore[no-untyped-def]
    def on_exit(event: Any, _context: LaunchContext) -> list[Any]:
        if label == 'plant' and event.returncode == 0:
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
