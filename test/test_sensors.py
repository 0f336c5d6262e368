"""Gyro and encoder models (issue 16) against independent computations: the noise's
PSD by scipy's Welch estimate, the bias walk by its Allan deviation, the lag's step
response and -3 dB point, the delay, the encoder's counts, and repeatability."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import welch

from irst_ros.core.params import ParameterError
from irst_ros.core.sensors import SensorModel, Sensors


def readings(sensors: Sensors, period: float, states) -> tuple[np.ndarray, np.ndarray]:
    model = SensorModel(sensors, period)
    out = [model.read(x) for x in states]
    return np.array([a for a, _ in out]), np.array([g for _, g in out])


def at_rest(n: int, rate=(0.0, 0.0, 0.0)):
    return [[0.0, 0.0, 0.0, *rate]] * n


def test_white_noise_has_the_density_asked_for():
    """One-sided PSD of the gyro error = noise_density^2, flat (Welch, 64 segments)."""
    density = (1e-3, 2e-4, 5e-5)
    _, gyro = readings(Sensors(enabled=True, noise_density=density, seed=3), 1e-3,
                       at_rest(2 ** 16))
    for i, d in enumerate(density):
        f, psd = welch(gyro[:, i], fs=1000.0, nperseg=1024)
        assert np.mean(psd[1:]) == pytest.approx(d ** 2, rel=0.05)
        # Flat: the low and the high halves of the band agree.
        half = psd.size // 2
        assert np.mean(psd[1:half]) == pytest.approx(np.mean(psd[half:]), rel=0.1)


def allan_deviation(y: np.ndarray, period: float, m: int) -> float:
    """Overlapping Allan deviation of rate samples ``y`` at tau = m * period."""
    theta = np.concatenate([[0.0], np.cumsum(y) * period])
    d = theta[2 * m:] - 2.0 * theta[m:-m] + theta[:-2 * m]
    return math.sqrt(np.mean(d ** 2) / (2.0 * (m * period) ** 2))


@pytest.mark.slow
def test_the_bias_walks_with_its_allan_slope():
    """Rate random walk K: Allan deviation K sqrt(tau / 3) at long tau (IEEE 952),
    averaged over eight seeds; white noise off so the slope is the walk's alone."""
    walk, period = 1e-4, 0.01
    ratios = []
    for seed in range(8):
        _, gyro = readings(Sensors(enabled=True, bias_walk=(walk, 0.0, 0.0), seed=seed),
                           period, at_rest(40_000))
        for tau in (20.0, 40.0):
            ratios.append(allan_deviation(gyro[:, 0], period, int(tau / period))
                          / (walk * math.sqrt(tau / 3.0)))
        assert np.all(gyro[:, 1:] == 0.0)
    assert np.mean(ratios) == pytest.approx(1.0, abs=0.15)


def test_the_lag_has_its_step_response_and_its_bandwidth():
    period, f_c = 1e-3, 20.0
    sensors = Sensors(enabled=True, bandwidth_hz=(f_c, 0.0, 0.0))
    states = at_rest(1) + at_rest(200, rate=(1.0, 1.0, 0.0))
    _, gyro = readings(sensors, period, states)
    a = math.exp(-2.0 * math.pi * f_c * period)
    k = np.arange(1, 201)
    np.testing.assert_allclose(gyro[1:, 0], 1.0 - a ** k, rtol=0, atol=1e-15)
    assert np.all(gyro[1:, 1] == 1.0)                       # no lag on pitch
    # A sine at f_c comes out at 1/sqrt(2), within the discretization's 1 %.
    t = np.arange(20_000) * period
    _, gyro = readings(sensors, period, [[0, 0, 0, math.sin(2 * math.pi * f_c * tk), 0, 0]
                                         for tk in t])
    late = gyro[10_000:, 0]
    assert np.sqrt(2.0) * np.std(late) == pytest.approx(1 / math.sqrt(2.0), rel=0.01)


def test_the_gyro_is_late_by_whole_periods_and_the_encoder_counts():
    delay = 3
    sensors = Sensors(enabled=True, delay_periods=delay, counts_per_rev=(4096, 0, 65536))
    rates = [0.0] * 10
    rates[2] = 1.0
    angles = [0.001, -0.0037, 2.5]
    angle, gyro = readings(sensors, 1e-3, [[*angles, r, 0.0, 0.0] for r in rates])
    assert gyro[:, 0].tolist() == [0.0] * (2 + delay) + [1.0] + [0.0] * (7 - delay)
    step = 2 * math.pi / 4096
    assert angle[0, 0] == math.floor(0.001 / step) * step and 0 <= 0.001 - angle[0, 0] < step
    assert angle[0, 1] == -0.0037                            # 0 counts: the exact angle
    assert 0.0 <= 2.5 - angle[0, 2] < 2 * math.pi / 65536


def test_a_seed_repeats_and_a_reset_starts_again():
    sensors = Sensors(enabled=True, noise_density=(1e-3,) * 3, bias_walk=(1e-3,) * 3, seed=5)
    model = SensorModel(sensors, 1e-3)
    first = [model.read([0.0] * 6)[1] for _ in range(100)]
    model.reset()
    again = [model.read([0.0] * 6)[1] for _ in range(100)]
    assert first == again
    other = SensorModel(Sensors(enabled=True, noise_density=(1e-3,) * 3, seed=6), 1e-3)
    assert [other.read([0.0] * 6)[1] for _ in range(100)] != first
    # Each axis its own stream: no two axes alike.
    assert len({g[0] for g in first} & {g[1] for g in first}) == 0


