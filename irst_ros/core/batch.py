"""Many gimbals at once: eq 13 vectorized across gimbals, for parameter sweeps.

Every quantity is an array over gimbals, shape ``(n,)``; a state batch is ``(6, n)``
(rows q1, q2, q3, q1', q2', q3'), so each row is contiguous. The equations are
those of :class:`irst_ros.core.fast.FastPlant` (tests hold the two equal to
rounding); work is done in blocks of :data:`BLOCK` gimbals so that the temporaries
stay in cache, and in place where numpy allows.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from irst_ros.core.params import GimbalParams, check_model

Array = NDArray[np.float64]

BLOCK = 4096
"""Gimbals per block: 20-odd temporaries of this many doubles fit in L2 cache."""


@dataclass(frozen=True)
class GimbalBatch:
    """Parameters of ``n`` gimbals, each field an array of shape (n,) in the units of
    :class:`irst_ros.core.params.GimbalParams` (kg m^2, N m s/rad, N m/rad)."""

    I3A: Array
    I1B: Array
    I2B: Array
    I3B: Array
    I1C: Array
    I2C: Array
    I3C: Array
    c1: Array
    c2: Array
    c3: Array
    k2: Array
    k3: Array

    @classmethod
    def broadcast(cls, p: GimbalParams, n: int, **overrides: ArrayLike) -> GimbalBatch:
        """``n`` copies of ``p``, with some fields replaced by arrays of shape (n,).

        Every gimbal is validated as :class:`GimbalParams` is (raises ParameterError).
        """
        names = [f.name for f in fields(cls)]
        unknown = set(overrides) - set(names)
        if unknown:
            raise ValueError(f'unknown gimbal parameter(s) {", ".join(sorted(unknown))}; '
                             f'choose among {", ".join(names)}')
        values = {}
        for name in names:
            value = np.broadcast_to(np.asarray(overrides.get(name, getattr(p, name)),
                                               dtype=float), (n,))
            values[name] = np.ascontiguousarray(value)
        batch = cls(**values)
        batch.validate()
        return batch

    @property
    def n(self) -> int:
        return int(self.I3A.shape[0])

    def gimbal(self, i: int) -> GimbalParams:
        """Gimbal ``i`` as validated GimbalParams."""
        return GimbalParams(**{f.name: float(getattr(self, f.name)[i]) for f in fields(self)})

    def validate(self) -> None:
        """Check every gimbal as GimbalParams does, naming the first bad one."""
        distinct = np.unique(np.stack([getattr(self, f.name) for f in fields(self)]), axis=1)
        for column in distinct.T:
            GimbalParams(**{f.name: float(v) for f, v in zip(fields(self), column)})

    def block(self, lo: int, hi: int) -> GimbalBatch:
        return GimbalBatch(**{f.name: getattr(self, f.name)[lo:hi] for f in fields(self)})


class BatchPlant:
    """RK4 of eq 13 for a batch of gimbals (paper or exact model)."""

    def __init__(self, gimbals: GimbalBatch, model: str = 'paper') -> None:
        self.gimbals = gimbals
        self.model = check_model(model)
        g = gimbals
        # Configuration-independent combinations, per gimbal.
        self._exact = model == 'exact' and bool(np.any(g.I2C != g.I3C))
        self._e = g.I2C - g.I3C
        # Paper model: m11 = m11_0 + s2 sin^2 q2, m22 constant.
        self._m11_0 = g.I3A + g.I3B + g.I3C
        self._s2 = g.I1B + g.I1C - g.I3B - g.I3C
        self._m22 = g.I2B + g.I2C

    def derivative(self, x: Array, u: Array) -> Array:
        """Return dx/dt, shape (6, n), for states ``x`` (6, n) and torques ``u`` (3, n)."""
        out = np.empty_like(x)
        for lo in range(0, x.shape[1], BLOCK):
            hi = min(lo + BLOCK, x.shape[1])
            out[:, lo:hi] = self._deriv(x[:, lo:hi], u[:, lo:hi], lo, hi)
        return out

    def _deriv(self, x: Array, u: Array, lo: int, hi: int) -> Array:
        g = self.gimbals
        q2, q3, w1, w2, w3 = x[1], x[2], x[3], x[4], x[5]
        I1C = g.I1C[lo:hi]
        s, c = np.sin(q2), np.cos(q2)
        if self._exact:
            return self._deriv_exact(x, u, lo, hi, s, c)
        # Paper model: m12 = 0 and M depends on q2 only.
        m11 = self._m11_0[lo:hi] + self._s2[lo:hi] * (s * s)
        m11_2 = 2.0 * self._s2[lo:hi] * (s * c)
        m13 = -I1C * s
        m13_2 = -I1C * c
        w1w2 = w1 * w2
        b1 = u[0] - m11_2 * w1w2 - m13_2 * (w2 * w3) - g.c1[lo:hi] * w1
        b2 = (u[1] + 0.5 * m11_2 * (w1 * w1) + m13_2 * (w1 * w3) - g.c2[lo:hi] * w2
              - g.k2[lo:hi] * q2)
        b3 = u[2] - m13_2 * w1w2 - g.c3[lo:hi] * w3 - g.k3[lo:hi] * q3
        # det M = m22 (m11 m33 - m13^2) with m33 = I1C.
        d = m11 * I1C - m13 * m13
        out = np.empty((6, hi - lo))
        out[0], out[1], out[2] = w1, w2, w3
        out[3] = (I1C * b1 - m13 * b3) / d
        out[4] = b2 / self._m22[lo:hi]
        out[5] = (m11 * b3 - m13 * b1) / d
        return out

    def _deriv_exact(self, x: Array, u: Array, lo: int, hi: int, s: Array, c: Array) -> Array:
        g = self.gimbals
        q2, q3, w1, w2, w3 = x[1], x[2], x[3], x[4], x[5]
        I1C, I2C, I3C, e = g.I1C[lo:hi], g.I2C[lo:hi], g.I3C[lo:hi], self._e[lo:hi]
        s3, c3 = np.sin(q3), np.cos(q3)
        cb3 = I2C * s3 * s3 + I3C * c3 * c3
        m22 = g.I2B[lo:hi] + I2C * c3 * c3 + I3C * s3 * s3
        m12 = e * c * s3 * c3
        m11_3 = c * c * e * 2.0 * s3 * c3
        m12_2 = -e * s * s3 * c3
        m12_3 = e * c * (c3 * c3 - s3 * s3)
        m22_3 = -e * 2.0 * s3 * c3
        m11 = g.I3A[lo:hi] + (g.I1B[lo:hi] + I1C) * s * s + (g.I3B[lo:hi] + cb3) * c * c
        m13 = -I1C * s
        m33 = I1C
        m11_2 = (g.I1B[lo:hi] + I1C - g.I3B[lo:hi] - cb3) * 2.0 * s * c
        m13_2 = -I1C * c
        dm11 = m11_2 * w2 + m11_3 * w3
        dm12 = m12_2 * w2 + m12_3 * w3
        dm13 = m13_2 * w2
        dm22 = m22_3 * w3
        b1 = u[0] - (dm11 * w1 + dm12 * w2 + dm13 * w3) - g.c1[lo:hi] * w1
        b2 = (u[1] - (dm12 * w1 + dm22 * w2 - 0.5 * m11_2 * w1 * w1 - m12_2 * w1 * w2
                      - m13_2 * w1 * w3) - g.c2[lo:hi] * w2 - g.k2[lo:hi] * q2)
        b3 = (u[2] - (dm13 * w1 - 0.5 * m11_3 * w1 * w1 - m12_3 * w1 * w2
                      - 0.5 * m22_3 * w2 * w2) - g.c3[lo:hi] * w3 - g.k3[lo:hi] * q3)
        det = m11 * m22 * m33 - m12 * m12 * m33 - m13 * m13 * m22
        out = np.empty((6, hi - lo))
        out[0], out[1], out[2] = w1, w2, w3
        out[3] = (m22 * m33 * b1 - m12 * m33 * b2 - m13 * m22 * b3) / det
        out[4] = (-m12 * m33 * b1 + (m11 * m33 - m13 * m13) * b2 + m12 * m13 * b3) / det
        out[5] = (-m13 * m22 * b1 + m12 * m13 * b2 + (m11 * m22 - m12 * m12) * b3) / det
        return out

    def integrate_period(self, x: Array, u: Array, dt: float, substeps: int) -> Array:
        """Advance every gimbal one control period ``dt`` (s), torques ``u`` (3, n) (N m)
        held (zero-order hold, as the plant node does). Returns the new states (6, n)."""
        out = np.empty_like(x)
        for lo in range(0, x.shape[1], BLOCK):
            hi = min(lo + BLOCK, x.shape[1])
            out[:, lo:hi] = self._rk4(x[:, lo:hi], u[:, lo:hi], dt, substeps, lo, hi)
        return out

    def _rk4(self, x: Array, u: Array, dt: float, substeps: int, lo: int, hi: int) -> Array:
        if not self._exact:
            return self._rk4_paper(x, u, dt, substeps, lo, hi)
        f = self._deriv
        h = dt / substeps
        x = x.copy()
        for _ in range(substeps):
            k1 = f(x, u, lo, hi)
            k2 = f(x + (0.5 * h) * k1, u, lo, hi)
            k3 = f(x + (0.5 * h) * k2, u, lo, hi)
            k4 = f(x + h * k3, u, lo, hi)
            x += (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
        return x

    def _rk4_paper(self, x: Array, u: Array, dt: float, substeps: int, lo: int,
                   hi: int) -> Array:
        """RK4 of the paper model with one sin and cos of q2 per step: each stage's are
        had by the angle-addition formulas from the stage's small offset of q2."""
        g = self.gimbals
        I1C, c1, c2, c3 = g.I1C[lo:hi], g.c1[lo:hi], g.c2[lo:hi], g.c3[lo:hi]
        stiff2, stiff3 = g.k2[lo:hi], g.k3[lo:hi]
        m11_0, s2, inv_m22 = self._m11_0[lo:hi], self._s2[lo:hi], 1.0 / self._m22[lo:hi]
        u1, u2, u3 = u[0], u[1], u[2]
        h = dt / substeps

        def accel(q2: Array, q3: Array, w1: Array, w2: Array, w3: Array, s: Array,
                  c: Array) -> tuple[Array, Array, Array]:
            m11 = m11_0 + s2 * (s * s)
            m11_2 = (2.0 * s2) * (s * c)
            m13 = -I1C * s
            m13_2 = -I1C * c
            w1w2 = w1 * w2
            b1 = u1 - m11_2 * w1w2 - m13_2 * (w2 * w3) - c1 * w1
            b2 = u2 + m11_2 * (0.5 * w1 * w1) + m13_2 * (w1 * w3) - c2 * w2 - stiff2 * q2
            b3 = u3 - m13_2 * w1w2 - c3 * w3 - stiff3 * q3
            inv_d = 1.0 / (m11 * I1C - m13 * m13)
            return (I1C * b1 - m13 * b3) * inv_d, b2 * inv_m22, (m11 * b3 - m13 * b1) * inv_d

        x = x.copy()
        q1, q2, q3, w1, w2, w3 = x
        h6, hh6 = h / 6.0, h * h / 6.0
        for _ in range(substeps):
            s0, c0 = np.sin(q2), np.cos(q2)
            k1, k2, k3 = accel(q2, q3, w1, w2, w3, s0, c0)
            # For q' = w, RK4 gives q + h w + h^2/6 (a_1 + a_2 + a_3) and
            # w + h/6 (a_1 + 2 a_2 + 2 a_3 + a_4), a_i the stages' accelerations.
            sa1, sa2, sa3 = k1, k2, k3        # a_1 + a_2 + a_3
            sw1, sw2, sw3 = k1, k2, k3        # a_1 + 2 a_2 + 2 a_3 + a_4
            kq2, kq3 = w2, w3
            for a, weight in ((0.5 * h, 2.0), (0.5 * h, 2.0), (h, 1.0)):
                sd, cd = _sincos_small(a * kq2)
                s, c = s0 * cd + c0 * sd, c0 * cd - s0 * sd
                v1, v2, v3 = w1 + a * k1, w2 + a * k2, w3 + a * k3
                k1, k2, k3 = accel(q2 + a * kq2, q3 + a * kq3, v1, v2, v3, s, c)
                kq2, kq3 = v2, v3
                if weight == 2.0:
                    sa1, sa2, sa3 = sa1 + k1, sa2 + k2, sa3 + k3
                    k1w, k2w, k3w = 2.0 * k1, 2.0 * k2, 2.0 * k3
                else:
                    k1w, k2w, k3w = k1, k2, k3
                sw1, sw2, sw3 = sw1 + k1w, sw2 + k2w, sw3 + k3w
            q1 += h * w1 + hh6 * sa1
            q2 += h * w2 + hh6 * sa2
            q3 += h * w3 + hh6 * sa3
            w1 += h6 * sw1
            w2 += h6 * sw2
            w3 += h6 * sw3
        return x


