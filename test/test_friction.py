"""Coulomb/Stribeck friction with real sticking (issue 16), against independent checks:
the breakaway threshold, the coupled holding torques from the reference dynamics, a
stick-slip limit cycle from scipy's event-located integrator, and the energy balance."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from irst_ros.core.dynamics import accelerations, mass_matrix, total_energy
from irst_ros.core.fast import FastPlant
from irst_ros.core.friction import Friction
from irst_ros.core.servo import ServoPlant
from irst_ros.core.params import ParameterError

DT, SUBSTEPS = 1e-3, 4
ROLL = dict(coulomb=(0.0, 0.0, 0.1), static=(0.0, 0.0, 0.15), stribeck_velocity=(1, 1, 0.02))


def run(plant, x, torque, steps):
    """``steps`` control periods; ``torque(k, x)`` gives the held torques (3,)."""
    out = [list(x)]
    for k in range(steps):
        x = plant.step(x, torque(k, x), DT, SUBSTEPS)
        out.append(x)
    return np.array(out)


@pytest.mark.parametrize('share', [0.999, 1.001])
def test_an_axis_breaks_away_only_above_its_static_torque(gimbal, share):
    """Roll at rest (pitch 0: decoupled): below T_s it stays put to the last bit, and
    the friction is exactly the torque applied; above it, it moves at once."""
    plant = ServoPlant(gimbal, friction=Friction(**ROLL))
    torque = [0.0, 0.0, share * 0.15]
    x = run(plant, [0.0] * 6, lambda k, x: torque, 1000)
    if share < 1.0:
        assert np.all(x == 0.0)
        assert plant.stuck[2] and plant.friction_torque[2] == -torque[2]
        assert plant.friction_work == 0.0
    else:
        assert x[1, 5] > 0.0 and x[1, 2] > 0.0      # moving after the first period
        assert plant.friction_work < 0.0


def test_stuck_axes_hold_what_the_coupled_equation_asks(gimbal):
    """Pitch 0.6 rad couples azimuth and roll (M13 = -I1C sin q2). With azimuth and
    roll stuck and pitch free, the holding torques equal M_KF a_F - b_K from the
    reference dynamics (numpy, dynamics.py) — and pitch moves as if they were welded."""
    fr = Friction(coulomb=(0.5, 0.0, 0.5), static=(2.0, 0.0, 2.0),
                  stribeck_velocity=(0.01, 1.0, 0.01))
    plant = ServoPlant(gimbal, friction=fr)
    x0 = [0.0, 0.6, 0.1, 0.0, 0.0, 0.0]
    u = [0.7, 0.3, -0.4]
    x1 = plant.step(x0, u, DT, SUBSTEPS)
    assert plant.stuck == [True, False, True]
    assert x1[0] == x0[0] and x1[2] == x0[2] and x1[3] == 0.0 and x1[5] == 0.0
    # Reference: b = M a_free-run, so b = M(q) accelerations(p, x, u) (no friction).
    x = np.array(x1)
    m = mass_matrix(gimbal, x[:3])
    b = m @ accelerations(gimbal, x, np.array(u))
    free, held = [1], [0, 2]
    a_free = np.linalg.solve(m[np.ix_(free, free)], b[free])
    hold = m[np.ix_(held, free)] @ a_free - b[held]
    assert plant.friction_torque[0] == pytest.approx(hold[0], rel=1e-12, abs=1e-14)
    assert plant.friction_torque[2] == pytest.approx(hold[1], rel=1e-12, abs=1e-14)


def _reference_stick_slip(p, fr, steps, setpoint_rate, kp, kd):
    """Roll alone (pitch 0), driven through a spring-like position loop on a slow
    ramp, u_k = kp (r t_k - q_k) - kd q'_k held each period: scipy's DOP853 with a
    terminal event where the rate reaches zero, and the stick/slip switch on its own."""
    inertia, c, k = p.I1C, p.c3, p.k3
    t_c, t_s, v_s = fr.coulomb[2], fr.static[2], fr.stribeck_velocity[2]
    q, v, stuck, direction = 0.0, 0.0, True, 0.0
    out = [(q, v)]

    def rhs(t, y, u, d):
        g = t_c + (t_s - t_c) * math.exp(-(y[1] / v_s) ** 2)
        return [y[1], (u - c * y[1] - k * y[0] - d * g) / inertia]

    def zero_rate(t, y, u, d):
        return d * y[1]
    zero_rate.terminal = True
    zero_rate.direction = -1.0   # the rate falling to zero; not the start of a slip

    for n in range(steps):
        u = kp * (setpoint_rate * n * DT - q) - kd * v
        t = 0.0
        while t < DT:
            if stuck:
                push = u - k * q
                if abs(push) <= t_s:
                    break                      # stuck for the rest of the period
                stuck, direction = False, math.copysign(1.0, push)
            sol = solve_ivp(rhs, (t, DT), [q, v], args=(u, direction), method='DOP853',
                            rtol=1e-12, atol=1e-15, events=zero_rate)
            if not sol.t_events[0].size:
                q, v = sol.y[0, -1], sol.y[1, -1]
                break
            q, v, t = sol.y_events[0][0][0], 0.0, sol.t_events[0][0]
            push = u - k * q
            if abs(push) <= t_s:
                stuck = True
            else:
                direction = math.copysign(1.0, push)
        out.append((q, v))
    return np.array(out)


def test_stick_slip_limit_cycle_matches_an_event_located_reference(gimbal):
    """A slow ramp through a soft position loop: the axis sticks, the loop's torque
    builds past T_s, it slips, overshoots and sticks again. The switch in the plant
    gives the same cycles as scipy's event-located DOP853 on the 1-DOF equation."""
    fr = Friction(**ROLL)
    kp, kd, rate = 10.0, 0.05, 0.05   # N m/rad, N m s/rad, rad/s
    steps = 3000
    plant = ServoPlant(gimbal, friction=fr)
    x = run(plant, [0.0] * 6, lambda k, x: [0.0, 0.0, kp * (rate * k * DT - x[2]) - kd * x[5]],
            steps)
    ref = _reference_stick_slip(gimbal, fr, steps, rate, kp, kd)
    stuck_ours, stuck_ref = x[:, 5] == 0.0, ref[:, 1] == 0.0
    # Several stick-slip cycles, stuck a good share of the time.
    slips = np.count_nonzero(stuck_ours[:-1] & ~stuck_ours[1:])
    assert slips >= 3 and 0.2 < stuck_ours.mean() < 0.95
    # Measured: stuck in the same periods, 6e-14 rad and 1.4e-12 rad/s apart.
    assert np.array_equal(stuck_ours, stuck_ref)
    assert np.max(np.abs(x[:, 2] - ref[:, 0])) < 1e-10             # rad
    assert np.max(np.abs(x[:, 5] - ref[:, 1])) < 1e-8              # rad/s
    assert np.all(x[:, 0] == 0.0) and np.all(x[:, 1] == 0.0)       # the rest did not move


