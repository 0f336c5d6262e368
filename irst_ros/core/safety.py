"""What the plant does when its inputs or its state go wrong, as pure functions.

- A lost controller (realtime): an axis whose newest command is older than the
  command timeout gets the safe torque instead of the stale command.
- Divergence: once a rate passes ``max_rate`` (or the state stops being finite) the
  plant latches a safety stop and applies the safe torque on every motor.

The safe torque is ``zero`` (motors off) or ``brake``: -brake_gain * q' per axis, N m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from irst_ros.core.params import real
from irst_ros.core.state import AXES, VELOCITY
from irst_ros.errors import ParameterError

SAFE_TORQUES = ('zero', 'brake')


@dataclass(frozen=True)
class SafetyConfig:
    """Safety settings (SI: s, N m s/rad, rad/s)."""

    command_timeout: float   # realtime: commands older than this are lost; 0 disables
    torque: str              # 'zero' or 'brake'
    brake_gain: float        # N m s/rad, for 'brake'
    max_rate: float          # rad/s; |q'| above it trips the safety stop; 0 disables

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> SafetyConfig:
        """Build from ``safety.*`` parameters; raise ParameterError naming the bad one."""
        torque = values['safety.torque']
        if torque not in SAFE_TORQUES:
            raise ParameterError(f'safety.torque must be one of {", ".join(SAFE_TORQUES)}, '
                                 f'got {torque!r}')
        out = {}
        for name in ('command_timeout', 'brake_gain', 'max_rate'):
            out[name] = real(f'safety.{name}', values[f'safety.{name}'])
            if out[name] < 0:
                raise ParameterError(f'safety.{name} must be >= 0, got {out[name]}')
        return cls(torque=str(torque), **out)


def safe_torque(cfg: SafetyConfig, rate: float) -> float:
    """The torque (N m) a motor applies when its command cannot be trusted."""
    return -cfg.brake_gain * rate if cfg.torque == 'brake' else 0.0


def stale_axes(last_ns: Sequence[int | None], now_ns: int, timeout_s: float) -> list[bool]:
    """Which axes' newest command (arrival, ns) is older than the timeout: their
    controller is lost. None (never heard from) is not lost: there was nothing to
    lose, and the command stays zero. A timeout of 0 disables the check.
    """
    if timeout_s <= 0.0:
        return [False] * len(last_ns)
    limit = int(timeout_s * 1e9)
    return [t is not None and now_ns - t > limit for t in last_ns]


def trip_reason(x: Sequence[float], max_rate: float) -> str | None:
    """Why state ``x`` (6,) [q, q'] must stop the gimbal, or None if it may go on."""
    if not all(math.isfinite(v) for v in x):
        return 'the state is no longer finite (the integration diverged)'
    if max_rate > 0.0:
        for axis, rate in zip(AXES, x[VELOCITY]):
            if abs(rate) > max_rate:
                return f'{axis} rate {rate:.4g} rad/s exceeds safety.max_rate {max_rate:g} rad/s'
    return None
