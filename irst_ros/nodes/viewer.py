"""Viewer node: the stack live in Foxglove, through a Foxglove WebSocket server.

Bridges every topic of the graph (minus ``exclude``) to a Foxglove channel with its
ROS 2 schema (``ros2msg``) and its CDR bytes as they come, never deserializing, as
foxglove_bridge does: Plot, Raw Messages, Diagnostics and State Transitions panels
work on them. Also serves:

- **time**: the newest state's stamp (simulated time in lockstep), ~30 times a second;
- **the gimbal in 3D**: the plant's ``robot_description`` (URDF) and ``/tf``, the frames
  of the states (:mod:`irst_ros.core.frames`) at ``frames_hz`` simulated;
- **tuning**: Foxglove's Parameters capability on every controller's ROS parameters,
  named ``/irst/<axis>_controller.<parameter>``. A value set in Foxglove goes to the
  controller's ``set_parameters`` service, so its checks and stability gate decide;
  a refusal comes back as a Foxglove status message with the controller's reason, and a
  change made elsewhere (``ros2 param set``, a tune topic) shows from
  ``/parameter_events``.

A topic is read from DDS only while a Foxglove client subscribes to it (the states, the
base motion and the description always), with reliable, volatile KEEP_LAST readers: the
stack's KEEP_LAST writers never wait for them, so a slow or stalled viewer cannot hold
the loop back. Whatever a client sends, however it leaves, the node logs it, counts it
and goes on.
"""

from __future__ import annotations

import re
import threading
import time
from dataclasses import dataclass
from typing import Any, Mapping

import foxglove
from foxglove.websocket import Capability, ServerListener, StatusLevel
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterEvent, ParameterType
from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
from rclpy.clock import Clock, ClockType
from rclpy.qos import DurabilityPolicy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python

from irst_ros.bag.cdr import TF_TYPE, FrameSampler
from irst_ros.bag.errors import BagError
from irst_ros.bag.cdr import cdr_stamp_ns
from irst_ros.core.base import BASE_TOPIC
from irst_ros.core.frames import ROBOT_DESCRIPTION_TOPIC, TF_TOPIC
from irst_ros.errors import ConfigError, ParameterError
from irst_ros.ros import diagnostics, qos
from irst_ros.ros.executor import make_cold, make_hot, set_batch_period
from irst_ros.core.schema import ParamSpec
from irst_ros.ros.params import ParameterGuard
from irst_ros.ros.runtime import close_before_teardown, main_for
from irst_ros.ros.types import message_class, state_time
from irst_ros.view.channels import ChannelTable
from irst_ros.names import CONTROLLER_NAMES, NAMESPACE, STATE_TOPIC, VIEWER, fqn, frame_prefix

VIEWER_SPECS = [
    ParamSpec('port', 'TCP port of the Foxglove WebSocket server (0: any free port)',
              0, 65535, read_only=True, kind='integer'),
    ParamSpec('host', 'address the server listens on (127.0.0.1: this machine only)',
              read_only=True, kind='string'),
    ParamSpec('exclude', 'topics not to bridge (a regular expression; empty: none)',
              read_only=True, kind='string'),
    ParamSpec('frames_hz', 'simulated rate (Hz) of the /tf frames made from the states '
              '(0: none)', 0.0, 1e4, read_only=True),
]

SET_TIMEOUT_S = 10.0
"""Longest a parameter set from Foxglove waits for the controller's answer (a gated set
answers in milliseconds; 3 s proved too short once, for a realtime stack on a machine
that a test suite also loaded)."""

SET_RETRY_S = 0.5
"""A set not answered in this long is sent again (until SET_TIMEOUT_S), the first reply
to any copy taken: a service drops the reply to a client whose reader it has not
matched yet (discovery is per pair of endpoints), and setting the same values twice
changes nothing."""

ASK_AGAIN_S = 2.0
"""Wall seconds after which a controller that has not told its parameters is asked again."""

