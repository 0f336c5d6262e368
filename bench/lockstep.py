"""Lockstep loop: the full stack at 1 kHz against a bare rclpy lockstep, same run."""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

from common import ROOT, Row

NAME = 'lockstep'


def _bare(executor: str, steps: int, topology: str = 'bare') -> float:
    out = subprocess.run([sys.executable, str(ROOT / 'bench' / 'lockstep_bare.py'),
                          '--steps', str(steps), '--executor', executor,
                          '--topology', topology],
                         capture_output=True, text=True, timeout=600, check=True)
    return float(out.stdout.split()[0])


def stack(scenario: str, duration: float, mode: str = 'lockstep',
          rate_hz: float | None = None) -> object:
    """Run ``scenario`` with every node (at ``rate_hz`` if given); return the RunResult."""
    from irst_ros.procs import pick_domain_id
    from irst_ros.runner import run_scenario
    from irst_ros.scenario import Scenario
    work = Path(tempfile.mkdtemp(prefix=f'irst-bench-{mode}-'))
    return run_scenario(Scenario.load(scenario), work, domain_id=pick_domain_id(), mode=mode,
                        overrides={'plant': {'stop_after': duration},
                                   **({'*': {'rate_hz': rate_hz}} if rate_hz else {})},
                        progress=lambda line: None)


def run(quick: bool = False) -> list[Row]:
    steps = 2000 if quick else 5000
    bare_default = _bare('default', steps)
    bare_loop = _bare('loop', steps)
    topology = _bare('loop', steps, 'stack')
    result = stack('scan', 3.0 if quick else 10.0)
    loop = result.loop
    cpu = ', '.join(f'{k} {100 * v:.0f}%' for k, v in loop['cpu'].items())
    rows = [
        Row(NAME, 'full stack (scan: plant, 3 controllers, disturbance, monitor, recorder)',
            loop['steps_per_s'], 'steps/s', 'bare rclpy lockstep, default executor',
            bare_default, '>= 1000 steps/s', loop['steps_per_s'] >= 1000.0,
            note=f'CPU share of one core: {cpu}'),
        Row(NAME, 'bare rclpy lockstep, LoopExecutor', bare_loop, 'steps/s',
            'the same, default executor', bare_default,
            note='1 publisher + 3 echo processes, no physics'),
        Row(NAME, "the stack's messages alone (8 processes, no physics, no logic), "
            'LoopExecutor', topology, 'steps/s', 'full stack, same run', loop['steps_per_s'],
            note='JointState to 4 echoes and 3 batching followers; the floor of this '
                 'topology'),
    ]
    return rows
