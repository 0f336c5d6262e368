"""Scenarios: named parameter files, and the plan of node processes that runs one.

A scenario is a ROS 2 parameter file in ``config/scenarios/``. Its ``/**/stack``
section (a node that never runs; rcl ignores it) tells the runner what to start:
``nodes`` (labels among :data:`NODE_LABELS`), ``duration`` (simulated s), a
``description``, and optionally ``runs`` (for several runs with different plant
initial states, e.g. fig2's q2(0) = 0, 10, 30 degrees, given as ``run_q2_deg``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

from irst_ros.config import (
    config_dir, defaults_file, parameters_for, read_parameter_file, write_overrides)
from irst_ros.core.base import BASE_TOPIC, INERTIAL_TOPIC
from irst_ros.core.faults import FaultSchedule, faults_from_values
from irst_ros.core.friction import FRICTION_TOPIC
from irst_ros.core.motor import CURRENT_TOPIC, Motor
from irst_ros.core.inputs import (
    DISTURBANCE_INPUT, MAX_REAL_TOPIC, RECORDER_READY, TORQUE_INPUTS)
from irst_ros.core.sensors import MEASURED_TOPIC
from irst_ros.core.state import ANGLE, AXES
from irst_ros import names
from irst_ros.errors import ConfigError, ParameterError
from irst_ros.names import CONTROLLER_NAMES, NAMESPACE, controller_name

MODES = ('lockstep', 'realtime')

LAYOUTS = ('composed', 'separate', 'single')
"""How a stack's nodes map to processes: ``composed`` (the default) runs the loop (plant,
controllers, disturbance) in one process and the followers (monitor, recorder) in
another; ``separate`` runs every node in its own; ``single`` runs them all in one. The
nodes, names, parameters and topics are the same in every layout (ROS 2 composition)."""

LOOP_NODES = (names.PLANT, *CONTROLLER_NAMES, names.DISTURBANCE)
"""The nodes on the lockstep loop's critical path; the others follow it."""

NODE_LABELS = (names.PLANT, *CONTROLLER_NAMES, names.DISTURBANCE, names.MONITOR, names.RECORDER)
"""Node labels a scenario may list; a label is also the node's name."""

VIEWER = names.VIEWER
"""The Foxglove bridge's label, which a plan adds on request (``irst up --view``)."""

EXE = {**{label: label for label in (names.PLANT, names.DISTURBANCE, names.MONITOR,
                                    names.RECORDER, VIEWER)},
       **{name: 'controller' for name in CONTROLLER_NAMES}}
"""Each node label's executable (:data:`irst_ros.entry.MODULES`): its own name, but for
the controllers'."""


def scenarios_dir() -> Path:
    """Return the directory of the named scenarios."""
    return config_dir() / 'scenarios'


def available() -> list[str]:
    """Return the names of the scenarios shipped in ``config/scenarios``."""
    return sorted(p.stem for p in scenarios_dir().glob('*.yaml'))


@dataclass(frozen=True)
class Scenario:
    """A scenario file and what its ``/**/stack`` section says."""

    name: str
    path: Path
    description: str
    duration: float
    nodes: tuple[str, ...]
    runs: tuple[dict[str, Any], ...] = field(default=({},))

    @classmethod
    def load(cls, name_or_path: str | Path) -> Scenario:
        """Load a scenario by name (``scan``) or by path to a parameter file.

        Raises
        ------
        ConfigError
            For an unknown name (listing the known ones) or a malformed stack section.
        """
        path = Path(name_or_path)
        if path.suffix not in ('.yaml', '.yml'):
            path = scenarios_dir() / f'{name_or_path}.yaml'
            if not path.is_file():
                raise ConfigError(f'unknown scenario {str(name_or_path)!r}; choose one of '
                                  f'{", ".join(available())} or give a parameter file path')
        elif not path.is_file():
            raise ConfigError(f'scenario file {path} does not exist')
        read_parameter_file(path)  # a clear error for a malformed file
        stack = parameters_for([path], '/stack')
        nodes = tuple(stack.get('nodes', ()))
        bad = [n for n in nodes if n not in NODE_LABELS]
        if bad or names.PLANT not in nodes:
            raise ConfigError(f'{path}: stack.nodes must list plant and labels among '
                              f'{", ".join(NODE_LABELS)}; got {list(nodes)}')
        duration = stack.get('duration')
        if not isinstance(duration, (int, float)) or not duration > 0:
            raise ConfigError(f'{path}: stack.duration must be a positive number of '
                              f'simulated seconds, got {duration!r}')
        runs: tuple[dict[str, Any], ...] = ({},)
        if 'run_q2_deg' in stack:
            runs = tuple({'q2_deg': float(v)} for v in stack['run_q2_deg'])
        return cls(name=path.stem, path=path, description=str(stack.get('description', '')),
                   duration=float(duration), nodes=nodes, runs=runs)


