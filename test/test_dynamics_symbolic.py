"""The model equals an independent symbolic derivation from the Lagrangian (paper eq 12).

The derivation here shares nothing with irst_ros.core: body angular velocities come
from rotation matrices (omega^ = R^T dR/dt), the kinetic energy from the inertia
tensors, and M, N, P from the Euler-Lagrange equations by sympy.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
import sympy as sp

from irst_ros.core.dynamics import (
    accelerations, mass_matrix, stiffness_terms, total_energy, velocity_terms)
from irst_ros.core.params import GimbalParams

NAMES = ['I3A', 'I1B', 'I2B', 'I3B', 'I1C', 'I2C', 'I3C', 'c1', 'c2', 'c3', 'k2', 'k3']


def _rot(axis: int, angle: sp.Symbol) -> sp.Matrix:
    c, s = sp.cos(angle), sp.sin(angle)
    if axis == 0:
        return sp.Matrix([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == 1:
        return sp.Matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


@functools.lru_cache(maxsize=None)
def derivation(model: str):
    q = sp.symbols('q1:4')
    w = sp.symbols('w1:4')
    P = dict(zip(NAMES, sp.symbols(' '.join(NAMES), positive=True)))

    def body_rate(R: sp.Matrix) -> sp.Matrix:
        dR = sum((R.diff(qi) * wi for qi, wi in zip(q, w)), sp.zeros(3, 3))
        Om = R.T * dR
        return sp.Matrix([Om[2, 1], Om[0, 2], Om[1, 0]])

    R_A = _rot(2, q[0])
    R_B = R_A * _rot(1, q[1])
    R_C = R_B * _rot(0, q[2])
    w_A, w_B, w_C = body_rate(R_A), body_rate(R_B), body_rate(R_C)
    if model == 'paper':
        # Eq 8: C's inertia taken about B's axes (C's rate expressed in B).
        w_C = _rot(0, q[2]) * w_C
    I_A = sp.diag(0, 0, P['I3A'])
    I_B = sp.diag(P['I1B'], P['I2B'], P['I3B'])
    I_C = sp.diag(P['I1C'], P['I2C'], P['I3C'])
    T = sum(((om.T * I * om)[0] for om, I in ((w_A, I_A), (w_B, I_B), (w_C, I_C))), 0) / 2
    V = (P['k2'] * q[1] ** 2 + P['k3'] * q[2] ** 2) / 2
    dT_dw = [sp.diff(T, wi) for wi in w]
    M = sp.Matrix(3, 3, lambda i, j: sp.diff(dT_dw[i], w[j]))
    # d/dt dT/dw at zero acceleration, minus dT/dq, plus damping and stiffness.
    rest = [sum(sp.diff(dT_dw[i], qj) * wj for qj, wj in zip(q, w)) - sp.diff(T, q[i])
            + P[f'c{i + 1}'] * w[i] + sp.diff(V, q[i]) for i in range(3)]
    args = (q, w, [P[n] for n in NAMES])
    return (sp.lambdify(args, M, 'numpy'), sp.lambdify(args, rest, 'numpy'),
            sp.lambdify(args, T + V, 'numpy'))


def random_gimbal(rng: np.random.Generator, symmetric_camera: bool) -> GimbalParams:
    def body() -> list[float]:
        while True:
            m = rng.uniform(0.05, 1.0, 3)
            if all(m[i] <= m.sum() - m[i] for i in range(3)):
                return list(m)
    b, c = body(), body()
    if symmetric_camera:
        c[2] = c[1]
    return GimbalParams(rng.uniform(0.5, 3.0), *b, *c, *rng.uniform(0.0, 1.0, 3),
                        *rng.uniform(0.0, 10.0, 2))


@pytest.mark.slow
@pytest.mark.parametrize('model', ['paper', 'exact'])
@pytest.mark.parametrize('seed', range(5))
def test_matches_symbolic_lagrangian(model, seed):
    rng = np.random.default_rng(seed)
    p = random_gimbal(rng, symmetric_camera=False)
    M_sym, rest_sym, E_sym = derivation(model)
    values = [getattr(p, n) for n in NAMES]
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, 3)
        w = rng.uniform(-8.0, 8.0, 3)
        x = np.concatenate([q, w])
        np.testing.assert_allclose(mass_matrix(p, q, model), M_sym(q, w, values),
                                   rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(velocity_terms(p, x, model) + stiffness_terms(p, q),
                                   np.array(rest_sym(q, w, values), dtype=float),
                                   rtol=1e-11, atol=1e-11)
        assert total_energy(p, x, model) == pytest.approx(E_sym(q, w, values), rel=1e-12)


def test_paper_model_is_exact_for_a_symmetric_camera():
    rng = np.random.default_rng(7)
    p = random_gimbal(rng, symmetric_camera=True)
    for _ in range(20):
        x = rng.uniform(-3, 3, 6)
        u = rng.uniform(-5, 5, 3)
        np.testing.assert_allclose(accelerations(p, x, u, 'paper'),
                                   accelerations(p, x, u, 'exact'), rtol=1e-12, atol=1e-12)


def test_asymmetric_camera_differs_between_models():
    p = random_gimbal(np.random.default_rng(3), symmetric_camera=False)
    x = np.array([0.0, 0.3, 0.7, 2.0, 0.5, 0.1])
    assert not np.allclose(accelerations(p, x, np.zeros(3), 'paper'),
                           accelerations(p, x, np.zeros(3), 'exact'))


def test_mass_matrix_has_the_derived_coupling_not_the_misprint(gimbal):
    # Erratum 1: -I1C sin q2 sits at M13 = M31; eq 14 misprints it at M32.
    M = mass_matrix(gimbal, [0.0, 0.4, 0.0])
    assert M[0, 2] == M[2, 0] == pytest.approx(-gimbal.I1C * np.sin(0.4))
    assert M[2, 1] == M[1, 2] == 0.0
    assert np.all(np.linalg.eigvalsh(M) > 0)


def test_accelerations_solve_the_equation_of_motion(gimbal):
    rng = np.random.default_rng(11)
    x = rng.uniform(-2, 2, (50, 6))
    u = rng.uniform(-10, 10, (50, 3))
    for model in ('paper', 'exact'):
        a = accelerations(gimbal.with_values(I2C=0.25), x, u, model)
        p = gimbal.with_values(I2C=0.25)
        lhs = np.einsum('nij,nj->ni', mass_matrix(p, x[:, :3], model), a) \
            + velocity_terms(p, x, model) + stiffness_terms(p, x[:, :3])
        np.testing.assert_allclose(lhs, u, rtol=1e-11, atol=1e-11)
