"""Bearing and seal friction: Coulomb and Stribeck, with sticking that is real.

Each axis has, beyond the gimbal's viscous damping ``c`` (which stays in the equation
of motion), a sliding friction of magnitude

    g(v) = T_c + (T_s - T_c) exp(-(v / v_s)^2)        (N m)

opposing the motion, with Coulomb torque ``T_c``, static (breakaway) torque
``T_s >= T_c`` and Stribeck velocity ``v_s`` (rad/s). An axis at rest *sticks*: its
rate is held at exactly zero, and the friction is whatever torque holds it there,
as long as that stays within ``T_s``. Above it the axis breaks away.

This is a stick/slip switch integrated with event location, not a smoothed sign
function, so a stuck axis does not creep. The modes (stuck, or sliding in a given
direction) stay fixed over each RK4 step; after a trial step the events are
checked, and the earliest one is located by regula falsi on the step length:

- a sliding axis whose rate reaches zero: there it sticks if the holding torque is
  within ``T_s``, else it slides on in the other direction;
- a stuck axis whose holding torque reaches ``T_s``: it breaks away in the direction
  the torque pushes it.

With several axes stuck the holding torques come from the coupled equation: the
stuck axes' accelerations are zero, so ``M_FF a_F = b_F`` for the free axes and the
stuck ones need ``f_K = M_KF a_F - b_K`` (``M q'' = b + f``).

The work the friction does is integrated with the state (by the same RK4 weights),
so an energy balance can be checked: E(t) - E(0) = int (F - c q') . q' dt + W_friction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from irst_ros.core.fast import FastPlant
from irst_ros.core.params import GimbalParams, ParameterError, axis_vector, real
from irst_ros.core.state import AXES

FRICTION_TOPIC = 'friction'
"""The plant's topic of friction torques (sensor_msgs/JointState, effort in N m), relative
to its namespace; published only with friction on."""

MAX_EVENTS_PER_SUBSTEP = 16
"""Stick and breakaway events handled in one RK4 substep before the rest of it is
taken in the modes reached (counted in :attr:`FrictionPlant.events_capped`)."""

EVENT_ITERATIONS = 60
"""Regula falsi (Illinois) iterations that locate an event within a substep."""

EVENT_TOLERANCE = 1e-13
"""Relative width of the substep fraction at which an event's location is accepted."""


@dataclass(frozen=True)
class Friction:
    """Per-axis friction (azimuth, pitch, roll), each a tuple of three floats.

    Attributes
    ----------
    coulomb : (3,) N m
        Sliding friction at rates well above the Stribeck velocity.
    static : (3,) N m
        Breakaway torque, >= coulomb; 0 with coulomb 0 is no friction on that axis.
    stribeck_velocity : (3,) rad/s
        How fast the friction falls from static to Coulomb as the rate grows.
    """

    coulomb: tuple[float, float, float] = (0.0, 0.0, 0.0)
    static: tuple[float, float, float] = (0.0, 0.0, 0.0)
    stribeck_velocity: tuple[float, float, float] = (0.01, 0.01, 0.01)

    def __post_init__(self) -> None:
        for name in ('coulomb', 'static', 'stribeck_velocity'):
            value = getattr(self, name)
            if len(value) != len(AXES):
                raise ParameterError(f'friction.{name} needs one value per axis '
                                     f'({", ".join(AXES)}), got {list(value)}')
            object.__setattr__(self, name, tuple(real(f'friction.{name}', v) for v in value))
        for axis, t_c, t_s, v_s in zip(AXES, self.coulomb, self.static, self.stribeck_velocity):
            if not (math.isfinite(t_c) and t_c >= 0.0):
                raise ParameterError(f'friction.coulomb of {axis} must be >= 0 N*m, got {t_c}')
            if not (math.isfinite(t_s) and t_s >= t_c):
                raise ParameterError(
                    f'friction.static of {axis} ({t_s} N*m) must be at least its Coulomb '
                    f'friction ({t_c} N*m): breakaway takes no less than sliding')
            if not (math.isfinite(v_s) and v_s > 0.0):
                raise ParameterError(f'friction.stribeck_velocity of {axis} must be > 0 '
                                     f'rad/s, got {v_s}')

    @property
    def enabled(self) -> bool:
        """Whether any axis has friction."""
        return any(t > 0.0 for t in self.static)

    @property
    def axes(self) -> tuple[str, ...]:
        """The axes with friction (static torque above 0)."""
        return tuple(a for a, t in zip(AXES, self.static) if t > 0.0)

    def sliding(self, axis: int, rate: float) -> float:
        """Magnitude g(rate) (N m) of the sliding friction of axis ``axis`` (0, 1, 2)."""
        t_c, t_s = self.coulomb[axis], self.static[axis]
        v = rate / self.stribeck_velocity[axis]
        return t_c + (t_s - t_c) * math.exp(-v * v)

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> Friction:
        """From the plant's ``friction.*`` parameters; raise ParameterError."""
        return cls(**{name: axis_vector(f'friction.{name}', values[f'friction.{name}'])
                      for name in ('coulomb', 'static', 'stribeck_velocity')})


