"""Measured frequency response against the prediction of the same loop (issue 15).

The estimator and the prediction first meet on the nonlinear plant driven by the
stack's own step semantics in-process (fast, exact lockstep order); the stack test
over real processes is in test_stack.py's frf case."""

from __future__ import annotations

import math

import numpy as np
import pytest

from irst_ros.analysis.frf import MIN_COHERENCE, measure, predicted, sweep_record
from irst_ros.analysis.loops import setup_from_scenario
from irst_ros.core.control import LawState, control_step
from irst_ros.core.disturbance import AxisDisturbance, Component
from irst_ros.core.fast import FastPlant
from irst_ros.core.frf import FrfError, agreement, h1_response
from irst_ros.core.inputs import applied_torque
from irst_ros.core.state import AXES
from irst_ros.errors import ParameterError
from irst_ros.scenario import Scenario

LIMIT = 20.0


def run_loop(setup, sweep: AxisDisturbance, axis: str, duration: float):
    """The stack's lockstep order: state k -> laws (torque from x_k) and d(t_k) ->
    applied over [t_k, t_k+1] -> state k+1 whose effort is that applied torque."""
    plant = FastPlant(setup.gimbal, setup.model)
    dt, n = setup.period, int(round(duration / setup.period))
    x = [0.0, setup.op.theta, setup.op.phi, setup.op.omega, 0.0, 0.0]
    laws = [LawState() for _ in AXES]
    i = AXES.index(axis)
    t = np.arange(n + 1) * dt
    d_all = sweep(t)
    xs, efforts, d3 = [x], [[0.0, 0.0, 0.0]], []
    for k in range(n):
        cmd = []
        for j in range(3):
            torque, laws[j], _ = control_step(setup.laws[j], laws[j], x[j], x[3 + j], dt,
                                              setup.gimbal.damping[j], LIMIT)
            cmd.append(torque)
        d = [0.0, 0.0, 0.0]
        d[i] = float(d_all[k])
        u, _ = applied_torque(cmd, d, LIMIT)
        x = plant.step(x, u, dt, 4)
        xs.append(x)
        efforts.append(u)
        d3.append(d)
    states = {'t': t, 'x': np.array(xs), 'effort': np.array(efforts)}
    return states, t[:-1], np.array(d3)


def chirp(amplitude: float, f0=0.3, f1=40.0, start=3.0, duration=30.0) -> AxisDisturbance:
    return AxisDisturbance(1.0, (Component('log_chirp', {
        'amplitude': amplitude, 'frequency_hz': f0, 'frequency_end_hz': f1, 'start': start,
        'duration': duration}),))


@pytest.fixture(scope='module')
def setup():
    return setup_from_scenario(Scenario.load('frf'))


@pytest.mark.slow
@pytest.mark.parametrize('axis', ['pitch', 'roll'])
def test_a_small_sweep_measures_the_predicted_loop(setup, axis):
    states, td, d3 = run_loop(setup, chirp(0.05), axis, 36.0)
    rec = sweep_record(states, td, d3, setup)
    assert rec.axis == axis
    m = measure(rec, setup, LIMIT, band_hz=(0.3, 40.0))
    pred = predicted(setup, axis, rec.op, m.frequency_hz)
    db, deg, n_ok = agreement(m.ps, pred['ps'], m.coherence)
    assert n_ok > 0.8 * m.frequency_hz.size
    assert m.frequency_hz[0] < 0.4 and m.frequency_hz[-1] > 39.0
    assert db < 1.0 and deg < 5.0, (db, deg)
    # The return ratio measured from the same injection, where margins are read (near
    # crossover; far from it u = S d is too small a signal for a ratio of estimates).
    # A ratio of two estimates carries both their leakage: 1 dB and 8 deg here.
    near = (np.abs(pred['loop']) > 0.5) & (np.abs(pred['loop']) < 2.0)
    db, deg, n_near = agreement(m.loop[near], pred['loop'][near], m.coherence[near])
    assert n_near >= 5 and db < 1.0 and deg < 8.0, (db, deg)
    assert m.saturation_share == 0.0
    # At 1 Hz of scan the coupling is in what was measured: the SISO prediction of this
    # loop is further from the measurement than the coupled one.
    siso = predicted(setup, axis, rec.op, m.frequency_hz, coupled=False)
    ok = m.coherence > MIN_COHERENCE
    err = [np.abs(np.log(m.ps[ok] / p[ok])).max() for p in (pred['ps'], siso['ps'])]
    assert err[0] < err[1]


