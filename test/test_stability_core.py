"""Linearization and stability against independent checks (DESIGN §1-2, errata 5-7)."""

from __future__ import annotations

import numpy as np
import pytest

from irst_ros.core.control import Gains
from irst_ros.core.dynamics import accelerations
from irst_ros.core.fast import FastPlant
from irst_ros.core.linearize import (
    OperatingPoint, closed_loop, equilibrium_torques, paper_eigenvalues, paper_state_matrix,
    plant_linearization)
from irst_ros.core.stability import analyse, axis_cases, gate, lyapunov_test


OFF = Gains('velocity_feedback', 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def velocity_feedback(p, f):
    return [OFF.with_values(k_v=f * c) for c in p.damping]


def sorted_complex(z):
    z = np.asarray(z)
    return z[np.lexsort((np.round(z.imag, 9), np.round(z.real, 9)))]


@pytest.mark.parametrize('f, expected', [
    (1.0, [0, 2.5j, -2.5j, 4.472136j, -4.472136j]),
    (0.5, [-0.0909091, -0.125 + 2.496873j, -0.125 - 2.496873j, -0.25 + 4.465143j,
           -0.25 - 4.465143j]),
    (1.5, [0.0909091, 0.125 + 2.496873j, 0.125 - 2.496873j, 0.25 + 4.465143j,
           0.25 - 4.465143j]),
])
def test_resting_eigenvalues_are_design_values(gimbal, f, expected):
    report = analyse(gimbal, OperatingPoint(), velocity_feedback(gimbal, f), 1e-3)
    np.testing.assert_allclose(sorted_complex(report.eigenvalues), sorted_complex(expected),
                               atol=1e-6)
    # eq 34 in closed form (with erratum 5's In3) and eq 33 agree at rest.
    np.testing.assert_allclose(sorted_complex(paper_eigenvalues(gimbal, [f * c for c in
                                                                          gimbal.damping])),
                               sorted_complex(expected), atol=1e-6)
    assert report.cases == ({1.0: 'I', 0.5: 'II', 1.5: 'III'}[f],) * 3
    assert report.paper_gap < 1e-9


def _numerical_jacobian(p, op, laws, model):
    """Central differences of the nonlinear closed loop, held at equilibrium by ubar."""
    from irst_ros.core.linearize import controller_matrices
    c = controller_matrices(laws)
    nz = len(c.integrating)
    x0 = np.concatenate([op.state, np.zeros(nz)])
    ubar = equilibrium_torques(p, op, model)

    def f(xz):
        x, z = xz[:6], xz[6:]
        u = ubar + c.Kx @ (x - op.state) + c.Kz @ z
        return np.concatenate([x[3:], accelerations(p, x, u, model), c.Zx @ (x - op.state)])
    assert np.abs(f(x0)[1:]).max() < 1e-12  # ubar makes it a steady spin (q1 is cyclic)
    J = np.zeros((x0.size, x0.size))
    for j in range(x0.size):
        h = 1e-6 * max(1.0, abs(x0[j]))
        e = np.zeros_like(x0)
        e[j] = h
        J[:, j] = (f(x0 + e) - f(x0 - e)) / (2 * h)
    return J


LAW_SETS = {
    'velocity': [OFF.with_values(k_v=0.3), OFF.with_values(k_v=0.2), OFF.with_values(k_v=0.05)],
    'scan': [OFF.with_values(law='rate_pi', kp=10.0, ki=10.0, rate_setpoint=6.28),
             OFF.with_values(law='position_pd', kp=20.0, kd=6.0, ki=5.0),
             OFF.with_values(law='position_pd', kp=8.0, kd=1.0)],
}


@pytest.mark.parametrize('model', ['paper', 'exact'])
@pytest.mark.parametrize('laws', list(LAW_SETS))
@pytest.mark.parametrize('op', [OperatingPoint(), OperatingPoint(theta=0.3, omega=2 * np.pi),
                                OperatingPoint(theta=-0.2, phi=0.4, omega=5.0)])
def test_analytic_linearization_equals_central_differences(gimbal, model, laws, op):
    p = gimbal.with_values(I2C=0.22, I3C=0.31)
    cl = closed_loop(p, op, LAW_SETS[laws], model)
    J = _numerical_jacobian(p, op, LAW_SETS[laws], model)
    if cl.states[0] != 'q1':
        J = J[1:, 1:]
    np.testing.assert_allclose(cl.A, J, atol=2e-7)


def test_spinning_adds_gyroscopic_coupling_and_centrifugal_stiffness(gimbal):
    omega = 2 * np.pi
    A, _ = plant_linearization(gimbal, OperatingPoint(omega=omega))
    in2 = gimbal.pitch_inertia
    k_eff = gimbal.k2 + (gimbal.I3B + gimbal.I3C - gimbal.I1B - gimbal.I1C) * omega ** 2
    assert -A[4, 1] * in2 == pytest.approx(k_eff)          # eq 21
    assert -A[4, 5] * in2 == pytest.approx(gimbal.I1C * omega)   # +I1C Omega q3' in pitch
    assert -A[5, 4] * gimbal.I1C == pytest.approx(-gimbal.I1C * omega)  # -I1C Omega q2'
    laws = [OFF.with_values(k_v=gimbal.c1)] + velocity_feedback(gimbal, 0.5)[1:]
    live = analyse(gimbal, OperatingPoint(omega=omega), laws, 1e-3)
    assert live.paper_gap > 0.5   # eq 33 misses these effects


def test_paper_calls_stable_what_diverges_when_spinning(gimbal):
    """Erratum 7: D > 0 makes the spinning pitch stiffness negative; eq 33 cannot see it."""
    p = gimbal.with_values(I1B=0.9)   # D = 0.25 > 0: k2 - D Omega^2 = -4.87 N m/rad
    omega = 2 * np.pi
    laws = [OFF.with_values(k_v=p.c1)] + velocity_feedback(p, 0.5)[1:]   # eq 35: k_a = c1
    paper = np.linalg.eigvals(paper_state_matrix(p, [g.k_v for g in laws]))
    assert paper.real.max() <= 1e-12                      # the paper: no growth
    live = analyse(p, OperatingPoint(omega=omega), laws, 1e-3)
    assert live.verdict == 'unstable' and live.pitch_stiffness < 0
    # The nonlinear simulation diverges at the live linearization's rate.
    fast = FastPlant(p)
    x = np.array([0.0, 1e-4, 0.0, omega, 0.0, 0.0])
    ts, q2 = [], []
    for k in range(2000):
        u = [g.k_v * x[3 + i] for i, g in enumerate(laws)]
        x = fast.integrate_period(x, u, 1e-3, 4)
        ts.append((k + 1) * 1e-3)
        q2.append(x[1])
    ts, q2 = np.array(ts), np.array(q2)
    rate = np.polyfit(ts[ts > 0.5], np.log(np.abs(q2[ts > 0.5])), 1)[0]
    assert rate == pytest.approx(live.max_real, rel=0.05)


def test_lyapunov_by_residual_and_case_i_has_no_unique_solution(gimbal):
    stable = closed_loop(gimbal, OperatingPoint(), velocity_feedback(gimbal, 0.5)).A
    r = lyapunov_test(stable)
    assert r.unique and r.positive_definite and r.residual < 1e-10
    np.testing.assert_allclose(stable.T @ r.P + r.P @ stable, -np.eye(5), atol=1e-10)
    marginal = closed_loop(gimbal, OperatingPoint(), velocity_feedback(gimbal, 1.0)).A
    r = lyapunov_test(marginal)
    assert not r.unique and r.P is None and 'no unique solution' in r.message
    unstable = closed_loop(gimbal, OperatingPoint(), velocity_feedback(gimbal, 1.5)).A
    assert lyapunov_test(unstable).positive_definite is False


def test_sampled_eigenvalues_approach_continuous_and_catch_a_too_slow_rate(gimbal):
    laws = velocity_feedback(gimbal, 0.5)
    cont = analyse(gimbal, OperatingPoint(), laws, 1e-3)
    assert cont.sampled_max_rate == pytest.approx(cont.max_real, rel=1e-3)
    # A stiff roll damper: very stable in continuous time, unstable sampled at 1 kHz.
    stiff = laws[:2] + [OFF.with_values(law='position_pd', kp=1.0, kd=300.0)]
    report = analyse(gimbal, OperatingPoint(), stiff, 1e-3)
    assert report.stable and report.sampled_max_modulus > 1.0
    assert 'unstable when sampled every 0.001 s' in gate(gimbal, OperatingPoint(), stiff, 1e-3)
    assert gate(gimbal, OperatingPoint(), stiff, 1e-4) is None


def test_gate_refuses_case_iii_with_the_predicted_eigenvalue(gimbal):
    reason = gate(gimbal, OperatingPoint(), velocity_feedback(gimbal, 1.5), 1e-3)
    assert 'unstable' in reason and 'max real part 0.25' in reason
    assert gate(gimbal, OperatingPoint(), velocity_feedback(gimbal, 1.0), 1e-3) is None


def test_equilibrium_torques_are_eq_20_to_22_for_small_angles(gimbal):
    omega, theta, phi = 2 * np.pi, 1e-4, 2e-4
    torques = equilibrium_torques(gimbal, OperatingPoint(theta=theta, phi=phi, omega=omega))
    assert torques[0] == pytest.approx(gimbal.c1 * omega)                         # eq 20
    k_eff = (gimbal.I3B + gimbal.I3C - gimbal.I1B - gimbal.I1C) * omega ** 2 + gimbal.k2
    assert torques[1] == pytest.approx(k_eff * theta, rel=1e-6)                  # eq 21
    assert torques[2] == pytest.approx(gimbal.k3 * phi - gimbal.I1C * 0.0, rel=1e-6)  # eq 22


def test_decoupled_inertias_remove_the_scan_rate_from_pitch(gimbal):
    p = gimbal.with_values(I1B=0.65)   # eq 23: I3B + I3C = I1B + I1C
    for omega in (0.0, 2 * np.pi, 20.0):
        A, _ = plant_linearization(p, OperatingPoint(omega=omega))
        assert -A[4, 1] * p.pitch_inertia == pytest.approx(p.k2)


def test_case_tolerance(gimbal):
    # MARGINAL_TOLERANCE (1e-9), the verdict's too: test_core_api holds them together.
    laws = [OFF.with_values(k_v=c * (1 + 1e-10)) for c in gimbal.damping]
    assert axis_cases(gimbal, laws) == ('I', 'I', 'I')
    laws = [OFF.with_values(k_v=c * (1 + 1e-8)) for c in gimbal.damping]
    assert axis_cases(gimbal, laws) == ('III', 'III', 'III')


def test_the_operating_point_filter_is_a_first_order_lag_seeded_by_its_first_sample():
    from irst_ros.core.linearize import OperatingPointFilter
    folded, updated = OperatingPointFilter(0.5), OperatingPointFilter(0.5)
    assert folded.point == OperatingPoint()
    samples = [(0.2, -0.1, 6.0)] + [(0.0, 0.0, 0.0)] * 200
    for k, m in enumerate(samples):
        folded.fold(*m, dt=0.01)
        got = updated.update(*m, dt=0.01)
        assert got == folded.point
        if k == 0:
            assert got == OperatingPoint(theta=0.2, phi=-0.1, omega=6.0)
    # After 200 samples of 0 at dt/tau = 0.02, what is left of the first is 0.98^200.
    assert folded.point.omega == pytest.approx(6.0 * 0.98 ** 200, rel=1e-12)
    jump = OperatingPointFilter(0.001)      # dt beyond tau: the lag is capped at one step
    jump.fold(1.0, 1.0, 1.0, dt=0.0)
    jump.fold(2.0, 3.0, 4.0, dt=0.01)
    assert jump.point == OperatingPoint(theta=2.0, phi=3.0, omega=4.0)
