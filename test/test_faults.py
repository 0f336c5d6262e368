"""Faults injected into a running stack: a lost or killed controller, divergence, a
full disk under the recorder. Each checks what the stack did and that it went on.

Layouts: ``start_stack`` and ``harness.start`` run one node per process (the
``separate`` layout, issue 8's promises); ``start_layout`` runs the runner's own
process commands, and the tests that use it name their layout (``composed``: the
loop in one process, the followers in another). test_stack.py's
``test_a_node_that_dies_stops_the_run_and_is_named`` covers a crash in ``irst up``'s
default composed layout."""

from __future__ import annotations

import math
import os
import signal
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from irst_ros.core.safety import SafetyConfig, safe_torque, stale_axes, trip_reason
from irst_ros.errors import ParameterError
from irst_ros.ros import qos
from rosutil import (as_arrays, plant_statuses, record_states, start_layout, start_stack,
                     wait_for_the_end)

SAFETY = {'safety.command_timeout': 0.25, 'safety.torque': 'brake', 'safety.brake_gain': 2.0,
          'safety.max_rate': 100.0}

LOSS_SAFETY = {**SAFETY, 'safety.command_timeout': 1.0}
"""For the lost-controller tests: a timeout no stall of the commands' source outlasts
while the suite's other worker loads both cores (at 0.25 s the harness's 100 Hz
publisher was once starved long enough to count a second loss), so the plant loses
exactly the axis the test takes away."""


def test_safety_core():
    cfg = SafetyConfig.from_values(SAFETY)
    assert safe_torque(cfg, 1.5) == -3.0
    assert safe_torque(SafetyConfig.from_values({**SAFETY, 'safety.torque': 'zero'}), 1.5) == 0
    assert stale_axes([0, 10**9, None], 10**9, 0.5) == [True, False, False]
    assert stale_axes([0, None], 10**12, 0.0) == [False, False]  # 0 disables
    assert trip_reason([0, 0, 0, 1, -101, 0], 100.0).startswith('pitch rate -101')
    assert 'finite' in trip_reason([0, math.nan, 0, 0, 0, 0], 0.0)
    assert trip_reason([0, 0, 0, 1e6, 0, 0], 0.0) is None
    for key, bad in (('safety.torque', 'sideways'), ('safety.brake_gain', -1.0),
                     ('safety.max_rate', math.inf), ('safety.command_timeout', 'soon')):
        with pytest.raises(ParameterError, match=key):
            SafetyConfig.from_values({**SAFETY, key: bad})


def _errors(diags: list, node: str) -> list[str]:
    return [s.message for s in diags if s.name.endswith(node)
            and int.from_bytes(s.level, 'little') == 2]


def test_realtime_plant_brakes_a_lost_controller_and_recovers(harness):
    diags: list = []
    harness.node.create_subscription(DiagnosticArray, '/diagnostics',
                                     lambda m: diags.extend(m.status), 50)
    statuses = plant_statuses(harness)
    harness.start('plant', {'mode': 'realtime', 'lockstep.wait_for': ['pitch/torque_cmd'],
                            'initial_velocity': [0.0, 1.0, 0.0], **LOSS_SAFETY})
    states = record_states(harness)
    pub = harness.node.create_publisher(Float64, 'pitch/torque_cmd', qos.COMMAND)
    timer = harness.node.create_timer(0.01, lambda: pub.publish(Float64(data=0.5)))
    harness.spin_until(lambda: len(states) > 300, 30, 'commanded states')
    assert states[-1].effort[1] == 0.5
    timer.cancel()  # the controller is gone
    lost_from = len(states)
    harness.spin_until(lambda: statuses and statuses[-1].axes_lost == 1, 30,
                       'plant/status to report the loss')
    assert statuses[-1].command_losses == 1
    # ... and the diagnostics say it to people, as an error.
    harness.spin_until(lambda: any('lost pitch/torque_cmd' in e for e in
                                   _errors(diags, '/plant')), 30, 'the loss in words')
    lost_at = len(states)
    harness.spin_until(lambda: len(states) > lost_at + 200, 30, 'braked states')
    braked = [k for k in range(lost_from + 1, len(states))
              if states[k].effort[1] == pytest.approx(-2.0 * states[k - 1].velocity[1],
                                                      rel=1e-9, abs=1e-12)]
    assert len(braked) > 50, 'the brake never applied'
    timer.reset()  # ... and back
    back = len(states)
    harness.spin_until(lambda: len(states) > back + 300, 30, 'states after the return')
    assert states[-1].effort[1] == 0.5
    # The loss is over: the next two statuses (a second apart) and the diagnostics
    # published with them say so.
    n, m = len(statuses), len(diags)
    harness.spin_until(lambda: len(statuses) >= n + 2, 10, 'two more plant statuses')
    assert [s.axes_lost for s in statuses[n:]] == [0] * (len(statuses) - n)
    assert statuses[-1].command_losses == 1
    assert not _errors(diags[m:], '/plant'), 'still an error after the controller returned'


