"""Linearization of the gimbal and of its closed loop at a live operating point.

The operating point is a steady spin: pitch angle ``theta`` (q2), roll angle ``phi``
(q3), azimuth rate ``omega`` (q1'), pitch and roll at rest. With q' = omega e1 the
Christoffel form of N gives, for both models (M does not depend on q1):

- dN_i/dq'_j = omega (G_ij - G_ji) + c_i delta_ij, with G_ij = dM_i1/dq_j
  (gyroscopic coupling: +I1C omega cos(theta) between pitch and roll rates);
- dN_i/dq_l  = -1/2 omega^2 d^2 M11/dq_i dq_l (the centrifugal stiffness of eq 21:
  pitch stiffness k2 - D omega^2 cos(2 theta), D = I1B + I1C - I3B - I3C).

These are exactly the terms the paper's eq 33 drops (DESIGN erratum 7). State order
of the plant matrices: x = [q1, q2, q3, q1', q2', q3'] (:mod:`irst_ros.core.state`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm

from irst_ros.core.control import Gains
from irst_ros.core.dynamics import _inertial, mass_matrix
from irst_ros.core.params import GimbalParams, check_model
from irst_ros.core.state import AXES

Array = NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class OperatingPoint:
    """A steady spin: q2 = theta (rad), q3 = phi (rad), q1' = omega (rad/s).

    Keyword-only: ``OperatingPoint(omega=6.283)`` is a 1 Hz scan, where a positional
    6.283 would have been a pitch angle.
    """

    theta: float = 0.0
    phi: float = 0.0
    omega: float = 0.0

    @property
    def state(self) -> Array:
        """x = [0, theta, phi, omega, 0, 0] (rad, rad/s), shape (6,)."""
        return np.array([0.0, self.theta, self.phi, self.omega, 0.0, 0.0])


def _m11_hessian(p: GimbalParams, model: str, theta: float, phi: float) -> Array:
    """d^2 M11 / dq dq, shape (3, 3); M11 depends on q2 and (exact model) on q3."""
    s2, c2 = np.sin(2 * theta), np.cos(2 * theta)
    if model == 'exact':
        e = p.I2C - p.I3C
        a = p.I3C + e * np.sin(phi) ** 2  # C's moment about b3
        d22 = 2.0 * (p.I1B + p.I1C - p.I3B - a) * c2
        d23 = -e * np.sin(2 * phi) * s2
        d33 = 2.0 * np.cos(theta) ** 2 * e * np.cos(2 * phi)
    else:
        d22 = 2.0 * (p.I1B + p.I1C - p.I3B - p.I3C) * c2
        d23 = d33 = 0.0
    return np.array([[0.0, 0.0, 0.0], [0.0, d22, d23], [0.0, d23, d33]])


def plant_linearization(p: GimbalParams, op: OperatingPoint,
                        model: str = 'paper') -> tuple[Array, Array]:
    """Return (A, B) of ``x' = A x + B u`` about the steady spin ``op``.

    Parameters
    ----------
    p : GimbalParams
    op : OperatingPoint
    model : {'paper', 'exact'}

    Returns
    -------
    A : ndarray, shape (6, 6)
        Plant state matrix, state order [q, q'].
    B : ndarray, shape (6, 3)
        Torque input matrix (rad/s^2 per N m).
    """
    check_model(model)
    k = _inertial(p, op.theta, op.phi, model)
    G = np.array([[0.0, k.m11_2, k.m11_3], [0.0, k.m12_2, k.m12_3], [0.0, k.m13_2, 0.0]])
    dn_dqd = op.omega * (G - G.T) + np.diag(p.damping)
    dn_dq = -0.5 * op.omega ** 2 * _m11_hessian(p, model, op.theta, op.phi)
    dn_dq += np.diag([0.0, p.k2, p.k3])
    m_inv = np.linalg.inv(mass_matrix(p, [0.0, op.theta, op.phi], model))
    A = np.zeros((6, 6))
    A[0:3, 3:6] = np.eye(3)
    A[3:6, 0:3] = -m_inv @ dn_dq
    A[3:6, 3:6] = -m_inv @ dn_dqd
    B = np.vstack([np.zeros((3, 3)), m_inv])
    return A, B


@dataclass(frozen=True)
class ControllerMatrices:
    """Linear form of the three axis laws: u = Kx x + Kz z, z' = Zx x (+ constants).

    ``z`` holds one integrator per axis whose law integrates (ki > 0), in axis order;
    ``integrating`` names those axes. Saturation is ignored (small signals).
    """

    Kx: Array  # (3, 6)
    Kz: Array  # (3, nz)
    Zx: Array  # (nz, 6)
    integrating: tuple[str, ...]


def controller_matrices(laws: Sequence[Gains]) -> ControllerMatrices:
    """Return the linear form of the laws of azimuth, pitch and roll (in that order)."""
    if len(laws) != 3:
        raise ValueError(f'need one law per axis ({", ".join(AXES)}), got {len(laws)}')
    Kx = np.zeros((3, 6))
    integrators: list[tuple[int, float, int]] = []  # (axis, ki, state index integrated)
    for i, g in enumerate(laws):
        if g.law == 'velocity_feedback':
            Kx[i, 3 + i] = g.k_v
        elif g.law == 'rate_pi':
            Kx[i, 3 + i] = -g.kp
            if g.ki > 0.0:
                integrators.append((i, g.ki, 3 + i))
        else:
            Kx[i, i] = -g.kp
            Kx[i, 3 + i] = -g.kd
            if g.ki > 0.0:
                integrators.append((i, g.ki, i))
    nz = len(integrators)
    Kz = np.zeros((3, nz))
    Zx = np.zeros((nz, 6))
    for j, (i, ki, measured) in enumerate(integrators):
        Kz[i, j] = ki
        Zx[j, measured] = -1.0  # z' = setpoint - measured
    return ControllerMatrices(Kx, Kz, Zx, tuple(AXES[i] for i, _, _ in integrators))


@dataclass(frozen=True)
class ClosedLoop:
    """A closed-loop state matrix and the names of its states."""

    A: Array
    states: tuple[str, ...]


def _reduce(A: Array, names: list[str]) -> ClosedLoop:
    # q1 is cyclic: with no law reading it, it only adds an eigenvalue 0 that says
    # nothing about stability (the paper drops it too, eq 28).
    if not np.any(A[:, 0]):
        A = A[1:, 1:]
        names = names[1:]
    return ClosedLoop(A, tuple(names))


STATE_NAMES = ['q1', 'q2', 'q3', 'q1_dot', 'q2_dot', 'q3_dot']


def closed_loop(p: GimbalParams, op: OperatingPoint, laws: Sequence[Gains],
                model: str = 'paper', linearization: tuple[Array, Array] | None = None
                ) -> ClosedLoop:
    """Return the continuous closed-loop matrix of plant and laws about ``op``.

    States: [q2, q3, q1', q2', q3'] (q1 kept only if a law reads it), then one
    integrator per integrating axis (``z_<axis>``). ``linearization`` is
    :func:`plant_linearization`'s (A, B) at ``op`` when the caller already has it.
    """
    A, B = linearization or plant_linearization(p, op, model)
    c = controller_matrices(laws)
    nz = len(c.integrating)
    top = np.hstack([A + B @ c.Kx, B @ c.Kz])
    bottom = np.hstack([c.Zx, np.zeros((nz, nz))])
    names = STATE_NAMES + [f'z_{a}' for a in c.integrating]
    return _reduce(np.vstack([top, bottom]), names)


def sampled_closed_loop(p: GimbalParams, op: OperatingPoint, laws: Sequence[Gains],
                        period: float, model: str = 'paper',
                        linearization: tuple[Array, Array] | None = None) -> ClosedLoop:
    """Return the discrete closed-loop matrix for a controller sampled every ``period`` s.

    Zero-order hold on the torque, and the laws as :func:`control_step` computes them:
    ``u_k = Kx x_k + Kz z_k``, ``z_{k+1} = z_k + period * Zx x_k``.
    """
    A, B = linearization or plant_linearization(p, op, model)
    c = controller_matrices(laws)
    n, m, nz = 6, 3, len(c.integrating)
    # Van Loan: expm of [[A, B], [0, 0]] T gives Phi and Gamma of the ZOH plant.
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = A, B
    e = expm(block * period)
    phi, gamma = e[:n, :n], e[:n, n:]
    top = np.hstack([phi + gamma @ c.Kx, gamma @ c.Kz])
    bottom = np.hstack([period * c.Zx, np.eye(nz)])
    F = np.vstack([top, bottom])
    names = STATE_NAMES + [f'z_{a}' for a in c.integrating]
    if not np.any(F[1:, 0]):  # q1 cyclic: its eigenvalue is exactly 1
        return ClosedLoop(F[1:, 1:], tuple(names[1:]))
    return ClosedLoop(F, tuple(names))


def paper_state_matrix(p: GimbalParams, k: Sequence[float]) -> Array:
    """Return the paper's eq 33 (5 x 5) for velocity feedback gains k = (k_a, k_b, k_c).

    State x_l = [q2, q3, q1', q2', q3']. The resting linearization: no gyroscopic or
    centrifugal terms, whatever the azimuth rate (the paper's claim, erratum 7).
    """
    ka, kb, kc = k
    in2, in3 = p.pitch_inertia, p.azimuth_inertia
    A = np.zeros((5, 5))
    A[0, 3] = A[1, 4] = 1.0
    A[2, 2] = (-p.c1 + ka) / in3
    A[3, 0], A[3, 3] = -p.k2 / in2, (-p.c2 + kb) / in2
    A[4, 1], A[4, 4] = -p.k3 / p.I1C, (-p.c3 + kc) / p.I1C
    return A


def paper_eigenvalues(p: GimbalParams, k: Sequence[float]) -> NDArray[np.complex128]:
    """Return eq 34's closed-form eigenvalues [l1, l2, l3, l4, l5] (1/s).

    l1 uses In3 = I3A + I3B + I3C, as eq 33 implies (erratum 5: the paper prints
    I3B + I3C).
    """
    ka, kb, kc = k
    in2 = p.pitch_inertia
    l1 = -(p.c1 - ka) / p.azimuth_inertia
    def pair(c: float, kk: float, stiff: float, inertia: float) -> list[complex]:
        root = np.sqrt(complex((c - kk) ** 2 - 4 * stiff * inertia))
        return [-((c - kk) - root) / (2 * inertia), -((c - kk) + root) / (2 * inertia)]
    return np.array([l1, *pair(p.c3, kc, p.k3, p.I1C), *pair(p.c2, kb, p.k2, in2)])


def equilibrium_torques(p: GimbalParams, op: OperatingPoint,
                        model: str = 'paper') -> Array:
    """Return the torques [M_A, M_B, M_C] (N m) that hold the steady spin ``op`` (eq 19-22).

    Exactly N(q, q') + P(q) at the operating point; for small theta this is eq 20-22:
    M_A = c1 omega, M_B ~ (k2 + (I3B + I3C - I1B - I1C) omega^2) theta, M_C = k3 phi.
    """
    from irst_ros.core.dynamics import stiffness_terms, velocity_terms
    x = op.state
    return velocity_terms(p, x, model) + stiffness_terms(p, x[:3])


def pitch_stiffness(p: GimbalParams, omega: float) -> float:
    """Return eq 21's effective pitch stiffness k2 + (I3B + I3C - I1B - I1C) omega^2 (N m/rad)."""
    return p.k2 - p.inertia_difference * omega ** 2


def decoupling_residual(p: GimbalParams) -> float:
    """Return eq 23's residual I3B + I3C - I1B - I1C (kg m^2); 0 decouples pitch from the scan."""
    return -p.inertia_difference


def laws_from(values: Any) -> list[Gains]:
    """Return the three axis laws from ``{axis: {param: value}}`` mappings."""
    return [Gains.from_mapping(values[a]) for a in AXES]


class OperatingPointFilter:
    """Follows the operating point (pitch, roll, azimuth rate) through a first-order lag.

    The oscillation about the operating point is what stability is about; the lag
    (time constant ``tau`` s) keeps it out of the estimate. The first sample seeds it.
    """

    def __init__(self, tau: float) -> None:
        if not tau > 0.0:
            raise ValueError(f'time constant must be positive, got {tau}')
        self.tau = tau
        self._v: list[float] | None = None

    def update(self, theta: float, phi: float, omega: float, dt: float) -> OperatingPoint:
        """Fold in one measurement taken ``dt`` s after the previous; return the estimate."""
        self.fold(theta, phi, omega, dt)
        return self.point

    def fold(self, theta: float, phi: float, omega: float, dt: float) -> None:
        """:meth:`update` without building the estimate (every state of a controller,
        which reads :attr:`point` only when its gate runs): pitch, roll (rad), azimuth
        rate (rad/s), ``dt`` (s)."""
        v = self._v
        if v is None:
            self._v = [theta, phi, omega]
            return
        a = min(1.0, dt / self.tau)
        self._v = [v[0] + a * (theta - v[0]), v[1] + a * (phi - v[1]), v[2] + a * (omega - v[2])]

    @property
    def point(self) -> OperatingPoint:
        """The current estimate (at rest before any measurement)."""
        if self._v is None:
            return OperatingPoint()
        theta, phi, omega = self._v
        return OperatingPoint(theta=theta, phi=phi, omega=omega)
