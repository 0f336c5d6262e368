"""A Foxglove WebSocket protocol client for the tests, on the ``websockets`` package.

Written from the protocol's specification (foxglove.websocket.v1; the SDK's server names
it foxglove.sdk.v1), independently of
the Foxglove SDK that the viewer serves with: JSON text messages with an ``op``, binary
messages with a one-byte opcode (server: 1 message data, 2 time, 5 playback state;
client: 3 playback control request).
"""

from __future__ import annotations

import json
import struct
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

SUBPROTOCOL = 'foxglove.sdk.v1'
"""What the Foxglove SDK's server speaks: foxglove.websocket.v1's messages, as above."""

# A connection kept open across calls, not a ``with`` block: websockets 17 warns of it.
warnings.filterwarnings('ignore', r'connect\(\) must be used', DeprecationWarning)


@dataclass
class Received:
    """What a client has heard, by kind."""

    server_info: dict[str, Any] | None = None
    channels: dict[int, dict[str, Any]] = field(default_factory=dict)   # id -> advertise
    messages: dict[int, list[tuple[int, bytes]]] = field(default_factory=dict)  # sub id ->
    times: list[int] = field(default_factory=list)
    parameters: list[dict[str, Any]] = field(default_factory=list)   # parameterValues ops
    statuses: list[dict[str, Any]] = field(default_factory=list)
    playback: list[tuple[int, int, float, bool, str]] = field(default_factory=list)
    other: list[Any] = field(default_factory=list)


class FoxgloveClient:
    """One connection; ``pump`` reads what the server sends into ``received``."""

    def __init__(self, url: str, timeout: float = 20.0) -> None:
        deadline = time.monotonic() + timeout
        while True:
            try:
                self.ws: ClientConnection = connect(url, subprotocols=[SUBPROTOCOL],
                                                    open_timeout=2.0, max_size=None)
                break
            except (OSError, TimeoutError):
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
        self.received = Received()
        self._next_sub = 1
        self.subscriptions: dict[int, str] = {}   # sub id -> topic

    def close(self) -> None:
        self.ws.close()

    def send(self, op: dict[str, Any] | bytes | str) -> None:
        self.ws.send(json.dumps(op) if isinstance(op, dict) else op)

    def pump(self, seconds: float) -> None:
        """Read for ``seconds`` (or until the server closes)."""
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            try:
                frame = self.ws.recv(timeout=left)
            except TimeoutError:
                return
            except ConnectionClosed:
                return
            self._take(frame)

    def until(self, predicate: Any, timeout: float = 20.0, what: str = '') -> None:
        """Read until ``predicate(received)`` holds; AssertionError after ``timeout``."""
        end = time.monotonic() + timeout
        while not predicate(self.received):
            if time.monotonic() > end:
                raise AssertionError(f'waited {timeout:g} s for {what or predicate}')
            self.pump(0.05)

    def _take(self, frame: str | bytes) -> None:
        r = self.received
        if isinstance(frame, str):
            msg = json.loads(frame)
            op = msg.get('op')
            if op == 'serverInfo':
                r.server_info = msg
            elif op == 'advertise':
                r.channels.update({c['id']: c for c in msg['channels']})
            elif op == 'unadvertise':
                for cid in msg['channelIds']:
                    r.channels.pop(cid, None)
            elif op == 'parameterValues':
                r.parameters.append(msg)
            elif op == 'status':
                r.statuses.append(msg)
            else:
                r.other.append(msg)
            return
        opcode = frame[0]
        if opcode == 1:
            sub, log_time = struct.unpack_from('<IQ', frame, 1)
            r.messages.setdefault(sub, []).append((log_time, bytes(frame[13:])))
        elif opcode == 2:
            r.times.append(struct.unpack_from('<Q', frame, 1)[0])
        elif opcode == 5:
            status, now, speed, seek = struct.unpack_from('<BQfB', frame, 1)
            (n,) = struct.unpack_from('<I', frame, 15)
            r.playback.append((status, now, speed, bool(seek),
                               bytes(frame[19:19 + n]).decode()))
        else:
            r.other.append(bytes(frame))

    # -- requests -------------------------------------------------------------------------
    def channel(self, topic: str) -> dict[str, Any]:
        found = [c for c in self.received.channels.values() if c['topic'] == topic]
        if not found:
            raise KeyError(f'{topic} is not advertised; advertised: '
                           f'{sorted(c["topic"] for c in self.received.channels.values())}')
        return found[0]

    def subscribe(self, topic: str) -> int:
        sub = self._next_sub
        self._next_sub += 1
        self.subscriptions[sub] = topic
        self.send({'op': 'subscribe',
                   'subscriptions': [{'id': sub, 'channelId': self.channel(topic)['id']}]})
        return sub

    def messages(self, topic: str) -> list[tuple[int, bytes]]:
        return [m for sub, t in self.subscriptions.items() if t == topic
                for m in self.received.messages.get(sub, [])]

    def get_parameters(self, names: list[str], request_id: str) -> None:
        self.send({'op': 'getParameters', 'parameterNames': names, 'id': request_id})

    def set_parameters(self, values: dict[str, Any], request_id: str) -> None:
        self.send({'op': 'setParameters', 'id': request_id,
                   'parameters': [{'name': k, 'value': v} for k, v in values.items()]})

    def subscribe_parameters(self, names: list[str]) -> None:
        self.send({'op': 'subscribeParameterUpdates', 'parameterNames': names})

    def answer(self, request_id: str) -> dict[str, Any] | None:
        return next((p for p in self.received.parameters if p.get('id') == request_id), None)

    def playback(self, *, play: bool, speed: float = 1.0, seek_ns: int | None = None,
                 request_id: str = 'r') -> None:
        rid = request_id.encode()
        self.send(struct.pack('<BBfBQI', 3, 0 if play else 1, speed, seek_ns is not None,
                              seek_ns or 0, len(rid)) + rid)
