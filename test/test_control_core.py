"""Control laws, disturbance signals, metrics and input checks as pure functions."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given, strategies as st

from irst_ros.config import defaults_file, parameters_for
from irst_ros.core.control import Gains, LawState, control_step
from irst_ros.core.disturbance import AxisDisturbance, noise_tones
from irst_ros.core.inputs import StampFilter, check_joint_state, disturbance_torques
from irst_ros.core.metrics import envelope_rate, settling_time
from irst_ros.errors import ParameterError
from irst_ros.scenario import Scenario, available

from conftest import default_gimbal

BASE = Gains(law='velocity_feedback', k_v=0.0, kp=0.0, ki=0.0, kd=0.0, setpoint=0.0,
             rate_setpoint=0.0, feedforward=0.0)


def test_velocity_feedback_is_eq_30_and_saturates():
    g = BASE.with_values(k_v=0.4)
    torque, _, sat = control_step(g, LawState(), 0.1, 2.0, 1e-3, 0.4, 20.0)
    assert torque == pytest.approx(0.8) and not sat
    torque, _, sat = control_step(g, LawState(), 0.1, 100.0, 1e-3, 0.4, 20.0)
    assert torque == 20.0 and sat


def test_rate_pi_feeds_forward_the_viscous_torque():
    g = BASE.with_values(law='rate_pi', rate_setpoint=2 * math.pi, kp=10.0, ki=5.0)
    torque, state, _ = control_step(g, LawState(), 0.0, 2 * math.pi, 1e-3, 0.5, 20.0)
    assert torque == pytest.approx(0.5 * 2 * math.pi) and state.integral == 0.0


def test_anti_windup_stops_integrating_into_the_limit():
    g = BASE.with_values(law='rate_pi', rate_setpoint=10.0, kp=10.0, ki=5.0)
    state = LawState()
    for _ in range(1000):
        torque, state, sat = control_step(g, state, 0.0, 0.0, 1e-3, 0.5, 20.0)
    assert sat and torque == 20.0 and state.integral == 0.0
    # Saturated by a wound-up integral, an error that pulls back out still integrates.
    torque, back, sat = control_step(g, LawState(10.0), 0.0, 10.5, 1e-3, 0.5, 20.0)
    assert sat and torque == 20.0 and back.integral == pytest.approx(10.0 - 0.5e-3)


def test_position_pd_holds_a_setpoint():
    g = BASE.with_values(law='position_pd', setpoint=0.1, kp=20.0, kd=6.0, ki=1.0)
    torque, state, _ = control_step(g, LawState(), 0.0, 0.5, 1e-3, 0.4, 20.0)
    assert torque == pytest.approx(20.0 * 0.1 - 6.0 * 0.5)
    assert state.integral == pytest.approx(0.1e-3)


@pytest.mark.parametrize('change, match', [
    ({'law': 'bang_bang'}, 'law must be one of'), ({'kp': -1.0}, 'kp must be >= 0'),
    ({'k_v': math.nan}, 'k_v must be finite'), ({'kd': 1e9}, 'beyond'),
])
def test_bad_gains_are_named(change, match):
    with pytest.raises(ParameterError, match=match):
        BASE.with_values(**change)


def _axis(**components) -> AxisDisturbance:
    values = parameters_for([__import__('irst_ros.config').config.defaults_file()],
                            '/irst/disturbance')
    for key, value in components.items():
        values[f'pitch.{key.replace("__", ".")}'] = value
    return AxisDisturbance.from_mapping(values, 'pitch')


def test_disturbance_components_match_their_definitions():
    t = np.linspace(0.0, 4.0, 4001)
    sine = _axis(sine__enabled=True, sine__amplitude=0.5, sine__frequency_hz=1.5,
                 sine__phase=0.3, sine__start=1.0)
    np.testing.assert_allclose(sine(t), np.where(t >= 1, 0.5 * np.sin(
        2 * np.pi * 1.5 * (t - 1) + 0.3), 0.0), atol=1e-15)
    step = _axis(step__enabled=True, step__amplitude=2.0, step__start=0.5, scale=-2.0)
    assert step(0.49) == 0.0 and step(0.5) == -4.0
    pulse = _axis(pulse__enabled=True, pulse__amplitude=3.0, pulse__period=1.0,
                  pulse__width=0.1, pulse__start=0.2)
    assert pulse(0.25) == 3.0 and pulse(0.35) == 0.0 and pulse(1.25) == 3.0
    impulse = _axis(pulse__enabled=True, pulse__amplitude=3.0, pulse__period=0.0,
                    pulse__width=0.1, pulse__start=0.2)
    assert impulse(0.25) == 3.0 and impulse(1.25) == 0.0
    chirp = _axis(chirp__enabled=True, chirp__amplitude=1.0, chirp__frequency_hz=1.0,
                  chirp__frequency_end_hz=3.0, chirp__duration=2.0)
    assert chirp(2.5) == 0.0
    # Instantaneous frequency sweeps linearly: zero crossings get denser.
    y = chirp(t[t <= 2.0])
    crossings = np.flatnonzero(np.diff(np.sign(y)) != 0)
    assert np.diff(crossings)[-1] < np.diff(crossings)[0]


def test_noise_has_its_std_and_bandwidth_and_repeats_from_its_seed():
    t = np.arange(0.0, 200.0, 1e-3)
    noise = _axis(noise__enabled=True, noise__std=0.3, noise__bandwidth_hz=20.0,
                  noise__seed=4)
    y = noise(t)
    assert np.std(y) == pytest.approx(0.3, rel=0.05)
    freqs, _ = noise_tones(4, 20.0)
    assert freqs.max() <= 20.0
    np.testing.assert_array_equal(y[:100], _axis(
        noise__enabled=True, noise__std=0.3, noise__bandwidth_hz=20.0, noise__seed=4)(t[:100]))
    assert not np.array_equal(y[:100], _axis(
        noise__enabled=True, noise__std=0.3, noise__bandwidth_hz=20.0, noise__seed=5)(t[:100]))


def test_bad_disturbance_values_are_named():
    with pytest.raises(ParameterError, match='pitch.sine.frequency_hz'):
        _axis(sine__enabled=True, sine__frequency_hz=-1.0)
    with pytest.raises(ParameterError, match='pitch.pulse.width'):
        _axis(pulse__enabled=True, pulse__width=2.0, pulse__period=1.0)


@given(sigma=st.floats(-0.5, 0.5), omega=st.floats(3.0, 20.0))
def test_envelope_rate_recovers_a_known_rate(sigma, omega):
    t = np.arange(0.0, 20.0, 1e-3)
    assert envelope_rate(t, 0.05 * np.exp(sigma * t) * np.cos(omega * t)) == \
        pytest.approx(sigma, abs=2e-3)


def test_settling_time():
    t = np.linspace(0, 10, 1001)
    assert settling_time(t, 1 - np.exp(-t), 1.0, 0.01) == pytest.approx(4.61, abs=0.02)


def test_stamp_filter():
    f = StampFilter()
    assert f.classify(0, 1e-3) == ('new', 1e-3)
    assert f.classify(1_000_000, 1e-3) == ('new', pytest.approx(1e-3))
    assert f.classify(1_000_000, 1e-3)[0] == 'duplicate'
    assert f.classify(0, 1e-3) == ('restart', 1e-3)


@pytest.mark.parametrize('names, pos, vel, match', [
    (['azimuth', 'roll'], [0, 0], [0, 0], 'no joint'),
    (['azimuth', 'pitch', 'roll'], [0, 0], [0, 0, 0], 'lengths disagree'),
    (['azimuth', 'pitch', 'roll'], [0, math.nan, 0], [0, 0, 0], 'not finite'),
])
def test_bad_joint_states_are_named(names, pos, vel, match):
    assert match in check_joint_state(names, pos, vel, 'pitch')
    assert check_joint_state(['pitch'], [0.1], [0.2], 'pitch') is None


@pytest.mark.parametrize('name', ['case1', 'case2', 'case3'])
def test_case_gains_are_the_stated_multiple_of_the_damping(name):
    """k_v = f c on every axis: a change to config/gimbal.yaml's c must be carried here."""
    scenario = Scenario.load(name)
    f = parameters_for([scenario.path], '/stack')['damping_ratio']
    c = default_gimbal().damping
    for axis, ci in zip(('azimuth', 'pitch', 'roll'), c):
        k_v = parameters_for([defaults_file(), scenario.path], f'/irst/{axis}_controller')['k_v']
        assert k_v == pytest.approx(f * ci), (name, axis)


