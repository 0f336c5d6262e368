"""The motor and amplifier (issue 16): the current loop's response, the gimbal driven
through it against scipy's DOP853 on the augmented equation, the current limit, and
every hardware model together."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from irst_ros.core.base import BaseMotion
from irst_ros.core.fast import FastPlant
from irst_ros.core.friction import Friction
from irst_ros.core.motor import Motor
from irst_ros.core.params import ParameterError
from irst_ros.core.servo import ServoPlant

DT, SUBSTEPS = 1e-3, 4


def test_the_current_follows_its_command_as_a_first_order_lag(gimbal):
    f_c = 50.0
    plant = ServoPlant(gimbal, motor=Motor(torque_constant=(0.5, 0.5, 0.5),
                                           bandwidth_hz=(f_c, f_c, 0.0)))
    x = [0.0] * 6
    currents = []
    for _ in range(40):
        x = plant.step(x, [1.0, -0.5, 0.25], DT, SUBSTEPS)
        currents.append(list(plant.current))
    t = DT * np.arange(1, 41)
    lag = 1.0 - np.exp(-2 * math.pi * f_c * t)
    np.testing.assert_allclose(np.array(currents)[:, 0], 2.0 * lag, rtol=1e-13)
    np.testing.assert_allclose(np.array(currents)[:, 1], -1.0 * lag, rtol=1e-13)
    assert all(c[2] == 0.5 for c in currents)                   # no lag: at once


def test_the_gimbal_driven_through_the_current_loop_matches_an_augmented_reference(gimbal):
    """Roll alone (pitch 0), a held torque command each period through a 30 Hz current
    loop: the plant against DOP853 on [q3, q3', i] with di/dt = 2 pi f_c (i_cmd - i)."""
    f_c, k_t = 30.0, 0.8
    plant = ServoPlant(gimbal, motor=Motor(torque_constant=(1.0, 1.0, k_t),
                                           bandwidth_hz=(0.0, 0.0, f_c)))
    commands = 0.3 * np.sin(2 * math.pi * 2.0 * DT * np.arange(500))
    x, ours = [0.0] * 6, []
    for c in commands:
        x = plant.step(x, [0.0, 0.0, float(c)], DT, SUBSTEPS)
        ours.append(x[2])
    inertia, damping, stiffness = gimbal.I1C, gimbal.c3, gimbal.k3

    def rhs(t, y, i_cmd):
        q, w, i = y
        return [w, (k_t * i - damping * w - stiffness * q) / inertia,
                2 * math.pi * f_c * (i_cmd - i)]
    y, ref = [0.0, 0.0, 0.0], []
    for c in commands:
        y = solve_ivp(rhs, (0.0, DT), y, args=(c / k_t,), method='DOP853', rtol=1e-12,
                      atol=1e-15).y[:, -1]
        ref.append(y[0])
    np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-10)
    assert max(abs(v) for v in ours) > 1e-3


def test_the_current_limit_clips_in_current_and_says_so(gimbal):
    motor = Motor(torque_constant=(2.0, 2.0, 2.0), current_limit=(1.5, 0.0, 1.5))
    plant = ServoPlant(gimbal, motor=motor)
    plant.step([0.0] * 6, [5.0, 5.0, -2.0], DT, SUBSTEPS)
    assert plant.current == [1.5, 2.5, -1.0]
    assert plant.current_saturated == [True, False, False]
    assert motor.torque_limits == (3.0, math.inf, 3.0)


@pytest.mark.slow
def test_every_model_at_once_still_conserves_what_it_should(gimbal):
    """Friction, a lagging motor and a moving base together: it runs, sticks, and with
    the base still and the motor instantaneous it is the friction plant exactly."""
    friction = Friction(coulomb=(0.2, 0.1, 0.05), static=(0.3, 0.15, 0.08),
                        stribeck_velocity=(0.01, 0.01, 0.01))
    together = ServoPlant(gimbal, friction=friction, motor=Motor(bandwidth_hz=(80, 80, 80)),
                          base=BaseMotion(amplitude=(0.05, 0.02, 0.01)))
    alone = ServoPlant(gimbal, friction=friction)
    same = ServoPlant(gimbal, friction=friction, motor=Motor(), base=BaseMotion())
    x = y = z = [0.0, 0.2, 0.0, 0.5, 0.0, 0.0]
    for k in range(2000):
        u = [0.1 * math.sin(0.01 * k), 0.05, 0.0]
        x = together.step(x, u, DT, SUBSTEPS, t0=k * DT)
        y = alone.step(y, u, DT, SUBSTEPS)
        z = same.step(z, u, DT, SUBSTEPS, t0=k * DT)
    assert all(map(math.isfinite, x)) and together.events > 0
    assert y == z