def test_lockstep_resumes_after_a_controller_is_killed_and_restarted(harness):
    states = record_states(harness)
    statuses = plant_statuses(harness)
    scenario, plant = start_stack(harness, 'case2', leave_out=('recorder', 'stability_monitor'),
                                  overrides={'plant': {'stop_after': 6.0}})
    pitch = next(p for p in harness.procs if p.label == 'pitch_controller')
    harness.spin_until(lambda: len(states) > 1500, 120, '1.5 s of the run')
    _kill(harness, pitch)
    # The plant says itself that it stands: two of its statuses (a second apart) after
    # the kill name the same step, the last state this harness has.
    n = len(statuses)
    harness.spin_until(lambda: len(statuses) >= n + 2 and statuses[-1].step
                       == statuses[-2].step, 10, 'the plant to report that it stands')
    stalled = statuses[-1].states
    assert len(states) == stalled, 'the loop went on without the pitch command'
    assert all(p.poll() is None for p in harness.procs), 'another node died'
    from irst_ros.scenario import plan
    launch = next(la for la in plan(scenario, leave_out=('recorder', 'stability_monitor')).nodes
                  if la.label == 'pitch_controller')
    harness.start(launch.exe, launch.overrides, label='pitch_controller_2',
                  name='pitch_controller', params_files=[scenario.path])
    wait_for_the_end(harness, plant, states, statuses, 120, 'the run to end')
    t, x, effort = as_arrays(states)
    # Every step once, in order, none lost or repeated across the restart.
    assert t[-1] == pytest.approx(6.0)
    np.testing.assert_array_equal(np.round(np.diff(t) * 1e3), np.ones(len(t) - 1))
    # The new controller answered the state it found waiting: k_v * qd of that state.
    k = stalled
    assert effort[k, 1] == pytest.approx(0.2 * x[k - 1, 4], abs=1e-15)


def test_divergence_latches_a_safety_stop_and_states_stay_finite(harness):
    diags: list = []
    harness.node.create_subscription(DiagnosticArray, '/diagnostics',
                                     lambda m: diags.extend(m.status), 50)
    statuses = plant_statuses(harness)
    states = record_states(harness)
    _, plant = start_stack(harness, 'case3', leave_out=('recorder', 'stability_monitor'),
                           overrides={'plant': {'stop_after': 6.0, 'safety.max_rate': 0.03}})
    harness.spin_until(lambda: plant.poll() == 0, 120, 'case3 to end')
    # The plant's last status (sent as it finishes) and the diagnostics sent with it.
    harness.spin_until(lambda: statuses and statuses[-1].finished, 10, 'the last status')
    assert statuses[-1].safety_stopped and statuses[-1].states == len(states)
    t, x, effort = as_arrays(states)
    assert np.all(np.isfinite(x)) and np.all(np.isfinite(effort))
    tripped = int(np.argmax(np.abs(x[:, 3:6]).max(axis=1) > 0.03))
    assert 0 < tripped < len(t) - 100, 'the limit was never passed'
    # From the next step on every motor brakes: effort_k = -2 qd_{k-1}.
    np.testing.assert_allclose(effort[tripped + 1:], -2.0 * x[tripped:-1, 3:6], atol=1e-12)
    assert any('SAFETY STOP' in e and 'exceeds safety.max_rate' in e
               for e in _errors(diags, '/plant'))


