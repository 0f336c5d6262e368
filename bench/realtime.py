"""Realtime loop at 1 kHz (and 250 Hz): state-to-command latency, missed and late cycles,
CPU."""

from __future__ import annotations

import time

import numpy as np

from common import Row
from lockstep import stack

NAME = 'realtime'


def _rows(result, rate_hz: float, floor: dict[str, float]) -> list[Row]:  # type: ignore[no-untyped-def]
    """The stack's rows; ``floor``: :func:`timer_floor` of the same rate, same run."""
    plant = result.plant   # the plant's last plant/status
    period_us = 1e6 / rate_hz
    cycles = plant.step
    p99 = 1e6 * plant.answer_latency_p99_s
    missed, late = plant.answers_missed, plant.late_cycles
    cpu = ', '.join(f'{k} {100 * v:.0f}%' for k, v in result.loop['cpu'].items())
    at = f'at {rate_hz:g} Hz'
    return [
        Row(NAME, f'{at}: state to last command, median',
            1e6 * plant.answer_latency_median_s, 'us',
            note='plant publishes state k; all its inputs answered'),
        Row(NAME, f'{at}: state to last command, p99', p99, 'us', 'control period', period_us,
            f'<= {period_us:g} us', p99 <= period_us,
            note=f'max {1e6 * plant.answer_latency_max_s:.0f} us over '
                 f'{plant.answers_timed} answered states'),
        # Issue 14's target (it replaced issue 7's <= 0.1 %, below this machine's own floor):
        # within one percentage point of the ticks a bare sleep loop loses, same run.
        Row(NAME, f'{at}: cycles whose answers missed the next tick', 100.0 * missed / cycles,
            '%', "the bare sleep loop's lost ticks", 100.0 * floor['lost_share'],
            "within 1 point of the bare loop's lost ticks",
            100.0 * missed / cycles <= 100.0 * floor['lost_share'] + 1.0,
            note=f'{missed} of {cycles}'),
        Row(NAME, f'{at}: ticks more than a period after the previous one',
            100.0 * late / cycles, '%', "the bare sleep loop's, same run",
            100.0 * floor['late_share'],
            note=f'{late} of {cycles}; real-time factor {result.real_time_factor:.2f}'),
        Row(NAME, f'{at}: CPU of the stack', sum(result.loop['cpu'].values()), 'cores',
            note=cpu),
    ]


def timer_floor(rate_hz: float, seconds: float) -> dict[str, float]:
    """The machine's own floor: one Python loop sleeping to the next tick at
    ``rate_hz`` and nothing else, skipping the ticks it missed as an rcl timer does.
    Returns the share of ticks that came more than a period after the previous one
    (the plant's late ticks), the share lost, and the p99 and largest wake-up lateness
    (s)."""
    period = 1.0 / rate_hz
    start = time.monotonic()
    end = start + seconds
    lateness, gaps = [], []
    k, previous = 1, start
    while (now := time.monotonic()) < end:
        due = start + k * period
        if due > now:
            time.sleep(due - now)
        woke = time.monotonic()
        lateness.append(woke - due)
        gaps.append(woke - previous)
        previous = woke
        k = max(k + 1, int((woke - start) / period) + 1)  # skip the ticks missed
    late, gap = np.array(lateness), np.array(gaps)
    return {'late_share': float(np.mean(gap > 2 * period)),
            'lost_share': 1.0 - len(gap) / (seconds * rate_hz),
            'p99': float(np.percentile(late, 99)), 'max': float(late.max())}


def run(quick: bool = False) -> list[Row]:
    rows = []
    for rate in (1000.0, 250.0):
        floor = timer_floor(rate, 5.0 if quick else 20.0)
        rows.append(Row(NAME, f'at {rate:g} Hz: a bare sleep loop, ticks more than a period '
                        'after the previous one', 100.0 * floor['late_share'], '%',
                        note=f'the machine alone, no ROS: {100 * floor["lost_share"]:.1f} % '
                             f'of ticks lost; wake-up lateness p99 {1e6 * floor["p99"]:.0f} '
                             f'us, max {1e6 * floor["max"]:.0f} us'))
        rows += _rows(stack('scan', 5.0 if quick else 20.0, mode='realtime', rate_hz=rate),
                      rate, floor)
    return rows
