"""Fixed-step RK4 integration of the gimbal with inputs held over a control period.

A digital servo applies a torque and holds it until the next sample (zero-order
hold), so the integrator advances exactly one control period ``dt`` with ``u``
constant, split into ``substeps`` RK4 steps.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from irst_ros.core.dynamics import state_derivative
from irst_ros.core.params import check_model

Array = NDArray[np.float64]
Derivative = Callable[[Array, Array], Array]


def rk4_step(fun: Derivative, x: Array, u: Array, h: float) -> Array:
    """Advance ``dx/dt = fun(x, u)`` by one classical Runge-Kutta step.

    Parameters
    ----------
    fun : callable
        ``fun(x, u) -> dx``, shapes as ``x``.
    x : ndarray, shape (..., n)
        State at the start of the step.
    u : ndarray, shape (..., m)
        Input, held constant over the step.
    h : float
        Step (s).

    Returns
    -------
    ndarray, shape (..., n)
    """
    k1 = fun(x, u)
    k2 = fun(x + 0.5 * h * k1, u)
    k3 = fun(x + 0.5 * h * k2, u)
    k4 = fun(x + h * k3, u)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def integrate_period(x: ArrayLike, u: ArrayLike, dt: float, substeps: int, p: Any,
                     model: str = 'paper') -> Array:
    """Advance the gimbal by one control period with the torques held.

    Parameters
    ----------
    x : array_like, shape (..., 6)
        State [q, q'] (rad, rad/s) at the start of the period.
    u : array_like, shape (..., 3)
        Torques [M_A, M_B, M_C] (N m), held for the whole period.
    dt : float
        Control period (s), > 0.
    substeps : int
        RK4 steps per period, >= 1.
    p : GimbalParams
    model : {'paper', 'exact'}

    Returns
    -------
    ndarray, shape (..., 6)
        State at the end of the period.
    """
    if not dt > 0.0:
        raise ValueError(f'dt must be positive, got {dt}')
    if int(substeps) != substeps or substeps < 1:
        raise ValueError(f'substeps must be a whole number >= 1, got {substeps}')
    check_model(model)
    x = np.array(x, dtype=float)
    u = np.asarray(u, dtype=float)
    h = dt / int(substeps)

    def fun(xs: Array, us: Array) -> Array:
        return state_derivative(p, xs, us, model)

    for _ in range(int(substeps)):
        x = rk4_step(fun, x, u, h)
    return x


def simulate(x0: ArrayLike, torque: Callable[[float, Array], ArrayLike], duration: float,
             dt: float, substeps: int, p: Any, model: str = 'paper') -> tuple[Array, Array]:
    """Integrate a sampled-data loop: ``u_k = torque(t_k, x_k)`` held over each period.

    Parameters
    ----------
    x0 : array_like, shape (6,)
        Initial state (rad, rad/s).
    torque : callable
        ``torque(t, x) -> u`` with u of shape (3,) (N m), called once per period.
    duration : float
        Simulated time (s); ``round(duration / dt)`` periods are taken.
    dt, substeps, p, model
        As for :func:`integrate_period`.

    Returns
    -------
    t : ndarray, shape (n + 1,)
        Sample times (s).
    x : ndarray, shape (n + 1, 6)
        States at those times.
    """
    n = int(round(duration / dt))
    xs = np.empty((n + 1, 6))
    xs[0] = np.asarray(x0, dtype=float)
    t = dt * np.arange(n + 1)
    for i in range(n):
        u = np.asarray(torque(float(t[i]), xs[i]), dtype=float)
        xs[i + 1] = integrate_period(xs[i], u, dt, substeps, p, model)
    return t, xs
