"""The plant with real servo hardware: friction, a motor, a moving base, together.

:class:`ServoPlant` integrates ``M(q) q'' + N + P + E = F + f`` by RK4 with

- ``f`` the friction of :mod:`irst_ros.core.friction`: sticking that is real, stick and
  breakaway events located within each substep;
- ``F`` the motor torques of :mod:`irst_ros.core.motor` (the current loop's exact
  response within the period) plus the disturbance;
- ``E`` the moving-base terms of :mod:`irst_ros.core.base`, with the base's motion at
  each stage time.

Each is optional; with all off, use :class:`irst_ros.core.fast.FastPlant` (the plant's
integrator choice, :func:`irst_ros.core.plant_config.integrator_for`).

Events: the modes (stuck, or sliding in a direction) stay fixed over each RK4 step;
after a trial step the events are checked, and the earliest one is located by
Illinois regula falsi on the step length. A sliding axis whose rate reaches zero
sticks if its holding torque is within ``T_s``, else slides on the other way; a
stuck axis whose holding torque reaches ``T_s`` breaks away in the direction it is
pushed. With several axes stuck the holding torques come from the coupled equation:
the stuck axes' accelerations are zero, ``M_FF a_F = b_F`` for the free ones, and the
stuck ones need ``f_K = M_KF a_F - b_K``. The work the friction does is integrated
with the state (the same RK4 weights).
"""

from __future__ import annotations

import math
from typing import Sequence

from irst_ros.core import _base_terms
from irst_ros.core.base import BaseMotion, camera_rate, los_attitude, los_rates
from irst_ros.core.fast import FastPlant
from irst_ros.core.friction import Friction, solve_held
from irst_ros.core.motor import Motor
from irst_ros.core.params import GimbalParams, check_model

MAX_EVENTS_PER_SUBSTEP = 16
"""Stick and breakaway events handled in one RK4 substep before the rest of it is
taken in the modes reached (counted in :attr:`ServoPlant.events_capped`)."""

EVENT_ITERATIONS = 60
"""Regula falsi (Illinois) iterations that locate an event within a substep."""

EVENT_TOLERANCE = 1e-13
"""Width of the substep fraction at which an event's location is accepted."""


