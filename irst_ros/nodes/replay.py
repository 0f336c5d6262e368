"""Replay node: publishes a bag's serialized messages back, on the bag's own timing.

Parameters: ``bag`` (directory), ``rate`` (time factor), ``loop``, ``start_offset`` and
``duration`` (s of bag time), ``topics`` (empty: all), ``remap`` (``from:=to`` entries),
``publish_clock`` (``/clock`` follows the bag's time; a recorded ``/clock`` is then not
replayed). Each topic is published with the QoS recorded in the bag's metadata.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Mapping

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg

from irst_ros.bag.errors import BagError
from irst_ros.bag.reader import info, iter_raw
from irst_ros.errors import ConfigError, ParameterError
from irst_ros.ros import qos
from irst_ros.ros.executor import make_hot
from irst_ros.core.schema import ParamSpec
from irst_ros.ros.params import ParameterGuard
from irst_ros.ros.runtime import NodeFinished, main_for
from irst_ros.ros.types import message_class, stamp
from irst_ros.names import NAMESPACE, REPLAY

REPLAY_SPECS = [
    ParamSpec('bag', 'bag directory to replay', read_only=True, kind='string'),
    ParamSpec('rate', 'playback speed factor (2: twice as fast)', 1e-3, 1e3, read_only=True),
    ParamSpec('loop', 'start again at the end', read_only=True, kind='bool'),
    ParamSpec('start_offset', 'bag seconds to skip at the start', 0.0, 1e9, read_only=True),
    ParamSpec('duration', 'bag seconds to play (0: to the end)', 0.0, 1e9, read_only=True),
    ParamSpec('topics', 'topics to replay (empty: all)', read_only=True, kind='string_array'),
    ParamSpec('remap', "topic remappings 'from:=to'", read_only=True, kind='string_array'),
    ParamSpec('publish_clock', 'publish /clock from the bag time', read_only=True, kind='bool'),
    ParamSpec('wait_for_subscribers', 'start once every replayed topic has this many readers',
              0, 1000, read_only=True, kind='integer'),
    ParamSpec('start_delay', 'wall time (s) between the readers matching and the first '
              'message (discovery is asymmetric: each reader must match the replay back)',
              0.0, 60.0, read_only=True),
]

TICK_S = 5e-4
REPLAY_DEPTH = 1000


def recorded_qos(profiles: list[dict[str, Any]]) -> QoSProfile:
    """Return the QoS a topic was offered with, from its parsed offered_qos_profiles
    (:func:`irst_ros.bag.qos.parse_profiles`)."""
    first = profiles[0] if profiles else {}
    reliable = first.get('reliability', 'reliable') == 'reliable'
    transient = first.get('durability', 'volatile') == 'transient_local'
    # Reliability and durability as recorded; a deep history so that playing faster
    # than readers acknowledge loses nothing (a late joiner may get up to REPLAY_DEPTH).
    return QoSProfile(history=HistoryPolicy.KEEP_LAST,
                      depth=max(int(first.get('depth', 1) or 1), REPLAY_DEPTH),
                      reliability=ReliabilityPolicy.RELIABLE if reliable
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if transient
                      else DurabilityPolicy.VOLATILE)


@dataclass(frozen=True)
class ReplayConfig:
    """The replay node's validated parameters (the bag itself is read by the node)."""

    bag: str
    rate: float
    loop: bool
    start_offset: float
    duration: float
    topics: frozenset[str]
    remap: Mapping[str, str]
    publish_clock: bool
    wait_for_subscribers: int
    start_delay: float

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> ReplayConfig:
        """Build from the node's ``{parameter: value}``; raise ParameterError."""
        if not values['bag']:
            raise ParameterError('bag must name a bag directory (-p bag:=/path/to/bag)')
        remap: dict[str, str] = {}
        for item in values['remap']:
            if not item:
                continue
            src, sep, dst = item.partition(':=')
            if not sep or not src or not dst:
                raise ParameterError(f"remap entries are 'from:=to', got {item!r}")
            remap[src] = dst
        return cls(bag=str(values['bag']), rate=float(values['rate']),
                   loop=bool(values['loop']), start_offset=float(values['start_offset']),
                   duration=float(values['duration']),
                   topics=frozenset(t for t in values['topics'] if t), remap=remap,
                   publish_clock=bool(values['publish_clock']),
                   wait_for_subscribers=int(values['wait_for_subscribers']),
                   start_delay=float(values['start_delay']))