def test_every_scenario_loads():
    assert {'case1', 'case2', 'case3', 'scan'} <= set(available())
    for name in available():
        Scenario.load(name)
    with pytest.raises(Exception, match='unknown scenario .*choose one of'):
        Scenario.load('warp')


def test_a_disturbance_message_sets_the_axes_it_names():
    current = np.array([1.0, 2.0, 3.0])
    torques, reason = disturbance_torques(['roll', 'azimuth'], [0.5, -0.5], current, 100.0)
    assert reason is None and torques == [-0.5, 2.0, 0.5]
    assert current.tolist() == [1.0, 2.0, 3.0]   # not changed in place
    torques, reason = disturbance_torques([], [], current, 100.0)
    assert reason is None and torques == [1.0, 2.0, 3.0]


@pytest.mark.parametrize('names, efforts, match', [
    (['yaw'], [1.0], "unknown axis name.*'yaw'"),
    (['pitch', 'pitch'], [1.0, 2.0], 'named twice'),
    (['pitch', 'roll'], [1.0], '2 names but 1 efforts'),
    (['pitch'], [math.nan], 'pitch: non-finite'),
    (['roll'], [1e6], 'roll: torque .* exceeds'),
])
def test_a_bad_disturbance_message_is_refused_whole_with_the_reason(names, efforts, match):
    torques, reason = disturbance_torques(names, efforts, np.ones(3), 1000.0)
    assert re.search(match, reason) and torques == [0.0, 0.0, 0.0]


@pytest.mark.parametrize('t0_ns', [0, 1_797_000_000_123_456_789])  # lockstep, realtime
def test_the_lookahead_equals_evaluating_each_state_alone(t0_ns):
    from irst_ros.core.disturbance import Lookahead
    values = parameters_for([defaults_file(), Scenario.load('scan').path], '/irst/disturbance')
    axes = [AxisDisturbance.from_mapping(values, a) for a in ('azimuth', 'pitch', 'roll')]
    ahead = Lookahead(axes, 1_000_000, block=700)
    # On the grid across block ends, then a restart and an off-grid stamp.
    stamps = [t0_ns + k * 1_000_000 for k in range(2000)] + [t0_ns, t0_ns + 1234, t0_ns + 5]
    for stamp in stamps:
        want = [float(a(stamp * 1e-9)) for a in axes]
        assert ahead(stamp) == want, stamp
