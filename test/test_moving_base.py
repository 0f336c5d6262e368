"""A moving base (issue 16): the equation of motion with the vehicle's rotation in it,
against an independent symbolic derivation, conservation of angular momentum, the
generated code's text, and the fixed base bit for bit."""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest
import sympy as sp

from irst_ros.core import _base_terms
from irst_ros.core.base import (
    BaseMotion, camera_rate, los_attitude, los_rates)
from irst_ros.core.servo import ServoPlant
from test_dynamics_symbolic import NAMES, _rot   # the same rotations, one place
from irst_ros.core.dynamics import stiffness_terms, velocity_terms
from irst_ros.core.fast import FastPlant
from irst_ros.core.params import ParameterError

@functools.lru_cache(maxsize=None)
def derivation(model: str):
    """Everything but M q'' of Lagrange's equations, with the base's attitude as three
    Euler angles e (yaw-pitch-roll, prescribed functions of time) in every rotation, and
    body rates from R^T dR/dt; plus the base's body rate and its derivative, and the
    body rates of A, B and C (in their own axes), all as functions of the angles."""
    q, w = sp.symbols('q1:4'), sp.symbols('w1:4')
    e, de, dde = sp.symbols('e1:4'), sp.symbols('de1:4'), sp.symbols('dde1:4')
    P = dict(zip(NAMES, sp.symbols(' '.join(NAMES), positive=True)))
    coords, rates = (*e, *q), (*de, *w)

    def body_rate(R: sp.Matrix) -> sp.Matrix:
        dR = sum((R.diff(c) * r for c, r in zip(coords, rates)), sp.zeros(3, 3))
        Om = R.T * dR
        return sp.Matrix([Om[2, 1], Om[0, 2], Om[1, 0]])

    R_0 = _rot(2, e[0]) * _rot(1, e[1]) * _rot(0, e[2])
    R_A = R_0 * _rot(2, q[0])
    R_B = R_A * _rot(1, q[1])
    R_C = R_B * _rot(0, q[2])
    w_0, w_A, w_B, w_C = (body_rate(R) for R in (R_0, R_A, R_B, R_C))
    if model == 'paper':
        w_C = _rot(0, q[2]) * w_C
    I_A = sp.diag(0, 0, P['I3A'])
    I_B = sp.diag(P['I1B'], P['I2B'], P['I3B'])
    I_C = sp.diag(P['I1C'], P['I2C'], P['I3C'])
    T = sum(((om.T * I * om)[0] for om, I in ((w_A, I_A), (w_B, I_B), (w_C, I_C))), 0) / 2
    V = (P['k2'] * q[1] ** 2 + P['k3'] * q[2] ** 2) / 2
    dT_dw = [sp.diff(T, wi) for wi in w]
    # d/dt dT/dw at zero joint acceleration: through the angles, their rates, and the
    # base's accelerations; minus dT/dq; plus damping and stiffness.
    rest = [sum(sp.diff(dT_dw[i], c) * r for c, r in zip(coords, rates))
            + sum(sp.diff(dT_dw[i], d) * a for d, a in zip(de, dde))
            - sp.diff(T, q[i]) + P[f'c{i + 1}'] * w[i] + sp.diff(V, q[i]) for i in range(3)]
    dw_0 = [sum(sp.diff(w_0[k], c) * r for c, r in zip(e, de))
            + sum(sp.diff(w_0[k], d) * a for d, a in zip(de, dde)) for k in range(3)]
    args = (q, w, e, de, dde, [P[n] for n in NAMES])
    camera = _rot(0, q[2]) * w_C if model == 'paper' else w_C   # C's rate in C's axes
    # cse: the expressions share most of their terms, and printing them whole is slow.
    return tuple(sp.lambdify(args, expr, 'numpy', cse=True)
                 for expr in (rest, [*w_0, *dw_0], list(camera)))


def random_state(rng):
    return (rng.uniform(-3, 3, 3), rng.uniform(-2, 2, 3), rng.uniform(-0.5, 0.5, 3),
            rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3))


