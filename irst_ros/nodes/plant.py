"""Plant simulator node: integrates the gimbal's equation of motion (paper eq 13).

Subscribes ``<axis>/torque_cmd`` (std_msgs/Float64, N m) and ``disturbance``
(sensor_msgs/JointState, effort in N m per named axis) and publishes ``joint_states``
(sensor_msgs/JointState) every control period. With the hardware models on it also
publishes, each stamped with its state: ``friction`` (effort: the friction torque of
each axis, N m; an axis with friction is stuck where its rate is exactly 0),
``motor/current`` (effort: currents, A), ``measured/joint_states`` (what the sensors
read), and on a moving base ``inertial/joint_states`` and ``base/motion``.
In ``lockstep`` mode it also publishes ``/clock`` and advances one period only when
every input in ``lockstep.wait_for`` has answered the current state.
"""

from __future__ import annotations

from typing import Any

import math
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Empty, Float64, Float64MultiArray, String
from std_srvs.srv import SetBool, Trigger

from irst_ros.bag.cdr import (
    JointStateReader, JointStateWriter, clock_cdr, read_float64)
from irst_ros.bag.errors import BagError
from irst_ros.core.base import BASE_AXES, BASE_TOPIC, INERTIAL_TOPIC
from irst_ros.core.frames import ROBOT_DESCRIPTION_TOPIC, urdf
from irst_ros.core.friction import FRICTION_TOPIC
from irst_ros.core.motor import CURRENT_TOPIC
from irst_ros.core.faults import FaultSchedule
from irst_ros.core.sensors import MEASURED_TOPIC, SensorModel
from irst_ros.core.servo import ServoPlant
from irst_ros.core.metrics import LatencyHistogram
from irst_ros.core.inputs import (
    ALL_INPUTS, DISTURBANCE_INPUT, SYNC_TOPICS, TORQUE_INPUTS, LockstepGate, applied_torque,
    check_input, disturbance_torques)
from irst_ros.core.plant_config import PLANT_SPECS, PlantConfig, integrator_for
from irst_ros.core.plant_status import PLANT_STATUS_FIELDS, PLANT_STATUS_TOPIC, PlantStatus
from irst_ros.core.safety import safe_torque, stale_axes, trip_reason
from irst_ros.core.state import AXES, POSITION, VELOCITY
from irst_ros.ros import diagnostics, qos
from irst_ros.ros.answers import refused_writers
from irst_ros.ros.executor import make_hot
from irst_ros.ros.params import ParameterGuard
from irst_ros.ros.runtime import NodeFinished, main_for
from irst_ros.ros.types import labelled_layout, stamp
from irst_ros.names import NAMESPACE, PLANT, STATE_TOPIC, frame_prefix

FINISH_GRACE_S = 0.05
"""Wall time between the last step and exit: one more turn of the executor. The last
messages are delivered by the flush at exit (irst_ros.ros.runtime.flush_publishers),
which waits for every reader's acknowledgement (a tenth of a second with the stack's
heartbeat, config/fastdds.xml)."""


STATE_CDR = JointStateWriter(AXES)
"""joint_states and its measured and inertial twins: q (rad), q' (rad/s), effort (N m)."""
EFFORT_CDR = JointStateWriter(AXES, counts=(0, 0, len(AXES)))
"""The motor currents (A) and friction torques (N m): effort only."""
BASE_CDR = JointStateWriter(BASE_AXES, counts=(3, 3, 0))
"""The base motion: Euler angles (rad) and body rates (rad/s)."""


