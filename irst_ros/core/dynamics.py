"""Equation of motion of the gimbal, ``M(q) q'' + N(q, q') + P(q) = F`` (paper eq 13).

Two variants, chosen by ``model``:

``'paper'``
    The paper's kinetic energy (eq 10): body C's moments about its 2- and 3-axes
    are taken about B's axes, as if they did not turn with q3. Exact when
    I2C = I3C (a camera symmetric about its optical axis).
``'exact'``
    Body C's 2- and 3-axes turn with q3 (DESIGN erratum 2). The mass matrix gains
    q3-dependent terms and an azimuth-pitch coupling M12 = (I2C - I3C) cos q2 sin q3 cos q3.

The mass matrix is the derived one (M13 = M31 = -I1C sin q2, DESIGN erratum 1), not
the misprinted eq 14. The velocity terms are the Christoffel form
``N = M'(q) q' - 1/2 d(q'^T M q')/dq + c * q'``, which for the paper model reduces to
eq 15 term by term.

Every function broadcasts: ``x`` has shape ``(..., 6)`` (see :mod:`irst_ros.core.state`)
and ``u`` shape ``(..., 3)``; the parameters may be a :class:`GimbalParams` or any
object with the same attributes holding floats or arrays that broadcast with ``x[..., 0]``.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from irst_ros.core.params import check_model

Array = NDArray[np.float64]


class _Inertial(NamedTuple):
    """Entries of M (M23 = 0 always) and their partial derivatives by q2 and q3."""

    m11: Any
    m12: Any
    m13: Any
    m22: Any
    m33: Any
    m11_2: Any
    m11_3: Any
    m12_2: Any
    m12_3: Any
    m13_2: Any
    m22_3: Any


def _inertial(q2: Any, q3: Any, p: Any, model: str) -> _Inertial:
    s, c = np.sin(q2), np.cos(q2)
    if model == 'exact':
        s3, c3 = np.sin(q3), np.cos(q3)
        e = p.I2C - p.I3C
        # Moments of C about B's 3- and 2-axes as C turns by q3 about b1.
        c_about_b3 = p.I2C * s3 * s3 + p.I3C * c3 * c3
        c_about_b2 = p.I2C * c3 * c3 + p.I3C * s3 * s3
        m12 = e * c * s3 * c3
        sin2q3 = 2.0 * s3 * c3
        m11_3 = c * c * e * sin2q3
        m12_2 = -e * s * s3 * c3
        m12_3 = e * c * (c3 * c3 - s3 * s3)
        m22_3 = -e * sin2q3
    elif model == 'paper':
        c_about_b3, c_about_b2 = p.I3C, p.I2C
        m12 = m11_3 = m12_2 = m12_3 = m22_3 = 0.0 * q2
    else:
        check_model(model)
    m11 = p.I3A + (p.I1B + p.I1C) * s * s + (p.I3B + c_about_b3) * c * c
    m11_2 = (p.I1B + p.I1C - p.I3B - c_about_b3) * 2.0 * s * c
    return _Inertial(
        m11=m11, m12=m12, m13=-p.I1C * s, m22=p.I2B + c_about_b2, m33=p.I1C + 0.0 * q2,
        m11_2=m11_2, m11_3=m11_3, m12_2=m12_2, m12_3=m12_3, m13_2=-p.I1C * c, m22_3=m22_3)


def mass_matrix(q: ArrayLike, p: Any, model: str = 'paper') -> Array:
    """Return the symmetric positive definite mass matrix M(q).

    Parameters
    ----------
    q : array_like, shape (..., 3)
        Angles [q1, q2, q3] (rad). M does not depend on q1.
    p : GimbalParams
        Inertias (kg m^2).
    model : {'paper', 'exact'}

    Returns
    -------
    ndarray, shape (..., 3, 3)
        M (kg m^2).
    """
    q = np.asarray(q, dtype=float)
    k = _inertial(q[..., 1], q[..., 2], p, model)
    zero = np.zeros_like(k.m11)
    rows = [[k.m11, k.m12 + zero, k.m13], [k.m12 + zero, k.m22 + zero, zero],
            [k.m13, zero, k.m33 + zero]]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def _coriolis(k: _Inertial, qd1: Any, qd2: Any, qd3: Any) -> tuple[Any, Any, Any]:
    # h = M'(q) q' - 1/2 d(q'^T M q')/dq, with M' = dM/dq2 q2' + dM/dq3 q3'.
    dm11 = k.m11_2 * qd2 + k.m11_3 * qd3
    dm12 = k.m12_2 * qd2 + k.m12_3 * qd3
    dm13 = k.m13_2 * qd2
    dm22 = k.m22_3 * qd3
    h1 = dm11 * qd1 + dm12 * qd2 + dm13 * qd3
    h2 = (dm12 * qd1 + dm22 * qd2
          - 0.5 * k.m11_2 * qd1 * qd1 - k.m12_2 * qd1 * qd2 - k.m13_2 * qd1 * qd3)
    h3 = (dm13 * qd1
          - 0.5 * k.m11_3 * qd1 * qd1 - k.m12_3 * qd1 * qd2 - 0.5 * k.m22_3 * qd2 * qd2)
    return h1, h2, h3


def velocity_terms(x: ArrayLike, p: Any, model: str = 'paper') -> Array:
    """Return N(q, q'): Coriolis and centrifugal torques plus viscous damping.

    Parameters
    ----------
    x : array_like, shape (..., 6)
        State [q, q'] (rad, rad/s).
    p : GimbalParams
    model : {'paper', 'exact'}

    Returns
    -------
    ndarray, shape (..., 3)
        N (N m), paper eq 15 for ``model='paper'``.
    """
    x = np.asarray(x, dtype=float)
    qd1, qd2, qd3 = x[..., 3], x[..., 4], x[..., 5]
    h1, h2, h3 = _coriolis(_inertial(x[..., 1], x[..., 2], p, model), qd1, qd2, qd3)
    return np.stack([h1 + p.c1 * qd1, h2 + p.c2 * qd2, h3 + p.c3 * qd3], axis=-1)


def stiffness_terms(q: ArrayLike, p: Any) -> Array:
    """Return P(q) = [0, k2 q2, k3 q3] (N m), paper eq 16. ``q`` has shape (..., 3)."""
    q = np.asarray(q, dtype=float)
    return np.stack([0.0 * q[..., 0], p.k2 * q[..., 1], p.k3 * q[..., 2]], axis=-1)


def _solve(k: _Inertial, b1: Any, b2: Any, b3: Any) -> tuple[Any, Any, Any]:
    # Closed-form solve of the symmetric M with M23 = 0; broadcasts over a batch.
    det = k.m11 * k.m22 * k.m33 - k.m12 * k.m12 * k.m33 - k.m13 * k.m13 * k.m22
    a1 = (k.m22 * k.m33 * b1 - k.m12 * k.m33 * b2 - k.m13 * k.m22 * b3) / det
    a2 = (-k.m12 * k.m33 * b1 + (k.m11 * k.m33 - k.m13 * k.m13) * b2
          + k.m12 * k.m13 * b3) / det
    a3 = (-k.m13 * k.m22 * b1 + k.m12 * k.m13 * b2
          + (k.m11 * k.m22 - k.m12 * k.m12) * b3) / det
    return a1, a2, a3


def accelerations(x: ArrayLike, u: ArrayLike, p: Any, model: str = 'paper') -> Array:
    """Return q'' = M(q)^-1 (F - N(q, q') - P(q)).

    Parameters
    ----------
    x : array_like, shape (..., 6)
        State [q, q'] (rad, rad/s).
    u : array_like, shape (..., 3)
        Applied torques F = [M_A, M_B, M_C] (N m).
    p : GimbalParams
    model : {'paper', 'exact'}

    Returns
    -------
    ndarray, shape (..., 3)
        Angular accelerations (rad/s^2).
    """
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    qd1, qd2, qd3 = x[..., 3], x[..., 4], x[..., 5]
    k = _inertial(x[..., 1], x[..., 2], p, model)
    h1, h2, h3 = _coriolis(k, qd1, qd2, qd3)
    b1 = u[..., 0] - h1 - p.c1 * qd1
    b2 = u[..., 1] - h2 - p.c2 * qd2 - p.k2 * x[..., 1]
    b3 = u[..., 2] - h3 - p.c3 * qd3 - p.k3 * x[..., 2]
    return np.stack(_solve(k, b1, b2, b3), axis=-1)


def state_derivative(x: ArrayLike, u: ArrayLike, p: Any, model: str = 'paper') -> Array:
    """Return dx/dt = [q', q''] for state ``x`` (..., 6) and torques ``u`` (..., 3)."""
    x = np.asarray(x, dtype=float)
    return np.concatenate([x[..., 3:6], accelerations(x, u, p, model)], axis=-1)


def kinetic_energy(x: ArrayLike, p: Any, model: str = 'paper') -> Array:
    """Return T = 1/2 q'^T M(q) q' (J), paper eq 10. ``x`` has shape (..., 6)."""
    x = np.asarray(x, dtype=float)
    qd1, qd2, qd3 = x[..., 3], x[..., 4], x[..., 5]
    k = _inertial(x[..., 1], x[..., 2], p, model)
    return 0.5 * (k.m11 * qd1 * qd1 + k.m22 * qd2 * qd2 + k.m33 * qd3 * qd3
                  + 2.0 * k.m12 * qd1 * qd2 + 2.0 * k.m13 * qd1 * qd3)


def potential_energy(x: ArrayLike, p: Any) -> Array:
    """Return V = 1/2 k2 q2^2 + 1/2 k3 q3^2 (J), paper eq 11. ``x`` has shape (..., 6)."""
    x = np.asarray(x, dtype=float)
    return 0.5 * p.k2 * x[..., 1] ** 2 + 0.5 * p.k3 * x[..., 2] ** 2


def total_energy(x: ArrayLike, p: Any, model: str = 'paper') -> Array:
    """Return E = T + V (J). ``x`` has shape (..., 6)."""
    return kinetic_energy(x, p, model) + potential_energy(x, p)


def power_balance(x: ArrayLike, u: ArrayLike, p: Any) -> Array:
    """Return dE/dt = F . q' - sum(c_i q_i'^2) (W): input power less viscous loss.

    ``x`` has shape (..., 6), ``u`` shape (..., 3). Gyroscopic terms do no work,
    so this holds for both models.
    """
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    qd = x[..., 3:6]
    c = np.stack(np.broadcast_arrays(p.c1, p.c2, p.c3), axis=-1)
    return np.sum(u * qd, axis=-1) - np.sum(c * qd * qd, axis=-1)