@pytest.mark.parametrize('kwargs, words', [
    (dict(noise_density=(-1e-3, 0, 0)), 'sensors.noise_density of azimuth must be >= 0'),
    (dict(counts_per_rev=(0, 1000.5, 0)), 'sensors.counts_per_rev of pitch must be a whole'),
    (dict(delay_periods=1.5), 'sensors.delay_periods must be a whole number'),
    (dict(bias=(0.0, math.nan, 0.0)), 'sensors.bias must be three finite numbers'),
])
def test_bad_sensors_are_refused_with_their_names(kwargs, words):
    with pytest.raises(ParameterError, match=words.replace('.', r'\.')):
        Sensors(enabled=True, **kwargs)


def test_a_bandwidth_above_the_control_rates_nyquist_is_refused():
    from irst_ros.config import defaults_file, parameters_for
    from irst_ros.core.plant_config import PlantConfig
    values = {**parameters_for([defaults_file()], '/irst/plant'), 'sensors.enabled': True,
              'sensors.bandwidth_hz': [0.0, 600.0, 0.0]}
    with pytest.raises(ParameterError, match='bandwidth_hz of pitch .600 Hz. is at or above '
                                             'the Nyquist frequency'):
        PlantConfig.from_values(values)


def test_the_monitor_and_the_loop_analysis_take_the_gyros_lag_and_delay():
    """The plan hands the plant's gyro bandwidth and delay (and motor bandwidth) to the
    monitor, and the loop analysis of the scenario uses the same: one statement, the
    plant's parameters."""
    from irst_ros.analysis.loops import margins_of, setup_from_scenario
    from irst_ros.core.loops import LoopHardware
    from irst_ros.scenario import Scenario, plan
    scenario = Scenario.load('sensors')
    monitor = next(n for n in plan(scenario).nodes if n.label == 'stability_monitor')
    assert monitor.overrides['hardware.gyro_bandwidth_hz'] == [100.0, 100.0, 100.0]
    assert monitor.overrides['hardware.gyro_delay_periods'] == 1
    setup = setup_from_scenario(scenario)
    assert setup.hardware == LoopHardware(gyro_bandwidth_hz=(100.0,) * 3, gyro_delay_periods=1)
    ideal = margins_of(setup_from_scenario(scenario, overrides={
        'plant': {'sensors.enabled': False}}))
    assert margins_of(setup).sampled['pitch'].phase_margin_deg < \
        ideal.sampled['pitch'].phase_margin_deg
    motor = next(n for n in plan(scenario, overrides={'plant': {
        'motor.bandwidth_hz': [0.0, 300.0, 0.0]}}).nodes if n.label == 'stability_monitor')
    assert motor.overrides['hardware.motor_bandwidth_hz'] == [0.0, 300.0, 0.0]


@pytest.mark.slow
def test_the_predicted_gyro_noise_jitter_is_what_the_loop_shows():
    """The linear loop's prediction of the LOS jitter white gyro noise causes (discrete
    Lyapunov) against the nonlinear core loop with that noise alone, 40 s at 1 kHz, on
    the sensors scenario's loops, lag and delay."""
    from irst_ros.analysis.loops import setup_from_scenario
    from irst_ros.config import defaults_file, parameters_for
    from irst_ros.core.control import LawState, control_step
    from irst_ros.core.fast import FastPlant
    from irst_ros.core.loops import noise_jitter
    from irst_ros.core.plant_config import PlantConfig
    from irst_ros.scenario import Scenario
    scenario = Scenario.load('sensors')
    setup = setup_from_scenario(scenario)
    cfg = PlantConfig.from_values(parameters_for([defaults_file(), scenario.path],
                                                 '/irst/plant'))
    noise = (1.7e-4, 1.7e-4, 1.7e-4)
    sensors = Sensors(enabled=True, noise_density=noise, bandwidth_hz=(100.0,) * 3,
                      delay_periods=1, seed=3)
    predicted = noise_jitter(setup.gimbal, setup.op, setup.laws, period=cfg.dt,
                             noise_density=noise, hardware=setup.hardware)
    plant, model = FastPlant(setup.gimbal), SensorModel(sensors, cfg.dt)
    x, laws, angles = list(cfg.initial_state), [LawState() for _ in range(3)], []
    for k in range(40_000):
        q, rate = model.read(x)
        u = []
        for j in range(3):
            torque, laws[j], _ = control_step(setup.laws[j], laws[j], q[j], rate[j], cfg.dt,
                                              setup.gimbal.damping[j], cfg.torque_limit)
            u.append(torque)
        x = plant.step(x, u, cfg.dt, cfg.substeps)
        if k >= 5000:
            angles.append(x[1:3])
    measured = np.sqrt(np.mean(np.array(angles) ** 2, axis=0))
    np.testing.assert_allclose(measured, predicted, rtol=0.15)
    assert predicted[0] > 1e-5
