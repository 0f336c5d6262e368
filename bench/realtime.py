"""Realtime loop at 1 kHz (and 250 Hz): state-to-command latency, missed and late cycles,
CPU."""

from __future__ import annotations

from common import Row
from lockstep import stack

NAME = 'realtime'


def _rows(result, rate_hz: float) -> list[Row]:  # type: ignore[no-untyped-def]
    plant = next(v for k, v in result.diagnostics.items() if k.endswith('/plant'))
    period_us = 1e6 / rate_hz
    cycles = int(plant['step'])
    p99 = float(plant['answer_latency_p99_us'])
    missed, late = int(plant['answers_missed']), int(plant['late_cycles'])
    cpu = ', '.join(f'{k} {100 * v:.0f}%' for k, v in result.loop['cpu'].items())
    at = f'at {rate_hz:g} Hz'
    return [
        Row(NAME, f'{at}: state to last command, median',
            float(plant['answer_latency_median_us']), 'us',
            note='plant publishes state k; all six inputs answered'),
        Row(NAME, f'{at}: state to last command, p99', p99, 'us', 'control period', period_us,
            f'<= {period_us:g} us', p99 <= period_us,
            note=f'max {float(plant["answer_latency_max_us"]):.0f} us over '
                 f'{plant["answers_timed"]} answered states'),
        Row(NAME, f'{at}: cycles whose answers missed the next tick', 100.0 * missed / cycles,
            '%', target='<= 0.1 %', met=missed <= 0.001 * cycles, note=f'{missed} of {cycles}'),
        Row(NAME, f'{at}: ticks more than a period after the previous one',
            100.0 * late / cycles, '%', target='<= 0.1 %', met=late <= 0.001 * cycles,
            note=f'{late} of {cycles}; real-time factor {result.real_time_factor:.2f}'),
        Row(NAME, f'{at}: CPU of the stack', sum(result.loop['cpu'].values()), 'cores',
            note=cpu),
    ]


def run(quick: bool = False) -> list[Row]:
    rows = []
    for rate in (1000.0, 250.0):
        rows += _rows(stack('scan', 5.0 if quick else 20.0, mode='realtime', rate_hz=rate),
                      rate)
    return rows
