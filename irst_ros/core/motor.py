"""The motor and its amplifier: torque constant, current limit, current-loop bandwidth.

The loop commands torque (N m, on the same topics as ever); the amplifier turns it into
a current command ``i_cmd = tau_cmd / K_t``, clipped at the current limit (the
saturation is in current, and counted as such), and its current loop follows it as a
first-order lag of bandwidth ``f_c``:

    i(t) = i_cmd + (i(t0) - i_cmd) exp(-2 pi f_c (t - t0))      within a period,

exactly, whatever the integrator's substeps (the command is held over the period and
an ideal current loop rejects the back-EMF). The motor's torque is ``K_t i``. With
``bandwidth_hz`` 0 the current follows at once; with ``current_limit`` 0 it is not
limited. All off (both 0) is no motor model: the commanded torque is applied.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from irst_ros.core.params import ParameterError, axis_vector
from irst_ros.core.state import AXES

CURRENT_TOPIC = 'motor/current'
"""The plant's topic of the motor currents (sensor_msgs/JointState, effort: the current of
each axis at the state's time, A); only with the motor model on."""


@dataclass(frozen=True)
class Motor:
    """Per axis (azimuth, pitch, roll), tuples of three floats.

    Attributes
    ----------
    torque_constant : (3,) N m/A, > 0
    current_limit : (3,) A, >= 0 (0: no limit)
    bandwidth_hz : (3,) Hz, >= 0 (0: the current follows at once)
    """

    torque_constant: tuple[float, float, float] = (1.0, 1.0, 1.0)
    current_limit: tuple[float, float, float] = (0.0, 0.0, 0.0)
    bandwidth_hz: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ('torque_constant', 'current_limit', 'bandwidth_hz'):
            object.__setattr__(self, name, axis_vector(f'motor.{name}', getattr(self, name)))
        for axis, k in zip(AXES, self.torque_constant):
            if not k > 0.0:
                raise ParameterError(f'motor.torque_constant of {axis} must be > 0 N*m/A, '
                                     f'got {k}')
        for name in ('current_limit', 'bandwidth_hz'):
            for axis, v in zip(AXES, getattr(self, name)):
                if v < 0.0:
                    raise ParameterError(f'motor.{name} of {axis} must be >= 0 (0: none), '
                                         f'got {v}')

    @property
    def enabled(self) -> bool:
        """Whether any axis has a current limit or a current-loop lag."""
        return any(v > 0.0 for v in (*self.current_limit, *self.bandwidth_hz))

    @property
    def torque_limits(self) -> tuple[float, float, float]:
        """K_t i_max of each axis (N m); inf without a current limit."""
        return tuple(k * i if i > 0.0 else math.inf  # type: ignore[return-value]
                     for k, i in zip(self.torque_constant, self.current_limit))

    def current_command(self, torque: Sequence[float]) -> tuple[list[float], list[bool]]:
        """The amplifier's current commands (A) for torque commands (N m), clipped at
        the current limit, and which axes were clipped."""
        out, clipped = [], []
        for tau, k, limit in zip(torque, self.torque_constant, self.current_limit):
            i = float(tau) / k
            if limit > 0.0 and abs(i) > limit:
                out.append(math.copysign(limit, i))
                clipped.append(True)
            else:
                out.append(i)
                clipped.append(False)
        return out, clipped

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> Motor:
        """From the plant's ``motor.*`` parameters; raise ParameterError."""
        return cls(**{name: values[f'motor.{name}']
                      for name in ('torque_constant', 'current_limit', 'bandwidth_hz')})


__all__ = ['CURRENT_TOPIC', 'Motor']
