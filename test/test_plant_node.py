"""The plant node across real processes and DDS."""

from __future__ import annotations

import math
import subprocess

import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from irst_ros.core.fast import FastPlant
from irst_ros.core.inputs import applied_torque
from irst_ros.procs import node_command
from irst_ros.ros import qos
from irst_ros.ros.answers import HeldPublisher

from conftest import default_gimbal, default_values
from rosutil import (STEADY_COMMAND_TIMEOUT, Harness, plant_statuses, record_states,
                     steady_command)

pytestmark = pytest.mark.ros

TORQUES = ('azimuth/torque_cmd', 'pitch/torque_cmd', 'roll/torque_cmd')
LOCKSTEP_TORQUES_ONLY = {'lockstep.wait_for': list(TORQUES)}


def law(x):
    """A test controller: spin the turret up, hold pitch and roll with PD."""
    return [2.0 - 0.5 * x[3], -8.0 * x[1] - 1.0 * x[4], -3.0 * x[2] - 0.2 * x[5]]


class Responder:
    """Answers every new joint_states with one torque per axis, as a controller would."""

    def __init__(self, h: Harness, torque=law,
                 corrupt: dict[int, tuple[int, float]] | None = None, also=None):
        self.states: list[JointState] = []
        self._also = also  # called with (k, state k) after the torques are sent
        # Held until the plant's reader has matched, as a controller's: the answers are
        # volatile, and one lost before the match would leave the lockstep plant waiting.
        self._pubs = [HeldPublisher(h.node, Float64, t, qos.COMMAND, readers=1)
                      for t in TORQUES]
        self._torque = torque
        self._corrupt = corrupt or {}
        self._last_stamp = None
        h.node.create_subscription(JointState, 'joint_states', self._on_state,
                                   qos.STATE_SUBSCRIPTION)

    def _on_state(self, msg: JointState) -> None:
        stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        if stamp == self._last_stamp:
            return
        self._last_stamp = stamp
        self.states.append(msg)
        u = self._torque([*msg.position, *msg.velocity])
        if len(self.states) - 1 in self._corrupt:
            axis, value = self._corrupt[len(self.states) - 1]
            u[axis] = value
        for pub, value in zip(self._pubs, u):   # bytes: sent as they are, raw
            pub.publish(value if isinstance(value, bytes) else Float64(data=float(value)))
        if self._also is not None:
            self._also(len(self.states) - 1, msg)


def as_array(states: list[JointState]) -> np.ndarray:
    return np.array([[*m.position, *m.velocity, *m.effort] for m in states])


def core_run(x0, steps: int) -> np.ndarray:
    """The same loop in the core: what the plant must publish."""
    values = default_values()
    fast = FastPlant(default_gimbal(), values['model'])
    x, rows, effort = np.array(x0, float), [], np.zeros(3)
    for _ in range(steps):
        rows.append([*x, *effort])
        effort, _ = applied_torque(np.array(law(x)), np.zeros(3), values['torque_limit'])
        x = fast.integrate_period(x, effort, 1e-3, values['substeps'])
    return np.array(rows)


X0 = [0.0, 0.2, -0.1, 0.0, 0.0, 0.0]


def test_lockstep_states_match_the_core_integration(harness):
    harness.start('plant', {**LOCKSTEP_TORQUES_ONLY, 'initial_position': X0[:3]})
    responder = Responder(harness)
    harness.spin_until(lambda: len(responder.states) >= 300, 60, '300 lockstep states')
    got = as_array(responder.states[:300])
    assert [m.name for m in responder.states[:3]] == [['azimuth', 'pitch', 'roll']] * 3
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in responder.states]
    assert np.all(np.diff(stamps[:300]) == 1_000_000)  # one 1 ms step per message
    np.testing.assert_allclose(got, core_run(X0, 300), rtol=0, atol=1e-12)


@pytest.mark.parametrize('plant_first', [True, False])
def test_lockstep_sequence_does_not_depend_on_start_order(tmp_path, plant_first):
    sequences = []
    for run in range(2):
        h = Harness(tmp_path / f'{plant_first}-{run}')
        (tmp_path / f'{plant_first}-{run}').mkdir()
        try:
            if plant_first:
                h.start('plant', LOCKSTEP_TORQUES_ONLY | {'initial_position': X0[:3]})
                h.spin_for(2.0)  # the plant publishes state 0 long before anyone listens
                responder = Responder(h)
            else:
                responder = Responder(h)
                h.spin_for(1.0)
                h.start('plant', LOCKSTEP_TORQUES_ONLY | {'initial_position': X0[:3]})
            h.spin_until(lambda: len(responder.states) >= 200, 60, '200 states')
            sequences.append(as_array(responder.states[:200]))
        finally:
            h.close()
    np.testing.assert_array_equal(sequences[0], sequences[1])
    np.testing.assert_allclose(sequences[0], core_run(X0, 200), rtol=0, atol=1e-12)