def _sincos_small(d: Array) -> tuple[Array, Array]:
    """sin and cos of small angles ``d`` (rad): Taylor series where |d| <= 0.25 (error
    below 1e-16 there; fewer terms below 0.005), numpy's functions otherwise."""
    largest = float(np.abs(d).max()) if d.size else 0.0
    if largest > 0.25:
        return np.sin(d), np.cos(d)
    d2 = d * d
    if largest <= 0.005:  # next terms d^6/720, d^7/5040 < 2e-17
        return d * (1.0 - d2 * (1 / 6 - d2 / 120)), 1.0 - d2 * (0.5 - d2 / 24)
    cos = 1.0 - d2 * (0.5 - d2 * (1 / 24 - d2 * (1 / 720 - d2 * (1 / 40320 - d2 / 3628800))))
    sin = d * (1.0 - d2 * (1 / 6 - d2 * (1 / 120 - d2 * (1 / 5040 - d2 / 362880))))
    return sin, cos


def velocity_feedback_run(gimbals: GimbalBatch, k_v: Array, x0: Array, *, rate_hz: float,
                          duration: float, substeps: int, model: str = 'paper',
                          torque_limit: float = np.inf, record_every: int = 1
                          ) -> tuple[Array, Array]:
    """Simulate every gimbal under the eq 30 law, torque = k_v * q' per axis, sampled
    and held each control period like the stack's controllers.

    Parameters
    ----------
    k_v : ndarray, shape (3, n)
        Gains (N m s/rad) of azimuth, pitch, roll.
    x0 : ndarray, shape (6, n)
    rate_hz, duration : control rate (Hz) and simulated time (s).
    record_every : keep every this many states.

    Returns
    -------
    t : ndarray, shape (m,), s
    x : ndarray, shape (m, 6, n)
    """
    plant = BatchPlant(gimbals, model)
    dt = 1.0 / rate_hz
    steps = int(round(duration * rate_hz))
    x = np.array(x0, dtype=float)
    kept_t, kept_x = [0.0], [x.copy()]
    for k in range(1, steps + 1):
        u = np.clip(k_v * x[3:6], -torque_limit, torque_limit)
        x = plant.integrate_period(x, u, dt, substeps)
        if k % record_every == 0:
            kept_t.append(k * dt)
            kept_x.append(x.copy())
    return np.array(kept_t), np.stack(kept_x)


def growth_rate(t: Array, amplitude: Array) -> Array:
    """Least-squares growth rate (1/s) of ``amplitude`` (m, n) sampled at ``t`` (m,) s:
    the slope of its log, per gimbal; shape (n,).

    Give an amplitude that is nearly constant over a cycle, such as
    sqrt(q^2 + (q' / omega)^2) with omega the natural frequency, so the fit follows
    the envelope.
    """
    y = np.log(np.maximum(amplitude, 1e-300))
    tc = t - t.mean()
    return (tc[:, None] * (y - y.mean(axis=0))).sum(axis=0) / (tc ** 2).sum()


def batch_from(gimbals: Sequence[GimbalParams]) -> GimbalBatch:
    """A batch of the given gimbals, in order."""
    return GimbalBatch(**{f.name: np.array([getattr(p, f.name) for p in gimbals])
                          for f in fields(GimbalBatch)})
