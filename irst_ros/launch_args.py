"""The arguments of ``ros2 launch irst_ros irst.launch.py`` and the plan they ask for.

Pure (no ``launch`` import), so it is tested without a ROS 2 command line;
:mod:`irst_ros.launching` turns the plan into launch actions.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

from irst_ros.errors import ConfigError
from irst_ros.names import DISTURBANCE, NAMESPACE, PLANT
from irst_ros.scenario import (
    LAYOUTS, MODES, NODE_LABELS, Scenario, StackPlan, available, plan,
    sweep_overrides)

ARGUMENTS = (
    ('scenario', 'scan', 'a scenario of config/scenarios (irst scenarios lists them)'),
    ('namespace', NAMESPACE, 'namespace of every node of the stack'),
    ('mode', 'lockstep', f'time mode: {" | ".join(MODES)}'),
    ('duration', '', "simulated seconds to run (default: the scenario's)"),
    ('run', '0', 'which run of a scenario that has several (fig2: 0, 1, 2)'),
    ('leave_out', '', f'comma-separated nodes not to start, among {", ".join(NODE_LABELS)}'),
    (DISTURBANCE, 'true', 'false leaves the disturbance node out'),
    ('record', 'true', 'record a bag (true | false)'),
    ('output', '', 'run directory for the bag and parameter files '
                   '(default runs/<scenario>-<time>)'),
    ('sync_monitor', 'false', 'lockstep: the plant waits for the monitor at every step'),
    ('layout', 'composed', f'nodes to processes: {" | ".join(LAYOUTS)}'),
    ('view', 'false', 'serve the stack to Foxglove (true | false)'),
    ('view_port', '8765', 'the Foxglove WebSocket port with view:=true (0: any free port)'),
    ('sweep_axis', '', "axis to inject the scenario's frequency sweep on (frf; default: "
                       "the scenario's)"),
)


def _flag(value: str, name: str) -> bool:
    if value.lower() in ('true', '1', 'yes'):
        return True
    if value.lower() in ('false', '0', 'no'):
        return False
    raise ConfigError(f'{name}:={value!r} must be true or false')


def stack_from_arguments(args: dict[str, str]) -> tuple[StackPlan, Path]:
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
    if not _flag(args[DISTURBANCE], DISTURBANCE) and DISTURBANCE in scenario.nodes:
        leave_out.append(DISTURBANCE)
    overrides: dict[str, dict[str, Any]] = {}
    if args['duration']:
        try:
            overrides[PLANT] = {'stop_after': float(args['duration'])}
        except ValueError:
            raise ConfigError(f'duration:={args["duration"]!r} is not a number of '
                              f'seconds') from None
    if args['sweep_axis']:
        overrides.update(sweep_overrides(scenario, args['sweep_axis']))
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
    view_port = None
    if _flag(args['view'], 'view'):
        try:
            view_port = int(args['view_port'])
        except ValueError:
            raise ConfigError(f'view_port:={args["view_port"]!r} is not a port number') from None
    stack = plan(scenario, mode=args['mode'], leave_out=leave_out, overrides=overrides,
                 run=run, sync_monitor=_flag(args['sync_monitor'], 'sync_monitor'),
                 namespace=args['namespace'], bag=bag, layout=args['layout'],
                 view_port=view_port)
    return stack, directory


def defaults() -> dict[str, str]:
    """Return every argument at its default value."""
    return {name: default for name, default, _ in ARGUMENTS}
