"""Realtime loop at 1 kHz: state-to-command latency, missed and late cycles, CPU."""

from __future__ import annotations

from common import Row
from lockstep import stack

NAME = 'realtime'


def run(quick: bool = False) -> list[Row]:
    result = stack('scan', 5.0 if quick else 30.0, mode='realtime')
    plant = next(v for k, v in result.diagnostics.items() if k.endswith('/plant'))
    cycles = int(plant['step'])
    median = float(plant['answer_latency_median_us'])
    p99 = float(plant['answer_latency_p99_us'])
    missed = int(plant['answers_missed'])
    late = int(plant['late_cycles'])
    cpu = ', '.join(f'{k} {100 * v:.0f}%' for k, v in result.loop['cpu'].items())
    return [
        Row(NAME, 'state to last command, median', median, 'us', target='',
            note='plant publishes state k; all six inputs answered'),
        Row(NAME, 'state to last command, p99', p99, 'us', 'control period', 1000.0,
            '<= 1000 us', p99 <= 1000.0, note=f'max {float(plant["answer_latency_max_us"]):.0f}'
            f' us over {plant["answers_timed"]} answered states'),
        Row(NAME, 'cycles whose answers missed the next tick', 100.0 * missed / cycles, '%',
            target='<= 0.1 %', met=missed <= 0.001 * cycles, note=f'{missed} of {cycles}'),
        Row(NAME, 'timer ticks more than one period late', 100.0 * late / cycles, '%',
            target='<= 0.1 %', met=late <= 0.001 * cycles, note=f'{late} of {cycles}'),
        Row(NAME, 'CPU per node', sum(result.loop['cpu'].values()), 'cores in total',
            note=cpu),
    ]
