"""The loop's speed with a Foxglove viewer attached against without, in the same run:
lockstep steps/s, and the realtime 1 kHz loop's p99 latency and missed cycles."""

from __future__ import annotations

import socket
import sys
import tempfile
import threading
from pathlib import Path

import numpy as np

from common import ROOT, Row

NAME = 'viewer'


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


class _Watcher(threading.Thread):
    """A Foxglove client reading all the time: subscribed to what the layout shows
    (``topics``), or to every channel (None)."""

    def __init__(self, port: int, topics: tuple[str, ...] | None) -> None:
        super().__init__(daemon=True)
        self.port = port
        self.topics = topics
        self.frames = 0
        self.stop = threading.Event()

    def run(self) -> None:
        sys.path.insert(0, str(ROOT / 'test'))
        from foxglove_client import FoxgloveClient
        client = FoxgloveClient(f'ws://127.0.0.1:{self.port}', timeout=120)
        subscribed: set[int] = set()
        while not self.stop.is_set():
            client.pump(0.1)
            for cid, channel in client.received.channels.items():
                if cid not in subscribed and (self.topics is None
                                              or channel['topic'] in self.topics):
                    client.send({'op': 'subscribe',
                                 'subscriptions': [{'id': cid, 'channelId': cid}]})
                    subscribed.add(cid)
            self.frames += sum(len(v) for v in client.received.messages.values())
            client.received.messages.clear()
        client.close()


def _run(mode: str, duration: float, view: str) -> tuple[object, int]:
    """``view``: 'none', 'idle' (a viewer, no client), 'layout' (a client on what the
    layout shows) or 'everything' (a client on every channel)."""
    from irst_ros.procs import pick_domain_id
    from irst_ros.runner import run_scenario
    from irst_ros.scenario import Scenario
    port = _free_port() if view != 'none' else None
    sys.path.insert(0, str(ROOT / 'tools'))
    from foxglove_layout import WATCHED
    watcher = (_Watcher(port, WATCHED if view == 'layout' else None)
               if view in ('layout', 'everything') else None)
    if watcher is not None:
        watcher.start()
    work = Path(tempfile.mkdtemp(prefix=f'irst-bench-viewer-{view}-'))
    try:
        result = run_scenario(Scenario.load('scan'), work, domain_id=pick_domain_id(),
                              mode=mode, overrides={'plant': {'stop_after': duration}},
                              progress=lambda line: None, view_port=port)
    finally:
        if watcher is not None:
            watcher.stop.set()
            watcher.join(timeout=10)
    return result, watcher.frames if watcher is not None else 0


def run(quick: bool = False) -> list[Row]:
    duration = 3.0 if quick else 10.0
    repeats = 2 if quick else 3
    # Interleaved, so that a slow minute of the shared machine falls on every kind alike.
    speed: dict[str, list[float]] = {'none': [], 'idle': [], 'layout': [], 'everything': []}
    frames = {k: 0 for k in speed}
    for _ in range(repeats):
        for view in speed:
            result, got = _run('lockstep', duration, view)
            speed[view].append(result.loop['steps_per_s'])
            frames[view] += got
    median = {k: float(np.median(v)) for k, v in speed.items()}
    spread = {k: f'runs: {", ".join(f"{x:.0f}" for x in v)}' for k, v in speed.items()}
    rows = [Row(NAME, 'lockstep scan without a viewer (median)', median['none'], 'steps/s',
                note=spread['none'])]
    for view, label in (('idle', 'a viewer in the followers process, no client'),
                        ('layout', "a viewer and a client on the layout's topics"),
                        ('everything', 'a viewer and a client on every topic')):
        rows.append(Row(NAME, f'lockstep scan, {label} (median)', median[view], 'steps/s',
                        'without a viewer, same run', median['none'],
                        note=spread[view] + (f'; {frames[view]} messages reached the client'
                                             if frames[view] else '')))
    realtime: dict[str, list[tuple[float, float]]] = {'none': [], 'layout': [],
                                                      'everything': []}
    for _ in range(repeats):
        for view in realtime:
            result, _ = _run('realtime', duration, view)
            plant = result.plant
            realtime[view].append((1e6 * plant.answer_latency_p99_s,
                                   100.0 * plant.answers_missed / plant.step))
    for view, label in (('none', 'without a viewer'),
                        ('layout', "viewer + client on the layout's topics"),
                        ('everything', 'viewer + client on every topic')):
        p99 = float(np.median([r[0] for r in realtime[view]]))
        missed = float(np.median([r[1] for r in realtime[view]]))
        rows += [
            Row(NAME, f'realtime 1 kHz, {label}: state to last command, p99 (median of runs)',
                p99, 'us', 'control period', 1000.0, '<= 1000 us', p99 <= 1000.0,
                note='runs: ' + ', '.join(f'{r[0]:.0f}' for r in realtime[view])),
            Row(NAME, f'realtime 1 kHz, {label}: cycles whose answers missed the next tick',
                missed, '%', target='<= 1 %', met=missed <= 1.0,
                note='runs: ' + ', '.join(f'{r[1]:.2f}' for r in realtime[view])),
        ]
    return rows