@dataclass(frozen=True)
class NodeLaunch:
    """One process of a stack: label (= node name), executable, overrides."""

    label: str
    exe: str
    overrides: dict[str, Any]


@dataclass(frozen=True)
class StackPlan:
    """Everything that starts one run of a scenario: the single description behind both
    ``irst up`` and ``ros2 launch irst_ros irst.launch.py``."""

    scenario: Scenario
    namespace: str
    nodes: tuple[NodeLaunch, ...]
    duration: float
    """Simulated seconds (the plant's ``stop_after``)."""
    layout: str = 'composed'

    def processes(self) -> list[tuple[str, tuple[NodeLaunch, ...]]]:
        """Return ``[(process label, its nodes)]`` for the layout, the plant's first; a
        process of one node is labelled by the node."""
        if self.layout == 'separate':
            groups = [(n.label, (n,)) for n in self.nodes]
        elif self.layout == 'single':
            groups = [('stack', self.nodes)]
        else:
            groups = [('loop', tuple(n for n in self.nodes if n.label in LOOP_NODES)),
                      ('followers', tuple(n for n in self.nodes if n.label not in LOOP_NODES))]
        out = [(label if len(nodes) > 1 else nodes[0].label, nodes)
               for label, nodes in groups if nodes]
        return sorted(out, key=lambda p: all(n.label != names.PLANT for n in p[1]))

    def parameter_files(self, node: NodeLaunch, work_dir: Path) -> list[Path]:
        """Return the node's parameter files in rcl's order: the defaults, the scenario,
        then its overrides written to ``work_dir`` as a section for exactly this node, so
        they win over every file (a ``-p`` would lose to a node-specific file section)."""
        fqn = names.fqn(node.label, self.namespace)
        files = [defaults_file(), self.scenario.path]
        if node.overrides:
            path = Path(work_dir) / f'{fqn.strip("/").replace("/", ".")}.overrides.yaml'
            files.append(write_overrides(path, fqn, node.overrides))
        return files


@dataclass(frozen=True)
class Sweep:
    """A scenario's frequency sweep: the axis it is injected on, the disturbance component
    (one of :data:`irst_ros.core.disturbance.SWEEPS`) and its field values (SI)."""

    axis: str
    kind: str
    values: dict[str, float]

    @property
    def band_hz(self) -> tuple[float, float]:
        """(lowest, highest) frequency swept (Hz)."""
        return self.values['frequency_hz'], self.values['frequency_end_hz']


def sweep_of(scenario: Scenario, overrides: dict[str, dict[str, Any]] | None = None
             ) -> Sweep | None:
    """Return the sweep ``scenario`` (with ``overrides``) injects, or None.

    Raises
    ------
    ConfigError
        If it enables more than one sweep: a frequency response needs one input.
    """
    from irst_ros.core.disturbance import COMPONENT_FIELDS, SWEEPS
    values = {**parameters_for([defaults_file(), scenario.path], names.fqn(names.DISTURBANCE)),
              **(overrides or {}).get(names.DISTURBANCE, {})}
    found = [(a, k) for a in AXES for k in SWEEPS if values.get(f'{a}.{k}.enabled')]
    if len(found) > 1:
        raise ConfigError(f'scenario {scenario.name} enables {len(found)} sweeps ('
                          + ', '.join(f'{a}.{k}' for a, k in found)
                          + '); a frequency response needs exactly one')
    if not found:
        return None
    axis, kind = found[0]
    return Sweep(axis, kind, {f: float(values[f'{axis}.{kind}.{f}'])
                              for f in COMPONENT_FIELDS[kind]})