def _disturbance_for(k: int, last: list[float]) -> tuple[list[str], list[float], list[float]]:
    """What the test sends on ``disturbance`` for state k: (names, efforts, and what the
    plant must apply given ``last``, the torques it applied for state k - 1)."""
    if k == 10:
        return ['pitch'], [0.7], [last[0], 0.7, last[2]]   # the other axes keep theirs
    if k == 15:
        return ['yaw'], [1.0], [0.0, 0.0, 0.0]             # refused: 0 N*m for the step
    d = [0.1 * math.sin(0.3 * k), -0.2, 0.05 * k]
    return ['azimuth', 'pitch', 'roll'], d, d


def test_lockstep_applies_the_stamped_disturbance_of_the_current_state_only(harness):
    statuses = plant_statuses(harness)
    harness.start('plant', {'lockstep.wait_for': [*TORQUES, 'disturbance'],
                            'initial_position': X0[:3]})
    pub = HeldPublisher(harness.node, JointState, 'disturbance', qos.COMMAND, readers=1)
    last = [0.0, 0.0, 0.0]

    def disturb(k: int, state: JointState) -> None:
        if k == 5:  # an answer to state 4 arriving late: stale, must not count
            pub.publish(JointState(header=responder.states[4].header,
                                   name=['azimuth', 'pitch', 'roll'], effort=[9.0] * 3))
        names, efforts, applied = _disturbance_for(k, last)
        last[:] = applied
        pub.publish(JointState(header=state.header, name=names, effort=efforts))
    responder = Responder(harness, also=disturb)
    harness.spin_until(lambda: len(responder.states) >= 40, 60, '40 states')
    got = as_array(responder.states[:40])
    values = default_values()
    fast = FastPlant(default_gimbal(), values['model'])
    x, last_applied, want = np.array(X0, float), [0.0, 0.0, 0.0], []
    for k in range(40):
        want.append(x.copy())
        _, _, applied = _disturbance_for(k, last_applied)
        last_applied = applied
        u, _ = applied_torque(np.array(law(x)), np.array(applied), values['torque_limit'])
        x = fast.integrate_period(x, u, 1e-3, values['substeps'])
    np.testing.assert_allclose(got[:, :6], np.array(want), rtol=0, atol=1e-12)

    harness.spin_until(lambda: any(s.refused['disturbance'] == 1 for s in statuses), 10,
                       'plant/status counting the refused disturbance')


def test_non_finite_torque_is_refused_counted_and_not_integrated(harness):
    from diagnostic_msgs.msg import DiagnosticArray
    diags: list = []
    harness.node.create_subscription(DiagnosticArray, '/diagnostics',
                                     lambda m: diags.extend(m.status), 10)
    statuses = plant_statuses(harness)
    harness.start('plant', LOCKSTEP_TORQUES_ONLY | {'initial_position': X0[:3]})
    responder = Responder(harness, corrupt={10: (1, math.nan), 20: (2, math.inf),
                                            30: (0, 1e12), 40: (1, b'\x00\x01\x00\x00')})
    harness.spin_until(lambda: len(responder.states) >= 60, 60, '60 states')
    got = as_array(responder.states[:60])
    assert np.all(np.isfinite(got))
    # The refused command is replaced by 0 N*m for exactly that step.
    # A command that is not a Float64 at all (4 bytes: the CDR header alone) likewise.
    assert got[11, 7] == 0.0 and got[21, 8] == 0.0 and got[31, 6] == 0.0
    assert got[41, 7] == 0.0
    assert got[12, 7] != 0.0 and got[42, 7] != 0.0

    harness.spin_until(lambda: any(sum(s.refused.values()) == 4 for s in statuses), 10,
                       'plant/status counting 4 refused inputs')
    refused = next(s.refused for s in statuses if sum(s.refused.values()) == 4)
    assert refused == {'azimuth/torque_cmd': 1, 'pitch/torque_cmd': 2,
                       'roll/torque_cmd': 1, 'disturbance': 0}
    # ... and the diagnostics tell people (a warning, with the count in words).
    harness.spin_until(lambda: any(s.name == '/irst/plant' and '4 inputs refused' in s.message
                                   for s in diags), 10, 'the warning for people')
    last = [s for s in diags if s.name == '/irst/plant'][-1]
    assert last.level == b'\x01'


