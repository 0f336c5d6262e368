"""Many gimbals at once: eq 13 vectorized across gimbals, for parameter sweeps.

Every quantity is an array over gimbals, shape ``(n,)``; a state batch is ``(6, n)``
(rows q1, q2, q3, q1', q2', q3'), so each row is contiguous. The terms are
:func:`irst_ros.core.eom.terms`, the one statement the scalar plant and the reference
use too, and for the paper model's RK4 :func:`irst_ros.core.eom.paper_kernel`, the same
terms collected for fewer operations, which the scalar plant steps with too (tests hold
the batch to the scalar plant to rounding). Work is done in blocks of :data:`BLOCK`
gimbals so that the temporaries stay in cache, and in place where numpy allows.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from irst_ros.core.control import TUNABLE, law_output
from irst_ros.core import eom
from irst_ros.core.eom import terms
from irst_ros.core.params import GimbalParams, check_model
from irst_ros.errors import ParameterError
from irst_ros.core.state import POSITION, VELOCITY

Array = NDArray[np.float64]

BLOCK = 8192
"""Gimbals per block: the block's 40-odd temporaries stay in L2 cache, and numpy's
per-call overhead (about 0.25 us) stays under a tenth of each operation."""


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

    def __init__(self, gimbals: GimbalBatch, model: str = 'paper', *,
                 elementwise: bool = False, paper_kernel: bool = True) -> None:
        """``elementwise``: every gimbal's result independent of the others in its
        block (the paper kernel's small-angle series then picks its length per gimbal,
        not per block; a little slower), so that a gimbal's trajectory does not depend on
        which batch it runs in, to the bit. ``paper_kernel=False`` integrates the paper
        model with the general kernel, from :func:`irst_ros.core.eom.terms` alone (the
        same results to rounding, about 2.7 times slower; for checks and benchmarks)."""
        self.gimbals = gimbals
        self.model = check_model(model)
        self._small = _sincos_small_each if elementwise else _sincos_small
        g = gimbals
        # Configuration-independent combinations, per gimbal.
        self._exact = model == 'exact' and bool(np.any(g.I2C != g.I3C))
        self._general = self._exact or not paper_kernel
        self._e = g.I2C - g.I3C
        self._blocks: dict[tuple[int, int], GimbalBatch] = {}
        self._kernels: dict[tuple[int, int], eom.Accel] = {}   # eom.paper_kernel per block

    def derivative(self, x: Array, u: Array) -> Array:
        """Return dx/dt, shape (6, n), for states ``x`` (6, n) and torques ``u`` (3, n)."""
        out = np.empty_like(x)
        for lo in range(0, x.shape[1], BLOCK):
            hi = min(lo + BLOCK, x.shape[1])
            out[:, lo:hi] = self._deriv(x[:, lo:hi], u[:, lo:hi], lo, hi)
        return out

    def _deriv(self, x: Array, u: Array, lo: int, hi: int) -> Array:
        """dx/dt of the block lo:hi from the one statement of the terms (eom.terms)."""
        g = self._block(lo, hi)
        q2, q3 = x[1], x[2]
        trig = (np.sin(q3), np.cos(q3)) if self._exact else (None, None)
        k = terms(g, q2, q3, x[3], x[4], x[5], u[0], u[1], u[2], np.sin(q2), np.cos(q2),
                  *trig)
        out = np.empty((6, hi - lo))
        out[POSITION] = x[VELOCITY]
        out[3], out[4], out[5] = k[17:20]   # a1, a2, a3 (eom.TERMS)
        return out

    def _block(self, lo: int, hi: int) -> GimbalBatch:
        """The parameters of gimbals lo:hi, made once."""
        g = self._blocks.get((lo, hi))
        if g is None:
            g = self._blocks[(lo, hi)] = self.gimbals.block(lo, hi)
        return g

    def integrate_period(self, x: Array, u: Array, dt: float, substeps: int) -> Array:
        """Advance every gimbal one control period ``dt`` (s), torques ``u`` (3, n) (N m)
        held (zero-order hold, as the plant node does). Returns the new states (6, n)."""
        out = np.array(x, dtype=float)
        u = np.asarray(u, dtype=float)
        n = self.gimbals.n
        if out.shape != (6, n) or u.shape != (3, n):
            raise ParameterError(f'need x of shape (6, {n}) and u of shape (3, {n}) (one column '
                                 f'per gimbal), got {out.shape} and {u.shape}')
        for lo in range(0, x.shape[1], BLOCK):
            hi = min(lo + BLOCK, x.shape[1])
            if self._general:
                out[:, lo:hi] = self._rk4(out[:, lo:hi], u[:, lo:hi], dt, substeps, lo, hi)
            else:
                self._rk4_paper(out[:, lo:hi], u[:, lo:hi], dt, substeps, lo, hi)
        return out

    def _rk4(self, x: Array, u: Array, dt: float, substeps: int, lo: int, hi: int) -> Array:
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
                   hi: int) -> None:
        """RK4 of the paper model, in place on the rows of ``x`` (6, b).

        Each stage's accelerations come from :func:`irst_ros.core.eom.paper_kernel`
        (eq 13's terms collected for fewer array operations; each costs about 0.4 ns per
        gimbal once the block spills to L2). One sine and cosine of q2 per step (from
        tan(q2/2), half the cost of numpy's sin and cos); each stage's come by angle
        addition from the stage's small offset of q2.
        """
        accel = self._kernels.get((lo, hi))
        if accel is None:
            accel = self._kernels[(lo, hi)] = eom.paper_kernel(self._block(lo, hi))
        u1, u2, u3 = u
        _, q2, q3, w1, w2, w3 = x
        h = dt / substeps
        h6, hh6 = h / 6.0, h * h / 6.0
        t = np.empty_like(q2)
        for _ in range(substeps):
            s0, c0 = _sincos(q2)
            stages = [accel(q2, q3, w1, w2, w3, u1, u2, u3, s0, c0)]
            v2, v3 = w2, w3
            for a in (0.5 * h, 0.5 * h, h):
                a1, a2, a3 = stages[-1]
                d = a * v2
                sd, cd = self._small(d)
                s = c0 * sd
                np.multiply(s0, cd, out=t)
                s += t
                c = c0 * cd
                np.multiply(s0, sd, out=t)
                c -= t
                d += q2
                e = a * v3
                e += q3
                v1 = a * a1
                v1 += w1
                v2 = a * a2
                v2 += w2
                v3 = a * a3
                v3 += w3
                stages.append(accel(d, e, v1, v2, v3, u1, u2, u3, s, c))
            # For q' = w, RK4 gives q + h w + h^2/6 (a_1 + a_2 + a_3) and
            # w + h/6 (a_1 + 2 a_2 + 2 a_3 + a_4), a_i the stages' accelerations.
            for axis in range(3):
                k1, k2, k3, k4 = (stage[axis] for stage in stages)
                q, w = x[axis], x[3 + axis]
                k2 += k3
                k4 += k1
                k1 += k2
                k1 *= hh6
                q += k1
                np.multiply(w, h, out=k3)
                q += k3
                k2 += k2
                k2 += k4
                k2 *= h6
                w += k2


def _sincos(q: Array) -> tuple[Array, Array]:
    """sin and cos of ``q`` (rad) from t = tan(q/2): 2t/(1+t^2) and (1-t^2)/(1+t^2),
    within a few ulp of numpy's and at half the cost of calling both."""
    t = np.tan(0.5 * q)
    t2 = t * t
    r = 1.0 + t2
    np.divide(1.0, r, out=r)
    s = t + t
    s *= r
    np.subtract(1.0, t2, out=t2)
    t2 *= r
    return s, t2


def _sincos_small(d: Array) -> tuple[Array, Array]:
    """sin and cos of small angles ``d`` (rad): Taylor series where |d| <= 0.25 (the
    first term left out is below 1e-17; fewer terms where |d| <= 0.005 or 0.001),
    numpy's functions otherwise."""
    largest = max(float(d.max()), -float(d.min())) if d.size else 0.0
    if largest > 0.25:
        return np.sin(d), np.cos(d)
    d2 = d * d
    if largest <= 1e-3:  # next terms d^5/120 < 1e-17, d^6/720 < 2e-21
        sin = d2 * d
        sin *= -1 / 6
        sin += d
        cos = d2 * (1 / 24)
        cos -= 0.5
        cos *= d2
        cos += 1.0
        return sin, cos
    if largest <= 0.005:  # next terms d^6/720, d^7/5040 < 2e-17
        return d * (1.0 - d2 * (1 / 6 - d2 / 120)), 1.0 - d2 * (0.5 - d2 / 24)
    cos = 1.0 - d2 * (0.5 - d2 * (1 / 24 - d2 * (1 / 720 - d2 * (1 / 40320 - d2 * (
        1 / 3628800 - d2 / 479001600)))))
    sin = d * (1.0 - d2 * (1 / 6 - d2 * (1 / 120 - d2 * (1 / 5040 - d2 * (
        1 / 362880 - d2 / 39916800)))))
    return sin, cos


def _sincos_small_each(d: Array) -> tuple[Array, Array]:
    """:func:`_sincos_small` decided per element: the longest series wherever |d| <= 0.25,
    numpy's functions elsewhere."""
    d2 = d * d
    cos = 1.0 - d2 * (0.5 - d2 * (1 / 24 - d2 * (1 / 720 - d2 * (1 / 40320 - d2 * (
        1 / 3628800 - d2 / 479001600)))))
    sin = d * (1.0 - d2 * (1 / 6 - d2 * (1 / 120 - d2 * (1 / 5040 - d2 * (
        1 / 362880 - d2 / 39916800)))))
    large = np.abs(d) > 0.25
    if large.any():
        sin[large], cos[large] = np.sin(d[large]), np.cos(d[large])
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
    n = gimbals.n
    k_v = np.asarray(k_v, dtype=float)
    x = np.array(x0, dtype=float)
    # Exact shapes: with three gimbals a per-axis (3,) gain would broadcast, per gimbal,
    # without an error, and be wrong.
    if k_v.shape != (3, n):
        raise ParameterError(f'k_v must have shape (3, {n}) (axis, gimbal), got {k_v.shape}: '
                             f'for one gain per axis use np.repeat(k[:, None], {n}, axis=1)')
    if x.shape != (6, n):
        raise ParameterError(f'x0 must have shape (6, {n}) (state, gimbal), got {x.shape}')
    plant = BatchPlant(gimbals, model)
    dt = 1.0 / rate_hz
    steps = int(round(duration * rate_hz))
    zero = np.zeros(n)
    laws = [LawBatch(law='velocity_feedback', k_v=k_v[j],
                     **{name: zero for name in TUNABLE if name != 'k_v'}) for j in range(3)]
    kept_t, kept_x = [0.0], [x.copy()]
    for k in range(1, steps + 1):
        raw = np.stack([law_output(law, x[j], x[3 + j], 0.0, 0.0)[0]   # the law, once
                        for j, law in enumerate(laws)])
        u = np.clip(raw, -torque_limit, torque_limit)
        x = plant.integrate_period(x, u, dt, substeps)
        if k % record_every == 0:
            kept_t.append(k * dt)
            kept_x.append(x.copy())
    return np.array(kept_t), np.stack(kept_x)


@dataclass(frozen=True)
class LawBatch:
    """One axis' law across a batch: the law is shared, every gain an array of shape
    (n,) in the units of :class:`irst_ros.core.control.Gains`."""

    law: str
    k_v: Array
    kp: Array
    ki: Array
    kd: Array
    setpoint: Array
    rate_setpoint: Array
    feedforward: Array

    @classmethod
    def of(cls, gains: Sequence[Any]) -> LawBatch:
        """The batch of ``gains`` (a sequence of Gains, one per gimbal, one law)."""
        laws = {g.law for g in gains}
        if len(laws) != 1:
            raise ParameterError(f'one law per axis across a batch, got {", ".join(sorted(laws))}')
        return cls(law=laws.pop(), **{name: np.array([getattr(g, name) for g in gains])
                                      for name in TUNABLE})


def closed_loop_run(gimbals: GimbalBatch, laws: Sequence[LawBatch], x0: Array, *,
                    dt: float, steps: int, substeps: int, model: str = 'paper',
                    torque_limit: Array, disturbance: Array | None = None,
                    faults: Any = None, max_rate: float = 0.0, observer: Any = None,
                    elementwise: bool = True) -> tuple[Array, Array]:
    """Run every gimbal's closed loop as the lockstep stack runs it.

    In each period k the laws read state k (with a fault's gyro bias), integrate and
    saturate at their limit exactly as :func:`irst_ros.core.control.control_step`; the
    plant zeroes a dropped command, clips to its limit (a fault's reduced one), adds the
    disturbance and holds the sum over the period. Each gimbal's run is independent of
    the others in the batch, to the bit (``BatchPlant(elementwise=True)``, unless
    ``elementwise=False``), so a campaign's sample does not depend on its chunk.

    Parameters
    ----------
    laws : azimuth, pitch, roll, each a :class:`LawBatch` over the n gimbals
    x0 : ndarray, shape (6, n) or (6,)
    dt : control period (s); steps : periods to run; substeps : RK4 steps per period
    torque_limit : ndarray, shape (n,)
        The motors' limit (N m), the laws' and the plant's.
    disturbance : ndarray, shape (steps, 3), or None
        External torque (N m) of each period, the same for every gimbal.
    faults : a :class:`irst_ros.core.faults.FaultSchedule`, or None
    max_rate : float
        The plant's ``safety.max_rate`` (rad/s; 0: none). A gimbal whose state stops being
        finite or whose rate passes it has diverged: the stack would stop it. Its state
        is frozen from then on.
    observer : object with ``add_state(k, x)`` and ``add_torque(motor, limits)``, or None
        Sees every state (6, n), k = 0 .. steps, and each period's motor torques (3, n).
    elementwise : as :class:`BatchPlant` takes it; False is a little faster, and each
        gimbal's result then depends on its batch within rounding.

    Returns
    -------
    x : ndarray, shape (6, n), the last state
    diverged_at : ndarray, shape (n,), the time (s) a gimbal diverged; NaN if it did not
    """
    n = gimbals.n
    if len(laws) != 3 or any(law.k_v.shape != (n,) for law in laws):
        raise ParameterError(f'closed_loop_run needs 3 laws of shape ({n},), one per axis')
    limit = np.broadcast_to(np.asarray(torque_limit, dtype=float), (n,))
    plant = BatchPlant(gimbals, model, elementwise=elementwise)
    x = np.array(np.broadcast_to(np.asarray(x0, dtype=float).reshape(6, -1), (6, n)))
    integral = np.zeros((3, n))
    cmd = np.empty((3, n))
    damping = (gimbals.c1, gimbals.c2, gimbals.c3)
    diverged_at = np.full(n, np.nan)
    # Per step only what can change: without faults, the gains, limits and bias stand.
    healthy = ((1.0,) * 3, (np.inf,) * 3, (0.0,) * 3, None)
    healthy_limits = np.stack([limit] * 3)
    integrates = [law.law != 'velocity_feedback' and bool(np.any(law.ki > 0.0))
                  for law in laws]
    bounded = bool(np.isfinite(limit).any())   # an unlimited motor clips nothing
    if observer is not None:
        observer.add_state(0, x)
    with np.errstate(invalid='ignore', over='ignore'):
        for k in range(steps):
            gain, fault_limit, bias, _ = faults.at(k) if faults else healthy
            for j, law in enumerate(laws):
                q, qd = x[j], x[3 + j] + bias[j] if bias[j] else x[3 + j]
                raw, error, ki = law_output(law, q, qd, integral[j], damping[j])
                torque = np.minimum(np.maximum(raw, -limit), limit) if bounded else raw
                if integrates[j]:
                    # Conditional integration, as control_step: not into the limit.
                    held = (torque != raw) & (error * raw > 0.0)
                    integral[j] = np.where((ki > 0.0) & ~held, integral[j] + error * dt,
                                           integral[j])
                cmd[j] = torque * gain[j] if faults else torque
            if faults:
                limits = np.stack([np.minimum(limit, fault_limit[j]) for j in range(3)])
                motor = np.minimum(np.maximum(cmd, -limits), limits)
            else:   # the laws' own clip was the limit
                limits, motor = healthy_limits, cmd.copy()
            u = motor + disturbance[k][:, None] if disturbance is not None else motor
            new = plant.integrate_period(x, u, dt, substeps)
            tripped = ~np.all(np.isfinite(new), axis=0)
            if max_rate > 0.0:
                tripped |= np.any(np.abs(new[VELOCITY]) > max_rate, axis=0)
            if tripped.any():
                fresh = tripped & np.isnan(diverged_at)
                diverged_at[fresh] = (k + 1) * dt
            if not np.isnan(diverged_at).all():
                gone = ~np.isnan(diverged_at)
                new[:, gone] = x[:, gone]
            x = new
            if observer is not None:
                observer.add_torque(motor, limits)
                observer.add_state(k + 1, x)
    return x, diverged_at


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