def test_reset_releases_a_safety_stop(harness):
    states = record_states(harness)
    harness.start('plant', {'mode': 'realtime', 'initial_velocity': [0.0, 2.0, 0.0],
                            **SAFETY, 'safety.max_rate': 1.0, 'safety.torque': 'zero'})
    harness.spin_until(lambda: len(states) > 100, 30, 'states')
    assert states[-1].effort[1] == 0.0 and abs(states[-1].velocity[1]) <= 2.0
    client = harness.node.create_client(Trigger, '/irst/plant/reset')
    reply = harness.call(client, Trigger.Request())
    assert reply.success and 'safety stop is released' in reply.message


def test_a_full_disk_under_the_recorder_is_reported_and_the_run_goes_on(harness, tmp_path):
    import resource
    diags: list = []
    harness.node.create_subscription(DiagnosticArray, '/diagnostics',
                                     lambda m: diags.extend(m.status), 50)
    states = record_states(harness)
    from irst_ros.scenario import Scenario, plan
    scenario = Scenario.load('case2')
    plant = None
    for launch in plan(scenario, leave_out=('stability_monitor',), bag=tmp_path / 'bag',
                       observers=1, overrides={'plant': {'stop_after': 4.0}}).nodes:
        limit = None
        if launch.label == 'recorder':
            # A file size limit makes every write past 64 kB fail with EFBIG (Python
            # ignores SIGXFSZ), as a full disk fails them with ENOSPC.
            limit = resource.getrlimit(resource.RLIMIT_FSIZE)
            resource.setrlimit(resource.RLIMIT_FSIZE, (64 * 1024, limit[1]))
        try:
            proc = harness.start(launch.exe, launch.overrides, label=launch.label,
                                 name=launch.label, params_files=[scenario.path])
        finally:
            if limit is not None:
                resource.setrlimit(resource.RLIMIT_FSIZE, limit)
        plant = proc if launch.label == 'plant' else plant
    harness.spin_until(lambda: plant.poll() == 0, 120, 'the run to end')
    # The writes fail once the compressed bag passes the limit, at one of the recorder's
    # flushes (once a second), which may come after the plant has ended.
    harness.spin_until(lambda: _errors(diags, '/recorder'), 30,
                       "the recorder's diagnostics reporting its write errors")
    assert len(states) == 4001
    recorder = next(p for p in harness.procs if p.label == 'recorder')
    assert recorder.poll() is None, 'the recorder died of a full disk'
    assert 'errors' in _errors(diags, '/recorder')[-1]
    log = recorder.output()
    assert 'File too large' in log or 'No space' in log


def test_dds_security_is_detected_in_the_middleware_library(tmp_path):
    from irst_ros.ros.security import check_security_request, dds_security_available
    with_plugins = tmp_path / 'libfastrtps.so.9'
    with_plugins.write_bytes(b'\0' * 100 + b'DDS:Auth:PKI-DH' + b'\0' * 10)
    without = tmp_path / 'libfastrtps.so.8'
    without.write_bytes(b'\0' * 100)
    assert dds_security_available(with_plugins) and not dds_security_available(without)
    check_security_request({'ROS_SECURITY_ENABLE': 'false'})  # nothing asked, nothing said


def test_a_request_for_sros2_security_is_refused_when_the_middleware_lacks_it(tmp_path):
    import subprocess
    import sys

    from irst_ros.procs import ros_env
    from irst_ros.ros.security import dds_security_available
    from rosutil import fresh_domain_id
    if dds_security_available():
        pytest.skip('this Fast DDS has the security plugins: nothing to refuse')
    env = {**ros_env(fresh_domain_id()), 'ROS_SECURITY_ENABLE': 'true'}
    done = subprocess.run([sys.executable, '-m', 'irst_ros.cli', 'up', 'case2', '--output',
                           str(tmp_path / 'run')], env=env, capture_output=True, text=True,
                          timeout=120, stdin=subprocess.DEVNULL)
    assert done.returncode == 2
    assert 'built without the DDS security plugins' in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


def _kill(harness, proc) -> None:
    """SIGKILL one of the harness's processes; its death is the point, not a failure."""
    os.kill(proc.pid, signal.SIGKILL)
    proc.popen.wait(timeout=10)
    harness.procs.remove(proc)