TIME_PERIOD_S = 1.0 / 30.0
"""Wall seconds between the time messages (and the robot description re-sends)."""

BACKLOG = 8192
"""Messages the server queues per client before it drops the oldest: 5 s of the layout's
topics in lockstep (the SDK's default, 1024, is under a second)."""

BATCH_PERIOD_S = 0.01
"""Wall time the viewer lets messages gather between takes (see irst_ros.ros.executor)."""


@dataclass(frozen=True)
class ViewerConfig:
    """The viewer's validated parameters."""

    port: int
    host: str
    exclude: re.Pattern[str] | None
    frames_hz: float

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> ViewerConfig:
        try:
            exclude = re.compile(values['exclude']) if values['exclude'] else None
        except re.error as exc:
            raise ParameterError(f'exclude is not a regular expression: {exc}') from None
        if not values['host']:
            raise ParameterError('host must name the address to listen on '
                                 '(-p host:=127.0.0.1)')
        return cls(port=int(values['port']), host=str(values['host']), exclude=exclude,
                   frames_hz=float(values['frames_hz']))


def _to_foxglove(name: str, ros_type: int, value: Any) -> foxglove.Parameter:
    """A ROS parameter value as Foxglove's: doubles keep their type when whole."""
    if ros_type == ParameterType.PARAMETER_DOUBLE:
        return foxglove.Parameter(name, value=float(value), type=foxglove.ParameterType.Float64)
    if ros_type == ParameterType.PARAMETER_DOUBLE_ARRAY:
        return foxglove.Parameter(name, value=[float(v) for v in value],
                                  type=foxglove.ParameterType.Float64Array)
    return foxglove.Parameter(name, value=list(value) if isinstance(value, tuple) else value)