def sweep_overrides(scenario: Scenario, axis: str) -> dict[str, dict[str, Any]]:
    """Disturbance overrides that move the scenario's sweep to ``axis`` (same signal).

    Raises
    ------
    ConfigError
        For an unknown axis, or a scenario without a sweep.
    """
    if axis not in AXES:
        raise ConfigError(f'sweep axis must be one of {", ".join(AXES)}, got {axis!r}')
    sweep = sweep_of(scenario)
    if sweep is None:
        raise ConfigError(f'scenario {scenario.name} injects no sweep to move; choose one '
                          f'that does (frf)')
    moved: dict[str, Any] = {f'{sweep.axis}.{sweep.kind}.enabled': False}
    moved.update({f'{axis}.{sweep.kind}.{k}': v for k, v in sweep.values.items()})
    moved[f'{axis}.{sweep.kind}.enabled'] = True
    return {names.DISTURBANCE: moved}


def _friction_on(plant_values: dict[str, Any]) -> bool:
    """Whether the plant will publish ``friction`` (a refusal of bad values is the
    plant's; here anything not clearly friction is none)."""
    try:
        return any(float(v) > 0.0 for v in plant_values.get('friction.static', ()))
    except (TypeError, ValueError):
        return False


def _motor_on(plant_values: dict[str, Any]) -> bool:
    """Whether the plant will publish ``motor/current`` (bad values are the plant's to
    refuse; here they are no motor)."""
    try:
        return Motor.from_values(plant_values).enabled
    except (KeyError, TypeError, ValueError, ParameterError):
        return False


def _check_motor(scenario: Scenario, namespace: str, labels: Sequence[str],
                 overrides: dict[str, dict[str, Any]], plant_values: dict[str, Any]) -> None:
    """Refuse a current limit below the steady torque a law needs: the viscous torque of
    a held rate (c x rate_setpoint), the spring torque of a held angle (k x setpoint),
    plus any feed-forward. Bad motor values are the plant's to refuse."""
    try:
        limits = Motor.from_values(plant_values).torque_limits
    except (KeyError, ValueError):
        return
    stiffness = {'azimuth': 0.0, 'pitch': 'gimbal.k2', 'roll': 'gimbal.k3'}
    for i, axis in enumerate(AXES):
        label = controller_name(axis)
        if label not in labels or not math.isfinite(limits[i]):
            continue
        v = {**parameters_for([defaults_file(), scenario.path], names.fqn(label, namespace)),
             **overrides.get('*', {}), **overrides.get(label, {})}
        need = abs(float(v.get('feedforward', 0.0)))
        if v.get('law') == 'rate_pi':
            need = abs(float(v[f'gimbal.c{i + 1}']) * float(v['rate_setpoint'])
                       + float(v.get('feedforward', 0.0)))
        elif v.get('law') == 'position_pd' and stiffness[axis]:
            need = abs(float(v[stiffness[axis]]) * float(v['setpoint'])
                       + float(v.get('feedforward', 0.0)))
        if need > limits[i]:
            k_t = Motor.from_values(plant_values).torque_constant[i]
            raise ConfigError(
                f'motor.current_limit of {axis} ({limits[i] / k_t:g} A x {k_t:g} N*m/A = '
                f'{limits[i]:g} N*m) is below the {need:.3g} N*m its {v["law"]} law needs to '
                f'hold its setpoint in scenario {scenario.name}; raise the current limit or '
                f'the torque constant')


def _hardware_of(plant_values: dict[str, Any]) -> Any:
    """The plant's linear hardware (a LoopHardware) for the monitor's margins, or None
    when its values are not valid (the plant refuses them with a reason)."""
    from irst_ros.core.loops import loop_hardware
    from irst_ros.core.sensors import Sensors
    try:
        return loop_hardware(Motor.from_values(plant_values), Sensors.from_values(plant_values))
    except (KeyError, ValueError, TypeError):
        return None


def _base_moves(plant_values: dict[str, Any]) -> bool:
    """Whether the plant's base will move (bad values are the plant's to refuse)."""
    try:
        return any(float(v) > 0.0 for key in ('base.amplitude', 'base.sea_rms')
                   for v in plant_values.get(key, ()))
    except (TypeError, ValueError):
        return False


