"""Recorder node: writes topics to a rosbag2-compatible MCAP bag, never deserializing.

Subscribes in raw mode to the topics it is told to record (``topics``, a ``regex``,
or all; minus ``exclude``), with QoS matched to what their publishers offer (KEEP_ALL,
so nothing is overwritten while Python catches up), and writes the CDR bytes as they
come. The bag is flushed at least every second, and within :data:`IDLE_FLUSH_S` twice
over of the messages stopping (the run ended or paused), so the bag on disk holds all of
a finished run at once; after ``kill -9``, ``irst bag recover`` rebuilds it up to the
last flush.

With ``frames_hz`` > 0 it also writes ``/tf`` (tf2_msgs/TFMessage, the gimbal's frames
of :mod:`irst_ros.core.frames`) from the states, at that simulated rate: tf2_msgs has
no wheel on PyPI, so no node of the stack can publish it, and a bag opened in Foxglove
or played by ``irst view --bag`` then shows the gimbal turn.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass
from typing import Any, Callable, Mapping

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Empty

from irst_ros.bag.cdr import TF_TYPE, FrameSampler
from irst_ros.bag.errors import BagError
from irst_ros.bag.qos import duration
from irst_ros.bag.cdr import cdr_stamp_ns
from irst_ros.bag.writer import BagWriter
from irst_ros.core.base import BASE_TOPIC
from irst_ros.core.frames import TF_TOPIC
from irst_ros.core.inputs import RECORDER_READY
from irst_ros.errors import ParameterError
from irst_ros.ros import diagnostics, qos
from irst_ros.ros.executor import make_hot, set_batch_period
from irst_ros.core.schema import ParamSpec
from irst_ros.ros.params import ParameterGuard
from irst_ros.ros.runtime import close_before_teardown, main_for
from irst_ros.ros.types import message_class, state_time
from irst_ros.names import NAMESPACE, RECORDER, STATE_TOPIC, fqn, frame_prefix

RECORDER_SPECS = [
    ParamSpec('output', 'bag directory to create (it must not exist)', read_only=True,
              kind='string'),
    ParamSpec('topics', 'topics to record; empty records every topic', read_only=True,
              kind='string_array'),
    ParamSpec('regex', 'also record topics matching this regular expression', read_only=True,
              kind='string'),
    ParamSpec('exclude', 'never record topics matching this regular expression',
              read_only=True, kind='string'),
    ParamSpec('expected_topics', "topics to subscribe before their publishers exist, as "
              "'name=pkg/msg/Type' (the stack's state and commands)", read_only=True,
              kind='string_array'),
    ParamSpec('compression', 'MCAP chunk compression: zstd, lz4 or none', read_only=True,
              kind='string'),
    ParamSpec('max_bag_size', 'split the bag past this many bytes (0: never)', 0, 1e15,
              read_only=True, kind='integer'),
    ParamSpec('max_bag_duration', 'split the bag past this many seconds (0: never)', 0.0, 1e9,
              read_only=True),
    ParamSpec('frames_hz', 'simulated rate (Hz) of the /tf frames written from the states '
              '(0: none)', 0.0, 1e4, read_only=True),
    ParamSpec('log_time', "messages' log time: 'clock' (the node clock; under use_sim_time "
              "the newest /clock) or 'state' (the stamp of the newest joint_states, which "
              "needs no /clock reader)", read_only=True, kind='string'),
]

LOG_TIMES = ('clock', 'state')


@dataclass(frozen=True)
class RecorderConfig:
    """The recorder's validated parameters."""

    output: str
    topics: tuple[str, ...]
    regex: re.Pattern[str] | None
    exclude: re.Pattern[str] | None
    expected: tuple[tuple[str, str], ...]
    """(topic, pkg/msg/Type) to subscribe before their publishers exist."""
    log_time: str
    compression: str
    max_bag_size: int
    max_bag_duration: float
    frames_hz: float

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> RecorderConfig:
        """Build from the node's ``{parameter: value}``; raise ParameterError."""
        if not values['output']:
            raise ParameterError('output must name the bag directory to create '
                                 '(-p output:=/path/to/bag)')
        try:
            regex = re.compile(values['regex']) if values['regex'] else None
            exclude = re.compile(values['exclude']) if values['exclude'] else None
        except re.error as exc:
            raise ParameterError(f'regex/exclude is not a regular expression: {exc}') from None
        expected = []
        for item in values['expected_topics']:
            if not item:
                continue
            name, sep, msgtype = item.partition('=')
            if not sep or msgtype.count('/') != 2:
                raise ParameterError(f"expected_topics entries are 'name=pkg/msg/Type', "
                                     f"got {item!r}")
            expected.append((name, msgtype))
        if values['log_time'] not in LOG_TIMES:
            raise ParameterError(f'log_time must be one of {", ".join(LOG_TIMES)}, '
                                 f'got {values["log_time"]!r}')
        return cls(output=str(values['output']),
                   topics=tuple(t for t in values['topics'] if t), regex=regex,
                   exclude=exclude, expected=tuple(expected), log_time=str(values['log_time']),
                   compression=str(values['compression']),
                   max_bag_size=int(values['max_bag_size']),
                   max_bag_duration=float(values['max_bag_duration']),
                   frames_hz=float(values['frames_hz']))

    def wants(self, topic: str, fqn_topics: set[str]) -> bool:
        if self.exclude is not None and self.exclude.search(topic):
            return False
        if not self.topics and self.regex is None:
            return True
        return topic in fqn_topics or bool(self.regex and self.regex.search(topic))