def test_composed_killing_the_followers_never_stalls_the_loop(harness):
    """composed: the monitor and recorder share a process; SIGKILL it mid-run and the
    loop (plant, controllers, disturbance in the other process) steps on to its end."""
    states = record_states(harness)
    statuses = plant_statuses(harness)
    procs = start_layout(harness, 'scan', 'composed',
                         overrides={'plant': {'stop_after': 4.0}})
    assert set(procs) == {'loop', 'followers'}
    harness.spin_until(lambda: len(states) > 1000, 120, '1 s of the run')
    _kill(harness, procs['followers'])
    killed_at = len(states)
    wait_for_the_end(harness, procs['loop'], states, statuses, 120, 'the loop to finish')
    t, _, _ = as_arrays(states)
    assert len(states) > killed_at + 2000 and t[-1] == pytest.approx(4.0)
    np.testing.assert_array_equal(np.round(np.diff(t) * 1e3), np.ones(len(t) - 1))


def test_composed_a_controller_killed_with_its_process_stops_a_lockstep_loop_cleanly(
        harness):
    """composed: a controller cannot die alone (its process is the loop's); SIGKILL of
    the loop process ends every loop node at once, and the followers go on waiting,
    unharmed, for states that no longer come."""
    states = record_states(harness)
    procs = start_layout(harness, 'case2', 'composed', leave_out=('recorder',),
                         overrides={'plant': {'stop_after': 30.0}})
    assert set(procs) == {'loop', 'stability_monitor'}
    harness.spin_until(lambda: len(states) > 500, 120, '0.5 s of the run')
    _kill(harness, procs['loop'])
    harness.spin_until(lambda: procs['loop'].poll() is not None, 10, 'the loop to be gone')
    harness.spin_for(0.5)   # what was in flight
    stopped = len(states)
    harness.spin_for(0.5)
    assert len(states) == stopped
    assert procs['stability_monitor'].poll() is None, 'the monitor died with the loop'


SABOTAGED_LAW = """
import sys
import irst_ros.nodes.controller as controller
from irst_ros.core.control import control_step
def sabotaged(gains, *args):
    if gains.k_v == 0.123:   # a gain the test sets: from then on the law raises
        raise ZeroDivisionError('a gain that raises inside the law')
    return control_step(gains, *args)
controller.control_step = sabotaged
from irst_ros.entry import main_of
main_of(sys.argv[1])(sys.argv[2:])
"""
"""The loop process's own command, with a law that raises at one gain (k_v = 0.123)."""