def plan(scenario: Scenario, *, mode: str = 'lockstep', leave_out: Sequence[str] = (),
         overrides: dict[str, dict[str, Any]] | None = None,
         run: dict[str, Any] | None = None, sync_monitor: bool = False,
         namespace: str = NAMESPACE, bag: str | Path | None = None,
         observers: int = 0, layout: str = 'composed',
         view_port: int | None = None) -> StackPlan:
    """Return the plan that runs ``scenario``.

    The plant gets ``stop_after`` = the duration and, in lockstep, ``lockstep.wait_for``
    = the inputs of the nodes that actually run, so leaving a node out never
    deadlocks the loop. In both modes state 0 waits until every reader of the states is
    connected (``lockstep.min_subscribers``), and, with a recorder, until it says that
    every topic it expects has matched a publisher (``lockstep.wait_ready``). In
    lockstep every node takes simulated time from the states it answers or records (the
    recorder's ``log_time: state``), so none reads ``/clock``.

    Parameters
    ----------
    leave_out : labels of nodes not to start (the recorder too).
    overrides : ``{label: {parameter: value}}``; ``'*'`` applies to every node.
    run : one entry of ``scenario.runs`` (e.g. ``{'q2_deg': 10.0}``).
    sync_monitor : in lockstep, make the plant wait for the monitor's answer to each
        state too (its eigenvalues then follow a gain change within one period, at
        the price of a slower loop); otherwise it follows on a KEEP_ALL reader.
    bag : the recorder's output directory; without one there is no recorder.
    observers : readers of the states outside the stack that state 0 waits for (the
        ``irst up`` runner is one).
    layout : one of :data:`LAYOUTS`.
    view_port : start the Foxglove bridge (:mod:`irst_ros.nodes.viewer`) on this port
        (0: any free one) among the followers; None: no bridge.
    """
    unknown = [n for n in leave_out if n not in scenario.nodes]
    if unknown:
        raise ConfigError(f'cannot leave out {", ".join(unknown)}: scenario {scenario.name} '
                          f'runs {", ".join(scenario.nodes)}')
    if names.PLANT in leave_out:
        raise ConfigError('the plant cannot be left out: it is the loop')
    if mode not in MODES:
        raise ConfigError(f'mode must be one of {", ".join(MODES)}, got {mode!r}')
    if layout not in LAYOUTS:
        raise ConfigError(f'layout must be one of {", ".join(LAYOUTS)}, got {layout!r}')
    if not namespace.startswith('/'):
        raise ConfigError(f'namespace must be absolute (start with /), got {namespace!r}')
    labels = [n for n in scenario.nodes if n not in leave_out
              and (n != names.RECORDER or bag is not None)]
    if view_port is not None:
        if not 0 <= view_port <= 65535:
            raise ConfigError(f'the viewer port must be in 0..65535, got {view_port}')
        labels.append(VIEWER)
    overrides = overrides or {}
    common = {'mode': mode, **overrides.get('*', {})}
    wait_for = [t for a, t in zip(AXES, TORQUE_INPUTS) if controller_name(a) in labels]
    if names.DISTURBANCE in labels:
        wait_for.append(DISTURBANCE_INPUT)
    if names.MONITOR in labels and mode == 'lockstep' and sync_monitor:
        wait_for.append(MAX_REAL_TOPIC)
    if mode == 'lockstep' and not wait_for:
        raise ConfigError('nothing would answer the plant: in lockstep at least one controller '
                          'or the disturbance node must run')
    duration = float(overrides.get(names.PLANT, {}).get('stop_after', scenario.duration))
    plant_values = {**parameters_for([defaults_file(), scenario.path],
                                     names.fqn(names.PLANT, namespace)),
                    **overrides.get('*', {}), **overrides.get(names.PLANT, {})}
    _check_motor(scenario, namespace, labels, overrides, plant_values)
    try:
        reads_faulted = FaultSchedule(faults_from_values(plant_values), 1.0).reads_rate()
    except ParameterError as exc:
        raise ConfigError(f'plant faults: {exc}') from None
    # A gyro fault is on what the laws read: they read measured/joint_states then too.
    sensors = plant_values.get('sensors.enabled') is True or reads_faulted
    moving = _base_moves(plant_values)
    controllers = [n for n in labels if n in CONTROLLER_NAMES]
    # With the sensors on the laws read what they measure, on a moving base the inertial
    # axis angles and rates; every other reader, the truth.
    law_topic = MEASURED_TOPIC if sensors else INERTIAL_TOPIC if moving else None
    recorded = names.RECORDER in labels
    law_readers = (len(controllers) + recorded) if law_topic else 0
    state_readers = len(labels) - 1 + observers - (len(controllers) if law_topic else 0)
    # Who must have matched an answer's writer before its first answer leaves (the answers
    # are volatile: irst_ros.ros.answers): the plant, and the recorder.
    answer_readers = 1 + recorded
    launches = []
    for label in labels:
        values = dict(common)
        if label == names.PLANT:
            # [''] stands for none: ROS parameter files cannot type an empty list.
            values.update({'stop_after': duration, 'lockstep.wait_for': wait_for or [''],
                           'lockstep.min_subscribers': state_readers,
                           'lockstep.min_law_subscribers': law_readers,
                           'lockstep.min_output_subscribers': int(recorded)})
            if recorded:
                # Discovery is per pair of endpoints: the recorder's command readers match
                # the controllers' writers on their own time; it says when they have.
                values['lockstep.wait_ready'] = [RECORDER_READY]
            if run and 'q2_deg' in run:
                position = list(plant_values['initial_position'])
                position[ANGLE['pitch']] = math.radians(run['q2_deg'])
                values['initial_position'] = position
        elif mode == 'lockstep' and label == names.RECORDER:
            # Log times in simulated time, as rosbag2 under use_sim_time would give, but
            # from the states' stamps: then nothing in the stack reads /clock, which
            # saves two deliveries a step. Replay makes /clock from the log times.
            values.update({'log_time': 'state', 'exclude': '^/clock$'})
        if label == names.RECORDER:
            values['output'] = str(bag)
            values['expected_topics'] = (
                ['joint_states=sensor_msgs/msg/JointState']
                + [f'{t}=std_msgs/msg/Float64' for t in wait_for if t in TORQUE_INPUTS]
                + ([f'{DISTURBANCE_INPUT}=sensor_msgs/msg/JointState']
                   if DISTURBANCE_INPUT in wait_for else [])
                + ([f'{FRICTION_TOPIC}=sensor_msgs/msg/JointState']
                   if _friction_on(plant_values) else [])
                + ([f'{CURRENT_TOPIC}=sensor_msgs/msg/JointState']
                   if _motor_on(plant_values) else [])
                + ([f'{MEASURED_TOPIC}=sensor_msgs/msg/JointState'] if sensors else [])
                + ([f'{t}=sensor_msgs/msg/JointState' for t in (INERTIAL_TOPIC, BASE_TOPIC)]
                   if moving else []))
        if label == VIEWER:
            values['port'] = view_port
        if label in controllers and law_topic:
            values['state_topic'] = law_topic
        if label in controllers or label == names.DISTURBANCE:
            values['answer_readers'] = answer_readers
        if label in controllers:
            # A raising law: in realtime its axis is lost and braked while the rest runs
            # on; in lockstep the run stops at once, naming the node (it would only wait).
            values['on_law_error'] = 'skip' if mode == 'realtime' else 'stop'
        hardware = _hardware_of(plant_values)
        if hardware is not None and (label == names.MONITOR or label in controllers):
            # The loop the monitor and the gain gates analyse is the plant's, lags and all.
            values.update({'hardware.motor_bandwidth_hz': list(hardware.motor_bandwidth_hz),
                           'hardware.gyro_bandwidth_hz': list(hardware.gyro_bandwidth_hz),
                           'hardware.gyro_delay_periods': hardware.gyro_delay_periods})
        if label == names.MONITOR:
            values['controlled_axes'] = [a for a in AXES if controller_name(a) in labels] or ['']
            values['answer_every_state'] = sync_monitor and mode == 'lockstep'
        values.update(overrides.get(label, {}))
        if label == names.PLANT:
            duration = float(values['stop_after'])
        launches.append(NodeLaunch(label, EXE[label], values))
    return StackPlan(scenario, namespace, tuple(launches), duration, layout)
