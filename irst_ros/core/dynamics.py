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

Every function takes the gimbal first, then the state and the torques, as the whole core
does (``analyse(p, op, laws)``, ``closed_loop(p, op, laws)``); a state or an array given
where the gimbal goes is refused with a ParameterError saying so. Every function
broadcasts: ``x`` has shape ``(..., 6)`` (see :mod:`irst_ros.core.state`) and ``u`` shape
``(..., 3)``; the parameters may be a :class:`GimbalParams` or any object with the same
attributes holding floats or arrays that broadcast with ``x[..., 0]``.
"""

from __future__ import annotations

import functools
from typing import Any, Callable, NamedTuple, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from irst_ros.core.eom import TERMS, terms
from irst_ros.core.params import check_model
from irst_ros.errors import ParameterError

Array = NDArray[np.float64]


Terms = NamedTuple('Terms', [(name, Any) for name in TERMS])
"""The equation's terms by name (:data:`irst_ros.core.eom.TERMS`)."""


def _gimbal(p: Any) -> Any:
    """``p`` if it holds a gimbal's parameters; a ParameterError if it is a state."""
    if not hasattr(p, 'I1C') or not hasattr(p, 'k2'):
        raise ParameterError(f'the gimbal comes first (GimbalParams, e.g. '
                             f'state_derivative(p, x, u)); got {type(p).__name__} there')
    return p


F = TypeVar('F', bound=Callable[..., Any])


def _gimbal_first(function: F) -> F:
    """Refuse, before anything else, a call whose first argument is not a gimbal."""
    @functools.wraps(function)
    def checked(p: Any, *args: Any, **kwargs: Any) -> Any:
        return function(_gimbal(p), *args, **kwargs)
    return checked  # type: ignore[return-value]


def _terms(p: Any, x: Any, u: Any, model: str) -> Terms:
    """:func:`irst_ros.core.eom.terms` at states ``x`` (..., 6), torques ``u`` (..., 3)."""
    check_model(model)
    q2, q3 = x[..., 1], x[..., 2]
    trig = (np.sin(q3), np.cos(q3)) if model == 'exact' else (None, None)
    return Terms(*terms(p, q2, q3, x[..., 3], x[..., 4], x[..., 5], u[..., 0], u[..., 1],
                        u[..., 2], np.sin(q2), np.cos(q2), *trig))


def _inertial(p: Any, q2: Any, q3: Any, model: str) -> Terms:
    """The terms at angles q2, q3 (rad) at rest: M's entries and their partials."""
    q2 = np.asarray(q2, dtype=float)
    x = np.stack(np.broadcast_arrays(0.0 * q2, q2, np.asarray(q3, dtype=float),
                                     0.0 * q2, 0.0 * q2, 0.0 * q2), axis=-1)
    return _terms(p, x, np.zeros(x.shape[:-1] + (3,)), model)


@_gimbal_first
def mass_matrix(p: Any, q: ArrayLike, model: str = 'paper') -> Array:
    """Return the symmetric positive definite mass matrix M(q).

    Parameters
    ----------
    p : GimbalParams
        Inertias (kg m^2).
    q : array_like, shape (..., 3)
        Angles [q1, q2, q3] (rad). M does not depend on q1.
    model : {'paper', 'exact'}

    Returns
    -------
    ndarray, shape (..., 3, 3)
        M (kg m^2).
    """
    q = np.asarray(q, dtype=float)
    k = _inertial(p, q[..., 1], q[..., 2], model)
    zero = np.zeros_like(k.m11)
    rows = [[k.m11, k.m12 + zero, k.m13 + zero], [k.m12 + zero, k.m22 + zero, zero],
            [k.m13 + zero, zero, k.m33 + zero]]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


