"""Per-axis SISO controller node: answers each ``joint_states`` with one ``torque_cmd``.

Run once per axis (parameter ``axis``). Gains are ROS parameters; a Float64 on
``<axis>/tune/<gain>`` becomes a parameter change through the same checks as
``ros2 param set`` (so it shows in ``/parameter_events`` and a parameter get).
"""

from __future__ import annotations

import math

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from typing import Any

from irst_ros.bag.cdr import JointStateReader, float64_cdr
from irst_ros.bag.errors import BagError
from irst_ros.core.control import (
    CONTROLLER_SPECS, OPEN_LOOP, TUNABLE, ControllerConfig, LawState, control_step)
from irst_ros.core.inputs import StampFilter, check_joint_state, torque_topic
from irst_ros.core.linearize import OperatingPointFilter
from irst_ros.core.stability import gate
from irst_ros.core.state import ANGLE, AXES
from irst_ros.errors import ParameterError
from irst_ros.ros.gains import GainTracker, controllers_for
from irst_ros.ros import diagnostics, qos
from irst_ros.ros.executor import make_hot
from irst_ros.ros.answers import HeldPublisher
from irst_ros.ros.params import ParameterGuard
from irst_ros.ros.runtime import main_for
from irst_ros.ros.types import state_time
from irst_ros.names import NAMESPACE, controller_name, fqn