def test_energy_lost_equals_the_work_of_friction(gimbal):
    """All three axes coupled (pitch away from 0), no viscous damping, constant
    torques: E(t) - E(0) = F . (q(t) - q(0)) + W_friction, through slips and sticks."""
    p = dataclasses.replace(gimbal, c1=0.0, c2=0.0, c3=0.0)
    fr = Friction(coulomb=(0.2, 0.3, 0.05), static=(0.3, 0.4, 0.08),
                  stribeck_velocity=(0.02, 0.02, 0.02))
    plant = ServoPlant(p, friction=fr)
    x0 = [0.0, 0.5, -0.2, 2.0, -1.0, 0.5]
    u = [0.25, 0.0, 0.1]
    x = run(plant, x0, lambda k, x: u, 4000)
    assert plant.events > 3 and plant.events_capped == 0
    gained = total_energy(p, x[-1]) - total_energy(p, np.array(x0))
    done = float(np.dot(u, x[-1, :3] - np.array(x0[:3])))
    assert plant.friction_work < -0.1
    assert gained == pytest.approx(done + plant.friction_work, abs=1e-9)


def test_the_default_plant_is_the_ideal_one_and_a_scenario_turns_friction_on():
    """Everything off (config/gimbal.yaml) gives the ideal integrator itself, so the
    plant is bit for bit what it was before friction existed; the friction scenario
    turns it on."""
    from irst_ros.config import config_dir, defaults_file, parameters_for
    from irst_ros.core.plant_config import PlantConfig, integrator_for
    for files, kind in (([defaults_file()], FastPlant),
                        ([defaults_file(), config_dir() / 'scenarios' / 'friction.yaml'],
                         ServoPlant)):
        cfg = PlantConfig.from_values(parameters_for(files, '/irst/plant'))
        assert type(integrator_for(cfg)) is kind


def test_no_friction_is_the_ideal_plant(gimbal):
    """Friction all zero: the same trajectory as the ideal plant to rounding."""
    ideal, plant = FastPlant(gimbal), ServoPlant(gimbal, friction=Friction())
    x0 = [0.1, 0.4, -0.2, 1.0, 0.5, -0.3]
    u = [0.3, -0.2, 0.1]
    a = run(ideal, x0, lambda k, x: u, 500)
    b = run(plant, x0, lambda k, x: u, 500)
    assert np.allclose(a, b, rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize('kwargs, words', [
    (dict(coulomb=(-0.1, 0, 0), static=(0.1, 0, 0)), 'coulomb of azimuth must be >= 0'),
    (dict(coulomb=(0, 0.3, 0), static=(0, 0.2, 0)), 'static of pitch (0.2 N*m) must be at least'),
    (dict(stribeck_velocity=(0.01, 0.01, 0.0)), 'stribeck_velocity of roll must be > 0'),
    (dict(coulomb=(0.1, 0.1)), 'one value per axis'),
])
def test_bad_friction_is_refused_with_its_name(kwargs, words):
    with pytest.raises(ParameterError, match=re.escape(words)):
        Friction(**kwargs)
