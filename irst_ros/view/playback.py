"""A recorded bag served to Foxglove with play, pause, seek and rate (``irst view --bag``).

No ROS here: the bag's CDR messages go to Foxglove channels with their ``ros2msg``
schemas in log-time order, paced by the wall clock times the playback speed, through the
SDK's PlaybackControl capability (Foxglove's playback bar drives it). A bag recorded
before the recorder wrote ``/tf`` gets its frames made from its states, as live.
"""

from __future__ import annotations

import bisect
import threading
import time
from pathlib import Path
from typing import Any

import foxglove
from foxglove.websocket import (
    Capability, PlaybackCommand, PlaybackState, PlaybackStatus, ServerListener)

from irst_ros.bag.cdr import TF_TYPE, FrameSampler
from irst_ros.bag.errors import BagError
from irst_ros.bag.reader import info, iter_raw
from irst_ros.core.base import BASE_TOPIC
from irst_ros.core.frames import TF_TOPIC
from irst_ros.names import NAMESPACE, STATE_TOPIC, fqn, frame_prefix
from irst_ros.view.channels import ChannelTable

TICK_S = 0.005
"""Wall seconds between the player's steps (messages due by then are sent)."""


class BagPlayer:
    """The messages of a bag in log-time order, and where playback stands.

    Parameters
    ----------
    path : the bag directory.
    namespace : the stack's namespace in the bag (its ``<ns>/joint_states`` are the states).
    context : the Foxglove context its channels log to.

    Raises
    ------
    BagError
        If ``path`` is not a readable bag, or holds no message.
    """

    def __init__(self, path: str | Path, *, namespace: str = NAMESPACE,
                 context: foxglove.Context) -> None:
        bag = info(path)
        self.table = ChannelTable(context)
        for topic, msgtype, _count in bag.topics:
            try:
                self.table.add(topic, msgtype)
            except BagError:
                pass   # a type whose definition is not installed is not served
        rows = sorted(((t, topic, data) for topic, _msgtype, data, t in iter_raw(path)
                       if topic in self.table.channels), key=lambda r: r[0])
        state = fqn(STATE_TOPIC, namespace)
        if TF_TOPIC not in self.table.channels and state in self.table.channels:
            frames = self._frames(rows, state, fqn(BASE_TOPIC, namespace),
                                  frame_prefix(namespace))
            self.table.add(TF_TOPIC, TF_TYPE)
            rows = sorted(rows + frames, key=lambda r: r[0])
        if not rows:
            raise BagError(f'{path} holds no message to play')
        self.times = [r[0] for r in rows]
        self._rows = rows
        self.start_ns, self.end_ns = self.times[0], self.times[-1]
        self.cursor = 0                  # index of the next message to send
        self.now_ns = self.start_ns      # playback time
        self.speed = 1.0
        self.playing = False

    @staticmethod
    def _frames(rows: list[tuple[int, str, bytes]], state: str, base: str, prefix: str
                ) -> list[tuple[int, str, bytes]]:
        """The frames of the states in ``rows`` (in log-time order), at the viewer's
        default ``frames_hz``, named with ``prefix``."""
        from irst_ros.view import viewer_defaults
        moving = any(topic == base for _, topic, _ in rows)
        sampler = FrameSampler(round(1e9 / float(viewer_defaults()['frames_hz'])),
                               moving_base=moving, prefix=prefix)
        out = []
        for t, topic, data in rows:
            if topic not in (state, base):
                continue
            try:
                frame = sampler.base(data) if topic == base else sampler.state(data)
            except BagError:
                continue
            if frame is not None:
                out.append((t, TF_TOPIC, frame[1]))
        return out

    def seek(self, t_ns: int) -> None:
        """Continue from ``t_ns`` (clamped to the bag): the next message is the first
        logged at or after it."""
        self.now_ns = min(max(int(t_ns), self.start_ns), self.end_ns)
        self.cursor = bisect.bisect_left(self.times, self.now_ns)

    def advance(self, wall_s: float) -> int:
        """Play ``wall_s`` wall seconds at the speed: send what falls due; return how many."""
        if not self.playing:
            return 0
        self.now_ns = min(self.end_ns, self.now_ns + round(wall_s * self.speed * 1e9))
        end = bisect.bisect_right(self.times, self.now_ns, lo=self.cursor)
        for t, topic, data in self._rows[self.cursor:end]:
            self.table.channels[topic].log(data, log_time=t)
        count = end - self.cursor
        self.cursor = end
        if self.cursor >= len(self._rows):
            self.playing = False
        return count

    @property
    def ended(self) -> bool:
        return self.cursor >= len(self._rows)

    def status(self) -> PlaybackStatus:
        if self.ended:
            return PlaybackStatus.Ended
        return PlaybackStatus.Playing if self.playing else PlaybackStatus.Paused


class _Listener(ServerListener):
    def __init__(self, server: BagServer) -> None:
        self._server = server

    def on_playback_control_request(self, playback_control_request: Any) -> PlaybackState | None:
        try:
            return self._server.control(playback_control_request)
        except Exception as exc:  # noqa: BLE001 - a client's request must never end the server
            self._server.errors += 1
            print(f'irst view: a playback request failed: {exc!r}', flush=True)
            return None


class BagServer:
    """A Foxglove WebSocket server playing one bag; :meth:`run` until :meth:`stop`."""

    def __init__(self, path: str | Path, *, port: int, host: str = '127.0.0.1',
                 namespace: str = NAMESPACE) -> None:
        self._context = foxglove.Context()
        self.player = BagPlayer(path, namespace=namespace, context=self._context)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self.errors = 0
        try:
            self.server = foxglove.start_server(
                name=f'irst_ros bag {Path(path).name}', host=host, port=port,
                capabilities=[Capability.Time], server_listener=_Listener(self),
                supported_encodings=['cdr'], context=self._context,
                playback_time_range=(self.player.start_ns, self.player.end_ns))
        except Exception as exc:  # noqa: BLE001 - the SDK raises its own error types
            raise BagError(f'cannot serve Foxglove on {host}:{port} ({exc}); choose another '
                           f'port with --port') from None
        self.port = self.server.port

    def control(self, request: Any) -> PlaybackState:
        """Apply a playback request (play/pause, speed, seek); return the new state."""
        with self._lock:
            p = self.player
            if request.playback_speed and request.playback_speed > 0:
                p.speed = float(request.playback_speed)
            did_seek = request.seek_time is not None
            if did_seek:
                p.seek(request.seek_time)
            if request.playback_command == PlaybackCommand.Play:
                if p.ended:
                    p.seek(p.start_ns)
                p.playing = True
            else:
                p.playing = False
            self.server.broadcast_time(p.now_ns)
            return PlaybackState(status=p.status(), current_time=p.now_ns,
                                 playback_speed=p.speed, did_seek=did_seek,
                                 request_id=request.request_id)

    def run(self) -> None:
        """Play until stopped: send what falls due every TICK_S, with the time."""
        last = time.monotonic()
        was = self.player.status()
        while not self._stop.wait(TICK_S):
            now = time.monotonic()
            with self._lock:
                p = self.player
                if p.playing:
                    p.advance(now - last)
                    self.server.broadcast_time(p.now_ns)
                status = p.status()
                if status != was and status == PlaybackStatus.Ended:
                    self.server.broadcast_playback_state(PlaybackState(
                        status=status, current_time=p.now_ns, playback_speed=p.speed,
                        did_seek=False, request_id=None))
                was = status
            last = now

    def stop(self) -> None:
        self._stop.set()
        self.server.stop()
        self.player.table.close()