def test_a_saturating_sweep_departs_and_says_how_often(setup):
    states, td, d3 = run_loop(setup, chirp(60.0, f1=10.0, duration=8.0), 'pitch', 10.5)
    rec = sweep_record(states, td, d3, setup)
    m = measure(rec, setup, LIMIT)
    pred = predicted(setup, 'pitch', rec.op, m.frequency_hz)
    db, deg, _ = agreement(m.loop, pred['loop'], m.coherence, min_coherence=0.0)
    assert m.saturation_share > 0.05
    assert db > 1.0 or deg > 5.0


def test_bad_sweeps_are_refused_with_the_fix(setup):
    t = np.arange(4000) * 1e-3
    d = np.sin(2 * np.pi * 5 * t)
    with pytest.raises(FrfError, match='above the Nyquist frequency 500 Hz'):
        h1_response(t, d, d, d, d, torque_limit=LIMIT, band_hz=(1.0, 600.0))
    with pytest.raises(FrfError, match='no spectral line'):
        h1_response(t, d, d, d, d, torque_limit=LIMIT, band_hz=(3.01, 3.02))
    with pytest.raises(FrfError, match='zero throughout'):
        h1_response(t, 0 * d, d, d, d, torque_limit=LIMIT, band_hz=(1.0, 10.0))
    with pytest.raises(FrfError, match='evenly spaced'):
        h1_response(np.r_[t[:100], t[200:]], d[:3900], d[:3900], d[:3900], d[:3900],
                    torque_limit=LIMIT, band_hz=(1.0, 10.0))
    sweep = AxisDisturbance(1.0, (Component('log_chirp', {
        'amplitude': 1.0, 'frequency_hz': 1.0, 'frequency_end_hz': 600.0, 'start': 0.0,
        'duration': 10.0}),))
    with pytest.raises(ParameterError, match='pitch.log_chirp.frequency_end_hz = 600 Hz is '
                                             'at or above the Nyquist frequency 500 Hz'):
        sweep.check_rate(1000.0, 'pitch')
    values = {'pitch.scale': 1.0, **{f'pitch.{k}.enabled': False for k in (
        'constant', 'step', 'sine', 'chirp', 'noise', 'pulse', 'log_chirp')},
        'pitch.stepped.enabled': True, 'pitch.stepped.amplitude': 1.0,
        'pitch.stepped.frequency_hz': 10.0, 'pitch.stepped.frequency_end_hz': 1.0,
        'pitch.stepped.points': 5, 'pitch.stepped.dwell': 1.0, 'pitch.stepped.start': 0.0}
    with pytest.raises(ParameterError, match='below frequency_hz'):
        AxisDisturbance.from_mapping(values, 'pitch')


def test_a_stepped_sine_measures_the_same_response(setup):
    from irst_ros.core.frf import stepped_response
    fields = {'amplitude': 0.05, 'frequency_hz': 1.0, 'frequency_end_hz': 30.0, 'points': 8,
              'dwell': 2.0, 'start': 1.0}
    sweep = AxisDisturbance(1.0, (Component('stepped', fields),))
    states, td, d3 = run_loop(setup, sweep, 'pitch', 17.5)
    rec = sweep_record(states, td, d3, setup, window=(0.0, 17.0))
    m = stepped_response(rec.t, rec.d, rec.regulated, rec.law_torque, rec.applied,
                         torque_limit=LIMIT, stepped=fields)
    assert m.frequency_hz.size == 8
    pred = predicted(setup, 'pitch', rec.op, m.frequency_hz)
    db, deg, n_ok = agreement(m.ps, pred['ps'], m.coherence)
    assert n_ok >= 6 and db < 1.0 and deg < 5.0, (db, deg, m.coherence)


def test_a_log_chirp_spends_equal_time_per_octave():
    sweep = chirp(1.0, f0=1.0, f1=16.0, start=0.0, duration=8.0)
    t = np.arange(0, 8.0, 1e-5)
    y = sweep(t)
    sign = np.signbit(y)
    crossings = t[1:][sign[1:] != sign[:-1]]
    # Zero crossings per second are 2 f(t), and f doubles every 2 s: a 2 s window from
    # t0 holds 2 f(t0) * 2 / ln 2 of them (to the one a window edge can split).
    for t0, f in ((0.0, 1.0), (2.0, 2.0), (4.0, 4.0), (6.0, 8.0)):
        count = ((crossings >= t0) & (crossings < t0 + 2.0)).sum()
        assert abs(count - 4 * f / math.log(2)) <= 1.0, (t0, count)
