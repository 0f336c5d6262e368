"""Scalar RK4 for one gimbal, for the plant's hot loop.

:mod:`irst_ros.core.dynamics` is the reference (vectorized, written for reading);
numpy's per-call overhead on three-element arrays costs tens of microseconds per
derivative, so the plant node steps with the same terms (:mod:`irst_ros.core.eom`,
one text for floats and arrays) on plain Python floats.
"""

from __future__ import annotations

from math import cos, sin
from typing import Sequence

import numpy as np
from numpy.typing import NDArray

from irst_ros.core.eom import terms
from irst_ros.core.params import GimbalParams, check_model


class FastPlant:
    """RK4 of ``M(q) q'' + N(q, q') + P(q) = F`` on Python floats.

    Parameters
    ----------
    p : GimbalParams
    model : {'paper', 'exact'}
    """

    def __init__(self, p: GimbalParams, model: str = 'paper') -> None:
        self.params = p
        self.model = check_model(model)
        self._exact = model == 'exact' and p.I2C != p.I3C

    def derivative(self, x: Sequence[float], u: Sequence[float]) -> list[float]:
        """Return dx/dt for state ``x`` (6,) and torques ``u`` (3,), as floats."""
        return list(self._deriv(x[1], x[2], x[3], x[4], x[5], u[0], u[1], u[2]))

    def terms(self, q2: float, q3: float, w1: float, w2: float, w3: float,
              u1: float, u2: float, u3: float) -> tuple[float, ...]:
        """The equation at one state: M's entries and the right-hand side b, with
        ``M(q) q'' = b = F - N(q, q') - P(q)`` (:func:`irst_ros.core.eom.terms`).

        Returns (m11, m12, m13, m22, m33, b1, b2, b3); M23 = 0 (kg m^2, N m).
        """
        trig = (sin(q3), cos(q3)) if self._exact else (None, None)
        return terms(self.params, q2, q3, w1, w2, w3, u1, u2, u3, sin(q2), cos(q2),
                     *trig)[:8]

    def _deriv(self, q2: float, q3: float, w1: float, w2: float, w3: float,
               u1: float, u2: float, u3: float) -> tuple[float, ...]:
        if self._exact:
            k = terms(self.params, q2, q3, w1, w2, w3, u1, u2, u3, sin(q2), cos(q2),
                      sin(q3), cos(q3))
        else:
            k = terms(self.params, q2, q3, w1, w2, w3, u1, u2, u3, sin(q2), cos(q2))
        return w1, w2, w3, k[17], k[18], k[19]   # a1, a2, a3 (eom.TERMS)

    def integrate_period(self, x: Sequence[float], u: Sequence[float], dt: float,
                         substeps: int) -> NDArray[np.float64]:
        """:meth:`step` as an ndarray of shape (6,)."""
        return np.array(self.step(x, u, dt, substeps))

    def step(self, x: Sequence[float], u: Sequence[float], dt: float,
             substeps: int) -> list[float]:
        """Advance one control period ``dt`` (s) with torques ``u`` (N m) held.

        Parameters
        ----------
        x : sequence of float, shape (6,)
            State [q, q'] (rad, rad/s).
        u : sequence of float, shape (3,)
        dt : float
        substeps : int
            RK4 steps in the period.

        Returns
        -------
        list of float, shape (6,)
            The state after the period, as Python floats (the plant's hot loop keeps
            them so; numpy's scalar overhead would cost more than the arithmetic).
        """
        f = self._deriv
        u1, u2, u3 = float(u[0]), float(u[1]), float(u[2])
        x0, x1, x2, x3, x4, x5 = (float(v) for v in x)
        h = dt / substeps
        h2, h6 = 0.5 * h, h / 6.0
        for _ in range(substeps):
            k1 = f(x1, x2, x3, x4, x5, u1, u2, u3)
            k2 = f(x1 + h2 * k1[1], x2 + h2 * k1[2], x3 + h2 * k1[3], x4 + h2 * k1[4],
                   x5 + h2 * k1[5], u1, u2, u3)
            k3 = f(x1 + h2 * k2[1], x2 + h2 * k2[2], x3 + h2 * k2[3], x4 + h2 * k2[4],
                   x5 + h2 * k2[5], u1, u2, u3)
            k4 = f(x1 + h * k3[1], x2 + h * k3[2], x3 + h * k3[3], x4 + h * k3[4],
                   x5 + h * k3[5], u1, u2, u3)
            x0 += h6 * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
            x1 += h6 * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
            x2 += h6 * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
            x3 += h6 * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3])
            x4 += h6 * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4])
            x5 += h6 * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5])
        return [x0, x1, x2, x3, x4, x5]
