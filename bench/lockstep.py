"""Lockstep loop: the full stack at 1 kHz against a bare rclpy lockstep, same run."""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

from common import ROOT, Row

NAME = 'lockstep'


def _bare(executor: str, steps: int, topology: str = 'bare', *options: str) -> float:
    out = subprocess.run([sys.executable, str(ROOT / 'bench' / 'lockstep_bare.py'),
                          '--steps', str(steps), '--executor', executor,
                          '--topology', topology, *options],
                         capture_output=True, text=True, timeout=600, check=True)
    return float(out.stdout.split()[0])


def stack(scenario: str, duration: float, mode: str = 'lockstep',
          rate_hz: float | None = None, layout: str = 'composed') -> object:
    """Run ``scenario`` with every node (at ``rate_hz`` if given) in ``layout``; return
    the RunResult."""
    from irst_ros.procs import pick_domain_id
    from irst_ros.runner import run_scenario
    from irst_ros.scenario import Scenario
    work = Path(tempfile.mkdtemp(prefix=f'irst-bench-{mode}-'))
    return run_scenario(Scenario.load(scenario), work, domain_id=pick_domain_id(), mode=mode,
                        overrides={'plant': {'stop_after': duration},
                                   **({'*': {'rate_hz': rate_hz}} if rate_hz else {})},
                        progress=lambda line: None, layout=layout)


def run(quick: bool = False) -> list[Row]:
    steps = 2000 if quick else 5000
    bare_default = _bare('default', steps)
    bare_loop = _bare('loop', steps)
    topology = _bare('loop', steps, 'stack')
    composed_floor = _bare('loop', steps, 'composed')
    # The same with what the stack sends beyond it: /clock and the stamped disturbance.
    own_floor = _bare('loop', steps, 'composed', '--clock', '--stamped')
    # ... and written and read as CDR bytes, as the stack's nodes do: the floor of its design.
    raw_floor = _bare('loop', steps, 'composed', '--clock', '--stamped', '--raw')
    separate_floor = _bare('loop', steps, 'stack', '--clock', '--stamped', '--raw')
    # The two layouts in turn, so that the machine's drift (its speed moves by 20-40 %
    # within an hour) falls on both alike: the ratio is the median of the pairs'.
    duration, pairs = (3.0, 1) if quick else (10.0, 3)
    runs = [(stack('scan', duration, layout='separate').loop, stack('scan', duration).loop)
            for _ in range(pairs)]
    separate, loop = sorted(runs, key=lambda r: r[1]['steps_per_s'] / r[0]['steps_per_s']
                            )[len(runs) // 2]
    pair_note = ('pairs (separate, composed, ratio): ' + '; '.join(
        f"{s['steps_per_s']:.0f}, {c['steps_per_s']:.0f}, "
        f"{c['steps_per_s'] / s['steps_per_s']:.2f}" for s, c in runs))
    single = stack('scan', duration, layout='single').loop

    def cpu(result: dict) -> str:
        return ', '.join(f'{k} {100 * v:.0f}%' for k, v in result['cpu'].items())
    rows = [
        Row(NAME, 'full stack, composed layout (default): loop process + followers process '
            f'(the median of {pairs} pairs run in turn)',
            loop['steps_per_s'], 'steps/s', 'the same stack, separate layout, same pair',
            separate['steps_per_s'], '>= 2x separate and >= 1500 steps/s',
            loop['steps_per_s'] >= max(2.0 * separate['steps_per_s'], 1500.0),
            note=f'CPU share of one core: {cpu(loop)}; {pair_note}'),
        Row(NAME, "the composed layout's no-logic floor (the stack's messages in its three "
            'processes, no physics, no logic)', composed_floor, 'steps/s',
            note='driver + 4 echoes in one process, recorder and monitor followers in '
                 'another, the runner in a third'),
        Row(NAME, 'full stack, composed, against its no-logic floor', loop['steps_per_s'],
            'steps/s', 'the composed floor, same run', composed_floor, '>= 0.8 of the floor',
            loop['steps_per_s'] >= 0.8 * composed_floor),
        Row(NAME, "the composed floor with the stack's own messages (/clock with every state, "
            'the disturbance a stamped JointState)', own_floor, 'steps/s',
            'the composed floor, same run', composed_floor),
        Row(NAME, 'full stack, composed, against the floor of its own messages',
            loop['steps_per_s'], 'steps/s', 'that floor, same run', own_floor),
        Row(NAME, "the composed floor of the stack's own messages as CDR bytes (raw "
            'publish and take, decoded by irst_ros.bag.cdr, as the nodes do)', raw_floor,
            'steps/s', 'the same as message objects, same run', own_floor),
        Row(NAME, 'full stack, composed, against the floor of its own messages as bytes',
            loop['steps_per_s'], 'steps/s', 'that floor, same run', raw_floor,
            note='what is left is the physics, the laws and the node adapters'),
        Row(NAME, 'full stack, single layout (one process)', single['steps_per_s'], 'steps/s',
            'separate layout, same run', separate['steps_per_s'],
            note=f'CPU: {cpu(single)}'),
        Row(NAME, 'full stack, separate layout (scan: plant, 3 controllers, disturbance, '
            'monitor, recorder, each its own process)',
            separate['steps_per_s'], 'steps/s', 'bare rclpy lockstep, default executor',
            bare_default, note=f'CPU: {cpu(separate)}'),
        Row(NAME, 'bare rclpy lockstep, LoopExecutor', bare_loop, 'steps/s',
            'the same, default executor', bare_default,
            note='1 publisher + 3 echo processes, no physics'),
        Row(NAME, "the stack's messages alone (8 processes, no physics, no logic), "
            'LoopExecutor', topology, 'steps/s', 'full stack separate, same run',
            separate['steps_per_s'],
            note='JointState to 4 echoes and 3 batching followers; the floor of this '
                 'topology'),
        Row(NAME, 'full stack, separate, against the floor of its own messages as bytes '
            '(8 processes)', separate['steps_per_s'], 'steps/s', 'that floor, same run',
            separate_floor, note='the composed row above is the same against its own'),
    ]
    return rows