@pytest.mark.slow
@pytest.mark.parametrize('model', ['paper', 'exact'])
def test_base_terms_match_an_independent_lagrangian(gimbal, model):
    """E(q, q', omega_b, omega_b') + N + P equals the Euler-Lagrange terms of a
    derivation in which the base's attitude is three Euler angles, at random states
    (the base's body rate and its derivative taken from that derivation)."""
    p = dataclasses.replace(gimbal, I2C=0.35) if model == 'exact' else gimbal
    rest, base_rate, _ = derivation(model)
    terms = getattr(_base_terms, f'base_terms_{model}')
    rng = np.random.default_rng(7)
    params = [getattr(p, n) for n in NAMES]
    for _ in range(25):
        q, w, e, de, dde = random_state(rng)
        expected = np.array(rest(q, w, e, de, dde, params), dtype=float)
        wb_ab = np.array(base_rate(q, w, e, de, dde, params), dtype=float)
        E = np.array(terms(p, *q, *w, *wb_ab))
        x = np.array([*q, *w])
        ours = velocity_terms(p, x, model) + stiffness_terms(p, q) + E
        np.testing.assert_allclose(ours, expected, rtol=1e-10, atol=1e-10)


def test_the_camera_rate_and_the_base_rate_are_those_of_the_rotations():
    """camera_rate against C's body rate from R^T dR/dt, and BaseMotion's omega_b and
    its derivative against the base's, with the Euler angles (yaw, pitch, roll) and
    their derivatives that BaseMotion prescribes."""
    _, base_rate, camera = derivation('exact')
    base = BaseMotion(amplitude=(0.3, 0.2, 0.4), frequency_hz=(0.3, 0.5, 0.2),
                      phase=(0.1, 0.7, 1.3), sea_rms=(0.05, 0.03, 0.02), sea_seed=2)
    rng = np.random.default_rng(8)
    params = [1.0] * len(NAMES)
    for t in rng.uniform(0.0, 50.0, 20):
        q, w = rng.uniform(-3, 3, 3), rng.uniform(-2, 2, 3)
        angle, rate, accel = (v[0] for v in base._series([t]))       # roll, pitch, yaw
        e, de, dde = angle[::-1], rate[::-1], accel[::-1]             # yaw, pitch, roll
        expected = np.array(base_rate(q, w, e, de, dde, params), dtype=float)
        np.testing.assert_allclose(base.rates(t), expected, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(camera_rate(q, w, expected[:3]),
                                   np.array(camera(q, w, e, de, dde, params), dtype=float),
                                   rtol=1e-12, atol=1e-12)


def test_the_line_of_sight_is_q_on_a_fixed_base_and_its_rates_its_derivative():
    rng = np.random.default_rng(9)
    for _ in range(10):
        q, w = rng.uniform(-1.2, 1.2, 3), rng.uniform(-2, 2, 3)
        attitude = los_attitude((0.0, 0.0, 0.0), q)
        np.testing.assert_allclose(attitude, q, atol=1e-12)
        np.testing.assert_allclose(los_rates(attitude, camera_rate(q, w, (0, 0, 0))), w,
                                   atol=1e-12)
    # On a moving base: the rates are the attitude's time derivative along a trajectory.
    base = BaseMotion(amplitude=(0.2, 0.1, 0.3), frequency_hz=(0.5, 0.4, 0.3))
    q0, w = np.array([0.3, -0.2, 0.1]), np.array([0.5, 0.2, -0.4])
    h, t = 1e-6, 1.7

    def attitude_at(tk):
        return np.array(los_attitude(base.angles([tk])[0], q0 + w * (tk - t)))
    numeric = (attitude_at(t + h) - attitude_at(t - h)) / (2 * h)
    analytic = los_rates(attitude_at(t), camera_rate(q0, w, base.rates(t)[:3]))
    np.testing.assert_allclose(analytic, numeric, rtol=1e-6, atol=1e-8)


def test_the_generated_terms_are_what_the_derivation_writes():
    """irst_ros/core/_base_terms.py is generated; regenerating gives the same text."""
    import importlib.util
    from pathlib import Path
    tool = Path(__file__).resolve().parents[1] / 'tools' / 'derive_base_terms.py'
    spec = importlib.util.spec_from_file_location('derive_base_terms', tool)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.source() == Path(_base_terms.__file__).read_text(), \
        'stale: run python tools/derive_base_terms.py'


def test_a_frictionless_azimuth_keeps_its_inertial_rate_while_the_base_yaws(gimbal):
    """Pitch and roll at 0, no damping on azimuth, no torque: nothing acts about the
    vertical, so A + B + C keep their inertial rate about it (the line of sight's
    heading rate) whatever the base's yaw does (angular momentum): the perfect
    isolation of a frictionless bearing."""
    p = dataclasses.replace(gimbal, c1=0.0)
    base = BaseMotion(amplitude=(0.0, 0.0, 0.2), frequency_hz=(0.1, 0.1, 0.5))   # yaw only
    plant = ServoPlant(p, base=base)
    x = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0]
    rates = []
    for k in range(3000):
        x = plant.step(x, [0.0, 0.0, 0.0], 1e-3, 4, t0=k * 1e-3)
        rates.append(plant.los_rate[0])
    assert np.ptp(rates) < 1e-9
    assert rates[0] == pytest.approx(1.0 + base.rates(0.0)[2], abs=1e-9)   # q1'(0) + yaw rate
    plant.reset(x, 3.0)
    assert plant.los_rate[0] == pytest.approx(rates[-1], abs=1e-9)
    assert np.ptp([x[1], x[2]]) == 0.0   # pitch and roll untouched