class Controller(Node):
    """Holds one axis' law state; the law itself is :func:`irst_ros.core.control.control_step`."""

    def __init__(self, **options: Any) -> None:
        """``options``: rclpy node options (``name``, ``cli_args``, ``context``, ...)."""
        super().__init__(options.pop('name', 'controller'), namespace=NAMESPACE, **options)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._tracker: GainTracker | None = None
        self._op = OperatingPointFilter(1.0)  # replaced by the parameter's lag below
        self._guard = ParameterGuard(self, CONTROLLER_SPECS, self._build, self._configure)
        axis = self._cfg.axis
        others = [a for a in AXES if a != axis]
        self._tracker = GainTracker(self, controllers_for(others))
        self._state = LawState()
        self._stamps = StampFilter()
        self._answered = 0
        self._answered_stamp: int | None = None   # of the last state answered (ns)
        self._bad_states = 0
        self._law_errors = 0
        self._last_law_error = ''
        self._tuning_refused = 0
        self._last_refusal = ''
        self._saturated = 0
        self._window = 0
        self._pub = HeldPublisher(self, Float64, torque_topic(axis), qos.COMMAND,
                                  readers=int(self.get_parameter('answer_readers').value))
        self._diag_pub = self.create_publisher(
            diagnostics.DiagnosticArray, '/diagnostics', qos.DIAGNOSTICS)
        # Raw: the state's bytes, decoded here (irst_ros.bag.cdr), cost a fifth of the
        # message object rclpy would build.
        self._reader = JointStateReader()
        make_hot(self, self.create_subscription(
            JointState, self._cfg.state_topic, self._on_state, qos.STATE_SUBSCRIPTION,
            raw=True))
        for gain in TUNABLE:
            self.create_subscription(Float64, f'{axis}/tune/{gain}', self._tuner(gain),
                                     qos.TUNING)
        # Health is reported on wall time so it keeps coming while simulated time stands.
        self.create_timer(1.0, self._publish_diagnostics, clock=self._steady)
        g = self._cfg.gains
        self.get_logger().info(f'{axis}: {g.law}, k_v={g.k_v:g} kp={g.kp:g} ki={g.ki:g} '
                               f'kd={g.kd:g}, limit {self._cfg.torque_limit:g} N*m')

    def _build(self, values: dict[str, Any]) -> ControllerConfig:
        """Validate a whole configuration, and refuse gains predicted to be unstable."""
        cfg = ControllerConfig.from_values(values)
        if not cfg.allow_unstable:
            # Other axes not heard from yet count as open loop: they add no energy.
            tracker = self._tracker
            laws = (tracker.laws(own=(cfg.axis, cfg.gains), unknown=OPEN_LOOP) if tracker
                    else [cfg.gains if a == cfg.axis else OPEN_LOOP
                          for a in AXES])
            reason = gate(cfg.gimbal, self._op.point, laws, cfg.period, cfg.model,
                          min_phase_margin_deg=cfg.min_phase_margin_deg,
                          min_gain_margin_db=cfg.min_gain_margin_db, hardware=cfg.hardware)
            if reason is not None:
                raise ParameterError(f'{cfg.axis} {cfg.gains.law} gains refused: {reason}')
        return cfg

    def _configure(self, cfg: ControllerConfig) -> None:
        self._cfg = cfg
        self._op.tau = float(self.get_parameter('operating_point.time_constant').value)

    def _on_state(self, data: bytes) -> None:
        cfg = self._cfg
        try:
            msg = self._reader.read(data)
        except BagError as exc:
            msg, reason = None, f'joint_states does not decode: {exc}'
        else:
            reason = check_joint_state(msg.name, msg.position, msg.velocity, cfg.axis)
        if reason is not None or msg is None:
            self._bad_states += 1
            self.get_logger().warning(f'ignored a state: {reason} ({self._bad_states} so far)',
                                      throttle_duration_sec=1.0)
            return
        stamp = msg.stamp_ns
        kind, dt = self._stamps.classify(stamp, cfg.period)
        if kind == StampFilter.DUPLICATE:
            # Sent again: the plant misses an answer; ours, if a reader matched since it
            # left (irst_ros.ros.answers). Not when the law raised on it: none was sent.
            if stamp == self._answered_stamp:
                self._pub.resend_if_joined()
            return
        if kind == StampFilter.RESTART:
            self.get_logger().info('simulated time went back: the plant restarted; law reset')
            self._state = LawState()
        names = msg.name
        i = names.index(cfg.axis)
        if names == AXES:
            self._op.fold(msg.position[ANGLE['pitch']], msg.position[ANGLE['roll']],
                          msg.velocity[ANGLE['azimuth']], dt)
        try:
            torque, state, saturated = control_step(
                cfg.gains, self._state, msg.position[i], msg.velocity[i], dt, cfg.damping,
                cfg.torque_limit)
        except Exception as exc:
            if cfg.on_law_error == 'stop':
                raise
            # skip: unanswered, the axis is lost to the plant, which brakes it after
            # safety.command_timeout; the nodes sharing this process run on.
            self._law_errors += 1
            self._last_law_error = f'{type(exc).__name__}: {exc}'
            self.get_logger().error(
                f'the {cfg.gains.law} law raised on the state of t = {stamp * 1e-9:.3f} s; '
                f'not answered ({self._law_errors} so far): {self._last_law_error}',
                throttle_duration_sec=1.0)
            return
        self._state = state
        self._pub.publish(float64_cdr(torque))
        self._answered += 1
        self._answered_stamp = stamp
        self._window += 1
        self._saturated += saturated

    def _tuner(self, gain: str):  # type: ignore[no-untyped-def]
        def callback(msg: Float64) -> None:
            self._tune(gain, msg.data)
        return callback

    def _tune(self, gain: str, value: float) -> None:
        if not self._cfg.tuning_enabled:
            reason = 'tuning topics are closed (set parameter tuning_enabled to true to open)'
        elif not math.isfinite(value):
            reason = f'{gain} must be finite, got {value}'
        else:
            result = self.set_parameters([Parameter(gain, Parameter.Type.DOUBLE, value)])[0]
            if result.successful:
                self.get_logger().info(f'tuned {gain} = {value:g} from the topic')
                return
            reason = result.reason
        self._tuning_refused += 1
        self._last_refusal = reason
        self.get_logger().warning(f'tuning {gain} = {value} refused: {reason}')

    def _publish_diagnostics(self) -> None:
        cfg, g = self._cfg, self._cfg.gains
        problems = []
        if self._law_errors:
            problems.append(f'{self._law_errors} states not answered: the law raised '
                            f'({self._last_law_error})')
        if self._bad_states:
            problems.append(f'{self._bad_states} bad states ignored')
        if self._tuning_refused:
            problems.append(f'{self._tuning_refused} tuning requests refused')
        share = self._saturated / max(self._window, 1)
        if share > 0:
            problems.append(f'saturated {100 * share:.0f}% of the last second')
        level = (diagnostics.ERROR if self._law_errors else
                 diagnostics.WARN if problems else diagnostics.OK)
        values = {'axis': cfg.axis, 'law': g.law, 'k_v': g.k_v, 'kp': g.kp, 'ki': g.ki,
                  'kd': g.kd, 'setpoint': g.setpoint, 'rate_setpoint': g.rate_setpoint,
                  'feedforward': g.feedforward, 'integral': self._state.integral,
                  'answered': self._answered, 'bad_states': self._bad_states,
                  'law_errors': self._law_errors, 'last_law_error': self._last_law_error,
                  'tuning_refused': self._tuning_refused, 'last_refusal': self._last_refusal,
                  'saturation_share': share, 'tuning_enabled': cfg.tuning_enabled}
        self._diag_pub.publish(diagnostics.array(
            state_time(self._stamps.last, self),
            diagnostics.status(self.get_fully_qualified_name(), level,
                               '; '.join(problems) or 'ok', values)))
        self._saturated = self._window = 0


def named_by_axis(**options: Any) -> Controller:
    """A controller started without a name (``ros2 run irst_ros controller --ros-args -p
    axis:=pitch``) is named for its axis, ``pitch_controller``, as the stack's other
    nodes, the monitor and ``ros2 param`` expect; a name given by ``-r __node:=`` stands."""
    node = Controller(**options)
    if node.get_name() != 'controller':
        return node
    axis = node._cfg.axis
    node.destroy_node()
    return Controller(name=controller_name(axis), **options)


node_factory = named_by_axis
"""Makes this executable's node from rclpy node options (see irst_ros.container)."""

main = main_for(node_factory, 'controller', specs=CONTROLLER_SPECS,
                summary=__doc__.split(chr(10))[0], fqn=fqn(controller_name('pitch')))

if __name__ == '__main__':
    main()
