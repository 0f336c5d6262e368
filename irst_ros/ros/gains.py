"""Following every controller's law and gains from ``/parameter_events``.

The monitor and the gated controllers both need the three axes' current laws; they
learn them the public way, from the parameter events the controllers emit and, at
start, from each controller's ``get_parameters`` service. No private channel.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any, Callable

from rcl_interfaces.msg import ParameterEvent
from rcl_interfaces.srv import GetParameters
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python

from irst_ros.core.control import OPEN_LOOP, Gains
from irst_ros.core.state import AXES
from irst_ros.names import controller_name, fqn

GAIN_NAMES = [f.name for f in fields(Gains)]


class GainTracker:
    """Holds the latest Gains of each axis' controller, by node name.

    Parameters
    ----------
    node : Node
    controllers : {axis: node name}, names relative to ``node``'s namespace
    on_change : called with the axis whose gains changed
    skip : an axis whose gains the caller owns (a controller tracks only the others)
    """

    def __init__(self, node: Node, controllers: dict[str, str],
                 on_change: Callable[[str], None] | None = None, skip: str | None = None):
        self._node = node
        ns = node.get_namespace().rstrip('/')
        self._fqn = {axis: fqn(name, ns) for axis, name in controllers.items() if axis != skip}
        self._axis_of = {fqn: axis for axis, fqn in self._fqn.items()}
        self._values: dict[str, dict[str, Any]] = {axis: {} for axis in self._fqn}
        self.gains: dict[str, Gains | None] = {axis: None for axis in self._fqn}
        self._on_change = on_change
        self._pending: dict[str, Any] = {}
        self.subscription = node.create_subscription(ParameterEvent, '/parameter_events',
                                                     self._on_event, 100)
        self._clients = {axis: node.create_client(GetParameters, f'{fqn}/get_parameters')
                         for axis, fqn in self._fqn.items()}
        # Wall time: under use_sim_time a ROS-clock timer would wait on simulated time,
        # which in lockstep may itself wait on the node that needs these gains.
        self._timer = node.create_timer(0.1, self._ask,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))

    @property
    def complete(self) -> bool:
        """True once every tracked axis' gains are known."""
        return all(g is not None for g in self.gains.values())

    def _ask(self) -> None:
        for axis, client in self._clients.items():
            if self.gains[axis] is None and axis not in self._pending and \
                    client.service_is_ready():
                future = client.call_async(GetParameters.Request(names=GAIN_NAMES))
                future.add_done_callback(lambda f, a=axis: self._on_reply(a, f))
                self._pending[axis] = future
        if self.complete:
            self._timer.cancel()

    def _on_reply(self, axis: str, future: Any) -> None:
        self._pending.pop(axis, None)
        result = future.result()
        if result is None or len(result.values) != len(GAIN_NAMES):
            return
        values = {n: parameter_value_to_python(v) for n, v in zip(GAIN_NAMES, result.values)}
        # An event may have arrived meanwhile: it is newer than this reply.
        self._values[axis] = {**values, **self._values[axis]}
        self._update(axis)

    def _on_event(self, event: ParameterEvent) -> None:
        axis = self._axis_of.get(event.node)
        if axis is None:
            return
        changed = {p.name: parameter_value_to_python(p.value)
                   for p in [*event.new_parameters, *event.changed_parameters]
                   if p.name in GAIN_NAMES}
        if changed:
            self._values[axis].update(changed)
            self._update(axis)

    def _update(self, axis: str) -> None:
        values = self._values[axis]
        if all(n in values for n in GAIN_NAMES):
            gains = Gains.from_mapping(values)
            if gains != self.gains[axis]:
                self.gains[axis] = gains
                if self._on_change is not None:
                    self._on_change(axis)

    def laws(self, own: tuple[str, Gains] | None = None,
             unknown: Gains | None = None) -> list[Gains] | None:
        """Return the three laws in axis order, ``own`` filled in; None if one is unknown.

        An axis with no tracked controller is open loop; ``unknown`` stands in for a
        tracked one not heard from yet, when given.
        """
        out = []
        for axis in AXES:
            if own is not None and axis == own[0]:
                out.append(own[1])
            elif axis not in self.gains:
                out.append(OPEN_LOOP)
            elif self.gains[axis] is not None:
                out.append(self.gains[axis])  # type: ignore[arg-type]
            elif unknown is not None:
                out.append(unknown)
            else:
                return None
        return out


def controllers_for(axes: list[str]) -> dict[str, str]:
    """Return ``{axis: '<axis>_controller'}``, the stack's node names, for ``axes``."""
    bad = [a for a in axes if a not in AXES]
    if bad:
        raise ValueError(f'controlled_axes names unknown axes {bad}; choose among {AXES}')
    return {axis: controller_name(axis) for axis in axes}
