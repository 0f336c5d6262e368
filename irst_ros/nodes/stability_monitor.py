"""Stability monitor: the closed loop's eigenvalues at the live operating point.

Learns every controller's law from ``/parameter_events`` (and ``get_parameters`` at
start), follows the operating point from ``joint_states``, and answers each state
with ``stability/max_real`` (std_msgs/Float64, 1/s) and ``stability/eigenvalues``
(std_msgs/Float64MultiArray: real parts, then imaginary parts). At once after a gain
change, and at most every ``margins.period`` of simulated time while only the
operating point moves, it publishes ``stability/margins`` (std_msgs/Float64MultiArray, shape
[kind][axis][figure] in the orders of :data:`irst_ros.core.margins.LOOP_KINDS`,
:data:`~irst_ros.core.state.AXES` and :data:`~irst_ros.core.margins.MARGIN_FIELDS`;
the layout's dimension labels say so too). ``/diagnostics``
carries the case of each axis, the Lyapunov verdict, the sampled-data rates, the
eq 23 residual, the distance from eq 33, and the observed decay or growth rate of
pitch and roll beside the predicted one.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray

from irst_ros.bag.cdr import JointStateReader, JointStateRow
from irst_ros.bag.errors import BagError
from irst_ros.core.inputs import StampFilter
from irst_ros.core.linearize import OperatingPointFilter
from irst_ros.core.margins import LOOP_KINDS, MARGIN_FIELDS, AxisMargins, axis_margins
from irst_ros.core.metrics import envelope_rate
from irst_ros.core.monitor_status import (
    LAW_FIELDS, MONITOR_SPECS, RATE_AXES, STATUS_FIELDS, MonitorConfig, MonitorStatus,
    laws_values)
from irst_ros.core.stability import StabilityReport, analyse
from irst_ros.core.state import ANGLE, AXES
from irst_ros.ros import diagnostics, qos
from irst_ros.ros.executor import make_hot, set_batch_period
from irst_ros.ros.gains import GainTracker, controllers_for
from irst_ros.ros.params import ParameterGuard
from irst_ros.ros.runtime import main_for
from irst_ros.ros.types import labelled_layout, state_time
from irst_ros.core.inputs import (
    EIGENVALUES_TOPIC, LAWS_TOPIC, MARGINS_TOPIC, MAX_REAL_TOPIC, STATUS_TOPIC)
from irst_ros.names import MONITOR, NAMESPACE, STATE_TOPIC

MARGINS_LAYOUT = labelled_layout(('kind', LOOP_KINDS), ('axis', AXES),
                                 ('figure', MARGIN_FIELDS))
"""``stability/margins``' layout: each dimension's label names its entries in order."""
STATUS_LAYOUT = labelled_layout(('figure', STATUS_FIELDS))
LAWS_LAYOUT = labelled_layout(('axis', AXES), ('field', LAW_FIELDS))

STATUS_PERIOD_S = 0.25
"""Wall time between ``stability/status`` messages (``stability/laws`` goes out on every
change of a law instead)."""

BATCH_PERIOD_S = 0.005
"""Wall time states gather between takes when the plant does not wait for the monitor."""
THETA_STEP = 1e-3   # rad: recompute when the operating point has moved this much
OMEGA_STEP = 1e-2   # relative change of the azimuth rate that triggers a recompute


class StabilityMonitor(Node):
    """Thin adapter over :func:`irst_ros.core.stability.analyse`."""

    def __init__(self, **options: Any) -> None:
        """``options``: rclpy node options (``name``, ``cli_args``, ``context``, ...)."""
        super().__init__(options.pop('name', MONITOR), namespace=NAMESPACE, **options)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._dirty = True
        self._guard = ParameterGuard(self, MONITOR_SPECS, MonitorConfig.from_values,
                                     self._configure)
        self._tracker = GainTracker(self, controllers_for(list(self._cfg.controlled_axes)),
                                    on_change=self._gains_changed)
        self._stamps = StampFilter()
        self._held: list[JointStateRow] = []
        self._reader = JointStateReader()   # the states are taken raw (irst_ros.bag.cdr)
        self._bad_states = 0
        self._report: StabilityReport | None = None
        self._since = 0
        self._history: deque[tuple[float, ...]] = deque()   # (t, *RATE_AXES' angles)
        self._observed = {'pitch': float('nan'), 'roll': float('nan')}
        self._answered = 0
        self._recomputed = 0
        self._published = 0   # stability/eigenvalues messages
        self._max_real_pub = self.create_publisher(Float64, MAX_REAL_TOPIC, qos.ANALYSIS)
        self._eig_pub = self.create_publisher(Float64MultiArray, EIGENVALUES_TOPIC,
                                              qos.ANALYSIS)
        self._margins: AxisMargins | None = None
        self._margins_due = True   # a gain change, or margins.period of simulated time
        self._margins_t = -math.inf
        self._margins_failed = 0
        self._margins_pub = self.create_publisher(Float64MultiArray, MARGINS_TOPIC,
                                                  qos.ANALYSIS)
        self._status_pub = self.create_publisher(Float64MultiArray, STATUS_TOPIC, qos.STATUS)
        self._laws_pub = self.create_publisher(Float64MultiArray, LAWS_TOPIC, qos.STATUS)
        self._diag_pub = self.create_publisher(
            diagnostics.DiagnosticArray, '/diagnostics', qos.DIAGNOSTICS)
        # Gain events first: taken in one wake-up with a state, they are applied before it.
        make_hot(self, self._tracker.subscription, self.create_subscription(
            JointState, STATE_TOPIC, self._on_state, qos.STATE_RECORDING, raw=True))
        self.create_timer(1.0, self._publish_diagnostics, clock=self._steady)
        self.create_timer(STATUS_PERIOD_S, self._publish_status, clock=self._steady)
        self._publish_laws()

    def _configure(self, cfg: MonitorConfig) -> None:
        self._cfg = cfg
        self._margins_due = True
        # Following asynchronously, it takes states in batches (irst_ros.ros.executor);
        # when the plant waits for its answers it must answer at once.
        set_batch_period(self, 0.0 if cfg.answer_every_state else BATCH_PERIOD_S)
        self._filter = OperatingPointFilter(cfg.tau)
        self._dirty = True

    def _gains_changed(self, axis: str) -> None:
        self._dirty = True
        self._margins_due = True
        self._publish_laws()
        if self._held and self._tracker.complete:
            held, self._held = self._held, []
            for msg in held:
                self._answer(msg)

    def _on_state(self, data: bytes) -> None:
        try:
            msg = self._reader.read(data)
        except BagError as exc:
            reason = f'a joint_states that does not decode: {exc}'
        else:
            reason = ('a joint_states without azimuth, pitch, roll'
                      if len(msg.position) < 3 or len(msg.velocity) < 3 or msg.name[:3] != AXES
                      else '')
        if reason:
            self._bad_states += 1
            self.get_logger().warning(f'ignored {reason} ({self._bad_states} so far)',
                                      throttle_duration_sec=1.0)
            return
        if not self._tracker.complete:
            self._held.append(msg)  # answered as soon as every controller's law is known
            return
        self._answer(msg)

    def _answer(self, msg: JointStateRow) -> None:
        cfg = self._cfg
        stamp = msg.stamp_ns
        kind, dt = self._stamps.classify(stamp, cfg.period)
        if kind == StampFilter.DUPLICATE:
            return
        if kind == StampFilter.RESTART:
            self._history.clear()
            self._filter = OperatingPointFilter(cfg.tau)
        t = stamp * 1e-9
        op = self._filter.update(msg.position[ANGLE['pitch']], msg.position[ANGLE['roll']],
                                 msg.velocity[ANGLE['azimuth']], dt)
        self._history.append((t, *(msg.position[ANGLE[a]] for a in RATE_AXES)))
        self._answered += 1
        while self._history and self._history[0][0] < t - cfg.window:
            self._history.popleft()
        self._since += 1
        # Moved since the point last analysed (not since the previous state: the lagged
        # point creeps a little every state while the scan spins up).
        last = self._report.op if self._report is not None else op
        moved = (abs(op.theta - last.theta) > THETA_STEP
                 or abs(op.phi - last.phi) > THETA_STEP
                 or abs(op.omega - last.omega) > OMEGA_STEP * max(1.0, abs(op.omega)))
        recompute = self._dirty or self._report is None or moved or self._since >= cfg.every
        if recompute:
            self._recompute(op, t)
        if not (recompute or cfg.answer_every_state):
            return
        report = self._report
        assert report is not None
        self._max_real_pub.publish(Float64(data=report.max_real))
        self._eig_pub.publish(Float64MultiArray(
            data=[*report.eigenvalues.real.tolist(), *report.eigenvalues.imag.tolist()]))
        self._published += 1

    def _recompute(self, op: Any, t: float) -> None:
        laws = self._tracker.laws()
        assert laws is not None
        cfg = self._cfg
        report = analyse(cfg.gimbal, op, laws, cfg.period, cfg.model, cfg.hardware)
        # The margins cost about 1.2 eigenvalue analyses (BENCHMARKS.md): at once after a
        # gain change, else at most every margins.period while the scan spins up.
        if self._margins_due or t - self._margins_t >= cfg.margins_period or t < self._margins_t:
            self._margins_due, self._margins_t = False, t
            try:
                self._margins = axis_margins(cfg.gimbal, op, laws, period=cfg.period,
                                             model=cfg.model, hardware=cfg.hardware)
            except (ValueError, np.linalg.LinAlgError) as exc:
                # A bug, not an input; the eigenvalues above still stand, so keep going.
                self._margins_failed += 1
                self.get_logger().error(f'margins not computed at {op}: {exc!r} '
                                        f'({self._margins_failed} so far)',
                                        throttle_duration_sec=1.0)
            else:
                self._margins_pub.publish(Float64MultiArray(layout=MARGINS_LAYOUT,
                                                            data=self._margins.values()))
        if self._report is not None and report.verdict != self._report.verdict:
            self.get_logger().info(f'closed loop now {report.summary()}')
        self._report = report
        self._dirty = False
        self._since = 0
        self._recomputed += 1

    def _observe(self) -> None:
        if len(self._history) < 10:
            return
        h = np.array(self._history)
        for col, axis in enumerate(RATE_AXES, start=1):
            # The raw angle: a window mean or a lagged operating point biases the peaks.
            self._observed[axis] = envelope_rate(h[:, 0], h[:, col])

    def _publish_laws(self) -> None:
        """``stability/laws``, once every law is known and whenever one changes."""
        laws = self._tracker.laws()
        if laws is not None:
            self._laws_pub.publish(Float64MultiArray(layout=LAWS_LAYOUT,
                                                     data=laws_values(laws)))

    def status(self) -> MonitorStatus:
        """The newest analysis and how far the states have been followed."""
        last = self._stamps.last
        counts = {'stamp_ns': -1 if last is None else last, 'answered': self._answered,
                  'recomputed': self._recomputed, 'published': self._published,
                  'margins_failed': self._margins_failed}
        if self._report is None:
            return MonitorStatus(**counts)
        return MonitorStatus.of(self._report, observed=self._observed, **counts)

    def _publish_status(self) -> None:
        self._status_pub.publish(Float64MultiArray(layout=STATUS_LAYOUT,
                                                   data=self.status().values()))

    def _publish_diagnostics(self) -> None:
        """For people: the status in words; nothing reads it back."""
        self._observe()
        report = self._report
        status = self.status()
        if report is None:
            missing = [a for a, g in self._tracker.gains.items() if g is None]
            line = diagnostics.status(
                self.get_fully_qualified_name(), diagnostics.WARN,
                f'waiting for the laws of {", ".join(missing)}' if missing else
                'waiting for joint_states', {'answered': self._answered,
                                             'bad_states': self._bad_states})
        else:
            level = {'asymptotically stable': diagnostics.OK,
                     'marginally stable': diagnostics.WARN}.get(report.verdict, diagnostics.ERROR)
            values: dict[str, Any] = {
                **{k: v for k, v in status.to_json().items() if k != 'paper_eq33_eigenvalues'},
                'lyapunov': report.lyapunov.message,
                'eigenvalues': _complex_text(report.eigenvalues),
                'bad_states': self._bad_states}
            if self._margins is not None:
                for axis, m in self._margins.sampled.items():
                    values[f'margins.{axis}'] = m.summary()
            if report.paper_eigenvalues is not None:
                values['paper_eq33_eigenvalues'] = _complex_text(report.paper_eigenvalues)
            line = diagnostics.status(self.get_fully_qualified_name(), level,
                                      status.summary(), values)
        self._diag_pub.publish(diagnostics.array(state_time(self._stamps.last, self), line))


def _complex_text(values: Any) -> str:
    return ', '.join(f'{z.real:.4g}{z.imag:+.4g}j' for z in values)


node_factory = StabilityMonitor
"""Makes this executable's node from rclpy node options (see irst_ros.container)."""

main = main_for(node_factory, MONITOR,
                specs=MONITOR_SPECS, summary=__doc__.split(chr(10))[0])

if __name__ == '__main__':
    main()