def _double(name: str, value: float) -> ParameterMsg:
    return ParameterMsg(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                        double_value=value))


@pytest.mark.parametrize('name, value, reason', [
    ('gimbal.I3A', -1.0, 'out of range|must be positive'),
    ('gimbal.I1C', 0.9, 'no rigid body'),
    ('gimbal.k2', math.nan, 'out of range|must be finite'),
    ('torque_limit', 0.0, 'out of range|torque_limit'),
])
def test_impossible_parameter_is_refused_and_the_old_value_stays(harness, name, value, reason):
    import re
    harness.start('plant', {'mode': 'realtime'})
    setter = harness.node.create_client(SetParameters, '/irst/plant/set_parameters')
    getter = harness.node.create_client(GetParameters, '/irst/plant/get_parameters')
    before = harness.call(getter, GetParameters.Request(names=[name])).values[0].double_value
    result = harness.call(setter, SetParameters.Request(parameters=[_double(name, value)]))
    assert not result.results[0].successful
    assert re.search(reason, result.results[0].reason), result.results[0].reason
    after = harness.call(getter, GetParameters.Request(names=[name])).values[0].double_value
    assert after == before
    ok = harness.call(setter, SetParameters.Request(parameters=[_double('gimbal.c2', 0.7)]))
    assert ok.results[0].successful


@pytest.mark.parametrize('override, names', [
    ({'gimbal.I1B': 5.0}, 'gimbal.I1B'),
    ({'gimbal.c1': -2.0}, 'gimbal.c1'),
    ({'substeps': 0}, 'substeps'),
    ({'mode': 'sometimes'}, 'mode'),
    ({'gimbal.I3A': 'heavy'}, 'gimbal.I3A'),
    ({'friction.coulomb': [0.2, 0.0, 0.0], 'friction.static': [0.1, 0.0, 0.0]},
     'friction.static of azimuth'),
])
def test_bad_startup_config_stops_with_one_line(tmp_path, override, names):
    argv = node_command('plant', work_dir=tmp_path, overrides=override)
    from irst_ros.procs import ros_env
    done = subprocess.run(argv, env=ros_env(99), capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    lines = [ln for ln in done.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and names in lines[0], done.stderr
    assert 'Traceback' not in done.stderr + done.stdout


def test_realtime_steps_on_the_wall_clock_with_newest_inputs(harness):
    harness.start('plant', {'mode': 'realtime', **STEADY_COMMAND_TIMEOUT})
    states: list[JointState] = []
    harness.node.create_subscription(JointState, 'joint_states', states.append,
                                     qos.STATE_RECORDING)
    harness.spin_until(lambda: len(states) > 50, 30, 'realtime states')
    steady_command(harness, 'azimuth/torque_cmd', 25.0)  # above the 20 N*m limit: saturates
    harness.spin_until(lambda: states[-1].velocity[0] > 0.05, 30, 'the turret to spin up')
    assert states[-1].effort[0] == pytest.approx(20.0)
    # Simulated time advances in exact 1 ms steps; realtime does not wait for readers,
    # so a reader on a loaded machine may miss some states, but never sees a step off it.
    stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in states])
    steps = np.diff(stamps)
    assert np.all(steps % 1_000_000 == 0) and np.all(steps > 0)
    assert np.mean(steps == 1_000_000) > 0.5


