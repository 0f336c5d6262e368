"""Scheduled faults: what goes wrong, on which axis, from when to when.

One definition serves a stack scenario (the plant's ``faults.*`` parameters) and a
Monte Carlo campaign (its ``faults:`` list), and :class:`FaultSchedule` says, for each
control period, what the faults do:

``dropout``
    The axis' motor command is lost: its motor gives 0 N m for ``start <= t < end``.
    The law does not know and runs on.
``gyro_bias``
    The rate the axis' law reads is off by ``value`` rad/s for ``start <= t < end``.
``torque_limit``
    The axis' motor delivers at most ``value`` N m for ``start <= t < end`` (an
    amplifier fold-back); the law does not know and runs on.
``friction_increase``
    The axis' Coulomb and static friction are ``value`` times the configured ones for
    ``start <= t < end`` (a dry bearing, ice); the axis must have friction.

Times are simulated seconds; a period ``k`` (state k's time ``k * dt``) is faulted when
its start time is inside the window.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, NamedTuple, Sequence

import numpy as np
from numpy.typing import NDArray

from irst_ros.core.state import AXES, axis_index
from irst_ros.errors import ParameterError

Array = NDArray[np.float64]

FAULT_KINDS = ('dropout', 'gyro_bias', 'torque_limit', 'friction_increase')

FAULT_FIELDS = ('kind', 'axis', 'start', 'end', 'value')
"""The plant's parameters ``faults.<field>``: one array each, one entry per fault."""


