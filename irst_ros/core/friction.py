"""Bearing and seal friction: Coulomb and Stribeck, with sticking that is real.

Each axis has, beyond the gimbal's viscous damping ``c`` (which stays in the equation
of motion), a sliding friction of magnitude

    g(v) = T_c + (T_s - T_c) exp(-(v / v_s)^2)        (N m)

opposing the motion, with Coulomb torque ``T_c``, static (breakaway) torque
``T_s >= T_c`` and Stribeck velocity ``v_s`` (rad/s). An axis at rest *sticks*: its
rate is held at exactly zero, and the friction is whatever torque holds it there,
as long as that stays within ``T_s``. Above it the axis breaks away.

:class:`irst_ros.core.servo.ServoPlant` integrates it. This is a stick/slip switch
integrated with event location, not a smoothed sign function, so a stuck axis does
not creep. The modes (stuck, or sliding in a given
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

from irst_ros.core.params import ParameterError, axis_vector, real
from irst_ros.core.state import AXES

FRICTION_TOPIC = 'friction'
"""The plant's topic of friction torques (sensor_msgs/JointState, effort in N m), relative
to its namespace; published only with friction on."""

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

    def scaled(self, factor: Sequence[float]) -> Friction:
        """This friction with each axis' Coulomb and static torques times ``factor``
        (3,), a fault's increase; the Stribeck velocities stay."""
        return Friction(coulomb=tuple(c * f for c, f in zip(self.coulomb, factor)),
                        static=tuple(t * f for t, f in zip(self.static, factor)),
                        stribeck_velocity=self.stribeck_velocity)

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


def solve_held(m: Sequence[Sequence[float]], b: Sequence[float], free: Sequence[int]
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


__all__ = ['FRICTION_TOPIC', 'Friction']