def offered_profiles(offered: list[QoSProfile]) -> list[dict[str, Any]]:
    """Return offered QoS profiles as rosbag2 records them (see :mod:`irst_ros.bag.qos`)."""
    def name(policy: Any) -> str:
        return policy.name.lower()
    return [{'history': name(q.history), 'depth': q.depth,
             'reliability': name(q.reliability), 'durability': name(q.durability),
             'deadline': duration(q.deadline.nanoseconds),
             'lifespan': duration(q.lifespan.nanoseconds),
             'liveliness': name(q.liveliness),
             'liveliness_lease_duration': duration(q.liveliness_lease_duration.nanoseconds),
             'avoid_ros_namespace_conventions': q.avoid_ros_namespace_conventions}
            for q in offered]


def matched_qos(infos: list[Any]) -> QoSProfile:
    """Return a reader QoS every publisher can serve: reliable / transient-local only if
    all offer it, KEEP_ALL always."""
    reliable = bool(infos) and all(
        i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
    transient = bool(infos) and all(
        i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE)


BATCH_PERIOD_S = 0.005
"""Wall time the recorder lets messages gather between takes: nothing waits on it."""


IDLE_FLUSH_S = 0.1
"""Wall seconds without a new message after which the recorder flushes what it wrote."""

READY_TIMEOUT_S = 10.0
"""Longest the recorder waits for a publisher of every expected topic before it says
``recorder/ready`` anyway (naming those it did not see)."""


class Recorder(Node):
    """Subscribes raw and writes; the bag format lives in :mod:`irst_ros.bag`."""

    def __init__(self, **options: Any) -> None:
        """``options``: rclpy node options (``name``, ``cli_args``, ``context``, ...)."""
        super().__init__(options.pop('name', RECORDER), namespace=NAMESPACE, **options)
        close_before_teardown(self, Recorder.close)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._guard = ParameterGuard(self, RECORDER_SPECS, RecorderConfig.from_values,
                                     self._configure)
        cfg = self._cfg
        self._subs: dict[str, Any] = {}
        set_batch_period(self, BATCH_PERIOD_S)   # see irst_ros.ros.executor
        # Under use_sim_time the log time is the newest /clock this recorder received
        # itself: the node clock follows /clock only when the executor's slow path runs.
        self._sim_time = bool(self.get_parameter('use_sim_time').value)
        self._clock_ns: int | None = None
        ns = self.get_namespace().rstrip('/')
        self._state_topic = fqn(STATE_TOPIC, ns)
        self._state_ns = 0  # log_time 'state': before the first state, simulated time 0
        self._last_state_stamp: int | None = None
        self._repeated = 0  # states the plant sent again, recorded once
        self._wanted = {fqn(t, ns) for t in cfg.topics}
        try:
            self._bag = BagWriter(cfg.output, compression=cfg.compression,
                                  max_size=cfg.max_bag_size,
                                  max_duration=cfg.max_bag_duration)
        except BagError as exc:
            raise ParameterError(str(exc)) from None
        self._errors = 0
        self._diag_pub = self.create_publisher(
            diagnostics.DiagnosticArray, '/diagnostics', qos.DIAGNOSTICS)
        self._base_topic = fqn(BASE_TOPIC, ns)
        # The stack's own streams, states and answers: their publishers' QoS is known (the
        # states' profile, qos.STATE = qos.COMMAND), so the channel and metadata.yaml can
        # say it before any publisher exists.
        self._expected = set()
        for name, msgtype in cfg.expected:
            topic = fqn(name, ns)
            self._expected.add(topic)
            self._subscribe(topic, msgtype, qos.STATE_RECORDING, offered_profiles([qos.STATE]))
        # The gimbal's frames, from the states (and the base motion, on a moving base).
        self._frames = (FrameSampler(round(1e9 / cfg.frames_hz),
                                     moving_base=self._base_topic in self._expected,
                                     prefix=frame_prefix(self.get_namespace()))
                        if cfg.frames_hz > 0 else None)
        if self._frames is not None:
            self._bag.add_topic(TF_TOPIC, TF_TYPE, offered_profiles([qos.FRAMES]))
        # Ready once every expected topic has a publisher matched (see _say_ready).
        self._ready_pub = self.create_publisher(Empty, RECORDER_READY, qos.READY)
        self._ready_topic = self._ready_pub.topic_name   # not recorded (see _discover)
        self._ready_since = self._steady.now()
        self._ready_timer = self.create_timer(0.02, self._say_ready, clock=self._steady)
        # Wall time: discovery and flushing must go on while simulated time stands.
        self.create_timer(0.2, self._discover, clock=self._steady)
        self.create_timer(1.0, self._heartbeat, clock=self._steady)
        self.create_timer(IDLE_FLUSH_S, self._flush_when_idle, clock=self._steady)
        self._discover()
        self.get_logger().info(f'recording to {cfg.output}')

    def _configure(self, cfg: RecorderConfig) -> None:
        self._cfg = cfg

    def _say_ready(self) -> None:
        """Publish ``recorder/ready`` once every expected topic's reader has matched a
        publisher (its own discovery, which the plant cannot see), or after
        READY_TIMEOUT_S with a warning naming those that have not."""
        waiting = [topic for topic, sub in self._subs.items()
                   if topic in self._expected and sub is not None
                   and sub.get_publisher_count() == 0]
        late = (self._steady.now() - self._ready_since).nanoseconds * 1e-9 > READY_TIMEOUT_S
        if waiting and not late:
            return
        if waiting:
            self.get_logger().warning(f'ready without a publisher of {", ".join(waiting)} '
                                      f'after {READY_TIMEOUT_S:g} s')
        self._ready_timer.cancel()
        self._ready_pub.publish(Empty())

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if (not types or not self._cfg.wants(topic, self._wanted)
                    or topic == self._ready_topic):
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue
            if topic in self._subs:
                continue
            self._subscribe(topic, types[0], matched_qos(infos),
                            offered_profiles([i.qos_profile for i in infos]))

    def _subscribe(self, topic: str, type_name: str, profile: QoSProfile,
                   offered: list[dict[str, Any]]) -> None:
        try:
            msg_class = message_class(type_name)
            self._bag.add_topic(topic, type_name, offered)
        except (BagError, ImportError, AttributeError, ValueError) as exc:
            self._errors += 1
            self.get_logger().warning(f'cannot record {topic} ({type_name}): {exc}')
            self._subs[topic] = None
            return
        self._subs[topic] = self.create_subscription(
            msg_class, topic, self._writer_for(topic), profile, raw=True)
        # /clock and the states first, so what answers a state taken in the same wake-up
        # is logged at its time.
        first = topic in ('/clock', self._state_topic)
        make_hot(self, self._subs[topic], first=first)

    def _writer_for(self, topic: str):  # type: ignore[no-untyped-def]
        follows_clock = topic == '/clock'
        by_state = self._cfg.log_time == 'state'
        is_state = topic == self._state_topic
        is_base = topic == self._base_topic

        def callback(data: bytes, info: dict[str, Any]) -> None:
            if follows_clock:
                try:
                    self._clock_ns = cdr_stamp_ns(data)
                except BagError:
                    pass  # an unreadable /clock is recorded, not followed
            if is_state:
                try:
                    stamp = cdr_stamp_ns(data)
                except BagError:
                    stamp = None  # an unreadable state is recorded; the log time stands
                if stamp is not None and stamp == self._last_state_stamp:
                    self._repeated += 1  # the plant sent it again (a late joiner's answer)
                    return
                if stamp is not None:
                    self._last_state_stamp = stamp
                    if by_state:
                        self._state_ns = stamp
            if by_state:
                now = self._state_ns
            elif not self._sim_time:
                now = time.time_ns()  # the ROS clock is the system clock here, and cheaper
            elif self._clock_ns is not None:
                now = self._clock_ns
            else:
                now = self.get_clock().now().nanoseconds
            try:
                # rosbag2's send_timestamp: when the publisher sent it (its source time).
                self._bag.write(topic, data, now, info['source_timestamp'])
                if self._frames is not None and (is_state or is_base):
                    frame = self._frames.base(data) if is_base else self._frames.state(data)
                    if frame is not None:
                        self._bag.write(TF_TOPIC, frame[1], now)
            except (BagError, OSError) as exc:
                self._errors += 1
                self.get_logger().error(f'writing {topic} failed: {exc}',
                                        throttle_duration_sec=1.0)
        return callback

    def _heartbeat(self) -> None:
        self._flush(self._bag.flush)
        counts = {t.name: t.message_count for t in self._bag.topics.values()}
        self._diag_pub.publish(diagnostics.array(
            state_time(self._last_state_stamp, self),   # the stack's time, as every node's
            diagnostics.status(self.get_fully_qualified_name(),
                               diagnostics.ERROR if self._errors else diagnostics.OK,
                               f'{self._errors} errors' if self._errors else 'recording',
                               {'output': self._cfg.output, 'topics': len(counts),
                                'messages': sum(counts.values()), 'errors': self._errors})))

    def _flush_when_idle(self) -> None:
        """Flush once no message came for a whole check period and some are unflushed."""
        self._flush(self._bag.flush_if_idle)

    def _flush(self, flush: Callable[[], Any]) -> None:
        """Run one of the bag's flushes; a failure (a full disk) is counted and said."""
        try:
            flush()
        except OSError as exc:
            self._errors += 1
            self.get_logger().error(f'flushing the bag failed: {exc}', throttle_duration_sec=5.0)

    def _drain(self) -> int:
        """Write what the readers still hold: when ``ros2 launch`` stops every node at
        once, the last states may have been acknowledged but not yet taken."""
        count = 0
        for sub in self._subs.values():
            if sub is None:
                continue
            try:
                while (taken := sub.handle.take_message(sub.msg_type, sub.raw)) is not None:
                    sub.callback(*taken)
                    count += 1
            except Exception:  # noqa: BLE001 - a handle already gone: what was written stays
                continue
        return count

    _closed = False

    def close(self) -> None:
        """Write what is still queued, then close the bag (summary and metadata); once."""
        if not self._closed:
            self._closed = True
            self._drain()
            self._bag.close()

    def destroy_node(self) -> None:
        """:meth:`close`, then the node."""
        self.close()
        super().destroy_node()


node_factory = Recorder
"""Makes this executable's node from rclpy node options (see irst_ros.container)."""

main = main_for(node_factory, RECORDER,
                specs=RECORDER_SPECS, summary=__doc__.split(chr(10))[0])

if __name__ == '__main__':
    main()