def test_one_reader_per_input_hears_writers_of_either_durability(harness):
    """One volatile reader per input: it takes the stack's own (volatile) answers, a
    transient-local writer's, and ``ros2 topic pub``'s at its defaults. A writer it
    cannot hear at all (best effort) is named in its log."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    plant = harness.start('plant', {'mode': 'realtime', **STEADY_COMMAND_TIMEOUT})
    states: list[JointState] = []
    harness.node.create_subscription(JointState, 'joint_states', states.append,
                                     qos.STATE_RECORDING)
    topic = 'azimuth/torque_cmd'
    harness.spin_until(lambda: len(states) > 50, 30, 'realtime states')
    steady_command(harness, topic, 5.0)                       # as a controller
    harness.spin_until(lambda: states[-1].effort[0] == 5.0, 30, 'the command applied')
    assert harness.node.count_subscribers(topic) == 1
    harness.node.create_publisher(Float64, topic, QoSProfile(
        depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    harness.spin_until(lambda: 'incompatible QoS' in plant.output(), 30,
                       'the plant naming the best-effort writer it cannot hear')
    assert 'is not heard' in plant.output() and harness.node.count_subscribers(topic) == 1
    for value, durability in ((7.0, DurabilityPolicy.VOLATILE),
                              (-3.0, DurabilityPolicy.TRANSIENT_LOCAL)):
        writer = harness.node.create_publisher(Float64, topic, QoSProfile(
            depth=10, durability=durability))
        timer = harness.node.create_timer(0.01, lambda w=writer, v=value: w.publish(
            Float64(data=v)))
        harness.spin_until(lambda v=value: any(m.effort[0] == v for m in states[-200:]), 30,
                           f"the {durability.name.lower()} writer's command applied")
        timer.cancel()
        assert harness.node.count_subscribers(topic) == 1


def test_reset_returns_to_the_initial_state(harness):
    harness.start('plant', {'mode': 'realtime', 'initial_velocity': [3.0, 0.0, 0.0]})
    states: list[JointState] = []
    harness.node.create_subscription(JointState, 'joint_states', states.append,
                                     qos.STATE_RECORDING)  # every state, the reset one too
    harness.spin_until(lambda: states and states[-1].position[0] > 0.5, 30, 'the turret to turn')
    client = harness.node.create_client(Trigger, '/irst/plant/reset')
    n = len(states)  # the reset may come before the reply does
    assert harness.call(client, Trigger.Request()).success
    harness.spin_until(lambda: len(states) > n + 20, 30, 'states after reset')
    assert min(m.position[0] for m in states[n:]) < 0.05


def test_two_plants_in_two_namespaces_do_not_hear_each_other(harness):
    harness.start('plant', {'mode': 'realtime', 'initial_velocity': [1.0, 0, 0]},
                  label='g1', namespace='/g1')
    harness.start('plant', {'mode': 'realtime', 'initial_velocity': [-1.0, 0, 0]},
                  label='g2', namespace='/g2')
    got = {'/g1': [], '/g2': []}
    for ns in got:
        harness.node.create_subscription(JointState, f'{ns}/joint_states', got[ns].append,
                                         qos.STATE_SUBSCRIPTION)
    harness.spin_until(lambda: len(got['/g1']) > 20 and len(got['/g2']) > 20, 30, 'both')
    assert all(m.velocity[0] > 0 for m in got['/g1'])
    assert all(m.velocity[0] < 0 for m in got['/g2'])


def _stamp(m: JointState) -> int:
    return m.header.stamp.sec * 10**9 + m.header.stamp.nanosec


@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_pause_step_and_resume(harness, mode):
    """~/set_paused holds the state, ~/step advances exactly step_count periods, and the
    run goes on from there on resume; in lockstep the trajectory is the unpaused one."""
    from std_srvs.srv import SetBool
    overrides = {'mode': mode, 'step_count': 5, 'start_paused': True}
    if mode == 'lockstep':
        overrides.update({**LOCKSTEP_TORQUES_ONLY, 'initial_position': X0[:3]})
    else:
        overrides.update({'lockstep.wait_for': [''], 'initial_velocity': [3.0, 0.0, 0.0]})
    harness.start('plant', overrides)
    responder = Responder(harness)
    # Every state once (the responder's reader keeps only the newest; a paused plant
    # sends its state again for readers that join while it stands).
    seen = record_states(harness)
    paused = harness.node.create_client(SetBool, '/irst/plant/set_paused')
    step = harness.node.create_client(Trigger, '/irst/plant/step')
    harness.spin_until(lambda: len(seen) >= 1, 30, 'state 0')
    # Paused from the start: state 0 stands (two report periods of the plant's diagnostics).
    harness.spin_for(0.5)
    assert len(seen) == 1
    reply = harness.call(step, Trigger.Request())
    assert reply.success, reply.message
    harness.spin_until(lambda: len(seen) >= 6, 30, 'five steps')
    harness.spin_for(0.5)
    assert len(seen) == 6, 'a step advanced more than step_count periods'
    stamps = [_stamp(m) for m in seen]
    assert np.all(np.diff(stamps) == 1_000_000)
    assert harness.call(paused, SetBool.Request(data=False)).success
    harness.spin_until(lambda: len(seen) >= 200, 60, 'the run to go on')
    assert not harness.call(step, Trigger.Request()).success  # not paused: refused
    reply = harness.call(paused, SetBool.Request(data=True))
    assert reply.success and 'paused at' in reply.message
    harness.spin_for(0.3)
    held = len(seen)
    harness.spin_for(0.5)
    assert len(seen) == held
    stamps = [_stamp(m) for m in seen]
    assert np.all(np.diff(stamps) == 1_000_000)  # simulated time stood while paused
    if mode == 'lockstep':
        got = as_array(responder.states[:200])
        np.testing.assert_allclose(got, core_run(X0, 200), rtol=0, atol=1e-12)


def test_a_stuck_axis_holds_below_breakaway_and_the_friction_topic_says_with_what(harness):
    """The plant node with friction on roll: a torque below the breakaway leaves roll
    at exactly 0 rad, and ``friction`` carries the holding torque; above it, roll moves.
    A breakaway below the Coulomb torque, set live, is refused and changes nothing."""
    harness.start('plant', {'mode': 'realtime', 'friction.coulomb': [0.0, 0.0, 0.1],
                            'friction.static': [0.0, 0.0, 0.15], **STEADY_COMMAND_TIMEOUT})
    states: list[JointState] = []
    friction: list[JointState] = []
    harness.node.create_subscription(JointState, 'joint_states', states.append,
                                     qos.STATE_RECORDING)
    harness.node.create_subscription(JointState, 'friction', friction.append,
                                     qos.STATE_RECORDING)
    command = steady_command(harness, 'roll/torque_cmd', 0.14)
    harness.spin_until(lambda: friction and friction[-1].effort[2] == pytest.approx(-0.14),
                       30, 'the holding torque')
    n = len(states)
    harness.spin_until(lambda: len(states) > n + 100, 30, 'states while held')
    assert all(m.position[2] == 0.0 and m.velocity[2] == 0.0 for m in states[n:])
    setter = harness.node.create_client(SetParameters, '/irst/plant/set_parameters')
    bad = ParameterMsg(name='friction.static', value=ParameterValue(
        type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=[0.0, 0.0, 0.05]))
    result = harness.call(setter, SetParameters.Request(parameters=[bad]))
    assert not result.results[0].successful
    assert 'friction.static of roll' in result.results[0].reason
    command.data = 0.16
    harness.spin_until(lambda: states[-1].velocity[2] > 0.0, 30, 'roll to break away')


def test_the_motor_clips_in_current_and_the_plant_publishes_the_currents(harness):
    """A command above K_t i_max drives the limited current (motor/current) and the
    torque joint_states reports is K_t i; the 100 Hz current loop gets there."""
    harness.start('plant', {'mode': 'realtime', 'motor.torque_constant': [2.0, 1.0, 1.0],
                            'motor.current_limit': [1.5, 0.0, 0.0],
                            'motor.bandwidth_hz': [100.0, 100.0, 100.0],
                            **STEADY_COMMAND_TIMEOUT})
    states: list[JointState] = []
    currents: list[JointState] = []
    harness.node.create_subscription(JointState, 'joint_states', states.append,
                                     qos.STATE_RECORDING)
    harness.node.create_subscription(JointState, 'motor/current', currents.append,
                                     qos.STATE_RECORDING)
    steady_command(harness, 'azimuth/torque_cmd', 10.0)
    harness.spin_until(lambda: currents and currents[-1].effort[0] > 1.5 - 1e-9, 30,
                       'the current to reach its limit')
    assert max(m.effort[0] for m in currents) <= 1.5
    harness.spin_until(lambda: states and states[-1].effort[0] > 3.0 - 1e-6, 30,
                       'the motor torque K_t i')
    assert states[-1].effort[0] <= 3.0


def test_on_a_moving_base_the_sensors_read_the_line_of_sight(harness):
    """Sensors on a moving base: the gyros read the line of sight's inertial rates and
    the angles come from an attitude reference, in counts; with no noise, lag or
    delay they are inertial/joint_states' own, counted."""
    counts = 4096.0
    harness.start('plant', {'mode': 'realtime', 'base.amplitude': [0.05, 0.02, 0.01],
                            'sensors.enabled': True,
                            'sensors.counts_per_rev': [counts, counts, counts]})
    inertial: dict[int, JointState] = {}
    measured: dict[int, JointState] = {}
    for topic, store in (('inertial/joint_states', inertial), ('measured/joint_states', measured)):
        harness.node.create_subscription(
            JointState, topic, lambda m, store=store: store.__setitem__(
                m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, m), qos.STATE_RECORDING)
    harness.spin_until(lambda: len(set(inertial) & set(measured)) > 200, 30,
                       'inertial and measured states')
    step = 2 * math.pi / counts
    for stamp in sorted(set(inertial) & set(measured))[:200]:
        truth, seen = inertial[stamp], measured[stamp]
        assert list(seen.velocity) == list(truth.velocity)
        assert list(seen.position) == [math.floor(q / step) * step for q in truth.position]


