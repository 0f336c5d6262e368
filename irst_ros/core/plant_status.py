"""The plant's own counts as data: what ``plant/status`` carries, and how a runner or a
benchmark reads it back.

A std_msgs/Float64MultiArray of the numbers in :data:`PLANT_STATUS_FIELDS`, in that
order and named in the message's layout labels; the plant publishes it with its
``/diagnostics`` (once a second of wall time, and when it finishes). The diagnostics say
the same for people; nothing reads them back.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any, Mapping, Sequence

from irst_ros.core.inputs import ALL_INPUTS
from irst_ros.core.schema import named_figures

PLANT_STATUS_TOPIC = 'plant/status'
"""The plant's std_msgs/Float64MultiArray of :data:`PLANT_STATUS_FIELDS`."""

COUNT_FIELDS: tuple[str, ...] = (
    'step', 'stamp_ns', 'finished', 'safety_stopped', 'late_cycles', 'answers_timed',
    'answers_missed', 'states_resent', 'command_losses', 'axes_lost')
"""Whole numbers: the state index (the states made are ``step + 1``), its stamp (ns of
simulated time), whether the plant has finished (``stop_after``) or made a safety stop
(0 or 1), the realtime ticks that came late, the states whose every answer was timed,
the states whose answers came after the next state was due, the states sent again to a
reader that had not answered, the times a controller's commands were declared lost, and
the axes whose commands are lost now (their motors on the safe torque)."""

TIME_FIELDS: tuple[str, ...] = (
    'answer_latency_median_s', 'answer_latency_p99_s', 'answer_latency_max_s',
    'behind_wall_clock_s')
"""Realtime only (NaN in lockstep), in s of wall time: from a state's publication to its
last answer (median, 99th percentile, largest), and how far the loop is behind the wall
clock."""

PLANT_STATUS_FIELDS: tuple[str, ...] = (
    *COUNT_FIELDS, *TIME_FIELDS, *(f'received.{t}' for t in ALL_INPUTS),
    *(f'refused.{t}' for t in ALL_INPUTS))
"""``plant/status``, in order; ``received.<input>`` and ``refused.<input>`` count the
messages of each input topic (:data:`~irst_ros.core.inputs.ALL_INPUTS`) the plant took
and the ones it refused as garbage."""


@dataclass(frozen=True)
class PlantStatus:
    """The plant's counts and, in realtime, its answer latency (s of wall time)."""

    step: int = -1
    stamp_ns: int = -1
    finished: bool = False
    safety_stopped: bool = False
    late_cycles: int = 0
    answers_timed: int = 0
    answers_missed: int = 0
    states_resent: int = 0
    command_losses: int = 0
    axes_lost: int = 0
    answer_latency_median_s: float = math.nan
    answer_latency_p99_s: float = math.nan
    answer_latency_max_s: float = math.nan
    behind_wall_clock_s: float = math.nan
    received: Mapping[str, int] = field(default_factory=dict)
    """Messages taken per input topic (relative name)."""
    refused: Mapping[str, int] = field(default_factory=dict)
    """Messages refused per input topic."""

    @property
    def states(self) -> int:
        """The states the plant has made (state 0 included)."""
        return self.step + 1

    def values(self) -> list[float]:
        """The status in :data:`PLANT_STATUS_FIELDS` order."""
        named = {**{k: float(getattr(self, k)) for k in (*COUNT_FIELDS, *TIME_FIELDS)},
                 **{f'received.{t}': float(self.received.get(t, 0)) for t in ALL_INPUTS},
                 **{f'refused.{t}': float(self.refused.get(t, 0)) for t in ALL_INPUTS}}
        return [named[k] for k in PLANT_STATUS_FIELDS]

    @classmethod
    def from_values(cls, values: Sequence[float]) -> PlantStatus:
        """Inverse of :meth:`values`; raises ValueError naming what does not fit."""
        named = named_figures(PLANT_STATUS_FIELDS, values, 'a plant status')
        for k in (*COUNT_FIELDS, *(f for f in PLANT_STATUS_FIELDS if '.' in f)):
            if not math.isfinite(named[k]) or named[k] != int(named[k]):
                raise ValueError(f'plant status field {k} must be a whole number, '
                                 f'got {named[k]}')
        kinds = {f.name: f.type for f in fields(cls)}
        counts: dict[str, Any] = {k: (bool if kinds[k] == 'bool' else int)(named[k])
                                  for k in COUNT_FIELDS}
        return cls(**counts, **{k: named[k] for k in TIME_FIELDS},
                   received={t: int(named[f'received.{t}']) for t in ALL_INPUTS},
                   refused={t: int(named[f'refused.{t}']) for t in ALL_INPUTS})

    def to_json(self) -> dict[str, Any]:
        """Plain numbers by field name (``plant.json``); NaN as None."""
        return {k: (None if isinstance(v, float) and math.isnan(v) else
                    dict(v) if isinstance(v, Mapping) else v)
                for k, v in asdict(self).items()}


__all__ = ['COUNT_FIELDS', 'PLANT_STATUS_FIELDS', 'PLANT_STATUS_TOPIC', 'TIME_FIELDS',
           'PlantStatus']