def _solve(m: Sequence[Sequence[float]], b: Sequence[float], free: Sequence[int]
           ) -> tuple[list[float], list[float]]:
    """Accelerations with the axes not in ``free`` held (a = 0), and the torque each
    held axis needs: ``M_FF a_F = b_F``, ``f_K = M_KF a_F - b_K``. ``m`` (3, 3)."""
    n = len(free)
    a = [0.0, 0.0, 0.0]
    if n == 3:
        (m11, m12, m13), (_, m22, m23), (_, _, m33) = m
        det = (m11 * (m22 * m33 - m23 * m23) - m12 * (m12 * m33 - m23 * m13)
               + m13 * (m12 * m23 - m22 * m13))
        a[0] = (b[0] * (m22 * m33 - m23 * m23) - m12 * (b[1] * m33 - m23 * b[2])
                + m13 * (b[1] * m23 - m22 * b[2])) / det
        a[1] = (m11 * (b[1] * m33 - m23 * b[2]) - b[0] * (m12 * m33 - m23 * m13)
                + m13 * (m12 * b[2] - b[1] * m13)) / det
        a[2] = (m11 * (m22 * b[2] - b[1] * m23) - m12 * (m12 * b[2] - b[1] * m13)
                + b[0] * (m12 * m23 - m22 * m13)) / det
    elif n == 2:
        i, j = free
        det = m[i][i] * m[j][j] - m[i][j] * m[j][i]
        a[i] = (b[i] * m[j][j] - m[i][j] * b[j]) / det
        a[j] = (m[i][i] * b[j] - m[j][i] * b[i]) / det
    elif n == 1:
        i = free[0]
        a[i] = b[i] / m[i][i]
    hold = [0.0, 0.0, 0.0]
    for k in range(3):
        if k not in free:
            hold[k] = sum(m[k][f] * a[f] for f in free) - b[k]
    return a, hold