def _to_ros(name: str, ros_type: int | None, value: Any) -> ParameterMsg:
    """A Foxglove value as the ROS parameter it sets; a whole number for a double (the
    wire cannot tell 1 from 1.0) becomes a double. Any other mismatch goes as it is:
    the controller refuses it with ROS's own reason."""
    if isinstance(value, bool):
        pass
    elif ros_type == ParameterType.PARAMETER_DOUBLE and isinstance(value, int):
        value = float(value)
    elif (ros_type == ParameterType.PARAMETER_DOUBLE_ARRAY and isinstance(value, list)
          and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        value = [float(v) for v in value]
    return Parameter(name, value=value).to_parameter_msg()


class ParameterMirror:
    """The controllers' ROS parameters, as Foxglove names them (``<node fqn>.<name>``).

    Learnt from each controller's ``list_parameters`` / ``get_parameters`` services when
    it appears, then kept from ``/parameter_events``. Sets go to ``set_parameters``.
    Every method may be called from the Foxglove server's threads.
    """

    def __init__(self, context: Any, namespace: str, name: str) -> None:
        # Its own node and executor thread: the viewer's executor takes the streams'
        # messages first (they are always ready), which would leave a service reply
        # waiting for as long as the stream flows.
        self._node = Node(name, namespace=namespace, context=context,
                          start_parameter_services=False)
        self._executor = SingleThreadedExecutor(context=context)
        self._executor.add_node(self._node)
        self._nodes = {fqn(n, namespace) for n in CONTROLLER_NAMES}
        self._values: dict[str, tuple[int, Any]] = {}
        self._lock = threading.Lock()
        # Every controller's clients from the start: its values may arrive by
        # /parameter_events before the graph lists it, and a set must find its client.
        self._clients = {node: (
            self._node.create_client(ListParameters, f'{node}/list_parameters'),
            self._node.create_client(GetParameters, f'{node}/get_parameters'),
            self._node.create_client(SetParameters, f'{node}/set_parameters'))
            for node in sorted(self._nodes)}
        self._asked: dict[str, float] = {}   # when each controller was last asked (monotonic s)
        self._known: set[str] = set()        # the controllers whose parameters came
        self.on_change: Any = None   # called with the changed names
        self.accepted = 0
        self.refused = 0
        self.errors = 0
        self._node.create_subscription(ParameterEvent, '/parameter_events', self._on_event, 100)
        self._thread = threading.Thread(target=self._spin, name=name, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            self._executor.spin()
        except (ExternalShutdownException, KeyboardInterrupt):
            pass

    def close(self) -> None:
        self._executor.shutdown(timeout_sec=1.0)
        self._thread.join(timeout=2.0)
        self._node.destroy_node()

    def discover(self, present: set[str]) -> None:
        """Mirror the controllers in ``present`` (fully qualified names): ask each for its
        parameters once its services are matched, and again every ASK_AGAIN_S until it
        answers (a service may drop a reply to a client whose reader it has not matched
        yet: DDS discovery is per pair of endpoints)."""
        now = time.monotonic()
        for node in sorted(self._nodes & present):
            lister = self._clients[node][0]
            if (node in self._known or now - self._asked.get(node, -ASK_AGAIN_S) < ASK_AGAIN_S
                    or not lister.service_is_ready()):
                continue
            self._asked[node] = now
            lister.call_async(ListParameters.Request()).add_done_callback(
                lambda f, node=node: self._on_list(node, f))

    def _on_list(self, fqn: str, future: Any) -> None:
        names = list(future.result().result.names) if future.result() else []
        request = GetParameters.Request(names=names)
        self._clients[fqn][1].call_async(request).add_done_callback(
            lambda f: self._on_values(fqn, names, f))

    def _on_values(self, fqn: str, names: list[str], future: Any) -> None:
        if future.result() is not None:
            self._learn([(f'{fqn}.{n}', v) for n, v in zip(names, future.result().values)])
            self._known.add(fqn)

    def _on_event(self, event: ParameterEvent) -> None:
        if event.node in self._nodes:
            self._learn([(f'{event.node}.{p.name}', p.value)
                         for p in (*event.new_parameters, *event.changed_parameters)])

    def _learn(self, values: list[tuple[str, Any]]) -> None:
        """Keep the values (rcl_interfaces ParameterValue) and tell ``on_change``; on this
        mirror's thread, which nothing may end (a failure is counted and logged)."""
        try:
            with self._lock:
                for name, value in values:
                    self._values[name] = (value.type, parameter_value_to_python(value))
            if values and self.on_change is not None:
                self.on_change([name for name, _ in values])
        except Exception as exc:  # noqa: BLE001 - the mirror thread must live on
            self.errors += 1
            self._node.get_logger().error(f'mirroring parameters failed: {exc!r}',
                                          throttle_duration_sec=5.0)

    def get(self, names: list[str]) -> list[foxglove.Parameter]:
        """The named parameters (all of them for none), those the mirror knows."""
        with self._lock:
            wanted = names or sorted(self._values)
            return [_to_foxglove(n, *self._values[n]) for n in wanted if n in self._values]

    def set(self, params: list[foxglove.Parameter]) -> tuple[list[str], list[str]]:
        """Set each parameter through its controller; return (names, refusals), each
        refusal a sentence naming the parameter, the value and the reason."""
        by_node: dict[str, list[tuple[str, Any]]] = {}
        refusals = []
        for p in params:
            fqn, _, name = p.name.partition('.')
            value = p.get_value()
            if fqn not in self._clients or not name:
                refusals.append(f'{p.name}: no such parameter; the viewer tunes '
                                f'<controller>.<parameter>, e.g. '
                                f'{sorted(self._nodes)[0]}.k_v')
            elif value is None:
                refusals.append(f'{p.name}: a value is needed')
            else:
                by_node.setdefault(fqn, []).append((name, value))
        for fqn, items in by_node.items():
            with self._lock:
                types = [self._values.get(f'{fqn}.{n}', (None,))[0] for n, _ in items]
            request = SetParameters.Request(
                parameters=[_to_ros(n, t, v) for (n, v), t in zip(items, types)])
            reply = _call_retrying(self._clients[fqn][2], request)
            if reply is None:
                refusals += [f'{fqn}.{n}: {fqn} did not answer within {SET_TIMEOUT_S:g} s'
                             for n, _ in items]
                continue
            for (name, value), result in zip(items, reply.results):
                if result.successful:
                    self.accepted += 1
                else:
                    self.refused += 1
                    refusals.append(f'{fqn}.{name} = {value!r} refused: {result.reason}')
        return [p.name for p in params], refusals


def _call_retrying(client: Any, request: Any) -> Any:
    """``client``'s reply to ``request``, sent again every SET_RETRY_S while none has come,
    the first reply to any copy taken; None if none came in SET_TIMEOUT_S. Not on the
    client node's executor thread."""
    end = time.monotonic() + SET_TIMEOUT_S
    done = threading.Event()
    pending = []
    try:
        while True:
            future = client.call_async(request)
            future.add_done_callback(lambda _f: done.set())
            pending.append(future)
            if done.wait(max(0.0, min(SET_RETRY_S, end - time.monotonic()))):
                return next(f.result() for f in pending if f.done())
            if time.monotonic() >= end:
                return None
    finally:
        for future in pending:
            if not future.done():
                client.remove_pending_request(future)


class _Listener(ServerListener):
    """Foxglove's callbacks, on the server's threads: never raise into it."""

    def __init__(self, viewer: Viewer) -> None:
        self._viewer = viewer

    def on_subscribe(self, client: Any, channel: Any) -> None:
        self._viewer.subscribed(channel.topic, +1)

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        self._viewer.subscribed(channel.topic, -1)

    def on_get_parameters(self, client: Any, param_names: list[str],
                          request_id: str | None = None) -> list[foxglove.Parameter]:
        return self._viewer.guarded('get parameters', lambda: self._viewer.params.get(
            list(param_names))) or []

    def on_set_parameters(self, client: Any, parameters: list[foxglove.Parameter],
                          request_id: str | None = None) -> list[foxglove.Parameter]:
        return self._viewer.guarded('set parameters', lambda: self._viewer.set_parameters(
            list(parameters))) or []


class Viewer(Node):
    """Bridges the graph to a Foxglove WebSocket server (see the module)."""

    def __init__(self, **options: Any) -> None:
        """``options``: rclpy node options (``name``, ``cli_args``, ``context``, ...)."""
        super().__init__(options.pop('name', VIEWER), namespace=NAMESPACE, **options)
        close_before_teardown(self, Viewer.close)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._guard = ParameterGuard(self, VIEWER_SPECS, ViewerConfig.from_values,
                                     self._configure)
        cfg = self._cfg
        ns = self.get_namespace().rstrip('/')
        self._state_topic = fqn(STATE_TOPIC, ns)
        self._base_topic = fqn(BASE_TOPIC, ns)
        self._description_topic = fqn(ROBOT_DESCRIPTION_TOPIC, ns)
        self._stamp_ns = 0        # the newest state's stamp: log time of what follows it
        self._sent_stamp = -1
        # Topics every publisher of which offers TRANSIENT_LOCAL (the description, the
        # monitor's laws and status, the plant's status): read so, so that a reader made
        # when a client subscribes gets what they last sent; the newest message of each,
        # while its reader is open; and those a new client subscribed to, to send again.
        self._latched: set[str] = set()
        self._last: dict[str, bytes] = {}
        self._resend: set[str] = set()
        self._subscribers: dict[str, int] = {}   # Foxglove subscriptions per topic
        self._types: dict[str, str] = {}         # the topics advertised, and their types
        self._subs: dict[str, Any] = {}          # the DDS readers now open
        self._always = {self._state_topic, self._base_topic, self._description_topic}
        self._frames: FrameSampler | None = None
        self.forwarded = 0
        self.errors = 0
        self._fox_context = foxglove.Context()
        self._table = ChannelTable(self._fox_context)
        self._tf = self._table.add(TF_TOPIC, TF_TYPE) if cfg.frames_hz > 0 else None
        set_batch_period(self, BATCH_PERIOD_S)   # every stream and the time tick are hot
        try:
            self.server = foxglove.start_server(
                name=f'irst_ros {ns}', host=cfg.host, port=cfg.port,
                capabilities=[Capability.Parameters, Capability.Time],
                server_listener=_Listener(self), supported_encodings=['cdr'],
                context=self._fox_context, message_backlog_size=BACKLOG)
        except Exception as exc:  # noqa: BLE001 - the SDK raises its own error types
            raise ConfigError(f'cannot serve Foxglove on {cfg.host}:{cfg.port} ({exc}); is '
                              f'another viewer or foxglove_bridge on that port? Choose '
                              f'another: irst view --port N, irst up --view N or '
                              f'-p port:=N (0: any free port)') from None
        self.port = self.server.port
        # After the server: a server that cannot start leaves no thread behind.
        self.params = ParameterMirror(self.context, ns, f'{self.get_name()}_tuning')
        self.params.on_change = self._publish_parameters
        self._diag_pub = self.create_publisher(
            diagnostics.DiagnosticArray, '/diagnostics', qos.DIAGNOSTICS)
        self.create_timer(0.25, self._discover, clock=self._steady)
        self.create_timer(0.05, self._follow_clients, clock=self._steady)
        make_hot(self, self.create_timer(TIME_PERIOD_S, self._tick, clock=self._steady))
        self.create_timer(1.0, self._heartbeat, clock=self._steady)
        self._discover()
        self.get_logger().info(f'Foxglove: ws://{cfg.host}:{self.port}')

    def _configure(self, cfg: ViewerConfig) -> None:
        self._cfg = cfg

    # -- the graph ------------------------------------------------------------------------
    def _discover(self) -> None:
        """Advertise every topic with a publisher (its channel), and learn the controllers."""
        present = {fqn(name, ns) for name, ns in self.get_node_names_and_namespaces()}
        self.params.discover(present)
        graph = self.get_topic_names_and_types()
        for topic, types in graph:
            if (topic in self._types or not types or not self.count_publishers(topic)
                    or (self._cfg.exclude is not None and self._cfg.exclude.search(topic))):
                continue
            try:
                message_class(types[0])
                self._table.add(topic, types[0])
            except (BagError, ImportError, AttributeError, ValueError) as exc:
                self.errors += 1
                self.get_logger().warning(f'cannot bridge {topic} ({types[0]}): {exc}')
                continue
            self._types[topic] = types[0]
            infos = self.get_publishers_info_by_topic(topic)
            if infos and all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                             for i in infos):
                self._latched.add(topic)
            if topic == self._state_topic and self._tf is not None:
                self._frames = FrameSampler(round(1e9 / self._cfg.frames_hz),
                                            moving_base=self._base_topic in dict(graph),
                                            prefix=frame_prefix(self.get_namespace()))
        self._follow_clients()

    def _follow_clients(self) -> None:
        """Read a topic from DDS only while a client subscribes to it, as foxglove_bridge
        does (a viewer nobody watches costs the loop nothing), except the states, the base
        motion and the description, which time, the frames and new clients need.
        On the node's thread, in the executor's slow path: it takes up the new list of
        hot entities before it waits again."""
        for topic, type_name in self._types.items():
            wanted = topic in self._always or self._subscribers.get(topic, 0) > 0
            sub = self._subs.get(topic)
            if wanted and sub is None:
                profile = qos.VIEW_LATCHED if topic in self._latched else qos.VIEW
                sub = self.create_subscription(
                    message_class(type_name), topic,
                    self._forward(topic, self._table.channels[topic]), profile, raw=True)
                self._subs[topic] = sub
                make_hot(self, sub)
            elif not wanted and sub is not None:
                make_cold(self, sub)
                self.destroy_subscription(sub)
                del self._subs[topic]
                self._last.pop(topic, None)   # a new reader will get what is newest then

    def _forward(self, topic: str, channel: Any):  # type: ignore[no-untyped-def]
        is_state = topic == self._state_topic
        is_base = topic == self._base_topic
        latched = topic in self._latched

        def callback(data: bytes) -> None:
            try:
                if is_state:
                    self._stamp_ns = cdr_stamp_ns(data)
                elif latched:
                    self._last[topic] = data
                channel.log(data, log_time=self._stamp_ns)
                self.forwarded += 1
                if self._frames is not None and (is_state or is_base):
                    frame = self._frames.base(data) if is_base else self._frames.state(data)
                    if frame is not None:
                        self._tf.log(frame[1], log_time=frame[0])
            except (BagError, ValueError, RuntimeError) as exc:
                self.errors += 1
                self.get_logger().warning(f'cannot forward a message of {topic}: {exc}',
                                          throttle_duration_sec=5.0)
        return callback

    # -- Foxglove -------------------------------------------------------------------------
    def subscribed(self, topic: str, change: int) -> None:
        """A client (un)subscribed ``topic``; a new one gets a latched topic's newest
        message (the description, the laws), as a late ROS reader would."""
        self._subscribers[topic] = max(0, self._subscribers.get(topic, 0) + change)
        if topic in self._latched and change > 0:
            self._resend.add(topic)

    def guarded(self, what: str, call: Any) -> Any:
        """Run a client's request; log and count whatever goes wrong (None then)."""
        try:
            return call()
        except Exception as exc:  # noqa: BLE001 - a client's request must never end us
            self.errors += 1
            self.get_logger().error(f'{what} from a Foxglove client failed: {exc!r}',
                                    throttle_duration_sec=5.0)
            return None

    def set_parameters(self, params: list[foxglove.Parameter]) -> list[foxglove.Parameter]:
        names, refusals = self.params.set(params)
        for sentence in refusals:
            self.get_logger().warning(sentence)
            self.server.publish_status(sentence, StatusLevel.Warning,
                                       id=sentence.partition(' ')[0].rstrip(':'))
        return self.params.get(names)

    def _publish_parameters(self, names: list[str]) -> None:
        self.server.publish_parameter_values(self.params.get(names))

    def _tick(self) -> None:
        if self._stamp_ns != self._sent_stamp:
            self._sent_stamp = self._stamp_ns
            self.server.broadcast_time(self._stamp_ns)
        while self._resend:
            topic = self._resend.pop()
            data = self._last.get(topic)
            if data is not None:
                self._table.channels[topic].log(data, log_time=self._stamp_ns)

    def _heartbeat(self) -> None:
        bridged = sorted(self._types)
        self._diag_pub.publish(diagnostics.array(
            state_time(self._stamp_ns or None, self),   # the stack's time, as every node's
            diagnostics.status(
                self.get_fully_qualified_name(),
                diagnostics.WARN if self.errors + self.params.errors else diagnostics.OK,
                f'{self.errors + self.params.errors} errors' if self.errors + self.params.errors
                else f'serving ws://{self._cfg.host}:{self.port}',
                {'port': self.port, 'topics': len(bridged), 'dds_readers': len(self._subs),
                 'subscriptions': sum(self._subscribers.values()),
                 'forwarded': self.forwarded, 'parameters_set': self.params.accepted,
                 'parameters_refused': self.params.refused,
                 'errors': self.errors + self.params.errors})))

    _closed = False

    def close(self) -> None:
        """Stop the server (clients see it close) and close its tables; once."""
        if not self._closed:
            self._closed = True
            self.server.stop()
            self.params.close()
            self._table.close()

    def destroy_node(self) -> None:
        """:meth:`close`, then the node."""
        self.close()
        super().destroy_node()


node_factory = Viewer
"""Makes this executable's node from rclpy node options (see irst_ros.container)."""

main = main_for(node_factory, VIEWER, specs=VIEWER_SPECS,
                summary=__doc__.split(chr(10))[0])

if __name__ == '__main__':
    main()