@pytest.mark.parametrize('kwargs, words', [
    (dict(torque_constant=(1.0, 0.0, 1.0)), 'motor.torque_constant of pitch must be > 0'),
    (dict(current_limit=(-1.0, 0.0, 0.0)), 'motor.current_limit of azimuth must be >= 0'),
    (dict(bandwidth_hz=(0.0, 0.0, -5.0)), 'motor.bandwidth_hz of roll must be >= 0'),
])
def test_bad_motors_are_refused_with_their_names(kwargs, words):
    with pytest.raises(ParameterError, match=re.escape(words)):
        Motor(**kwargs)


def test_a_current_limit_below_what_a_law_needs_is_refused_by_the_plan():
    """The scan's azimuth needs c1 x 2 pi = 3.1 N m to hold 1 Hz; a motor that gives
    less cannot scan, and the plan says so before anything starts."""
    from irst_ros.errors import ConfigError
    from irst_ros.scenario import Scenario, plan
    with pytest.raises(ConfigError, match=r'motor\.current_limit of azimuth \(1 A x 2 N\*m/A '
                                          r'= 2 N\*m\) is below the 3\.14'):
        plan(Scenario.load('scan'), overrides={'plant': {
            'motor.current_limit': [1.0, 0.0, 0.0], 'motor.torque_constant': [2.0, 1.0, 1.0]}})
    plan(Scenario.load('scan'), overrides={'plant': {'motor.current_limit': [2.0, 1.0, 1.0],
                                                     'motor.torque_constant': [2.0, 1.0, 1.0]}})


def test_no_motor_is_no_model(gimbal):
    assert not Motor().enabled
    ideal, plant = FastPlant(gimbal), ServoPlant(gimbal, motor=Motor())
    a = b = [0.1, 0.4, -0.2, 1.0, 0.5, -0.3]
    for _ in range(200):
        a = ideal.step(a, [0.3, -0.2, 0.1], DT, SUBSTEPS)
        b = plant.step(b, [0.3, -0.2, 0.1], DT, SUBSTEPS)
    assert a == b


def test_the_monitors_eigenvalues_take_the_motor_and_gyro_lags(gimbal):
    """At rest the axes are decoupled: under velocity feedback torque = k_v q' through a
    current loop of bandwidth w, each axis' poles are the roots of
    (I s^2 + c s + k)(1 + s/w) - k_v s; the analysis with the hardware has them, and
    without it the report is the ideal one."""
    from irst_ros.core.control import Gains
    from irst_ros.core.linearize import OperatingPoint
    from irst_ros.core.loops import LoopHardware
    from irst_ros.core.stability import analyse
    op = OperatingPoint(omega=0.0)
    laws = [Gains.velocity_feedback(k_v=0.5 * c) for c in gimbal.damping]
    ideal = analyse(gimbal, op, laws, DT)
    assert analyse(gimbal, op, laws, DT, hardware=LoopHardware()).max_real == ideal.max_real
    f_m = 20.0
    w = 2 * math.pi * f_m
    report = analyse(gimbal, op, laws, DT,
                     hardware=LoopHardware(motor_bandwidth_hz=(0.0, f_m, f_m)))
    for inertia, c, k, k_v in ((gimbal.I2B + gimbal.I2C, gimbal.c2, gimbal.k2, laws[1].k_v),
                               (gimbal.I1C, gimbal.c3, gimbal.k3, laws[2].k_v)):
        poles = np.roots(np.polysub(np.polymul([inertia, c, k], [1 / w, 1.0]), [k_v, 0.0]))
        for pole in poles:
            assert np.min(np.abs(report.eigenvalues - pole)) < 1e-9 * max(1.0, abs(pole))
    assert len(report.eigenvalues) == len(ideal.eigenvalues) + 2
    # The azimuth, whose motor has no lag, still sets the slowest decay.
    assert report.max_real == pytest.approx(ideal.max_real, rel=1e-12)
    assert report.verdict == 'asymptotically stable'