class Plant(Node):
    """Holds the gimbal state and steps it; all physics is in :mod:`irst_ros.core`."""

    def __init__(self, **options: Any) -> None:
        """``options``: rclpy node options (``name``, ``cli_args``, ``context``, ...)."""
        super().__init__(options.pop('name', PLANT), namespace=NAMESPACE, **options)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._friction_pub: Any = None   # created with friction on
        self._measured_pub: Any = None   # created with the sensors on
        self._inertial_pub: Any = None   # created with a moving base, and
        self._base_pub: Any = None
        self._current_pub: Any = None    # created with the motor model on
        self._description_pub: Any = None
        self._description = ''
        self._guard = ParameterGuard(self, PLANT_SPECS, PlantConfig.from_values,
                                     self._configure)
        cfg = self._guard.config
        self._x = [float(v) for v in cfg.initial_state]   # [q, q'] (rad, rad/s)
        self._effort = [0.0, 0.0, 0.0]
        self._latest = {topic: 0.0 for topic in TORQUE_INPUTS}
        self._disturbance = [0.0, 0.0, 0.0]
        self._step = 0
        self._reset_pending = False
        self._finished = False
        self._t0_ns = 0 if cfg.mode == 'lockstep' else self.get_clock().now().nanoseconds
        self._gate = LockstepGate(cfg.wait_for)
        self._stats_reset()
        self._refused = {topic: 0 for topic in ALL_INPUTS}
        self._received = {topic: 0 for topic in ALL_INPUTS}
        # Realtime: from publishing a state to the last awaited input answering it.
        self._latency = LatencyHistogram()
        self._published_ns = 0
        self._answered: set[str] = set()
        self._answers_missed = 0
        self._late_total = 0
        self._last_tick_ns = 0
        self._lag_ns = 0
        # Faults: arrival (monotonic ns) of each axis' newest command; the latched stop.
        self._command_ns: dict[str, int | None] = {t: None for t in TORQUE_INPUTS}
        self._lost = [False, False, False]
        self._lost_events = 0
        self._safety_stop = ''
        # What a retransmission sends again: the last state's CDR bytes, and those of its
        # measured and inertial readings (irst_ros.bag.cdr: the stack's messages are
        # written and read as bytes on the loop's path).
        self._state_cdr = self._measured_cdr = self._inertial_cdr = b''
        self._disturbance_reader = JointStateReader()

        self._js_pub = self.create_publisher(JointState, STATE_TOPIC, qos.STATE)
        self._diag_pub = self.create_publisher(
            diagnostics.DiagnosticArray, '/diagnostics', qos.DIAGNOSTICS)
        self._status_pub = self.create_publisher(Float64MultiArray, PLANT_STATUS_TOPIC,
                                                 qos.STATUS)
        self._clock_pub = (self.create_publisher(ClockMsg, '/clock', qos.CLOCK)
                           if cfg.mode == 'lockstep' else None)
        # The per-step entities, which irst_ros.ros.executor.LoopExecutor spins directly.
        # Volatile readers: they match writers of either durability (ros2 topic pub at
        # its defaults too); a writer of another reliability is named in a warning.
        for topic in TORQUE_INPUTS:
            make_hot(self, self.create_subscription(
                Float64, topic, self._input_callback(topic), qos.COMMAND_SUBSCRIPTION,
                event_callbacks=refused_writers(self, topic), raw=True))
        make_hot(self, self.create_subscription(
            JointState, DISTURBANCE_INPUT, self._on_disturbance, qos.COMMAND_SUBSCRIPTION,
            event_callbacks=refused_writers(self, DISTURBANCE_INPUT), raw=True))
        for topic in SYNC_TOPICS:
            if topic in cfg.wait_for:
                make_hot(self, self.create_subscription(
                    Float64, topic, self._sync_callback(topic), qos.SYNC_SUBSCRIPTION,
                    event_callbacks=refused_writers(self, topic), raw=True))
        self.create_service(Trigger, '~/reset', self._on_reset)
        # Simulation control, in the spirit of ROS simulation_interfaces.
        self._paused = bool(self.get_parameter('start_paused').value)
        self._steps_allowed = 0
        self._paused_at_ns = self.get_clock().now().nanoseconds
        self._paused_wall_ns = 0  # realtime: wall time spent paused
        self.create_service(SetBool, '~/set_paused', self._on_set_paused)
        self.create_service(Trigger, '~/step', self._on_step)
        self.create_timer(1.0, self._publish_diagnostics, clock=self._steady)
        self._resent = 0
        self._sent_at = time.monotonic_ns()   # steady ns: the hot path reads no rclpy Time
        retransmit = float(self.get_parameter('lockstep.retransmit_after').value)
        self.create_timer(min(retransmit, 0.05), self._retransmit_overdue, clock=self._steady)
        self._waiting_since = time.monotonic_ns()
        self._ready: set[str] = set()
        for topic in cfg.wait_ready:
            self.create_subscription(Empty, topic, lambda _msg, t=topic: self._ready.add(t),
                                     qos.READY)
        self._started = False
        self._matched_at = None
        if cfg.mode == 'realtime' and cfg.min_subscribers == 0:
            self._start()
        else:
            self._start_timer = self.create_timer(0.02, self._start_when_subscribed,
                                                  clock=self._steady)
        self.get_logger().info(
            f'{cfg.mode} plant, {cfg.model} model, {cfg.rate_hz:g} Hz x {cfg.substeps} '
            f'substeps, torque limit {cfg.torque_limit:g} N*m; x0 = {cfg.initial_state}')

    def _start_when_subscribed(self) -> None:
        law_pub = self._measured_pub or self._inertial_pub   # what the laws read, if not this
        law_readers = law_pub.get_subscription_count() if law_pub is not None else 0
        if (self._js_pub.get_subscription_count() < self._cfg.min_subscribers
                or law_readers < self._cfg.min_law_subscribers
                or self._unread_outputs()
                or len(self._ready) < len(self._cfg.wait_ready)):
            self._matched_at = None
            return
        now = self._steady.now()
        if self._matched_at is None:
            self._matched_at = now
        if (now - self._matched_at).nanoseconds * 1e-9 >= self._cfg.start_delay:
            self._start_timer.cancel()
            self._start()

    def _unread_outputs(self) -> list[str]:
        """The plant's other streams (motor current, friction, base motion) that have fewer
        readers than ``lockstep.min_output_subscribers``: they are volatile, so state 0
        waits for them."""
        return [p.topic_name for p in (self._current_pub, self._friction_pub, self._base_pub)
                if p is not None
                and p.get_subscription_count() < self._cfg.min_output_subscribers]

    def _start(self) -> None:
        if self._cfg.mode == 'realtime':
            # Simulated time is wall time from here on, one state per timer tick.
            self._t0_ns = self.get_clock().now().nanoseconds
            make_hot(self, self.create_timer(self._cfg.dt, self._realtime_tick,
                                             clock=self._steady))
        self._started = True
        self._publish_state()

    def _configure(self, cfg: PlantConfig) -> None:
        physics = (cfg.gimbal, cfg.model, cfg.friction, cfg.base, cfg.motor)
        old = getattr(self, '_cfg', None)
        self._cfg = cfg
        self._publish_description(cfg)
        self._faults = FaultSchedule(cfg.faults, cfg.dt)
        if old is None or (old.sensors, old.period_ns) != (cfg.sensors, cfg.period_ns):
            self._sensors = SensorModel(cfg.sensors, cfg.dt) if cfg.sensors.enabled else None
            if ((self._sensors is not None or self._faults.reads_rate())
                    and self._measured_pub is None):
                # Read as joint_states is, and one sample per state, as the answers are.
                self._measured_pub = self.create_publisher(JointState, MEASURED_TOPIC,
                                                           qos.COMMAND)
        if old is not None and (old.gimbal, old.model, old.friction, old.base,
                                old.motor) == physics:
            return  # e.g. a new torque limit: the friction modes carry on
        self._integrator = integrator_for(cfg)
        if isinstance(self._integrator, ServoPlant):
            # At start-up x0 at t = 0; on a live change, where the plant now is.
            self._integrator.reset(getattr(self, '_x', cfg.initial_state),
                                   getattr(self, '_step', 0) * cfg.dt)
        if cfg.motor.enabled and self._current_pub is None:
            self._current_pub = self.create_publisher(JointState, CURRENT_TOPIC, qos.COMMAND)
        if cfg.base.enabled:
            if self._inertial_pub is None:
                # What the laws read on a moving base; one sample per state, as answers.
                self._inertial_pub = self.create_publisher(JointState, INERTIAL_TOPIC,
                                                           qos.COMMAND)
                self._base_pub = self.create_publisher(JointState, BASE_TOPIC, qos.COMMAND)
        if cfg.friction.enabled and self._friction_pub is None:
            # One sample per state, as the answers are: the recorder takes it as one.
            self._friction_pub = self.create_publisher(JointState, FRICTION_TOPIC, qos.COMMAND)

    def _publish_description(self, cfg: PlantConfig) -> None:
        """Publish the URDF (irst_ros.core.frames) when it changes: inertias from the
        gimbal, each joint's effort limit the torque its motor can apply."""
        limits = [min(cfg.torque_limit, m) for m in cfg.motor.torque_limits]
        text = urdf(cfg.gimbal, torque_limits=limits, max_rate=cfg.safety.max_rate,
                    prefix=frame_prefix(self.get_namespace()))
        if text == self._description:
            return
        if self._description_pub is None:
            self._description_pub = self.create_publisher(
                String, ROBOT_DESCRIPTION_TOPIC, qos.DESCRIPTION)
        self._description = text
        self._description_pub.publish(String(data=text))

    def _stats_reset(self) -> None:
        self._window_steps = 0
        self._window_saturated = [0, 0, 0]
        self._window_current_saturated = [0, 0, 0]
        self._window_compute = 0.0
        self._window_compute_max = 0.0
        self._late = 0

    # -- inputs ---------------------------------------------------------------------------
    def _input_callback(self, topic: str):  # type: ignore[no-untyped-def]
        def callback(data: bytes) -> None:
            try:
                value = read_float64(data)
            except BagError as exc:
                self._on_input(topic, math.nan, f'it does not decode: {exc}')
            else:
                self._on_input(topic, value)
        return callback

    def _sync_callback(self, topic: str):  # type: ignore[no-untyped-def]
        def callback(data: bytes) -> None:   # its arrival is all that counts
            if self._cfg.mode == 'lockstep' and not self._finished and self._gate.offer(topic) \
                    and self._gate.complete:
                self._proceed()
        return callback

    def _on_input(self, topic: str, value: float, reason: str | None = None) -> None:
        """A torque input arrived; ``reason``: why it cannot be read, if so."""
        self._received[topic] += 1
        if topic in self._command_ns:
            self._command_ns[topic] = time.monotonic_ns()
        reason = reason or check_input(value, self._cfg.max_input_magnitude)
        if reason is not None:
            self._refuse(topic, reason)
            value = 0.0
        if self._this_steps(topic):
            self._latest[topic] = value
        self._answer(topic)

    def _on_disturbance(self, data: bytes) -> None:
        topic = DISTURBANCE_INPUT
        self._received[topic] += 1
        try:
            msg = self._disturbance_reader.read(data)
        except BagError as exc:
            # Unreadable: refused whole, as a message with a bad value is; the torques stay.
            torques, reason = self._disturbance, f'it does not decode: {exc}'
        else:
            if (self._cfg.mode == 'lockstep' and not self._finished
                    and topic in self._gate.expected
                    and msg.stamp_ns != self._t0_ns + self._step * self._cfg.period_ns):
                self._gate.duplicates += 1  # an earlier state's answer, from the history
                return
            torques, reason = disturbance_torques(msg.name, msg.effort, self._disturbance,
                                                  self._cfg.max_input_magnitude)
        if reason is not None:
            self._refuse(topic, reason)
        if self._this_steps(topic):
            self._disturbance = torques
        self._answer(topic)

    def _refuse(self, topic: str, reason: str) -> None:
        self._refused[topic] += 1
        self.get_logger().warning(
            f'{topic}: refused {reason}; applying 0 N*m for this step '
            f'({self._refused[topic]} refused so far)', throttle_duration_sec=1.0)

    def _this_steps(self, topic: str) -> bool:
        """Whether an input on ``topic`` applies now: in realtime always (the newest
        wins), in lockstep if it is the first on its topic since the state was made."""
        if self._cfg.mode == 'realtime' or self._finished:
            return True
        return self._gate.offer(topic)

    def _answer(self, topic: str) -> None:
        if self._cfg.mode == 'realtime' or self._finished:
            if topic in self._gate.expected and topic not in self._answered:
                self._answered.add(topic)
                if len(self._answered) == len(self._gate.expected):
                    self._latency.add((time.monotonic_ns() - self._published_ns) * 1e-9)
            return
        if self._gate.complete:
            self._proceed()

    def _proceed(self) -> None:
        """Advance one period unless paused (a ~/step allowance lets one through)."""
        if self._paused:
            if self._steps_allowed <= 0:
                return
            self._steps_allowed -= 1
        self._advance()

    def _on_set_paused(self, request: SetBool.Request,
                       response: SetBool.Response) -> SetBool.Response:
        was, self._paused = self._paused, bool(request.data)
        self._steps_allowed = 0
        if self._paused and not was:
            self._paused_at_ns = self.get_clock().now().nanoseconds
        when = f'step {self._step}, t = {self._step * self._cfg.dt:.6g} s'
        response.success = True
        response.message = (f'paused at {when}' if self._paused
                            else f'running from {when}')
        if was and not self._paused:
            self._resumed()
        if was != self._paused:
            self.get_logger().info(response.message)
        return response

    def _resumed(self) -> None:
        if self._cfg.mode == 'realtime':
            # Simulated time stood while paused and takes up where it stood (no gap in the
            # stamps: the controllers' laws integrate over them); it now runs behind the
            # wall clock by the pause. The commands held over the pause are as fresh as
            # the state they answered.
            self._paused_wall_ns += self.get_clock().now().nanoseconds - self._paused_at_ns
            self._last_tick_ns = 0
            heard = time.monotonic_ns()
            self._command_ns = {t: heard if v is not None else None
                                for t, v in self._command_ns.items()}
        elif self._started and not self._finished and self._gate.complete:
            self._advance()

    def _on_step(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if not self._paused:
            response.success = False
            response.message = 'the plant is running: pause it first with ~/set_paused true'
            return response
        n = int(self.get_parameter('step_count').value)
        self._steps_allowed += n
        response.success = True
        response.message = (f'advancing {n} period(s) of {self._cfg.dt:g} s from step '
                            f'{self._step}')
        if self._cfg.mode == 'lockstep' and self._started and not self._finished \
                and self._gate.complete:
            self._proceed()
        return response

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._reset_pending = True
        response.success = True
        response.message = f'state returns to {self._cfg.initial_state} at the next step'
        if self._safety_stop:
            response.message += '; the safety stop is released'
        return response

    # -- stepping -------------------------------------------------------------------------
    def _realtime_tick(self) -> None:
        if self._finished:
            return
        # Late: more than a period after the previous tick's due time (rcl then skips the
        # ticks it missed, so simulated time falls behind wall time by the lag).
        now_ns = self.get_clock().now().nanoseconds
        if self._last_tick_ns and now_ns - self._last_tick_ns > 2 * self._cfg.period_ns:
            self._late += 1
            self._late_total += 1
        self._last_tick_ns = now_ns
        self._lag_ns = (now_ns - self._t0_ns - self._paused_wall_ns
                        - (self._step + 1) * self._cfg.period_ns)
        if self._paused:
            if self._steps_allowed <= 0:
                return
            self._steps_allowed -= 1
        elif self._step > 0 and len(self._answered) < len(self._gate.expected):
            self._answers_missed += 1  # state k's answers came after state k + 1 was due
        self._advance()

    def _motor_commands(self) -> list[float]:
        """This step's motor commands (N m), the safe torque where they cannot be trusted."""
        cfg = self._cfg
        cmd = [self._latest[t] for t in TORQUE_INPUTS]
        if cfg.mode == 'realtime':
            # An axis without a controller in the loop has none to lose.
            last = [self._command_ns[t] if t in self._gate.expected else None
                    for t in self._command_ns]
            lost = stale_axes(last, time.monotonic_ns(), cfg.safety.command_timeout)
            for topic, was, now in zip(TORQUE_INPUTS, self._lost, lost):
                if now and not was:
                    self._lost_events += 1
                    self.get_logger().error(
                        f'{topic} lost (none for {cfg.safety.command_timeout:g} s): '
                        f'applying the {cfg.safety.torque} safe torque')
                elif was and not now:
                    self.get_logger().info(f'{topic} is back: its commands apply')
            self._lost = lost
        else:
            lost = [False, False, False]
        for i in range(3):
            if lost[i] or self._safety_stop:
                cmd[i] = safe_torque(cfg.safety, self._x[3 + i])
        return cmd

    def _advance(self) -> None:
        cfg = self._cfg
        cmd = self._motor_commands()
        limit: float | list[float] = cfg.torque_limit
        if self._faults:
            effect = self._faults.at(self._step)
            cmd, limit = effect.motor(cmd, cfg.torque_limit)
            if self._faults.changes_friction():
                friction = cfg.friction.scaled(effect.friction)
                if friction != self._integrator.friction:
                    self._integrator.set_friction(friction)
        u, saturated = applied_torque(cmd, self._disturbance, limit)
        start = time.perf_counter()  # compute-time statistic only, not node time
        servo = self._integrator
        if isinstance(servo, ServoPlant):
            # The limited commands go through the motor; the disturbance acts directly.
            limited, _ = applied_torque(cmd, (0.0, 0.0, 0.0), limit)
            x = servo.step(self._x, limited, cfg.dt, cfg.substeps, t0=self._step * cfg.dt,
                           disturbance=self._disturbance)
            if cfg.motor.enabled:
                u = [k * i + d for k, i, d in zip(cfg.motor.torque_constant, servo.current,
                                                  self._disturbance)]
                self._window_current_saturated = [
                    n + s for n, s in zip(self._window_current_saturated,
                                          servo.current_saturated)]
        else:
            x = servo.step(self._x, u, cfg.dt, cfg.substeps)
        reason = trip_reason(x, cfg.safety.max_rate)
        if reason is not None and not self._safety_stop:
            self._safety_stop = f'{reason} at t = {(self._step + 1) * cfg.dt:.6g} s'
            self.get_logger().error(f'SAFETY STOP: {self._safety_stop}; motors get the '
                                    f'{cfg.safety.torque} safe torque until ~/reset')
        if all(map(math.isfinite, x)):
            self._x = x
        # else the last finite state stands: joint_states never carries NaN or Inf.
        elapsed = time.perf_counter() - start
        self._window_compute += elapsed
        self._window_compute_max = max(self._window_compute_max, elapsed)
        self._window_steps += 1
        self._window_saturated = [n + s for n, s in zip(self._window_saturated, saturated)]
        self._effort = u
        self._step += 1
        if self._reset_pending:
            self._x = [float(v) for v in cfg.initial_state]
            if isinstance(self._integrator, ServoPlant):
                self._integrator.reset(self._x, self._step * cfg.dt)
            if self._sensors is not None:
                self._sensors.reset()
            self._reset_pending = False
            self._safety_stop = ''
            self.get_logger().info(f'reset to x0 at step {self._step}')
        self._gate.open_step()
        self._publish_state()
        if cfg.stop_after > 0.0 and self._step * cfg.period_ns >= cfg.stop_after * 1e9 - 1:
            self._finish()

    def _publish_state(self) -> None:
        now = self._t0_ns + self._step * self._cfg.period_ns
        if self._clock_pub is not None:
            self._clock_pub.publish(clock_cdr(now))
        x, effort = self._x, self._effort
        self._state_cdr = STATE_CDR.encode(now, x[POSITION], x[VELOCITY], effort)
        self._js_pub.publish(self._state_cdr)
        cfg = self._cfg
        if self._measured_pub is not None:
            # On a moving base the gyros read the line of sight's inertial rates, and the
            # angles are an attitude reference's; on a fixed base, the joints'.
            seen = ([*self._integrator.los, *self._integrator.los_rate] if cfg.base.enabled
                    else x)
            if self._sensors is not None:
                angles, rates = self._sensors.read(seen)
            else:   # ideal sensors, read for a gyro fault
                angles, rates = list(seen[POSITION]), list(seen[VELOCITY])
            if self._faults.reads_rate():
                rates = self._faults.at(self._step).read(rates)
            self._measured_cdr = STATE_CDR.encode(now, angles, rates, effort)
            self._measured_pub.publish(self._measured_cdr)
        if cfg.base.enabled:
            self._inertial_cdr = STATE_CDR.encode(now, self._integrator.los,
                                                  self._integrator.los_rate, effort)
            self._inertial_pub.publish(self._inertial_cdr)
            t = self._step * self._cfg.dt
            self._base_pub.publish(BASE_CDR.encode(now, self._cfg.base.angles([t])[0],
                                                   self._cfg.base.rates(t)[:3], ()))
        if cfg.motor.enabled:
            self._current_pub.publish(EFFORT_CDR.encode(now, (), (), self._integrator.current))
        if cfg.friction.enabled:
            self._friction_pub.publish(EFFORT_CDR.encode(now, (), (),
                                                         self._integrator.friction_torque))
        self._published_ns = time.monotonic_ns()
        self._answered = set()
        self._waiting_since = self._sent_at = self._published_ns

    def _retransmit_overdue(self) -> None:
        """Send the state again if its lockstep answers are overdue, or while paused: a
        node started (or restarted) after it was sent never received it, the stream
        being volatile."""
        if not self._started or self._finished:
            return
        waiting = self._cfg.mode == 'lockstep' and not self._gate.complete
        if not (waiting or self._paused):
            return
        overdue = float(self.get_parameter('lockstep.retransmit_after').value)
        now = time.monotonic_ns()
        if (now - self._sent_at) * 1e-9 >= overdue:
            self._js_pub.publish(self._state_cdr)
            if self._measured_pub is not None:
                self._measured_pub.publish(self._measured_cdr)   # the same reading again
            if self._cfg.base.enabled:
                self._inertial_pub.publish(self._inertial_cdr)
            self._sent_at = now
            self._resent += 1

    def _finish(self) -> None:
        self._finished = True
        self.get_logger().info(
            f'stop_after reached: {self._step} steps, t = {self._step * self._cfg.dt:.6g} s')
        self._publish_diagnostics()
        # Hot: a cold timer waits for the executor's slow path (every 0.1 s) twice over.
        make_hot(self, self.create_timer(FINISH_GRACE_S, self._exit, clock=self._steady))

    def _exit(self) -> None:
        raise NodeFinished

    # -- health ---------------------------------------------------------------------------
    def status(self) -> PlantStatus:
        """The plant's counts now (what ``plant/status`` carries)."""
        cfg, lat = self._cfg, self._latency
        realtime = cfg.mode == 'realtime'
        timed = {'answer_latency_median_s': lat.percentile(50),
                 'answer_latency_p99_s': lat.percentile(99),
                 'answer_latency_max_s': lat.max,
                 'behind_wall_clock_s': 1e-9 * self._lag_ns} if realtime else {}
        return PlantStatus(
            step=self._step, stamp_ns=self._t0_ns + self._step * cfg.period_ns,
            finished=self._finished, safety_stopped=bool(self._safety_stop),
            late_cycles=self._late_total, answers_timed=lat.total if realtime else 0,
            answers_missed=self._answers_missed, states_resent=self._resent,
            command_losses=self._lost_events, axes_lost=sum(self._lost), **timed,
            received=dict(self._received), refused=dict(self._refused))

    def _publish_diagnostics(self) -> None:
        self._status_pub.publish(Float64MultiArray(layout=STATUS_LAYOUT,
                                                   data=self.status().values()))
        cfg = self._cfg
        level, problems = diagnostics.OK, []
        refused = sum(self._refused.values())
        if refused:
            level = diagnostics.WARN
            problems.append(f'{refused} inputs refused')
        waited = (time.monotonic_ns() - self._waiting_since) * 1e-9
        missing = self._gate.missing if cfg.mode == 'lockstep' and not self._finished else []
        if not self._started:
            short = cfg.min_subscribers - self._js_pub.get_subscription_count()
            # Every reader matched: only the start delay is left, which is no problem.
            missing = [f'{short} more joint_states readers'] if short > 0 else []
            missing += [f'a reader of {topic}' for topic in self._unread_outputs()]
        if self._paused:
            missing = []  # nothing is awaited while the plant stands
            problems.insert(0, f'paused at t = {self._step * cfg.dt:.6g} s')
        if missing and waited > cfg.warn_after:
            level = diagnostics.WARN
            problems.append(f'waiting {waited:.1f} s for {", ".join(missing)}')
            self.get_logger().warning(problems[-1], throttle_duration_sec=5.0)
        lost = [topic for topic, gone in zip(TORQUE_INPUTS, self._lost) if gone]
        if lost:
            level = diagnostics.ERROR
            problems.insert(0, f'lost {", ".join(lost)}: {cfg.safety.torque} safe torque')
        if self._safety_stop:
            level = diagnostics.ERROR
            problems.insert(0, f'SAFETY STOP: {self._safety_stop}')
        steps = max(self._window_steps, 1)
        share = [n / steps for n in self._window_saturated]
        if max(share) > 0.0:
            problems.append('saturating ' + ', '.join(
                f'{a} {100 * s:.0f}%' for a, s in zip(AXES, share) if s > 0))
        values = {
            'mode': cfg.mode, 'model': cfg.model, 'step': self._step,
            'sim_time_s': self._step * cfg.dt, 'steps_last_window': self._window_steps,
            'inputs_refused': refused,
            **{f'refused.{t}': n for t, n in self._refused.items() if n},
            'duplicate_inputs': self._gate.duplicates,
            **{f'saturation_share.{a}': s for a, s in zip(AXES, share)},
            'step_compute_mean_us': 1e6 * self._window_compute / steps,
            'step_compute_max_us': 1e6 * self._window_compute_max,
            'late_cycles_last_window': self._late, 'waiting_for': ', '.join(missing),
            'finished': self._finished, 'safety_stop': self._safety_stop,
            'commands_lost': ', '.join(lost), 'command_losses': self._lost_events,
            'paused': self._paused, 'states_resent': self._resent,
        }
        if cfg.motor.enabled:
            current_share = [n / steps for n in self._window_current_saturated]
            values.update({f'current_saturation_share.{a}': v
                           for a, v in zip(AXES, current_share)})
            if max(current_share) > 0.0:
                problems.append('current-limited ' + ', '.join(
                    f'{a} {100 * v:.0f}%' for a, v in zip(AXES, current_share) if v > 0))
        if cfg.friction.enabled:
            fp = self._integrator
            values.update({'friction.stuck': ', '.join(a for a, on in zip(AXES, fp.stuck) if on),
                           'friction.work_j': fp.friction_work, 'friction.events': fp.events,
                           'friction.events_capped': fp.events_capped})
        if cfg.mode == 'realtime':
            lat = self._latency
            values.update({
                'answer_latency_median_us': 1e6 * lat.percentile(50),
                'answer_latency_p99_us': 1e6 * lat.percentile(99),
                'answer_latency_max_us': 1e6 * lat.max, 'answers_timed': lat.total,
                'answers_missed': self._answers_missed, 'late_cycles': self._late_total,
                'behind_wall_clock_ms': 1e-6 * self._lag_ns})
        self._diag_pub.publish(diagnostics.array(
            self.get_clock().now().to_msg() if cfg.mode == 'realtime' else
            stamp(self._step * cfg.period_ns),
            diagnostics.status(f'{self.get_fully_qualified_name()}', level,
                               '; '.join(problems) or 'ok', values)))
        self._stats_reset()


STATUS_LAYOUT = labelled_layout(('figure', PLANT_STATUS_FIELDS))

node_factory = Plant
"""Makes this executable's node from rclpy node options (see irst_ros.container)."""

main = main_for(node_factory, PLANT,
                specs=PLANT_SPECS, summary=__doc__.split(chr(10))[0])

if __name__ == '__main__':
    main()