@pytest.mark.parametrize('mode', ['realtime', 'lockstep'])
def test_composed_a_law_that_raises_loses_its_axis_in_realtime_and_stops_lockstep(harness,
                                                                                   mode):
    """composed: pitch's law raises inside the loop process (the plant, every controller
    and the disturbance). In realtime (``on_law_error: skip``, the plan's choice) the
    controller logs and counts it and answers no more; the plant brakes pitch after
    safety.command_timeout; the process, azimuth and roll run on; a gain that works
    brings pitch back. In lockstep (``stop``) the loop process ends at once, the error in
    its log, rather than wait forever; the followers live on."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    diags: list = []
    harness.node.create_subscription(DiagnosticArray, '/diagnostics',
                                     lambda m: diags.extend(m.status), 50)
    statuses = plant_statuses(harness)
    states = record_states(harness)

    def sabotaged(label: str, argv: list[str]) -> list[str]:
        assert argv[1:3] == ['-m', 'irst_ros.entry'], argv
        return [argv[0], '-c', SABOTAGED_LAW, *argv[3:]] if label == 'loop' else argv
    procs = start_layout(harness, 'case2', 'composed', argv_of=sabotaged, mode=mode,
                         leave_out=('recorder',),
                         overrides={'plant': {'stop_after': 60.0, **LOSS_SAFETY}})
    assert set(procs) == {'loop', 'stability_monitor'}
    setter = harness.node.create_client(SetParameters, '/irst/pitch_controller/set_parameters')

    def set_k_v(value: float) -> None:
        result = harness.call(setter, SetParameters.Request(parameters=[
            Parameter('k_v', value=value).to_parameter_msg()])).results[0]
        assert result.successful, result.reason
    harness.spin_until(lambda: len(states) > 500, 60, '0.5 s of the run')
    set_k_v(0.123)
    if mode == 'lockstep':
        harness.spin_until(lambda: procs['loop'].poll() is not None, 30,
                           'the loop process to stop')
        assert procs['loop'].poll() != 0
        assert 'ZeroDivisionError: a gain that raises inside the law' in procs['loop'].output()
        assert procs['stability_monitor'].poll() is None, 'the monitor died with the loop'
        return
    harness.spin_until(lambda: statuses and statuses[-1].axes_lost == 1, 30,
                       'plant/status to report pitch lost')
    harness.spin_until(lambda: any('the law raised' in e and 'ZeroDivisionError' in e
                                   for e in _errors(diags, '/pitch_controller')), 30,
                       "the controller's error, in words")
    lost_from = len(states)
    harness.spin_for(1.0)
    assert procs['loop'].poll() is None, 'the loop process died with the law'
    # pitch gets the brake (-2 q'), its own law's torque no more; azimuth and roll still
    # get theirs: the plant counts one axis lost.
    braked = [k for k in range(lost_from + 1, len(states))
              if states[k].effort[1] == pytest.approx(-2.0 * states[k - 1].velocity[1],
                                                      rel=1e-9, abs=1e-12)]
    assert len(braked) > 0.8 * (len(states) - lost_from - 1), (len(braked), len(states))
    assert statuses[-1].axes_lost == 1 and not statuses[-1].finished
    set_k_v(0.25)   # a gain whose law works: pitch answers again
    harness.spin_until(lambda: statuses and statuses[-1].axes_lost == 0, 30,
                       'plant/status to report pitch back')
    assert statuses[-1].command_losses == 1


def test_a_signal_inside_rclpy_take_ends_the_executor_not_in_a_traceback():
    """pybind11 reports a KeyboardInterrupt raised inside take's argument conversion as
    RuntimeError('Unable to convert call argument ...'), possibly before the context is
    shut down (seen under ros2 launch): the executor ends cleanly on it, and any other
    RuntimeError still propagates."""
    from types import SimpleNamespace

    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.subscription import Subscription

    from irst_ros.ros.executor import LoopExecutor

    def sub_raising(message):
        def take(msg_type, raw):
            raise RuntimeError(message)
        return SimpleNamespace(handle=SimpleNamespace(take_message=take), msg_type=object,
                               raw=False, callback=lambda msg: None,
                               _callback_type=Subscription.CallbackType.MessageOnly)
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        executor = LoopExecutor(context=context)
        with pytest.raises(ExternalShutdownException):
            executor._drain(sub_raising("Unable to convert call argument '0' to Python "
                                        "object (#define PYBIND11_DETAILED_ERROR_MESSAGES)"))
        with pytest.raises(RuntimeError, match='something else'):
            executor._drain(sub_raising('something else'))
        executor.shutdown()
    finally:
        rclpy.shutdown(context=context)


@pytest.mark.parametrize('message, ends', [
    ("Unable to convert call argument '0' to Python object", True), ('something else', False)])
def test_a_signal_inside_a_take_on_rclpys_general_path_ends_the_executor_too(message, ends):
    """The same on rclpy's general path, which takes what is not on the fast path (seen
    once in 20 Ctrl-C's to a launch: a subscription off the fast path taken as the
    signal came); any other RuntimeError still propagates."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node

    from irst_ros.ros.executor import LoopExecutor
    from rosutil import fresh_domain_id

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=fresh_domain_id())
    node = Node('general_path', context=context)
    try:
        executor = LoopExecutor(context=context)
        executor.add_node(node)
        node.create_subscription(Float64, 'cold', lambda msg: None, 10)  # not hot
        pub = node.create_publisher(Float64, 'cold', 10)

        def take(sub):
            raise RuntimeError(message)
        executor._take_subscription = take
        deadline = time.monotonic() + 30
        with pytest.raises(ExternalShutdownException if ends else RuntimeError):
            while time.monotonic() < deadline:
                pub.publish(Float64(data=1.0))
                executor.spin_for(0.2)
            pytest.fail('the cold subscription was never taken')
        executor.shutdown()
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