class Replay(Node):
    """Publishes due messages on a wall-clock tick; the bag reading is :mod:`irst_ros.bag`."""

    def __init__(self, **options: Any) -> None:
        """``options``: rclpy node options (``name``, ``cli_args``, ``context``, ...)."""
        super().__init__(options.pop('name', REPLAY), namespace=NAMESPACE, **options)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._guard = ParameterGuard(self, REPLAY_SPECS, ReplayConfig.from_values,
                                     self._configure)
        cfg = self._cfg
        try:
            self._info = info(cfg.bag)
        except BagError as exc:
            raise ConfigError(f'invalid start-up parameters: {exc}') from None
        self._pubs: dict[str, Any] = {}
        for name, msgtype, _ in self._info.topics:
            if cfg.topics and name not in cfg.topics:
                continue
            if name == '/clock' and cfg.publish_clock:
                continue
            try:
                msg_class = message_class(msgtype)
            except (ImportError, AttributeError, ValueError):
                # e.g. /tf: tf2_msgs has no wheel on PyPI (irst view --bag shows it)
                self.get_logger().warning(f'not replaying {name}: its type {msgtype} is not '
                                          f'installed here')
                continue
            self._pubs[name] = self.create_publisher(
                msg_class, cfg.remap.get(name, name),
                recorded_qos(self._info.offered_qos.get(name, [])))
        self._clock_pub = (self.create_publisher(ClockMsg, '/clock', qos.CLOCK)
                           if cfg.publish_clock else None)
        self._messages = self._load()
        if not self._messages:
            raise ParameterError(f'{cfg.bag} has nothing to replay in the chosen window')
        self._published = 0
        self._done = False
        self._playing = False
        self._matched_at: float | None = None
        # Spun directly by irst_ros.ros.executor.LoopExecutor: this is the playback clock.
        make_hot(self, self.create_timer(TICK_S, self._tick, clock=self._steady))
        span = (self._messages[-1][0] - self._messages[0][0]) * 1e-9
        self.get_logger().info(f'replaying {len(self._messages)} messages ({span:.3f} s of bag '
                               f'time) at rate {cfg.rate:g}')

    def _configure(self, cfg: ReplayConfig) -> None:
        self._cfg = cfg

    def _load(self) -> list[tuple[int, str, bytes]]:
        cfg = self._cfg
        start = self._info.start_ns + int(cfg.start_offset * 1e9)
        end = start + int(cfg.duration * 1e9) if cfg.duration > 0 else None
        out = [(log, topic, data)
               for topic, _, data, log in iter_raw(cfg.bag, set(self._pubs))
               if log >= start and (end is None or log <= end)]
        out.sort(key=lambda m: m[0])
        return out

    def _restart(self) -> None:
        self._index = 0
        self._t0_bag = self._messages[0][0]
        self._t0_wall = time.monotonic()  # playback pacing only; not node time

    def _tick(self) -> None:
        cfg = self._cfg
        if not self._playing:
            if any(p.get_subscription_count() < cfg.wait_for_subscribers
                   for p in self._pubs.values()):
                self._matched_at = None
                return
            now = time.monotonic()
            if self._matched_at is None:
                self._matched_at = now
            if cfg.wait_for_subscribers and now - self._matched_at < cfg.start_delay:
                return  # a reader that has not matched back would drop the first messages
            self._playing = True
            self._restart()
        now_bag = self._t0_bag + int((time.monotonic() - self._t0_wall) * cfg.rate * 1e9)
        msgs = self._messages
        while self._index < len(msgs) and msgs[self._index][0] <= now_bag:
            log, topic, data = msgs[self._index]
            if self._clock_pub is not None:
                self._clock_pub.publish(ClockMsg(clock=stamp(log)))
            self._pubs[topic].publish(data)
            self._index += 1
            self._published += 1
        if self._index >= len(msgs) and not self._done:
            if cfg.loop:
                self._restart()
            else:
                self._done = True
                self.get_logger().info(f'replay done: {self._published} messages')
                self.create_timer(0.5, self._exit, clock=self._steady)

    def _exit(self) -> None:
        raise NodeFinished


node_factory = Replay
"""Makes this executable's node from rclpy node options (see irst_ros.container)."""

main = main_for(node_factory, REPLAY,
                specs=REPLAY_SPECS, summary=__doc__.split(chr(10))[0])

if __name__ == '__main__':
    main()
