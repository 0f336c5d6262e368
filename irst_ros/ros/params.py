"""Declaring a node's parameters from specs, and one validation path for every change.

A node lists :class:`~irst_ros.core.schema.ParamSpec` entries (its one schema, in the
core); their defaults come from the package's ``config/gimbal.yaml`` (the one source of
truth). The :class:`ParameterGuard` declares them with descriptors rclpy enforces and
validates a whole candidate configuration (the specs' types and ranges, then the
node's own ``build`` function) before any change is accepted, whether it comes from a
parameter file at start-up, ``ros2 param set``, or a tuning topic, and applies it only
after it is accepted (rclpy's pre/on/post-set pattern).
"""

from __future__ import annotations

from typing import Any, Callable, Generic, Sequence, TypeVar

from rcl_interfaces.msg import (
    FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult)
from rclpy.node import Node
from rclpy.parameter import Parameter

from irst_ros.config import defaults_file, parameters_for
from irst_ros.core.schema import ParamSpec, check_values
from irst_ros.errors import ConfigError, IrstError

T = TypeVar('T')


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ParameterDescriptor rclpy enforces before our callbacks, from ``spec``."""
    d = ParameterDescriptor(name=spec.name, description=spec.description,
                            read_only=spec.read_only)
    if spec.lo is not None and spec.hi is not None:
        if spec.kind == 'integer':
            d.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi),
                                            step=1)]
        else:
            d.floating_point_range = [FloatingPointRange(
                from_value=float(spec.lo), to_value=float(spec.hi), step=0.0)]
    return d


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
        self._specs = list(specs)
        self._apply = apply
        self._names = [s.name for s in specs]

        def checked(values: dict[str, Any]) -> T:
            check_values(values, self._specs)   # the specs' types and ranges, then the rest
            return build(values)
        self._build = checked
        defaults = parameters_for([defaults_file()], node.get_fully_qualified_name())
        for spec in specs:
            if spec.name not in defaults:
                raise ConfigError(
                    f'{defaults_file()} gives no default for {spec.name!r} of node '
                    f'{node.get_fully_qualified_name()}')
            node.declare_parameter(spec.name, spec.coerce(defaults[spec.name]),
                                   descriptor(spec))
        try:
            self.config: T = self._build(self.values())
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
