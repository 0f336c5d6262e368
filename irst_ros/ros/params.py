"""Declaring a node's parameters from specs, and one validation path for every change.

A node lists :class:`ParamSpec` entries; their defaults come from the package's
``config/gimbal.yaml`` (the one source of truth), their ranges from the core. The
:class:`ParameterGuard` validates a whole candidate configuration with the node's
own ``build`` function before any change is accepted, whether it comes from a
parameter file at start-up, ``ros2 param set``, or a tuning topic, and applies it
only after it is accepted (rclpy's pre/on/post-set pattern).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, Callable, Generic, Sequence, TypeVar

from rcl_interfaces.msg import (
    FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult)
from rclpy.node import Node
from rclpy.parameter import Parameter

from irst_ros.config import defaults_file, parameters_for
from irst_ros.core.params import GimbalParams
from irst_ros.errors import ConfigError, IrstError

T = TypeVar('T')


@dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter: name, description with unit, range and mutability."""

    name: str
    description: str
    lo: float | None = None
    hi: float | None = None
    read_only: bool = False
    kind: str = 'double'
    """One of ``double``, ``integer``, ``string``, ``bool``, ``double_array``, ``string_array``."""

    def coerce(self, value: Any) -> Any:
        """Return a config-file ``value`` as this parameter's type (``2`` -> ``2.0``)."""
        try:
            if self.kind == 'double' and not isinstance(value, bool):
                return float(value)
            if self.kind == 'integer' and float(value) == int(value):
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

    def descriptor(self) -> ParameterDescriptor:
        """Return the ParameterDescriptor rclpy enforces before our callbacks."""
        d = ParameterDescriptor(name=self.name, description=self.description,
                                read_only=self.read_only)
        if self.lo is not None and self.hi is not None:
            if self.kind == 'integer':
                d.integer_range = [IntegerRange(from_value=int(self.lo),
                                                to_value=int(self.hi), step=1)]
            else:
                d.floating_point_range = [FloatingPointRange(
                    from_value=float(self.lo), to_value=float(self.hi), step=0.0)]
        return d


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


SHARED_SPECS = [
    *gimbal_specs(),
    ParamSpec('model', 'dynamics variant: paper (eq 13 as derived) or exact (C turns with q3)',
              kind='string'),
    ParamSpec('mode', 'time mode: lockstep (plant publishes /clock) or realtime',
              read_only=True, kind='string'),
    ParamSpec('rate_hz', 'control and publish rate (Hz)', 1.0, 1.0e5, read_only=True),
    ParamSpec('torque_limit', 'motor torque limit of each axis (N*m)', 1e-6, 1.0e4),
]
"""Parameters every node of the stack reads from the ``/**`` section of the defaults."""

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


def gimbal_from(values: dict[str, Any]) -> GimbalParams:
    """Return the GimbalParams held in a node's ``{name: value}`` parameters."""
    return GimbalParams.from_mapping(
        {k: v for k, v in values.items() if k.startswith('gimbal.')})


class ParameterGuard(Generic[T]):
    """Declare ``specs`` on ``node`` and keep ``build(values)`` the only gate for them.

    Parameters
    ----------
    node : Node
        The node; its fully qualified name selects the defaults' sections.
    specs : sequence of ParamSpec
    build : callable
        ``build({name: value}) -> config``; raises IrstError (or ValueError) for an
        invalid whole configuration. Must have no side effects.
    apply : callable
        ``apply(config)``, called once at start-up and after every accepted change.

    Raises
    ------
    ConfigError
        At start-up, if a default is missing or the starting values are invalid;
        the message names the parameter.
    """

    def __init__(self, node: Node, specs: Sequence[ParamSpec],
                 build: Callable[[dict[str, Any]], T], apply: Callable[[T], None]) -> None:
        self._node = node
        self._build = build
        self._apply = apply
        self._names = [s.name for s in specs]
        defaults = parameters_for([defaults_file()], node.get_fully_qualified_name())
        for spec in specs:
            if spec.name not in defaults:
                raise ConfigError(
                    f'{defaults_file()} gives no default for {spec.name!r} of node '
                    f'{node.get_fully_qualified_name()}')
            node.declare_parameter(spec.name, spec.coerce(defaults[spec.name]),
                                   spec.descriptor())
        try:
            self.config: T = build(self.values())
        except (IrstError, ValueError) as exc:
            raise ConfigError(f'invalid start-up parameters: {exc}') from None
        apply(self.config)
        self.refused = 0
        self._pending: T | None = None
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._accepted)

    def values(self) -> dict[str, Any]:
        """Return the current ``{name: value}`` of the guarded parameters."""
        return {n: self._node.get_parameter(n).value for n in self._names}

    def check(self, changes: dict[str, Any]) -> str | None:
        """Return why ``changes`` would be refused, or None if they are acceptable."""
        return self._candidate(changes)[1]

    def _candidate(self, changes: dict[str, Any]) -> tuple[T | None, str | None]:
        candidate = self.values()
        candidate.update(changes)
        try:
            return self._build(candidate), None
        except (IrstError, ValueError) as exc:
            return None, str(exc)

    def _validate(self, params: list[Parameter]) -> SetParametersResult:
        changes = {p.name: p.value for p in params if p.name in self._names}
        if not changes:
            return SetParametersResult(successful=True)
        config, reason = self._candidate(changes)
        if reason is not None:
            self.refused += 1
            self._node.get_logger().warning(f'parameter change refused: {reason}')
            return SetParametersResult(successful=False, reason=reason)
        self._pending = config  # applied as validated, not rebuilt (a gate may move)
        return SetParametersResult(successful=True)

    def _accepted(self, params: list[Parameter]) -> None:
        if any(p.name in self._names for p in params) and self._pending is not None:
            self.config, self._pending = self._pending, None
            self._apply(self.config)
