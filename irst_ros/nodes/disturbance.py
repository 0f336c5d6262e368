"""Disturbance injector node: answers each ``joint_states`` with every axis' torque.

One ``disturbance`` message (sensor_msgs/JointState) per state: ``name`` the three
axes, ``effort`` each axis' signal (N m) at the state's stamp (simulated time), and
the state's stamp in its header, so a lockstep run is reproducible and the plant can
tell the answer to its current state from an older one. Components
are parameters ``<axis>.<component>.<field>``, switchable (``.enabled``) and scalable
(``<axis>.scale``, ``enabled``) at run time.
"""

from __future__ import annotations

from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState

from irst_ros.bag.cdr import JointStateReader, JointStateWriter
from irst_ros.bag.errors import BagError
from irst_ros.core.disturbance import (
    COMPONENT_FIELDS, INTEGER_FIELDS, DisturbanceConfig, Lookahead)
from irst_ros.core.inputs import DISTURBANCE_INPUT, StampFilter
from irst_ros.core.state import AXES
from irst_ros.ros import diagnostics, qos
from irst_ros.ros.executor import make_hot
from irst_ros.core.schema import ANSWER_READERS, ParamSpec
from irst_ros.ros.answers import HeldPublisher
from irst_ros.ros.params import ParameterGuard
from irst_ros.ros.runtime import main_for
from irst_ros.ros.types import state_time
from irst_ros.names import DISTURBANCE, NAMESPACE, STATE_TOPIC


def disturbance_specs() -> list[ParamSpec]:
    """Return the node's parameter specs, built from the core's component table."""
    specs = [ANSWER_READERS,
             ParamSpec('enabled', 'publish the disturbances (false: publish 0 N*m)',
                       kind='bool'),
             ParamSpec('rate_hz', 'control rate (Hz), for the nominal period', 1.0, 1.0e5,
                       read_only=True)]
    for axis in AXES:
        specs.append(ParamSpec(f'{axis}.scale', f'factor on every {axis} component',
                               -1e4, 1e4))
        for kind, fields in COMPONENT_FIELDS.items():
            specs.append(ParamSpec(f'{axis}.{kind}.enabled', f'{axis}: add the {kind}',
                                   kind='bool'))
            for name, (unit, lo, hi) in fields.items():
                integer = name in INTEGER_FIELDS
                specs.append(ParamSpec(
                    f'{axis}.{kind}.{name}', f'{axis} {kind} {name}' + (f' ({unit})' if unit
                                                                        else ''),
                    lo, hi, kind='integer' if integer else 'double'))
    return specs


class Disturbance(Node):
    """Publishes each axis' disturbance at every state's simulated time."""

    def __init__(self, **options: Any) -> None:
        """``options``: rclpy node options (``name``, ``cli_args``, ``context``, ...)."""
        super().__init__(options.pop('name', DISTURBANCE), namespace=NAMESPACE, **options)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._guard = ParameterGuard(self, disturbance_specs(), DisturbanceConfig.from_values,
                                     self._configure)
        self._nominal = 1.0 / float(self.get_parameter('rate_hz').value)
        self._stamps = StampFilter()
        self._answered = 0
        self._pub = HeldPublisher(self, JointState, DISTURBANCE_INPUT, qos.COMMAND,
                                  readers=int(self.get_parameter('answer_readers').value))
        # Raw on both sides (irst_ros.bag.cdr): of a state it uses the stamp alone, but
        # answers only what decodes as a JointState.
        self._reader = JointStateReader()
        self._writer = JointStateWriter(AXES, counts=(0, 0, len(AXES)))
        self._bad_states = 0
        self._diag_pub = self.create_publisher(
            diagnostics.DiagnosticArray, '/diagnostics', qos.DIAGNOSTICS)
        make_hot(self, self.create_subscription(
            JointState, STATE_TOPIC, self._on_state, qos.STATE_SUBSCRIPTION, raw=True))
        self.create_timer(1.0, self._publish_diagnostics, clock=self._steady)
        self._last = [0.0, 0.0, 0.0]

    def _configure(self, cfg: DisturbanceConfig) -> None:
        self._cfg = cfg
        self._ahead: Lookahead | None = None  # new signals from the next state on

    def _on_state(self, data: bytes) -> None:
        try:
            stamp = self._reader.read(data).stamp_ns
        except BagError as exc:
            self._bad_states += 1
            self.get_logger().warning(f'ignored a state: joint_states does not decode: {exc} '
                                      f'({self._bad_states} so far)', throttle_duration_sec=1.0)
            return
        kind, _ = self._stamps.classify(stamp, self._nominal)
        if kind == StampFilter.DUPLICATE:
            # Sent again: the plant misses an answer; ours, if a reader matched since.
            self._pub.resend_if_joined()
            return
        if self._ahead is None:
            self._ahead = Lookahead(self._cfg.axes, round(self._nominal * 1e9))
        self._last = self._ahead(stamp) if self._cfg.enabled else [0.0, 0.0, 0.0]
        self._pub.publish(self._writer.encode(stamp, (), (), self._last))
        self._answered += 1

    def _publish_diagnostics(self) -> None:
        values: dict[str, Any] = {'enabled': self._cfg.enabled, 'answered': self._answered,
                                  'bad_states': self._bad_states}
        for axis, signal, last in zip(AXES, self._cfg.axes, self._last):
            values[f'{axis}.components'] = ', '.join(c.kind for c in signal.components)
            values[f'{axis}.last_torque'] = last
        self._diag_pub.publish(diagnostics.array(
            state_time(self._stamps.last, self),
            diagnostics.status(self.get_fully_qualified_name(),
                               diagnostics.WARN if self._bad_states else diagnostics.OK,
                               ('on' if self._cfg.enabled else 'off') + (
                                   f'; {self._bad_states} bad states ignored'
                                   if self._bad_states else ''), values)))


node_factory = Disturbance
"""Makes this executable's node from rclpy node options (see irst_ros.container)."""

main = main_for(node_factory, DISTURBANCE,
                specs=disturbance_specs(), summary=__doc__.split(chr(10))[0])

if __name__ == '__main__':
    main()
