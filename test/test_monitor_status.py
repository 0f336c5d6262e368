"""The monitor's typed results (stability/status, stability/laws): what the runner and the
analysis read back is what the monitor's analysis said, number for number (issue 17)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from irst_ros.core.control import OPEN_LOOP, Gains
from irst_ros.core.linearize import OperatingPoint
from irst_ros.core.monitor_status import (
    LAW_FIELDS, STATUS_FIELDS, MonitorStatus, laws_from_values, laws_values)
from irst_ros.core.stability import analyse
from irst_ros.core.state import AXES


def case_report(p, factor, op=OperatingPoint()):
    laws = [Gains.velocity_feedback(k_v=factor * c) for c in p.damping]
    return analyse(p, op, laws, 1e-3), laws


def test_status_round_trips_through_the_topic_and_json(gimbal):
    report, _ = case_report(gimbal, 1.5, OperatingPoint(theta=0.1, phi=-0.05, omega=1.0))
    status = MonitorStatus.of(report, stamp_ns=12_345_000_000, answered=12_346,
                              recomputed=17, margins_failed=0,
                              observed={'pitch': 0.12, 'roll': float('nan')})
    values = status.values()
    assert len(values) == len(STATUS_FIELDS)
    named = dict(zip(STATUS_FIELDS, values))
    assert named['max_real'] == report.max_real
    assert named['operating_point.omega'] == 1.0
    assert named['verdict'] == 2.0   # case III grows: 'unstable'
    for back in (MonitorStatus.from_values(values),
                 MonitorStatus.from_json(json.loads(json.dumps(status.to_json())))):
        assert back.verdict == 'unstable' == report.verdict
        assert back.cases == report.cases == ('III', 'III', 'III')
        assert (back.stamp_ns, back.answered, back.recomputed) == (12_345_000_000, 12_346, 17)
        assert back.figures['predicted_rate.pitch'] == report.mode_rates['pitch']
        assert math.isnan(back.figures['observed_rate.roll'])
        np.testing.assert_array_equal(back.paper_eq33_eigenvalues, report.paper_eigenvalues)


def test_status_before_any_analysis_and_without_eq33(gimbal):
    empty = MonitorStatus.from_values(MonitorStatus(answered=3).values())
    assert (empty.verdict, empty.cases, empty.stamp_ns, empty.answered) == (None, None, -1, 3)
    assert empty.summary() == 'no analysis yet'
    # A rate PI on azimuth: eq 33 (velocity feedback on every axis) does not apply.
    laws = [Gains.rate_pi(kp=0.5, ki=0.1, rate_setpoint=1.0),
            *(Gains.velocity_feedback(k_v=0.5 * c) for c in gimbal.damping[1:])]
    report = analyse(gimbal, OperatingPoint(omega=1.0), laws, 1e-3)
    status = MonitorStatus.of(report, stamp_ns=0, answered=1, recomputed=1, margins_failed=0,
                              observed={'pitch': 0.0, 'roll': 0.0})
    assert MonitorStatus.from_values(status.values()).paper_eq33_eigenvalues is None


def test_status_that_does_not_fit_is_refused_with_what_is_wrong():
    with pytest.raises(ValueError, match=f'has {len(STATUS_FIELDS)} figures'):
        MonitorStatus.from_values([0.0] * 5)
    values = MonitorStatus().values()
    values[STATUS_FIELDS.index('verdict')] = 7.0
    with pytest.raises(ValueError, match='verdict = 7 is not an index'):
        MonitorStatus.from_values(values)


def test_laws_round_trip_and_refuse_a_wrong_length():
    laws = [Gains.rate_pi(kp=0.5, ki=0.1, rate_setpoint=6.25, feedforward=0.01),
            Gains.position_pd(kp=2.0, kd=0.3, setpoint=-0.1), OPEN_LOOP]
    values = laws_values(laws)
    assert len(values) == len(AXES) * len(LAW_FIELDS)
    assert laws_from_values(values) == dict(zip(AXES, laws))
    with pytest.raises(ValueError, match='have 24 figures'):
        laws_from_values(values[:-1])
    with pytest.raises(ValueError, match='one law per axis'):
        laws_values(laws[:2])
    values[0] = 3.0   # no fourth law
    with pytest.raises(ValueError, match='azimuth law = 3 is not an index'):
        laws_from_values(values)