class FrictionPlant:
    """RK4 of ``M(q) q'' + N(q, q') + P(q) = F + f`` with the friction ``f`` of
    :class:`Friction`, stick and slip located as events.

    The same interface as :class:`irst_ros.core.fast.FastPlant` (:meth:`step`), and
    modes that persist from one control period to the next: :attr:`stuck`, the
    friction torques :attr:`friction_torque` after the last step (N m, (3,)), and the
    work the friction has done since :meth:`reset`, :attr:`friction_work` (J, <= 0).
    """

    def __init__(self, p: GimbalParams, friction: Friction, model: str = 'paper') -> None:
        self.params = p
        self.friction = friction
        self._eq = FastPlant(p, model)
        self._on = [t > 0.0 for t in friction.static]
        self.reset()

    def reset(self) -> None:
        """Forget the modes and the friction work (the next step starts sliding or,
        at rest, stuck where the holding torque allows)."""
        self.stuck = [False, False, False]
        self.direction = [0.0, 0.0, 0.0]   # of sliding axes: sign of the rate's motion
        self.friction_torque = [0.0, 0.0, 0.0]
        self.friction_work = 0.0
        self.events = 0
        self.events_capped = 0
        self._last_key: tuple[float, ...] = ()
        self._last: tuple[list[float], list[float], list[float]] = ([], [], [])

    # -- the equation in the current modes --------------------------------------

    def _matrix(self, q2: float, q3: float, w1: float, w2: float, w3: float,
                u: Sequence[float]) -> tuple[list[list[float]], list[float]]:
        m11, m12, m13, m22, m33, b1, b2, b3 = self._eq.terms(q2, q3, w1, w2, w3, *u)
        return [[m11, m12, m13], [m12, m22, 0.0], [m13, 0.0, m33]], [b1, b2, b3]

    def _forces(self, w: Sequence[float]) -> list[float]:
        """Sliding friction of every axis not stuck, in its current direction."""
        f = [0.0, 0.0, 0.0]
        for i in range(3):
            if self._on[i] and not self.stuck[i]:
                d = self.direction[i] or math.copysign(1.0, w[i])
                f[i] = -d * self.friction.sliding(i, w[i])
        return f

    def _accel(self, x: Sequence[float], u: Sequence[float]
               ) -> tuple[list[float], list[float], list[float]]:
        """Accelerations (rad/s^2), friction torques (N m) and the stuck axes' holding
        torques at state ``x`` (6,), in the current modes. The last answer is kept: the
        end of one step is where the next starts."""
        if not any(self.stuck):
            # Friction is then a known torque: the ideal plant's own solve.
            f = self._forces(x[3:6])
            a = self._eq._deriv(x[1], x[2], x[3], x[4], x[5],
                                u[0] + f[0], u[1] + f[1], u[2] + f[2])[3:]
            return list(a), f, [0.0, 0.0, 0.0]
        key = (*x, *u, *self.stuck, *self.direction)
        if key == self._last_key:
            return self._last
        m, b = self._matrix(x[1], x[2], x[3], x[4], x[5], u)
        f = self._forces(x[3:6])
        free = [i for i in range(3) if not self.stuck[i]]
        a, hold = _solve(m, [b[i] + f[i] for i in range(3)], free)
        for i in range(3):
            if self.stuck[i]:
                f[i] = hold[i]
        self._last_key, self._last = key, (a, f, hold)
        return a, f, hold

    def _rk4(self, x: Sequence[float], u: Sequence[float], h: float
             ) -> tuple[list[float], float]:
        """One RK4 step of length ``h`` in the current modes: the state and the work
        of the friction over it (J)."""
        def deriv(xs: Sequence[float]) -> tuple[list[float], float]:
            a, f, _ = self._accel(xs, u)
            rates = [0.0 if self.stuck[i] else xs[3 + i] for i in range(3)]
            return [*rates, *a], sum(fi * wi for fi, wi in zip(f, rates))

        k1, p1 = deriv(x)
        k2, p2 = deriv([xi + 0.5 * h * ki for xi, ki in zip(x, k1)])
        k3, p3 = deriv([xi + 0.5 * h * ki for xi, ki in zip(x, k2)])
        k4, p4 = deriv([xi + h * ki for xi, ki in zip(x, k3)])
        h6 = h / 6.0
        out = [xi + h6 * (a + 2.0 * (b + c) + d) for xi, a, b, c, d in zip(x, k1, k2, k3, k4)]
        for i in range(3):
            if self.stuck[i]:
                out[3 + i] = 0.0
        return out, h6 * (p1 + 2.0 * (p2 + p3) + p4)

    # -- events -------------------------------------------------------------------

    def _margins(self, x: Sequence[float], u: Sequence[float]) -> list[float]:
        """Per axis, a quantity that is > 0 while the mode holds: the rate along the
        direction of a sliding axis, the static torque left of a stuck one."""
        hold = self._accel(x, u)[2] if any(self.stuck) else (0.0, 0.0, 0.0)
        out = []
        for i in range(3):
            if not self._on[i]:
                out.append(math.inf)
            elif self.stuck[i]:
                out.append(self.friction.static[i] - abs(hold[i]))
            else:
                out.append(self.direction[i] * x[3 + i] if self.direction[i] else math.inf)
        return out

    def _settle(self, x: list[float], u: Sequence[float]) -> None:
        """Decide the modes at ``x``: an axis at rest (or whose rate just reached zero)
        sticks if its holding torque allows, and every stuck axis whose holding torque
        exceeds ``T_s`` breaks away, one at a time (the largest excess first)."""
        for i in range(3):
            if self._on[i] and not self.stuck[i] and x[3 + i] == 0.0:
                self.stuck[i] = True
        while any(self.stuck):
            _, _, hold = self._accel(x, u)
            excess = [abs(hold[i]) / self.friction.static[i] if self.stuck[i] else 0.0
                      for i in range(3)]
            worst = max(range(3), key=lambda i: excess[i])
            if excess[worst] <= 1.0:
                break
            self.stuck[worst] = False
            # The holding torque opposes the push: the axis moves against it.
            self.direction[worst] = -math.copysign(1.0, hold[worst])
        for i in range(3):
            if self._on[i] and not self.stuck[i] and x[3 + i] != 0.0:
                self.direction[i] = math.copysign(1.0, x[3 + i])

    def _locate(self, x: Sequence[float], u: Sequence[float], h: float, axis: int,
                start: float, end: float) -> float:
        """Fraction of the step ``h`` at which axis ``axis``' margin reaches zero,
        from its value ``start`` (> 0, or 0 on leaving a boundary) at 0 and ``end``
        (<= 0) at 1: Illinois regula falsi on the step length."""
        lo, hi, f_lo, f_hi = 0.0, 1.0, start, end
        side = 0
        for _ in range(EVENT_ITERATIONS):
            if f_lo <= 0.0:  # leaving a boundary (rate 0): bisect until inside
                mid = 0.5 * (lo + hi)
            else:
                mid = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
            trial, _ = self._rk4(x, u, mid * h)
            f_mid = self._margins(trial, u)[axis]
            if f_mid > 0.0:
                lo, f_lo = mid, f_mid
                if side == 1:
                    f_hi *= 0.5
                side = 1
            else:
                hi, f_hi = mid, f_mid
                if side == -1 and f_lo > 0.0:
                    f_lo *= 0.5
                side = -1
            if hi - lo <= EVENT_TOLERANCE:
                break
        return hi

    def _substep(self, x: list[float], u: Sequence[float], h: float) -> list[float]:
        remaining = h
        for _ in range(MAX_EVENTS_PER_SUBSTEP):
            self._settle(x, u)
            trial, work = self._rk4(x, u, remaining)
            end = self._margins(trial, u)
            # A stuck axis holds up to T_s inclusive (as in _settle); a sliding one has
            # stopped once its rate along its direction is no longer positive.
            hits = [i for i in range(3) if (end[i] < 0.0 if self.stuck[i] else end[i] <= 0.0)]
            if not hits:
                self.friction_work += work
                return trial
            start = self._margins(x, u)
            fractions = {i: self._locate(x, u, remaining, i, start[i], end[i]) for i in hits}
            axis = min(fractions, key=fractions.get)  # type: ignore[arg-type]
            taken = fractions[axis] * remaining
            x, work = self._rk4(x, u, taken)
            self.friction_work += work
            self.events += 1
            if not self.stuck[axis]:
                x[3 + axis] = 0.0          # the rate reached zero: exactly, so it may stick
            remaining -= taken
            if remaining <= 0.0:
                return x
        self.events_capped += 1
        trial, work = self._rk4(x, u, remaining)
        self.friction_work += work
        return trial

    def step(self, x: Sequence[float], u: Sequence[float], dt: float,
             substeps: int) -> list[float]:
        """Advance one control period ``dt`` (s) with torques ``u`` (N m) held.

        ``x`` (6,): [q, q'] (rad, rad/s). Returns the state after the period, floats.
        """
        state = [float(v) for v in x]
        torques = [float(v) for v in u]
        h = dt / substeps
        for _ in range(substeps):
            state = self._substep(state, torques, h)
        self._settle(state, torques)
        _, self.friction_torque, _ = self._accel(state, torques)
        return state


__all__ = ['FRICTION_TOPIC', 'Friction', 'FrictionPlant']