@dataclass(frozen=True)
class Fault:
    """One scheduled fault (see the module docstring); times in s, ``value`` in rad/s
    (gyro_bias) or N m (torque_limit)."""

    kind: str
    axis: str
    start: float
    end: float = math.inf
    value: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise ParameterError(f'fault kind must be one of {", ".join(FAULT_KINDS)}, '
                                 f'got {self.kind!r}')
        if self.axis not in AXES:
            raise ParameterError(f'fault {self.kind}: axis must be one of {", ".join(AXES)}, '
                                 f'got {self.axis!r}')
        for name in ('start', 'end', 'value'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    math.isnan(value):
                raise ParameterError(f'fault {self.kind} on {self.axis}: {name} must be a '
                                     f'number, got {value!r}')
            object.__setattr__(self, name, float(value))
        if not (math.isfinite(self.start) and self.start >= 0.0 and self.end > self.start):
            raise ParameterError(f'fault {self.kind} on {self.axis}: needs 0 <= start < end, '
                                 f'got start {self.start}, end {self.end}')
        if self.kind == 'torque_limit' and not (math.isfinite(self.value) and
                                                self.value >= 0.0):
            raise ParameterError(f'fault torque_limit on {self.axis}: value is the reduced '
                                 f'limit in N m, >= 0, got {self.value}')
        if self.kind == 'friction_increase' and not (math.isfinite(self.value) and
                                                     self.value > 0.0):
            raise ParameterError(f'fault friction_increase on {self.axis}: value is the '
                                 f'factor on its friction, > 0, got {self.value}')
        if self.kind == 'gyro_bias' and not math.isfinite(self.value):
            raise ParameterError(f'fault gyro_bias on {self.axis}: value must be finite')

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> Fault:
        """From ``{kind: dropout, axis: pitch, start: 5.0, end: 5.5}`` (a campaign file)."""
        if not isinstance(values, Mapping):
            raise ParameterError(f'a fault is a mapping such as {{kind: dropout, axis: pitch, '
                                 f'start: 5.0, end: 5.5}}, got {values!r}')
        unknown = sorted(set(values) - set(FAULT_FIELDS))
        if unknown:
            raise ParameterError(f'fault: unknown key(s) {", ".join(unknown)}; '
                                 f'known: {", ".join(FAULT_FIELDS)}')
        missing = [k for k in ('kind', 'axis', 'start') if k not in values]
        if missing:
            raise ParameterError(f'fault {dict(values)}: missing {", ".join(missing)}')
        numbers = {k: _float(values[k]) for k in ('start', 'end', 'value') if k in values}
        return cls(kind=values['kind'], axis=values['axis'], **numbers)

    def active(self, t: Array) -> NDArray[np.bool_]:
        """Whether the fault acts in the periods starting at ``t`` (s)."""
        return (t >= self.start) & (t < self.end)


def _float(value: Any) -> Any:
    if isinstance(value, str):
        try:
            return float(value)    # YAML 1.1 reads 1e-3 and .inf as strings
        except ValueError:
            return value
    return value


def faults_from_values(values: Mapping[str, Any]) -> tuple[Fault, ...]:
    """The plant's ``faults.*`` parameters (parallel arrays; ``['']`` or ``[]`` for none)
    as faults."""
    columns = {}
    for name in FAULT_FIELDS:
        column = values.get(f'faults.{name}', [])
        if not isinstance(column, (list, tuple)):
            raise ParameterError(f'faults.{name} must be an array (one entry per fault), '
                                 f'got {column!r}')
        columns[name] = list(column)
    kinds = [k for k in columns['kind'] if k != '']
    if not kinds:
        return ()
    for name in FAULT_FIELDS:
        if len(columns[name]) != len(kinds):
            raise ParameterError(
                f'faults.{name} has {len(columns[name])} entries, faults.kind {len(kinds)}: '
                f'give every fault its kind, axis, start, end and value (end .inf for none)')
    return tuple(Fault(kind=k, axis=a, start=s, end=e, value=v) for k, a, s, e, v in zip(
        *(columns[name] for name in FAULT_FIELDS)))


def faults_as_values(faults: Sequence[Fault]) -> dict[str, list[Any]]:
    """The inverse of :func:`faults_from_values`: the plant's ``faults.*`` parameters."""
    if not faults:
        return {'faults.kind': [''], 'faults.axis': [''], 'faults.start': [0.0],
                'faults.end': [0.0], 'faults.value': [0.0]}
    return {f'faults.{name}': [getattr(f, name) for f in faults] for name in FAULT_FIELDS}


class FaultEffect(NamedTuple):
    """What the faults do in one control period, each a list of 3 in axis order."""

    gain: list[float]
    """On the motor command: 1, or 0 in a dropout."""
    limit: list[float]
    """The motor's reduced limit (N m), inf for none."""
    bias: list[float]
    """Added to the rate the law reads (rad/s)."""
    friction: list[float]
    """Factor on the axis' Coulomb and static friction."""

    def motor(self, command: Sequence[float], torque_limit: float
              ) -> tuple[list[float], list[float]]:
        """The motor commands (N m) after the dropouts, and each motor's limit (N m)
        after the fold-backs, for ``command`` (3,) and the plant's ``torque_limit``."""
        return ([c * g for c, g in zip(command, self.gain)],
                [min(torque_limit, f) for f in self.limit])

    def read(self, rates: Sequence[float]) -> list[float]:
        """The rates (rad/s) the laws read, with the gyro biases."""
        return [v + b if b else v for v, b in zip(rates, self.bias)]


class FaultSchedule:
    """What a set of faults does in each control period of length ``dt`` (s).

    Parameters
    ----------
    faults : the faults
    dt : float, the control period (s)
    """

    def __init__(self, faults: Sequence[Fault], dt: float) -> None:
        self.faults = tuple(faults)
        self.dt = float(dt)

    def __bool__(self) -> bool:
        return bool(self.faults)

    def at(self, k: int) -> FaultEffect:
        """What the faults do in period ``k``."""
        t = k * self.dt
        effect = FaultEffect([1.0, 1.0, 1.0], [math.inf] * 3, [0.0, 0.0, 0.0],
                             [1.0, 1.0, 1.0])
        for f in self.faults:
            if f.start <= t < f.end:
                j = axis_index(f.axis)
                if f.kind == 'dropout':
                    effect.gain[j] = 0.0
                elif f.kind == 'torque_limit':
                    effect.limit[j] = min(effect.limit[j], f.value)
                elif f.kind == 'friction_increase':
                    effect.friction[j] *= f.value
                else:
                    effect.bias[j] += f.value
        return effect

    def reads_rate(self) -> bool:
        """Whether a fault changes what the laws read (a gyro bias)."""
        return any(f.kind == 'gyro_bias' for f in self.faults)

    def changes_friction(self) -> bool:
        """Whether a fault changes the friction."""
        return any(f.kind == 'friction_increase' for f in self.faults)
