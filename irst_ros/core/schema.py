"""Each node's parameters declared once: name, type, range, description (SI units).

A node's list of :class:`ParamSpec` is the one statement of its parameters. The ROS layer
builds the parameter descriptors rclpy enforces from it (:mod:`irst_ros.ros.params`),
``--help`` prints it, and :func:`check_values` applies the same types and ranges to a
whole configuration wherever one is built (a node at start-up and on every change, or
the core from ``config/`` files, with no ROS at all), so the frozen configs' own
validators keep only what no range can say (one value against another). Defaults come
from ``config/gimbal.yaml``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, Mapping, Sequence

from irst_ros.core.params import GimbalParams
from irst_ros.errors import ConfigError, ParameterError, is_real

KINDS = ('double', 'integer', 'string', 'bool', 'double_array', 'string_array')


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name, description with unit, range (inclusive) and mutability."""

    name: str
    description: str
    lo: float | None = None
    hi: float | None = None
    read_only: bool = False
    kind: str = 'double'
    """One of :data:`KINDS`."""

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f'{self.name}: kind must be one of {", ".join(KINDS)}, '
                             f'got {self.kind!r}')

    def coerce(self, value: Any) -> Any:
        """Return a config-file ``value`` as this parameter's type (``2`` -> ``2.0``)."""
        try:
            if self.kind == 'double' and not isinstance(value, bool):
                return float(value)
            if self.kind == 'integer' and math.isfinite(value) and float(value) == int(value):
                return int(value)
            if self.kind == 'double_array':
                return [float(v) for v in value]
            if self.kind == 'string_array' and all(isinstance(v, str) for v in value):
                return list(value)
            if self.kind == 'string' and isinstance(value, str):
                return value
            if self.kind == 'bool' and isinstance(value, bool):
                return value
        except (TypeError, ValueError):
            pass
        raise ConfigError(f'parameter {self.name!r} must be of type {self.kind}, got {value!r}')

    def why_not(self, value: Any) -> str | None:
        """Why ``value`` is not a value of this parameter (type or range), or None."""
        if self.kind in ('double', 'integer'):
            whole = self.kind == 'integer'
            if not is_real(value) or math.isnan(value) or (
                    whole and not (math.isfinite(value) and value == int(value))):
                return (f'{self.name} must be {"a whole number" if whole else "a number"}, '
                        f'got {value!r}')
            lo = -math.inf if self.lo is None else self.lo
            hi = math.inf if self.hi is None else self.hi
            if not lo <= value <= hi:
                return f'{self.name} = {value:g} is outside [{lo:g}, {hi:g}]'
            return None
        if self.kind == 'bool':
            return None if isinstance(value, bool) else \
                f'{self.name} must be true or false, got {value!r}'
        if self.kind == 'string':
            return None if isinstance(value, str) else \
                f'{self.name} must be a string, got {value!r}'
        if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
            return f'{self.name} must be a list, got {value!r}'   # array.array is one
        if self.kind == 'string_array':
            return None if all(isinstance(v, str) for v in value) else \
                f'{self.name} must be a list of strings, got {value!r}'
        if not all(is_real(v) for v in value):
            return f'{self.name} must be a list of numbers, got {value!r}'
        return None


def check_values(values: Mapping[str, Any], specs: Sequence[ParamSpec]) -> None:
    """Raise ParameterError naming the first parameter of ``specs`` that ``values`` lacks
    or holds a value of the wrong type or out of its range; the one range check."""
    for spec in specs:
        if spec.name not in values:
            raise ParameterError(f'missing parameter {spec.name!r}')
        why = spec.why_not(values[spec.name])
        if why is not None:
            raise ParameterError(why)


def gimbal_specs() -> list[ParamSpec]:
    """Return the ``gimbal.*`` specs, built from :class:`GimbalParams` field metadata."""
    specs = []
    for f in fields(GimbalParams):
        m = f.metadata
        lower = 'positive' if m['positive'] else 'non-negative'
        specs.append(ParamSpec(
            name=f'gimbal.{f.name}', description=f'{m["description"]} ({m["unit"]}, {lower})',
            lo=m['min'], hi=m['max']))
    return specs


RATE_RANGE_HZ = (1.0, 1.0e5)
"""The control rates a stack may run at (Hz)."""

SHARED_SPECS = [
    *gimbal_specs(),
    ParamSpec('model', 'dynamics variant: paper (eq 13 as derived) or exact (C turns with q3)',
              kind='string'),
    ParamSpec('mode', 'time mode: lockstep (plant publishes /clock) or realtime',
              read_only=True, kind='string'),
    ParamSpec('rate_hz', 'control and publish rate (Hz)', *RATE_RANGE_HZ, read_only=True),
    ParamSpec('torque_limit', 'motor torque limit of each axis (N*m)', 1e-6, 1.0e4),
]
"""Parameters every node of the stack reads from the ``/**`` section of the defaults."""

ANSWER_READERS = ParamSpec(
    'answer_readers', 'hold the answers until this many of their readers have matched (the '
    'plant, and a recorder: the stack plan counts them; 0: never hold)', 0, 1000,
    read_only=True, kind='integer')
"""An answering node's (controller, disturbance) start-up hold: see irst_ros.ros.answers."""

HARDWARE_SPECS = [
    ParamSpec('hardware.motor_bandwidth_hz', "the plant's current-loop bandwidth of each "
              'axis in the loop analysis (Hz; 0: none; the plan sets it)', kind='double_array'),
    ParamSpec('hardware.gyro_bandwidth_hz', "the plant's gyro bandwidth of each axis in the "
              'loop analysis (Hz; 0: none; the plan sets it with the sensors on)',
              kind='double_array'),
    ParamSpec('hardware.gyro_delay_periods', "the plant's gyro delay in the sampled loop "
              'analysis (control periods)', 0, 1000, kind='integer'),
]
"""The plant's linear hardware, for the nodes that analyse the loop (monitor, gate)."""


def named_figures(names: Sequence[str], values: Sequence[float], what: str
                  ) -> dict[str, float]:
    """A message's numbers by the names of its layout (``names``, in order), as floats;
    ValueError naming ``what`` and its layout when the count does not fit."""
    if len(values) != len(names):
        raise ValueError(f'{what} has {len(names)} figures ({", ".join(names[:3])}, ...), '
                         f'got {len(values)}')
    return dict(zip(names, (float(v) for v in values)))