def test_a_still_base_is_the_ideal_plant_bit_for_bit(gimbal):
    still, ideal = ServoPlant(gimbal, base=BaseMotion()), FastPlant(gimbal)
    x = y = [0.1, 0.4, -0.2, 3.0, 0.5, -0.3]
    for k in range(500):
        x = still.step(x, [0.3, -0.2, 0.1], 1e-3, 4, t0=k * 1e-3)
        y = ideal.step(y, [0.3, -0.2, 0.1], 1e-3, 4)
    assert x == y


def test_the_sea_has_the_rms_asked_for_and_the_series_its_derivatives():
    base = BaseMotion(sea_rms=(0.05, 0.02, 0.0), sea_peak_hz=(0.1, 0.15, 0.1), sea_seed=4)
    t = np.arange(0.0, 2000.0, 0.05)
    angles = base.angles(t)
    assert np.sqrt(np.mean(angles[:, 0] ** 2)) == pytest.approx(0.05, rel=0.05)
    assert np.sqrt(np.mean(angles[:, 1] ** 2)) == pytest.approx(0.02, rel=0.05)
    assert np.all(angles[:, 2] == 0.0)
    h = 1e-5
    for tk in (3.0, 17.5):
        (_, rate, accel), (before, rate_before, _), (after, rate_after, _) = (
            base._series([v]) for v in (tk, tk - h, tk + h))
        np.testing.assert_allclose(rate, (after - before) / (2 * h), rtol=1e-6, atol=1e-10)
        np.testing.assert_allclose(accel, (rate_after - rate_before) / (2 * h), rtol=1e-6,
                                   atol=1e-10)


@pytest.mark.parametrize('kwargs, words', [
    (dict(amplitude=(-0.1, 0, 0)), 'base.amplitude of roll must be >= 0'),
    (dict(frequency_hz=(0.1, 0.0, 0.1)), 'base.frequency_hz of pitch must be > 0'),
    (dict(sea_seed=-1), 'base.sea_seed must be a whole number'),
])
def test_bad_base_motion_is_refused_with_its_name(kwargs, words):
    with pytest.raises(ParameterError, match=words.replace('.', r'\.')):
        BaseMotion(**kwargs)


def test_base_motion_too_fast_for_the_control_rate_is_refused():
    with pytest.raises(ParameterError, match='base motion of yaw reaches 60 Hz'):
        BaseMotion(amplitude=(0, 0, 0.01), frequency_hz=(0.1, 0.1, 60.0)).check_rate(1000.0)
    assert math.isfinite(BaseMotion(amplitude=(0.1, 0, 0)).rates(1.0)[0])