def test_the_followers_of_the_states_ignore_garbage_count_it_and_answer_the_next(harness):
    """A controller, the disturbance and the monitor read joint_states as raw CDR: bytes
    that are not a JointState, or a JointState without their joint, are ignored and
    counted (diagnostics), and the good state after them is answered."""
    from diagnostic_msgs.msg import DiagnosticArray
    diags: list = []
    harness.node.create_subscription(DiagnosticArray, '/diagnostics',
                                     lambda m: diags.extend(m.status), 10)
    answers: dict[str, list] = {'pitch/torque_cmd': [], 'disturbance': []}
    harness.node.create_subscription(Float64, 'pitch/torque_cmd',
                                     answers['pitch/torque_cmd'].append, qos.STATE_SUBSCRIPTION)
    harness.node.create_subscription(JointState, 'disturbance', answers['disturbance'].append,
                                     qos.STATE_SUBSCRIPTION)
    harness.start('controller', {'axis': 'pitch'}, name='pitch_controller')
    harness.start('disturbance', {})
    harness.start('stability_monitor', {'controlled_axes': ['pitch']})
    states = harness.node.create_publisher(JointState, 'joint_states', qos.STATE)

    def state(ns: int) -> JointState:
        msg = JointState(name=['azimuth', 'pitch', 'roll'], position=[0.0, 0.05, 0.0],
                         velocity=[0.0, 0.1, 0.0], effort=[0.0] * 3)
        msg.header.stamp.nanosec = ns
        return msg

    # State 0 until both answer: every reader has matched this writer (the stream is
    # volatile: what is sent before that is not theirs).
    def answered(ns: int) -> bool:
        return bool(answers['disturbance']) and answers['disturbance'][-1].header.stamp \
            .nanosec == ns and len(answers['pitch/torque_cmd']) == len(answers['disturbance'])
    harness.spin_until(lambda: states.get_subscription_count() >= 3, 30, 'three readers')
    while not answered(0):
        states.publish(state(0))
        harness.spin_until(lambda: harness.node.count_publishers('disturbance') > 0, 30,
                           'the disturbance')
        harness.spin_for(0.2)
        assert len(answers['disturbance']) <= 1, 'state 0 answered twice'
    def count(name: str, key: str = 'bad_states') -> int:
        last = [s for s in diags if s.name == name]
        values = dict((v.key, v.value) for v in last[-1].values) if last else {}
        return int(values.get(key, 0))

    # One at a time: the answering nodes read only the newest state (a burst would leave
    # them the last). Each is counted before the next is sent.
    bad = [b'\x00\x01\x00\x00', b'\x00\x01\x00\x00' + bytes(range(40)),
           b'\x01\x00\x00\x00' + bytes(60),   # big-endian CDR: not what ROS 2 sends
           state(1_000_000)]
    bad[-1].name = ['yaw']   # not this gimbal's: decodes, and has no pitch
    bad[-1].position, bad[-1].velocity, bad[-1].effort = [0.0], [0.0], []
    for k, data in enumerate(bad, start=1):
        states.publish(data)
        undecodable = min(k, 3)   # the disturbance answers any JointState: yaw's too
        harness.spin_until(lambda: count('/irst/pitch_controller') == k
                           and count('/irst/stability_monitor') == k
                           and count('/irst/disturbance') == undecodable, 20,
                           f'bad state {k} counted by every follower')
    states.publish(state(2_000_000))
    harness.spin_until(lambda: len(answers['pitch/torque_cmd']) == 2
                       and answers['disturbance'][-1].header.stamp.nanosec == 2_000_000, 30,
                       'the answers to the good state')
    # None answered the bad states, and the yaw state got the disturbance's answer only.
    assert [len(a) for a in answers.values()] == [2, 3]
    assert any(s.name == '/irst/pitch_controller' and '4 bad states ignored' in s.message
               for s in diags)
    for proc in harness.procs:
        assert proc.poll() is None, proc.output()