@_gimbal_first
def velocity_terms(p: Any, x: ArrayLike, model: str = 'paper') -> Array:
    """Return N(q, q'): Coriolis and centrifugal torques plus viscous damping.

    Parameters
    ----------
    p : GimbalParams
    x : array_like, shape (..., 6)
        State [q, q'] (rad, rad/s).
    model : {'paper', 'exact'}

    Returns
    -------
    ndarray, shape (..., 3)
        N (N m), paper eq 15 for ``model='paper'``.
    """
    x = np.asarray(x, dtype=float)
    k = _terms(p, x, np.zeros(x.shape[:-1] + (3,)), model)
    return np.stack([k.h1 + p.c1 * x[..., 3], k.h2 + p.c2 * x[..., 4],
                     k.h3 + p.c3 * x[..., 5]], axis=-1)


@_gimbal_first
def stiffness_terms(p: Any, q: ArrayLike) -> Array:
    """Return P(q) = [0, k2 q2, k3 q3] (N m), paper eq 16. ``q`` has shape (..., 3)."""
    q = np.asarray(q, dtype=float)
    return np.stack([0.0 * q[..., 0], p.k2 * q[..., 1], p.k3 * q[..., 2]], axis=-1)


@_gimbal_first
def accelerations(p: Any, x: ArrayLike, u: ArrayLike, model: str = 'paper') -> Array:
    """Return q'' = M(q)^-1 (F - N(q, q') - P(q)).

    Parameters
    ----------
    p : GimbalParams
    x : array_like, shape (..., 6)
        State [q, q'] (rad, rad/s).
    u : array_like, shape (..., 3)
        Applied torques F = [M_A, M_B, M_C] (N m).
    model : {'paper', 'exact'}

    Returns
    -------
    ndarray, shape (..., 3)
        Angular accelerations (rad/s^2).
    """
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    k = _terms(p, x, u, model)
    return np.stack(np.broadcast_arrays(k.a1, k.a2, k.a3), axis=-1)


@_gimbal_first
def state_derivative(p: Any, x: ArrayLike, u: ArrayLike, model: str = 'paper') -> Array:
    """Return dx/dt = [q', q''] for state ``x`` (..., 6) and torques ``u`` (..., 3)."""
    x = np.asarray(x, dtype=float)
    return np.concatenate([x[..., 3:6], accelerations(p, x, u, model)], axis=-1)


@_gimbal_first
def kinetic_energy(p: Any, x: ArrayLike, model: str = 'paper') -> Array:
    """Return T = 1/2 q'^T M(q) q' (J), paper eq 10. ``x`` has shape (..., 6)."""
    x = np.asarray(x, dtype=float)
    qd1, qd2, qd3 = x[..., 3], x[..., 4], x[..., 5]
    k = _terms(p, x, np.zeros(x.shape[:-1] + (3,)), model)
    return 0.5 * (k.m11 * qd1 * qd1 + k.m22 * qd2 * qd2 + k.m33 * qd3 * qd3
                  + 2.0 * k.m12 * qd1 * qd2 + 2.0 * k.m13 * qd1 * qd3)


@_gimbal_first
def potential_energy(p: Any, x: ArrayLike) -> Array:
    """Return V = 1/2 k2 q2^2 + 1/2 k3 q3^2 (J), paper eq 11. ``x`` has shape (..., 6)."""
    x = np.asarray(x, dtype=float)
    return 0.5 * p.k2 * x[..., 1] ** 2 + 0.5 * p.k3 * x[..., 2] ** 2


@_gimbal_first
def total_energy(p: Any, x: ArrayLike, model: str = 'paper') -> Array:
    """Return E = T + V (J). ``x`` has shape (..., 6)."""
    return kinetic_energy(p, x, model) + potential_energy(p, x)


@_gimbal_first
def power_balance(p: Any, x: ArrayLike, u: ArrayLike) -> Array:
    """Return dE/dt = F . q' - sum(c_i q_i'^2) (W): input power less viscous loss.

    ``x`` has shape (..., 6), ``u`` shape (..., 3). Gyroscopic terms do no work,
    so this holds for both models.
    """
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    qd = x[..., 3:6]
    c = np.stack(np.broadcast_arrays(p.c1, p.c2, p.c3), axis=-1)
    return np.sum(u * qd, axis=-1) - np.sum(c * qd * qd, axis=-1)
