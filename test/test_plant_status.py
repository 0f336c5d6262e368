"""``plant/status`` as numbers: the plant's counts survive the message, and a message
that does not fit is refused with a reason."""

from __future__ import annotations

import math

import pytest

from irst_ros.core.inputs import ALL_INPUTS
from irst_ros.core.plant_status import PLANT_STATUS_FIELDS, PlantStatus


def test_a_plant_status_survives_its_message():
    status = PlantStatus(step=41, stamp_ns=41_000_000, finished=True, late_cycles=3,
                         answers_timed=40, answers_missed=2, states_resent=1,
                         command_losses=0, answer_latency_median_s=2.5e-4,
                         answer_latency_p99_s=9e-4, answer_latency_max_s=1.2e-3,
                         behind_wall_clock_s=0.0,
                         received={t: 40 + i for i, t in enumerate(ALL_INPUTS)},
                         refused={ALL_INPUTS[0]: 2})
    values = status.values()
    assert len(values) == len(PLANT_STATUS_FIELDS)
    back = PlantStatus.from_values(values)
    assert back == PlantStatus(**{**status.__dict__,
                                  'refused': {t: 2 if t == ALL_INPUTS[0] else 0
                                              for t in ALL_INPUTS}})
    assert back.states == 42 and back.finished is True and back.safety_stopped is False
    assert back.to_json()['received'][ALL_INPUTS[1]] == 41


def test_lockstep_has_no_latency_and_says_so_in_json():
    status = PlantStatus.from_values(PlantStatus(step=0, stamp_ns=0).values())
    assert math.isnan(status.answer_latency_p99_s)
    assert status.to_json()['answer_latency_p99_s'] is None


@pytest.mark.parametrize('values, why', [
    ([0.0] * 3, 'has'),
    ([1.5] + [0.0] * (len(PLANT_STATUS_FIELDS) - 1), 'step must be a whole number'),
    ([math.nan] + [0.0] * (len(PLANT_STATUS_FIELDS) - 1), 'step must be a whole number'),
])
def test_a_status_that_does_not_fit_is_refused_with_its_reason(values, why):
    with pytest.raises(ValueError, match=why):
        PlantStatus.from_values(values)
