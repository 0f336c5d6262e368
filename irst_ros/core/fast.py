"""Scalar RK4 for one gimbal, for the plant's hot loop.

:mod:`irst_ros.core.dynamics` is the reference (vectorized, written for reading);
numpy's per-call overhead on three-element arrays costs tens of microseconds per
derivative, so the plant node steps with the same terms (:mod:`irst_ros.core.eom`,
one text for floats and arrays) on plain Python floats: the paper model's collected
kernel (:func:`irst_ros.core.eom.paper_kernel`, shared with the batch integrator), the
exact model's full terms.
"""

from __future__ import annotations

from math import cos, sin
from typing import Sequence

import numpy as np
from numpy.typing import NDArray

from irst_ros.core.eom import Accel, paper_kernel, terms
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
        # The paper kernel serves the exact model too when I2C = I3C (the two agree).
        self._accel = _exact_kernel(p) if self._exact else paper_kernel(p)

    def derivative(self, x: Sequence[float], u: Sequence[float]) -> list[float]:
        """Return dx/dt for state ``x`` (6,) and torques ``u`` (3,), as floats."""
        return [x[3], x[4], x[5], *self.accelerations(x[1], x[2], x[3], x[4], x[5], *u)]

    def accelerations(self, q2: float, q3: float, w1: float, w2: float, w3: float,
                      u1: float, u2: float, u3: float) -> tuple[float, float, float]:
        """q'' (rad/s^2) at pitch and roll ``q2, q3`` (rad), rates ``w`` (rad/s) and
        torques ``u`` (N m)."""
        return self._accel(q2, q3, w1, w2, w3, u1, u2, u3, sin(q2), cos(q2))

    def terms(self, q2: float, q3: float, w1: float, w2: float, w3: float,
              u1: float, u2: float, u3: float) -> tuple[float, ...]:
        """The equation at one state: M's entries and the right-hand side b, with
        ``M(q) q'' = b = F - N(q, q') - P(q)`` (:func:`irst_ros.core.eom.terms`).

        Returns (m11, m12, m13, m22, m33, b1, b2, b3); M23 = 0 (kg m^2, N m).
        """
        trig = (sin(q3), cos(q3)) if self._exact else (None, None)
        return terms(self.params, q2, q3, w1, w2, w3, u1, u2, u3, sin(q2), cos(q2),
                     *trig)[:8]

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
        accel = self._accel
        u1, u2, u3 = float(u[0]), float(u[1]), float(u[2])
        x0, x1, x2, x3, x4, x5 = (float(v) for v in x)
        h = dt / substeps
        h2, h6 = 0.5 * h, h / 6.0
        for _ in range(substeps):
            # Each stage: its state (the rates are the positions' derivatives), then its
            # accelerations.
            a1, a2, a3 = accel(x1, x2, x3, x4, x5, u1, u2, u3, sin(x1), cos(x1))
            y3, y4, y5 = x3 + h2 * a1, x4 + h2 * a2, x5 + h2 * a3
            y1, y2 = x1 + h2 * x4, x2 + h2 * x5
            b1, b2, b3 = accel(y1, y2, y3, y4, y5, u1, u2, u3, sin(y1), cos(y1))
            z3, z4, z5 = x3 + h2 * b1, x4 + h2 * b2, x5 + h2 * b3
            z1, z2 = x1 + h2 * y4, x2 + h2 * y5
            c1, c2, c3 = accel(z1, z2, z3, z4, z5, u1, u2, u3, sin(z1), cos(z1))
            v3, v4, v5 = x3 + h * c1, x4 + h * c2, x5 + h * c3
            v1, v2 = x1 + h * z4, x2 + h * z5
            d1, d2, d3 = accel(v1, v2, v3, v4, v5, u1, u2, u3, sin(v1), cos(v1))
            x0 += h6 * (x3 + 2.0 * (y3 + z3) + v3)
            x1 += h6 * (x4 + 2.0 * (y4 + z4) + v4)
            x2 += h6 * (x5 + 2.0 * (y5 + z5) + v5)
            x3 += h6 * (a1 + 2.0 * (b1 + c1) + d1)
            x4 += h6 * (a2 + 2.0 * (b2 + c2) + d2)
            x5 += h6 * (a3 + 2.0 * (b3 + c3) + d3)
        return [x0, x1, x2, x3, x4, x5]


def _exact_kernel(p: GimbalParams) -> Accel:
    """The exact model's accelerations, as :func:`irst_ros.core.eom.paper_kernel`'s are
    called: from :func:`irst_ros.core.eom.terms` with the sines of q3 too."""
    def accel(q2: float, q3: float, w1: float, w2: float, w3: float, u1: float, u2: float,
              u3: float, s: float, c: float) -> tuple[float, float, float]:
        k = terms(p, q2, q3, w1, w2, w3, u1, u2, u3, s, c, sin(q3), cos(q3))
        return k[17], k[18], k[19]   # a1, a2, a3 (eom.TERMS)
    return accel
