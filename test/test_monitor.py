"""The stability monitor and stability-gated tuning across real processes."""

from __future__ import annotations

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from std_msgs.msg import Float64, Float64MultiArray

from irst_ros.core.margins import MARGIN_FIELDS, AxisMargins
from irst_ros.core.monitor_status import STATUS_FIELDS, MonitorStatus, laws_from_values
from irst_ros.ros import qos

from conftest import default_gimbal
from rosutil import last_refusal, record_states, start_stack

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def _param(name: str, value) -> ParameterMsg:
    if isinstance(value, bool):
        v = ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=value)
    else:
        v = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    return ParameterMsg(name=name, value=v)


def test_eigenvalues_follow_a_gain_change_within_one_control_period(harness):
    p = default_gimbal()
    new_pitch = -(p.c2 - 0.3) / (2 * p.pitch_inertia)
    eigen: list = []
    harness.node.create_subscription(Float64MultiArray, 'stability/eigenvalues',
                                     lambda m: eigen.append(np.array(m.data)),
                                     qos.ANALYSIS_RECORDING)
    margins: list = []
    harness.node.create_subscription(Float64MultiArray, 'stability/margins',
                                     margins.append, qos.ANALYSIS_RECORDING)
    status: list = []
    harness.node.create_subscription(Float64MultiArray, 'stability/status', status.append,
                                     qos.STATUS)
    laws: list = []
    harness.node.create_subscription(Float64MultiArray, 'stability/laws', laws.append,
                                     qos.STATUS)
    states = record_states(harness)
    _, plant = start_stack(harness, 'case2', sync_monitor=True, leave_out=('recorder',),
                           overrides={'plant': {'stop_after': 5.0,
                                                # time for the eigenvalue reader to match
                                                'lockstep.start_delay': 3.0}})
    setter = harness.node.create_client(SetParameters, '/irst/pitch_controller/set_parameters')
    harness.spin_until(lambda: len(states) > 300, 60, '300 states')
    assert harness.call(setter, SetParameters.Request(
        parameters=[_param('k_v', 0.3)])).results[0].successful
    harness.spin_until(lambda: plant.poll() == 0, 120, 'the run to end')
    # The monitor's status says, as data, when it has answered the last state and how
    # many eigenvalue messages it published before: the reader has them all then.
    head = states[-1].header.stamp
    last = head.sec * 1_000_000_000 + head.nanosec

    def caught_up() -> bool:
        final = MonitorStatus.from_values(status[-1].data) if status else MonitorStatus()
        return final.stamp_ns == last and len(eigen) >= final.published
    harness.spin_until(caught_up, 10, 'the status of the last state, and its eigenvalues')
    # The first state whose torque used the new gain: effort_k = 0.3 * qd_{k-1}.
    first = next(k for k in range(1, len(states)) if states[k].effort[1] ==
                 pytest.approx(0.3 * states[k - 1].velocity[1], abs=1e-15)
                 and states[k].effort[1] != pytest.approx(0.2 * states[k - 1].velocity[1],
                                                          abs=1e-15))
    # In sync mode the monitor answers every state once, in order, the last one too; this
    # reader may have missed the first few, so align from the end.
    offset = len(states) - len(eigen)
    assert 0 <= offset < first - 5

    def shows_new_gain(k: int) -> bool:
        e = eigen[k - offset]
        return bool(np.any(np.abs(e[:e.size // 2] - new_pitch) < 1e-6))
    # The answer to the state made with the new torque already has the new eigenvalues:
    # the plant could not make the next state before the monitor had answered.
    assert shows_new_gain(first) and not shows_new_gain(first - 5)
    # The margins follow too: velocity feedback's gain margin is c / k_v (20 log10).
    labels = [d.label for d in margins[-1].layout.dim]
    assert labels == ['kind(continuous,sampled)', 'axis(azimuth,pitch,roll)',
                      f'figure({",".join(MARGIN_FIELDS)})']
    pitch_gm = [AxisMargins.from_values(m.data, op=None, period=1e-3, delay_periods=0)
                .continuous['pitch'].gain_margin_db for m in margins]
    assert pitch_gm[0] == pytest.approx(20 * np.log10(p.c2 / 0.2), abs=1e-6)
    assert pitch_gm[-1] == pytest.approx(20 * np.log10(p.c2 / 0.3), abs=1e-6)
    # The status and the laws, typed: the count of states answered, the verdict, and the
    # pitch law before and after the change.
    final = MonitorStatus.from_values(status[-1].data)
    assert [d.label for d in status[-1].layout.dim] == [f'figure({",".join(STATUS_FIELDS)})']
    assert final.answered == final.published == len(eigen)   # each answer has eigenvalues
    assert final.verdict == 'asymptotically stable'
    assert final.figures['predicted_rate.pitch'] == pytest.approx(new_pitch, rel=1e-9)
    k_v = [laws_from_values(m.data)['pitch'].k_v for m in laws]
    assert k_v[0] == 0.2 and k_v[-1] == 0.3, k_v


def test_gated_tuning_refuses_unstable_gains_by_both_routes(harness):
    diags: list = []
    harness.node.create_subscription(DiagnosticArray, '/diagnostics',
                                     lambda m: diags.extend(m.status), 50)
    states = record_states(harness)
    start_stack(harness, 'case2', leave_out=('recorder',),
                overrides={'plant': {'stop_after': 60.0}})
    setter = harness.node.create_client(SetParameters, '/irst/pitch_controller/set_parameters')
    harness.spin_until(lambda: len(states) > 300, 60, '300 states')
    # k_v = 1.5 c2: the pitch mode would grow at +0.125 1/s.
    refused = harness.call(setter, SetParameters.Request(parameters=[_param('k_v', 0.6)]))
    reason = refused.results[0].reason
    assert not refused.results[0].successful
    assert 'unstable' in reason and 'max real part 0.125' in reason, reason
    tune = harness.node.create_publisher(Float64, 'pitch/tune/k_v', qos.TUNING)
    tune.publish(Float64(data=0.6))

    harness.spin_until(lambda: last_refusal(diags), 30, 'the topic refusal')
    # The same refusal; only the live operating point it names has moved on.
    assert last_refusal(diags).split(' at pitch')[0] == reason.split(' at pitch')[0]
    # A robustness floor refuses a stable gain that leaves too little margin: k_v = 0.3
    # leaves pitch 20 log10(0.4 / 0.3) = 2.5 dB; 0.25 leaves 4.1 dB.
    assert harness.call(setter, SetParameters.Request(
        parameters=[_param('min_gain_margin_db', 4.0)])).results[0].successful
    fragile = harness.call(setter, SetParameters.Request(parameters=[_param('k_v', 0.3)]))
    assert not fragile.results[0].successful
    assert 'fragile: the pitch loop has GM 2.5 dB' in fragile.results[0].reason, \
        fragile.results[0].reason
    assert harness.call(setter, SetParameters.Request(
        parameters=[_param('k_v', 0.25)])).results[0].successful
    # With allow_unstable the same gain goes through.
    assert harness.call(setter, SetParameters.Request(
        parameters=[_param('allow_unstable', True)])).results[0].successful
    assert harness.call(setter, SetParameters.Request(
        parameters=[_param('k_v', 0.6)])).results[0].successful
    n = len(states)
    harness.spin_until(lambda: len(states) > n + 50, 30, 'the loop to go on')
    k = len(states) - 1
    assert states[k].effort[1] == pytest.approx(0.6 * states[k - 1].velocity[1], abs=1e-15)
