"""The closed loop across real processes and DDS: cases I-III, the scan duty, tuning."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from irst_ros.config import defaults_file, parameters_for
from irst_ros.core.disturbance import AxisDisturbance
from irst_ros.core.metrics import envelope_rate
from irst_ros.ros import qos
from irst_ros.scenario import Scenario

from conftest import default_gimbal
from rosutil import (as_arrays, last_refusal, plant_statuses, record_states, run_stack,
                     start_stack, wait_for_the_end)

pytestmark = [pytest.mark.ros, pytest.mark.slow]

LIGHT = ('recorder', 'stability_monitor')
"""Nodes these tests do not look at (tested on their own), left out to save CI time."""


def predicted_rates(name: str) -> tuple[float, float]:
    """-(c - k_v) / (2 I) for pitch (I = I2B + I2C) and roll (I = I1C), DESIGN §1."""
    p = default_gimbal()
    path = Scenario.load(name).path
    k = [parameters_for([defaults_file(), path], f'/irst/{a}_controller')['k_v']
         for a in ('pitch', 'roll')]
    return (-(p.c2 - k[0]) / (2 * p.pitch_inertia), -(p.c3 - k[1]) / (2 * p.I1C))


@pytest.mark.parametrize('name', ['case2', 'case3'])
def test_case_envelope_rates_match_the_prediction(recorded_run, name):
    """irst up of the case (the case II run is shared with test_bag's analysis of its
    bag): pitch and roll decay or grow at the predicted rates, and the monitor saw the
    same in its last word."""
    # 12 s of case II hold ~10 peaks per axis: plenty for a 5 % rate, and CI time counts.
    duration = {'case2': 12.0, 'case3': Scenario.load('case3').duration}[name]
    # Case III as a second gimbal would run (shared with test_bag's /g2 analysis).
    out = recorded_run(name, duration, {'case2': '/irst', 'case3': '/g2'}[name])
    with np.load(out / 'run.npz') as rec:
        t, x = rec['t'], rec['x']
    assert len(t) == round(duration * 1000) + 1  # every step seen
    pitch, roll = predicted_rates(name)
    assert envelope_rate(t, x[:, 1]) == pytest.approx(pitch, rel=0.05)
    assert envelope_rate(t, x[:, 2]) == pytest.approx(roll, rel=0.05)
    assert np.sign(pitch) == (1 if name == 'case3' else -1)
    # The monitor saw the same: its observed rates agree with its predictions.
    # (monitor.json: its last stability/status, numbers as the topic carried them)
    v = json.loads((out / 'monitor.json').read_text())
    assert v['case.pitch'] == v['case.roll'] == {'case2': 'II', 'case3': 'III'}[name]
    assert v['verdict'] == {'case2': 'asymptotically stable', 'case3': 'unstable'}[name]
    assert v['stamp_ns'] == round(t[-1] * 1e9)   # it answered the last state
    for axis, rate in (('pitch', pitch), ('roll', roll)):
        assert v[f'predicted_rate.{axis}'] == pytest.approx(rate, rel=1e-3)
        assert v[f'observed_rate.{axis}'] == pytest.approx(rate, rel=0.05), axis
    # The plant's last plant/status (plant.json): it made every state the runner saw,
    # finished, took each controller's answer to every state but perhaps the last
    # (sent as it exits), and refused nothing.
    plant = json.loads((out / 'plant.json').read_text())
    assert plant['step'] == len(t) - 1 and plant['finished'] is True
    assert plant['stamp_ns'] == round(t[-1] * 1e9) and not plant['safety_stopped']
    for axis in ('azimuth', 'pitch', 'roll'):
        assert len(t) - 1 <= plant['received'][f'{axis}/torque_cmd'] <= len(t), axis
    assert sum(plant['refused'].values()) == 0
    assert plant['answer_latency_p99_s'] is None   # realtime only


def test_case1_keeps_its_amplitude(harness):
    # 10 s: at case II's rates (-0.125, -0.25 /s) it would fall by 63 and 86 % between the
    # first and the last 2 s.
    t, x, _ = run_stack(harness, 'case1', overrides={'plant': {'stop_after': 10.0}},
                        leave_out=LIGHT)
    assert t[-1] == pytest.approx(10.0)
    for axis in (1, 2):
        first = np.abs(x[t < 2.0, axis]).max()
        last = np.abs(x[t > 8.0, axis]).max()
        assert last == pytest.approx(first, rel=0.02), axis


def test_scan_holds_1_hz_and_stabilizes_the_line_of_sight(harness):
    from std_srvs.srv import SetBool
    answers = []   # (stamp s, [azimuth, pitch, roll] N*m) of each disturbance message
    sub = harness.node.create_subscription(
        JointState, 'disturbance',
        lambda m: answers.append((m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec,
                                  dict(zip(m.name, m.effort)))),
        qos.STATE_RECORDING)
    # Paused at state 0 until this harness's disturbance reader has matched the
    # disturbance node's writer too, not only the plant's (DDS discovery is per pair of
    # endpoints): then it sees every answer.
    states = record_states(harness)
    statuses = plant_statuses(harness)
    _, plant = start_stack(harness, 'scan', overrides={'plant': {
        'stop_after': 11.0, 'start_paused': True}}, leave_out=LIGHT)
    harness.spin_until(lambda: sub.get_publisher_count() > 0, 60, 'the disturbance writer')
    resume = harness.node.create_client(SetBool, '/irst/plant/set_paused')
    assert harness.call(resume, SetBool.Request(data=False)).success
    wait_for_the_end(harness, plant, states, statuses, 240, 'the scan to finish')
    t, x, effort = as_arrays(states)
    omega = 2 * math.pi
    settled = t > 8.0
    assert np.abs(x[settled, 3] - omega).max() < 0.01 * omega   # within 1 % of 1 Hz
    assert np.abs(x[t > 5.0, 1]).max() < 0.02                    # pitch within 20 mrad
    assert np.abs(x[t > 5.0, 2]).max() < 0.02                    # roll within 20 mrad
    # The disturbance node answered every state once, stamped with it, for all three
    # axes, with its definition at the state's simulated time (held over the step).
    stamps = np.array([s for s, _ in answers])
    assert stamps.shape == t.shape
    np.testing.assert_allclose(stamps, t, rtol=0, atol=1e-9)
    values = parameters_for([defaults_file(), Scenario.load('scan').path], '/irst/disturbance')
    for i, axis in enumerate(('azimuth', 'pitch', 'roll')):
        got = np.array([a[axis] for _, a in answers])
        expected = AxisDisturbance.from_mapping(values, axis)(t)
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
        # ... and it is what the plant applied on top of the motor torque (the answer
        # to state k is in the effort of state k + 1; the last one is never applied).
        motor = effort[1:, i] - got[:-1]
        assert np.all(np.abs(motor) <= 20.0 + 1e-9)


def test_sine_disturbance_amplitude_and_frequency_from_the_recorded_torque(harness):
    """With every controller at k_v = 0 the applied torque is the disturbance itself."""
    overrides = {'disturbance': {'pitch.noise.enabled': False, 'pitch.sine.amplitude': 0.5,
                                 'pitch.sine.frequency_hz': 1.5},
                 'plant': {'stop_after': 4.0},
                 **{f'{a}_controller': {'law': 'velocity_feedback', 'k_v': 0.0, 'kp': 0.0,
                                        'ki': 0.0, 'kd': 0.0, 'feedforward': 0.0}
                    for a in ('azimuth', 'pitch', 'roll')}}
    t, _, effort = run_stack(harness, 'scan', overrides=overrides, leave_out=LIGHT)
    y, ts = effort[1:, 1], t[:-1]   # effort of state k+1 was applied from t_k
    basis = np.column_stack([np.sin(2 * np.pi * 1.5 * ts), np.cos(2 * np.pi * 1.5 * ts)])
    coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
    assert np.hypot(*coef) == pytest.approx(0.5, rel=1e-6)
    spectrum = np.abs(np.fft.rfft(y * np.hanning(y.size)))
    peak_hz = np.fft.rfftfreq(y.size, 1e-3)[np.argmax(spectrum)]
    assert peak_hz == pytest.approx(1.5, abs=0.25)   # resolution 1/4 s


def test_seeded_noise_repeats_exactly(tmp_path):
    from rosutil import Harness
    runs = []
    for i in range(2):
        (tmp_path / str(i)).mkdir()
        h = Harness(tmp_path / str(i))
        try:
            t, _, effort = run_stack(h, 'scan', overrides={'plant': {'stop_after': 1.5}},
                                     leave_out=LIGHT)
            runs.append(effort)
        finally:
            h.close()
    np.testing.assert_array_equal(runs[0], runs[1])


def _double(name: str, value: float) -> ParameterMsg:
    return ParameterMsg(name=name, value=ParameterValue(
        type=ParameterType.PARAMETER_DOUBLE, double_value=value))


def test_gain_changes_take_effect_on_the_next_step_by_both_routes(harness):
    diags: list = []
    harness.node.create_subscription(DiagnosticArray, '/diagnostics',
                                     lambda m: diags.extend(m.status), 50)
    states = record_states(harness)
    start_stack(harness, 'case2', leave_out=LIGHT,
                overrides={'plant': {'stop_after': 60.0}})
    setter = harness.node.create_client(SetParameters, '/irst/pitch_controller/set_parameters')
    getter = harness.node.create_client(GetParameters, '/irst/pitch_controller/get_parameters')
    tune = harness.node.create_publisher(Float64, 'pitch/tune/k_v', qos.TUNING)
    harness.spin_until(lambda: len(states) > 500, 60, '500 states')

    def uses_gain(k: int, k_v: float) -> bool:
        # effort of state k is the torque computed from state k-1 (no disturbance here).
        return states[k].effort[1] == pytest.approx(k_v * states[k - 1].velocity[1], abs=1e-15)

    # 1) ros2 param set, through the parameter service.
    assert harness.call(setter, SetParameters.Request(
        parameters=[_double('k_v', 0.3)])).results[0].successful
    n1 = len(states)
    harness.spin_until(lambda: len(states) > n1 + 200, 60, 'states after the change')
    # One switch, no later than the reply, and the new gain from then on. (The loop
    # runs on while the reply travels, so the switch may be some states before n1.)
    first = next(k for k in range(1, len(states)) if not uses_gain(k, 0.2))
    assert 500 < first <= n1 + 2
    assert all(uses_gain(k, 0.3) for k in range(first, n1 + 200))

    # 2) the tuning topic: becomes the parameter.
    tune.publish(Float64(data=0.35))
    harness.spin_until(lambda: uses_gain(len(states) - 1, 0.35), 30, 'the tuned gain')
    got = harness.call(getter, GetParameters.Request(names=['k_v'])).values[0].double_value
    assert got == 0.35

    # 3) an out-of-range gain is refused by both routes with the same reason.
    refused = harness.call(setter, SetParameters.Request(parameters=[_double('k_v', 1e5)]))
    assert not refused.results[0].successful
    tune.publish(Float64(data=1e5))

    # A topic has no reply: the refusal's reason is told to people, in the diagnostics.
    harness.spin_until(lambda: last_refusal(diags), 30, 'the refusal in diagnostics')
    assert last_refusal(diags) == refused.results[0].reason
    n2 = len(states)
    harness.spin_until(lambda: len(states) > n2 + 100, 30, 'the loop to go on')
    assert uses_gain(len(states) - 1, 0.35)

    # 4) tuning_enabled = false closes the topics; the parameter route stays open.
    closed = ParameterMsg(name='tuning_enabled', value=ParameterValue(
        type=ParameterType.PARAMETER_BOOL, bool_value=False))
    assert harness.call(setter, SetParameters.Request(parameters=[closed])).results[0].successful
    tune.publish(Float64(data=0.25))

    harness.spin_until(lambda: 'tuning topics are closed' in last_refusal(diags), 30,
                       'the closed topic to refuse')
    n3 = len(states)
    harness.spin_until(lambda: len(states) > n3 + 50, 30, 'more states')
    assert uses_gain(len(states) - 1, 0.35)