class ServoPlant:
    """RK4 of the gimbal with friction, a motor and a moving base, each optional.

    :meth:`step` advances one control period. State that persists from period to
    period, read after a step:

    - friction: :attr:`stuck` (3,), :attr:`friction_torque` (N m, (3,)),
      :attr:`friction_work` since :meth:`reset` (J, <= 0), :attr:`events`;
    - motor: :attr:`current` (A, (3,)), :attr:`current_saturated` (3,) for the last
      period's commands;
    - moving base: :attr:`los` (heading, elevation, roll in inertial space, rad; the
      heading unwrapped) and :attr:`los_rate` (rad/s).
    """

    def __init__(self, p: GimbalParams, model: str = 'paper', *,
                 friction: Friction = Friction(), base: BaseMotion = BaseMotion(),
                 motor: Motor = Motor()) -> None:
        self.params, self.model = p, check_model(model)
        self.friction, self.base, self.motor = friction, base, motor
        self._eq = FastPlant(p, model)
        self._on = [t > 0.0 for t in friction.static]
        self._moving = base.enabled
        self._terms = (_base_terms.base_terms_exact if model == 'exact'
                       else _base_terms.base_terms_paper)
        self._rate = [2.0 * math.pi * f for f in motor.bandwidth_hz]
        self.los, self.los_rate = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
        self.reset()

    def set_friction(self, friction: Friction) -> None:
        """Change the friction from the next step on, keeping the modes (a fault's
        increase: a stuck axis stays stuck; :meth:`reset` is not called). An axis must
        keep having friction or not having it."""
        if [t > 0.0 for t in friction.static] != self._on:
            raise ValueError('set_friction may scale the friction, not add or remove it '
                             'on an axis')
        self.friction = friction
        self._last_key = ()

    def reset(self, x: Sequence[float] | None = None, t: float = 0.0) -> None:
        """Forget the friction modes and work, the motor currents, and (with ``x``, the
        state at time ``t``) observe the line of sight afresh."""
        self.stuck = [False, False, False]
        self.direction = [0.0, 0.0, 0.0]   # of sliding axes: sign of the rate's motion
        self.friction_torque = [0.0, 0.0, 0.0]
        self.friction_work = 0.0
        self.events = 0
        self.events_capped = 0
        self.current = [0.0, 0.0, 0.0]
        self.current_saturated = [False, False, False]
        self._last_key: tuple[float, ...] = ()
        self._last: tuple[list[float], list[float], list[float]] = ([], [], [])
        if x is not None and self._moving:
            self.los = [0.0, 0.0, 0.0]
            self._observe(x, t, unwrap=False)

    # -- the torques at an instant ----------------------------------------------

    def _begin(self, command: Sequence[float], disturbance: Sequence[float],
               t0: float) -> None:
        """Fix the period's inputs: the torque or current commands and the disturbance."""
        self._t0 = t0
        self._disturbance = [float(v) for v in disturbance]
        if self.motor.enabled:
            self._i_cmd, self.current_saturated = self.motor.current_command(command)
            self._i0 = list(self.current)
            self._command = [0.0, 0.0, 0.0]
        else:
            self._command = [float(v) for v in command]

    def _currents(self, t: float) -> list[float]:
        s = t - self._t0
        return [c + (i0 - c) * math.exp(-r * s) if r > 0.0 else c
                for c, i0, r in zip(self._i_cmd, self._i0, self._rate)]

    def _torque(self, x: Sequence[float], t: float,
                motion: Sequence[float] | None = None) -> list[float]:
        """Motor torque + disturbance - base terms E at state ``x`` and time ``t`` (N m);
        ``motion``: the base's at ``t`` (omega_b, omega_b'), when known."""
        if self.motor.enabled:
            u = [k * i + d for k, i, d in zip(self.motor.torque_constant, self._currents(t),
                                              self._disturbance)]
        else:
            u = [c + d for c, d in zip(self._command, self._disturbance)]
        if self._moving:
            if motion is None:
                motion = self.base.rates(t)
            e = self._terms(self.params, x[0], x[1], x[2], x[3], x[4], x[5], *motion)
            u = [ui - ei for ui, ei in zip(u, e)]
        return u

    # -- the equation in the current modes --------------------------------------

    def _forces(self, w: Sequence[float]) -> list[float]:
        """Sliding friction of every axis not stuck, in its current direction."""
        f = [0.0, 0.0, 0.0]
        for i in range(3):
            if self._on[i] and not self.stuck[i]:
                d = self.direction[i] or math.copysign(1.0, w[i])
                f[i] = -d * self.friction.sliding(i, w[i])
        return f

    def _accel(self, x: Sequence[float], t: float, motion: Sequence[float] | None = None
               ) -> tuple[list[float], list[float], list[float]]:
        """Accelerations (rad/s^2), friction torques (N m) and the stuck axes' holding
        torques at state ``x`` (6,) and time ``t``, in the current modes. The last answer
        is kept: the end of one step is where the next starts."""
        u = self._torque(x, t, motion)
        if not any(self.stuck):
            # Friction is then a known torque: the ideal plant's own solve.
            f = self._forces(x[3:6])
            a = self._eq.accelerations(x[1], x[2], x[3], x[4], x[5],
                                       u[0] + f[0], u[1] + f[1], u[2] + f[2])
            return list(a), f, [0.0, 0.0, 0.0]
        key = (*x, *u, *self.stuck, *self.direction)
        if key == self._last_key:
            return self._last
        m11, m12, m13, m22, m33, b1, b2, b3 = self._eq.terms(x[1], x[2], x[3], x[4], x[5], *u)
        f = self._forces(x[3:6])
        free = [i for i in range(3) if not self.stuck[i]]
        a, hold = solve_held([[m11, m12, m13], [m12, m22, 0.0], [m13, 0.0, m33]],
                             [b1 + f[0], b2 + f[1], b3 + f[2]], free)
        for i in range(3):
            if self.stuck[i]:
                f[i] = hold[i]
        self._last_key, self._last = key, (a, f, hold)
        return a, f, hold

    def _rk4(self, x: Sequence[float], t: float, h: float,
             motion: Sequence[Sequence[float] | None] | None = None
             ) -> tuple[list[float], float]:
        """One RK4 step of length ``h`` from time ``t`` in the current modes: the state
        and the work of the friction over it (J). ``motion``: the base's at the three
        stage times, when known."""
        half = 0.5 * h
        times = (t, t + half, t + h)
        if motion is None:   # the base's motion at the three stage times, in one go
            motion = self.base.motion_at(times) if self._moving else (None, None, None)

        def deriv(xs: Sequence[float], k: int) -> tuple[list[float], float]:
            a, f, _ = self._accel(xs, times[k], motion[k])
            rates = [0.0 if self.stuck[i] else xs[3 + i] for i in range(3)]
            return [*rates, *a], sum(fi * wi for fi, wi in zip(f, rates))

        k1, p1 = deriv(x, 0)
        k2, p2 = deriv([xi + half * ki for xi, ki in zip(x, k1)], 1)
        k3, p3 = deriv([xi + half * ki for xi, ki in zip(x, k2)], 1)
        k4, p4 = deriv([xi + h * ki for xi, ki in zip(x, k3)], 2)
        h6 = h / 6.0
        out = [xi + h6 * (a + 2.0 * (b + c) + d) for xi, a, b, c, d in zip(x, k1, k2, k3, k4)]
        for i in range(3):
            if self.stuck[i]:
                out[3 + i] = 0.0
        return out, h6 * (p1 + 2.0 * (p2 + p3) + p4)

    # -- events -------------------------------------------------------------------

    def _margins(self, x: Sequence[float], t: float) -> list[float]:
        """Per axis, a quantity that is > 0 while the mode holds: the rate along the
        direction of a sliding axis, the static torque left of a stuck one."""
        hold = self._accel(x, t)[2] if any(self.stuck) else (0.0, 0.0, 0.0)
        out = []
        for i in range(3):
            if not self._on[i]:
                out.append(math.inf)
            elif self.stuck[i]:
                out.append(self.friction.static[i] - abs(hold[i]))
            else:
                out.append(self.direction[i] * x[3 + i] if self.direction[i] else math.inf)
        return out

    def _settle(self, x: list[float], t: float) -> None:
        """Decide the modes at ``x``: an axis at rest (or whose rate just reached zero)
        sticks if its holding torque allows, and every stuck axis whose holding torque
        exceeds ``T_s`` breaks away, one at a time (the largest excess first)."""
        for i in range(3):
            if self._on[i] and not self.stuck[i] and x[3 + i] == 0.0:
                self.stuck[i] = True
        while any(self.stuck):
            _, _, hold = self._accel(x, t)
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

    def _locate(self, x: Sequence[float], t: float, h: float, axis: int,
                start: float, end: float) -> float:
        """Fraction of the step ``h`` from time ``t`` at which axis ``axis``' margin
        reaches zero, from its value ``start`` (> 0, or 0 on leaving a boundary) at 0
        and ``end`` (<= 0) at 1: Illinois regula falsi on the step length."""
        lo, hi, f_lo, f_hi = 0.0, 1.0, start, end
        side = 0
        for _ in range(EVENT_ITERATIONS):
            if f_lo <= 0.0:  # leaving a boundary (rate 0): bisect until inside
                mid = 0.5 * (lo + hi)
            else:
                mid = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
            trial, _ = self._rk4(x, t, mid * h)
            f_mid = self._margins(trial, t + mid * h)[axis]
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

    def _substep(self, x: list[float], t: float, h: float,
                 motion: Sequence[Sequence[float] | None]) -> list[float]:
        if not any(self._on):   # no friction: no modes, no events
            return self._rk4(x, t, h, motion)[0]
        remaining, end_t = h, t + h
        for _ in range(MAX_EVENTS_PER_SUBSTEP):
            self._settle(x, t)
            trial, work = self._rk4(x, t, remaining, motion if remaining == h else None)
            end = self._margins(trial, end_t)
            # A stuck axis holds up to T_s inclusive (as in _settle); a sliding one has
            # stopped once its rate along its direction is no longer positive.
            hits = [i for i in range(3) if (end[i] < 0.0 if self.stuck[i] else end[i] <= 0.0)]
            if not hits:
                self.friction_work += work
                return trial
            start = self._margins(x, t)
            fractions = {i: self._locate(x, t, remaining, i, start[i], end[i]) for i in hits}
            axis = min(fractions, key=fractions.get)  # type: ignore[arg-type]
            taken = fractions[axis] * remaining
            x, work = self._rk4(x, t, taken)
            self.friction_work += work
            self.events += 1
            if not self.stuck[axis]:
                x[3 + axis] = 0.0          # the rate reached zero: exactly, so it may stick
            remaining -= taken
            t += taken
            if remaining <= 0.0:
                return x
        self.events_capped += 1
        trial, work = self._rk4(x, t, remaining)
        self.friction_work += work
        return trial

    def _observe(self, x: Sequence[float], t: float, unwrap: bool = True,
                 motion: Sequence[float] | None = None) -> None:
        attitude = list(los_attitude(self.base.angles([t])[0], x[0:3]))
        if unwrap:   # the heading turns by whole revolutions while the azimuth scans
            attitude[0] += 2.0 * math.pi * round((self.los[0] - attitude[0]) / (2.0 * math.pi))
        self.los = attitude
        wb = (motion if motion is not None else self.base.rates(t))[:3]
        self.los_rate = list(los_rates(attitude, camera_rate(x[0:3], x[3:6], wb)))

    def step(self, x: Sequence[float], u: Sequence[float], dt: float, substeps: int,
             t0: float = 0.0, disturbance: Sequence[float] = (0.0, 0.0, 0.0)) -> list[float]:
        """Advance one control period ``dt`` (s) from time ``t0`` (s).

        ``x`` (6,): [q, q'] (rad, rad/s). ``u`` (3,): the torque commands (N m), through
        the motor when it is on (else applied as they are); ``disturbance`` (3,): torque
        (N m) applied directly. Returns the state after the period, floats.
        """
        state = [float(v) for v in x]
        self._begin(u, disturbance, t0)
        h = dt / substeps
        # The base's motion at every stage time of the period (and its end), in one go.
        motion: list = ([None] * (2 * substeps + 1) if not self._moving else
                        self.base.motion_at([t0 + 0.5 * h * j for j in range(2 * substeps + 1)]))
        for k in range(substeps):
            state = self._substep(state, t0 + k * h, h, motion[2 * k:2 * k + 3])
        t1 = t0 + dt
        if any(self._on):
            self._settle(state, t1)
            _, self.friction_torque, _ = self._accel(state, t1)
        if self.motor.enabled:
            self.current = self._currents(t1)
        if self._moving:
            self._observe(state, t1, motion=motion[-1])
        return state


__all__ = ['EVENT_ITERATIONS', 'EVENT_TOLERANCE', 'MAX_EVENTS_PER_SUBSTEP', 'ServoPlant']
