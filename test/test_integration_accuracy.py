"""The integrator against invariants and an independent high-accuracy reference."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from irst_ros.core.dynamics import power_balance, state_derivative, total_energy
from irst_ros.core.fast import FastPlant
from irst_ros.core.integrate import integrate_period, simulate

from conftest import default_values

DT = 1e-3  # 1 kHz, the default control rate


SUBSTEPS = int(default_values()['substeps'])  # what the plant node integrates with


@pytest.mark.parametrize('model', ['paper', 'exact'])
def test_energy_is_conserved_without_torque_or_damping(gimbal, model):
    p = gimbal.with_values(c1=0.0, c2=0.0, c3=0.0, I2C=0.26)
    fast = FastPlant(p, model)
    x = np.array([0.0, 0.3, -0.2, 2 * np.pi, 0.4, -0.6])
    e0 = total_energy(p, x, model)
    worst = 0.0
    for _ in range(10_000):  # 10 s at 1 kHz
        x = fast.integrate_period(x, (0.0, 0.0, 0.0), DT, SUBSTEPS)
        worst = max(worst, abs(total_energy(p, x, model) - e0) / e0)
    assert worst < 1e-9


@pytest.mark.parametrize('model', ['paper', 'exact'])
def test_energy_balance_with_torque_and_damping(gimbal, model):
    """E(t) - E(0) equals the work of the torques less the viscous loss."""
    p = gimbal.with_values(I2C=0.26)
    u = np.array([3.0, -0.8, 0.5])

    def augmented(t, z):
        return np.concatenate([state_derivative(p, z[:6], u, model),
                               [power_balance(p, z[:6], u)]])

    z0 = np.array([0.0, 0.2, 0.1, 1.0, 0.0, 0.3, 0.0])
    sol = solve_ivp(augmented, (0.0, 5.0), z0, method='DOP853', rtol=1e-12, atol=1e-12)
    x_end, work = sol.y[:6, -1], sol.y[6, -1]
    gained = total_energy(p, x_end, model) - total_energy(p, z0[:6], model)
    assert gained == pytest.approx(work, rel=1e-9, abs=1e-10)
    # The plant's RK4 agrees with the reference on the same run.
    x = z0[:6].copy()
    fast = FastPlant(p, model)
    for _ in range(5000):
        x = fast.integrate_period(x, u, DT, SUBSTEPS)
    np.testing.assert_allclose(x, x_end, atol=1e-8)


@pytest.mark.parametrize('q2_deg', [0.0, 10.0, 30.0])
def test_fig2_matches_dop853_reference(gimbal, q2_deg):
    """DESIGN §2 fig2: open loop, no damping or stiffness, M_A = 10 N m, 10 s."""
    p = gimbal.with_values(c1=0.0, c2=0.0, c3=0.0, k2=0.0, k3=0.0)
    u = np.array([10.0, 0.0, 0.0])
    x0 = np.array([0.0, np.radians(q2_deg), 0.0, 0.0, 0.0, 0.0])
    t_eval = np.arange(0.0, 10.0 + 1e-9, 0.01)
    ref = solve_ivp(lambda t, x: state_derivative(p, x, u), (0.0, 10.0), x0, method='DOP853',
                    rtol=1e-13, atol=1e-13, t_eval=t_eval)
    fast = FastPlant(p)
    x, worst = x0.copy(), 0.0
    for k in range(1, 10_001):
        x = fast.integrate_period(x, u, DT, SUBSTEPS)
        if k % 10 == 0:
            worst = max(worst, np.abs(x[:3] - ref.y[:3, k // 10]).max())
    assert worst < 1e-8
    if q2_deg == 0.0:
        # Paper fig 2: from q2 = 0 the pitch stays put whatever M_A does.
        assert np.abs(ref.y[1:3]).max() < 1e-12


@pytest.mark.parametrize('model', ['paper', 'exact'])
def test_fast_plant_equals_reference_dynamics(gimbal, model):
    rng = np.random.default_rng(5)
    p = gimbal.with_values(I2C=0.22, I3C=0.31)
    fast = FastPlant(p, model)
    for _ in range(50):
        x = rng.uniform(-3, 3, 6)
        u = rng.uniform(-20, 20, 3)
        np.testing.assert_allclose(fast.derivative(x, u), state_derivative(p, x, u, model),
                                   rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(fast.integrate_period(x, u, DT, 3),
                                   integrate_period(x, u, DT, 3, p, model),
                                   rtol=1e-13, atol=1e-13)


def test_simulate_holds_the_torque_over_each_period(gimbal):
    calls = []

    def torque(t, x):
        calls.append(t)
        return [1.0, 0.0, 0.0]
    t, xs = simulate(np.zeros(6), torque, 0.01, DT, 2, gimbal)
    assert len(calls) == 10 and xs.shape == (11, 6)
    assert calls == pytest.approx(list(t[:-1]))


@pytest.mark.parametrize('dt, substeps, match', [
    (0.0, 1, 'dt must be positive'), (1e-3, 0, 'substeps'), (1e-3, 1.5, 'substeps')])
def test_integrator_refuses_misuse(gimbal, dt, substeps, match):
    with pytest.raises(ValueError, match=match):
        integrate_period(np.zeros(6), np.zeros(3), dt, substeps, gimbal)
