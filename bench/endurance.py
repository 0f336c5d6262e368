"""Endurance: a long realtime run of the full stack; memory per node over time, lost
messages in the bag, latency. Not in the default set (it takes --minutes of wall time):

    ./irst bench endurance [--minutes 10]
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import threading
import time
from pathlib import Path

from common import Row

NAME = 'endurance'
MINUTES = float(os.environ.get('IRST_ENDURANCE_MINUTES', '10'))


def _rss_mb(pid: int) -> float:
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float('nan')


def run(quick: bool = False) -> list[Row]:
    from irst_ros.bag.reader import info, read_joint_states
    from irst_ros.core.inputs import DISTURBANCE_INPUT, TORQUE_INPUTS
    from irst_ros.core.state import AXES
    from irst_ros.names import fqn
    from irst_ros.procs import pick_domain_id
    from irst_ros.runner import run_scenario
    from irst_ros.scenario import Scenario

    seconds = 60.0 if quick else 60.0 * MINUTES
    work = Path(tempfile.mkdtemp(prefix='irst-endurance-'))
    samples: list[tuple[float, dict[str, float]]] = []
    done = threading.Event()

    def sample() -> None:
        procs = work / 'processes.json'
        while not done.is_set():
            if procs.exists() and procs.stat().st_size:
                try:
                    pids = json.loads(procs.read_text())
                except json.JSONDecodeError:
                    pids = {}
                samples.append((time.monotonic(), {k: _rss_mb(p) for k, p in pids.items()}))
            done.wait(10.0)
    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    try:
        result = run_scenario(Scenario.load('scan'), work, domain_id=pick_domain_id(),
                              mode='realtime', overrides={'plant': {'stop_after': seconds}},
                              progress=lambda line: None, timeout_s=seconds * 3 + 120)
    finally:
        done.set()
        sampler.join()
    (work / 'rss.json').write_text(json.dumps(samples))
    plant = result.plant   # the plant's last plant/status
    bag_states = read_joint_states(result.bag)['t'].size
    counts = {name: n for name, _, n in info(result.bag).topics}
    rows = [Row(NAME, f'{seconds / 60:g} min realtime scan at 1 kHz: states in the bag',
                bag_states, 'states', 'states the plant made', plant.states,
                'no loss', bag_states == plant.states)]
    # Every answer that reached the plant is in the bag: the recorder, another reader of
    # the same writers, lost none (in realtime a controller that falls behind answers only
    # the newest state, so there are fewer answers than states).
    for topic in (TORQUE_INPUTS[AXES.index('pitch')], DISTURBANCE_INPUT):
        got = counts.get(fqn(topic), 0)
        rows.append(Row(NAME, f'{fqn(topic)} messages in the bag', got, 'messages',
                        'messages the plant received', plant.received[topic], 'no loss',
                        got == plant.received[topic]))
    rows.append(Row(NAME, 'state to last command p99 over the whole run',
                    1e6 * plant.answer_latency_p99_s, 'us',
                    note=f'median {1e6 * plant.answer_latency_median_s:.0f} us, '
                         f'{plant.answers_missed} cycles missed of {plant.step}'))
    # Memory: the RSS of each node in the last sample against the one a minute in.
    settled = [s for s in samples if s[0] - samples[0][0] >= 60.0] or samples
    first = settled[0][1]
    for label in sorted(first):
        # The last sample taken while the node still ran.
        alive = [v for _, rss in samples if not math.isnan(v := rss.get(label, math.nan))]
        growth = alive[-1] - first[label]
        rows.append(Row(NAME, f'RSS growth of {label} after the first minute', growth, 'MB',
                        'RSS a minute in', first.get(label, float('nan')),
                        target='no growth', met=growth < 5.0,
                        note=f'{len(samples)} samples, 10 s apart; {work / "rss.json"}'))
    return rows
