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

from irst_ros.core.eom import TERMS, terms
from irst_ros.core.params import check_model

Array = NDArray[np.float64]


Terms = NamedTuple('Terms', [(name, Any) for name in TERMS])
"""The equation's terms by name (:data:`irst_ros.core.eom.TERMS`)."""


def _terms(x: Any, u: Any, p: Any, model: str) -> Terms:
    """:func:`irst_ros.core.eom.terms` at states ``x`` (..., 6), torques ``u`` (..., 3)."""
    check_model(model)
    q2, q3 = x[..., 1], x[..., 2]
    trig = (np.sin(q3), np.cos(q3)) if model == 'exact' else (None, None)
    return Terms(*terms(p, q2, q3, x[..., 3], x[..., 4], x[..., 5], u[..., 0], u[..., 1],
                        u[..., 2], np.sin(q2), np.cos(q2), *trig))


def _inertial(q2: Any, q3: Any, p: Any, model: str) -> Terms:
    """The terms at angles q2, q3 (rad) at rest: M's entries and their partials."""
    q2 = np.asarray(q2, dtype=float)
    x = np.stack(np.broadcast_arrays(0.0 * q2, q2, np.asarray(q3, dtype=float),
                                     0.0 * q2, 0.0 * q2, 0.0 * q2), axis=-1)
    return _terms(x, np.zeros(x.shape[:-1] + (3,)), p, model)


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
    rows = [[k.m11, k.m12 + zero, k.m13 + zero], [k.m12 + zero, k.m22 + zero, zero],
            [k.m13 + zero, zero, k.m33 + zero]]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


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
    k = _terms(x, np.zeros(x.shape[:-1] + (3,)), p, model)
    return np.stack([k.h1 + p.c1 * x[..., 3], k.h2 + p.c2 * x[..., 4],
                     k.h3 + p.c3 * x[..., 5]], axis=-1)


def stiffness_terms(q: ArrayLike, p: Any) -> Array:
    """Return P(q) = [0, k2 q2, k3 q3] (N m), paper eq 16. ``q`` has shape (..., 3)."""
    q = np.asarray(q, dtype=float)
    return np.stack([0.0 * q[..., 0], p.k2 * q[..., 1], p.k3 * q[..., 2]], axis=-1)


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
    k = _terms(x, u, p, model)
    return np.stack(np.broadcast_arrays(k.a1, k.a2, k.a3), axis=-1)


def state_derivative(x: ArrayLike, u: ArrayLike, p: Any, model: str = 'paper') -> Array:
    """Return dx/dt = [q', q''] for state ``x`` (..., 6) and torques ``u`` (..., 3)."""
    x = np.asarray(x, dtype=float)
    return np.concatenate([x[..., 3:6], accelerations(x, u, p, model)], axis=-1)


def kinetic_energy(x: ArrayLike, p: Any, model: str = 'paper') -> Array:
    """Return T = 1/2 q'^T M(q) q' (J), paper eq 10. ``x`` has shape (..., 6)."""
    x = np.asarray(x, dtype=float)
    qd1, qd2, qd3 = x[..., 3], x[..., 4], x[..., 5]
    k = _terms(x, np.zeros(x.shape[:-1] + (3,)), p, model)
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
