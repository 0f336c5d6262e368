"""Stability of the closed loop: eigenvalues, the Lyapunov test, cases I/II/III.

The sound statement of the paper's section 3.2 (DESIGN erratum 6): the linear
system x' = A x is asymptotically stable iff every eigenvalue of A has a negative
real part, iff for Q = I the Lyapunov equation A^T P + P A = -Q has a unique
symmetric solution P that is positive definite. When an eigenvalue lies on the
imaginary axis (case I) the equation has no unique solution; we say so rather than
return a meaningless matrix.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import solve_continuous_lyapunov

from irst_ros.core.control import Gains
from irst_ros.core.linearize import (
    ClosedLoop, OperatingPoint, closed_loop, decoupling_residual, paper_state_matrix,
    plant_linearization, sampled_closed_loop)
from irst_ros.core.loops import LoopHardware
from irst_ros.core.params import GimbalParams
from irst_ros.errors import ParameterError
from irst_ros.core.state import AXES

VERDICTS: tuple[str, ...] = ('asymptotically stable', 'marginally stable', 'unstable')
"""What :func:`analyse` can say of a loop."""

MARGINAL_TOLERANCE = 1e-9
"""The one relative tolerance of marginality: an axis whose net damping is within it
of zero is case I (c = k), and a loop whose largest real part is within it of zero
is marginally stable (see :func:`verdict_scale`), so a case I loop is never called
unstable for a rounding error, nor a gain 1e-7 above c case I."""


@dataclass(frozen=True)
class LyapunovResult:
    """Outcome of solving A^T P + P A = -I.

    ``P`` is None when no unique solution exists (an eigenvalue pair sums to ~0,
    e.g. a pair on the imaginary axis); ``positive_definite`` is then None too.
    """

    unique: bool
    P: NDArray[np.float64] | None
    positive_definite: bool | None
    min_eigenvalue_P: float
    residual: float
    message: str


def lyapunov_test(A: NDArray[np.float64], tol: float = 1e-9,
                  eigenvalues: NDArray[np.complex128] | None = None) -> LyapunovResult:
    """Solve A^T P + P A = -I and tell whether P is symmetric positive definite.

    Parameters
    ----------
    A : ndarray, shape (n, n)
    tol : float
        Relative tolerance on lambda_i + lambda_j = 0 (the equation's singularity).
    eigenvalues : ndarray, optional
        A's eigenvalues, when the caller has them already.
    """
    A = np.asarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f'A must be a square matrix, got shape {A.shape}')
    lam = np.linalg.eigvals(A) if eigenvalues is None else np.asarray(eigenvalues)
    scale = max(1.0, float(np.abs(lam).max()) if lam.size else 1.0)
    sums = np.abs(lam[:, None] + lam[None, :])
    if sums.min() <= tol * scale:
        i, j = np.unravel_index(np.argmin(sums), sums.shape)
        return LyapunovResult(False, None, None, float('nan'), float('nan'),
                              f'no unique solution: eigenvalues {lam[i]:.6g} and {lam[j]:.6g} '
                              f'sum to ~0 (an eigenvalue on the imaginary axis: case I)')
    n = A.shape[0]
    P = solve_continuous_lyapunov(A.T, -np.eye(n))
    P = 0.5 * (P + P.T)
    residual = float(np.abs(A.T @ P + P @ A + np.eye(n)).max())
    min_eig = float(np.linalg.eigvalsh(P).min())
    pd = min_eig > 0.0
    message = ('P is positive definite: asymptotically stable' if pd else
               f'P is not positive definite (min eigenvalue {min_eig:.3g}): unstable')
    return LyapunovResult(True, P, pd, min_eig, residual, message)


def net_damping(p: GimbalParams, laws: Sequence[Gains]) -> tuple[float, float, float]:
    """Return each axis' net damping (N m s/rad): c - k_v, c + kp (rate_pi), c + kd (PD)."""
    out = []
    for c, g in zip(p.damping, laws):
        if g.law == 'velocity_feedback':
            out.append(c - g.k_v)
        elif g.law == 'rate_pi':
            out.append(c + g.kp)
        else:
            out.append(c + g.kd)
    return tuple(out)  # type: ignore[return-value]


def axis_cases(p: GimbalParams, laws: Sequence[Gains],
               tolerance: float = MARGINAL_TOLERANCE) -> tuple[str, str, str]:
    """Classify each axis as the paper's case I (c = k), II (c > k) or III (c < k).

    From the axis' net damping d: |d| <= tolerance * max(c, k, 1e-12) is I, d > 0 II,
    d < 0 III.
    """
    cases = []
    for c, d, g in zip(p.damping, net_damping(p, laws), laws):
        ref = max(abs(c), abs(g.k_v), 1e-12)
        cases.append('I' if abs(d) <= tolerance * ref else ('II' if d > 0 else 'III'))
    return tuple(cases)  # type: ignore[return-value]


@dataclass(frozen=True)
class StabilityReport:
    """Everything the monitor publishes for one operating point and set of gains.

    Eigenvalues are in 1/s; ``max_real`` is the largest real part (continuous);
    ``sampled_max_rate`` the largest equivalent continuous rate ln|mu|/T of the
    sampled-data loop; ``paper_gap`` the largest distance from an eq 33 eigenvalue
    to the nearest live one.
    """

    op: OperatingPoint
    states: tuple[str, ...]
    eigenvalues: NDArray[np.complex128]
    max_real: float
    stable: bool
    verdict: str
    lyapunov: LyapunovResult
    cases: tuple[str, str, str]
    sampled_max_modulus: float
    sampled_max_rate: float
    paper_eigenvalues: NDArray[np.complex128] | None
    paper_gap: float
    decoupling_residual: float
    pitch_stiffness: float
    mode_rates: dict[str, float]
    """Real part (1/s) of the pitch and of the roll mode: the eigenvalue whose
    eigenvector has the largest share in q2, resp. q3."""

    def summary(self) -> str:
        """One line for logs and refusals."""
        worst = self.eigenvalues[np.argmax(self.eigenvalues.real)]
        return (f'{self.verdict}: max real part {self.max_real:.4g} 1/s (eigenvalue '
                f'{worst.real:.4g}{worst.imag:+.4g}j) at pitch {self.op.theta:.3g} rad, '
                f'azimuth rate {self.op.omega:.4g} rad/s')


def verdict_scale(p: GimbalParams, laws: Sequence[Gains], eigenvalues: NDArray[np.complex128]
                  ) -> float:
    """The rate (1/s) the largest real part is compared with, times
    :data:`MARGINAL_TOLERANCE`: at least 1, the largest eigenvalue modulus, and each
    axis' damping or gain over its inertia. With the last, an axis that is case I within
    the tolerance (|c - k| <= tol * max(c, k)), whose mode then grows or decays at
    |c - k| / (2 I), is marginally stable within it too."""
    inertias = (p.azimuth_inertia, p.pitch_inertia, p.I1C)
    damping = max(max(abs(c), abs(g.k_v)) / i for c, g, i in zip(p.damping, laws, inertias))
    return max(1.0, float(np.abs(eigenvalues).max()), damping)


def eigen_modes(cl: ClosedLoop) -> tuple[NDArray[np.complex128], dict[str, float]]:
    """Eigenvalues (1/s) of a closed loop, sorted by decreasing real part, and the real
    part of the mode in which pitch (q2) and roll (q3) each take the largest share."""
    lam, vectors = np.linalg.eig(cl.A)
    order = np.lexsort((lam.imag, -lam.real))
    lam, vectors = lam[order], vectors[:, order]
    share = np.abs(vectors) / np.linalg.norm(vectors, axis=0)
    modes = {axis: float(lam[int(np.argmax(share[cl.states.index(name)]))].real)
             for axis, name in (('pitch', 'q2'), ('roll', 'q3'))}
    return lam, modes


def analyse(p: GimbalParams, op: OperatingPoint, laws: Sequence[Gains],
            period: float | None = None, model: str = 'paper',
            hardware: LoopHardware = LoopHardware()) -> StabilityReport:
    """Return the stability report of the closed loop at ``op`` with ``laws``.

    Parameters
    ----------
    p : GimbalParams
    op : OperatingPoint
    laws : sequence of Gains, one per axis (azimuth, pitch, roll)
    period : float or None
        Controller period (s) for the sampled-data eigenvalues; None for the continuous
        analysis alone (the sampled-data figures are then NaN).
    model : {'paper', 'exact'}
    hardware : LoopHardware
        The motors' and gyros' lags and the gyros' delay. With any, the eigenvalues,
        ``max_real``, the verdict, the Lyapunov test and the sampled-data figures are
        those of the loop with them (more states: the lags'); the cases, the mode
        rates and the paper's comparisons stay those of the ideal loop.
    """
    linearization = plant_linearization(p, op, model)  # shared by both loops
    cl = closed_loop(p, op, laws, model, linearization)
    lam, modes = eigen_modes(cl)
    states, A_cl = cl.states, cl.A
    if hardware.enabled:
        from irst_ros.core.loops import _open_at, linear_plant
        plant = linear_plant(p, op, model=model, hardware=hardware)
        rr = _open_at(p, op, laws, range(3), model, None, 0, True, plant)
        A_cl = rr.A - rr.B @ rr.C
        lam, states = np.linalg.eigvals(A_cl), rr.states
    max_real = float(lam.real.max())
    scale = verdict_scale(p, laws, lam)
    if max_real > MARGINAL_TOLERANCE * scale:
        stable, verdict = False, 'unstable'
    elif max_real >= -MARGINAL_TOLERANCE * scale:
        stable, verdict = False, 'marginally stable'
    else:
        stable, verdict = True, 'asymptotically stable'
    if period is None:
        max_mod = sampled_rate = float('nan')
    else:
        if not period > 0.0:
            raise ParameterError(f'the controller period must be > 0 s, got {period}')
        if hardware.enabled:
            rr = _open_at(p, op, laws, range(3), model, period, 0, True, plant)
            mu = np.linalg.eigvals(rr.A - rr.B @ rr.C)
        else:
            mu = np.linalg.eigvals(sampled_closed_loop(p, op, laws, period, model,
                                                       linearization).A)
        max_mod = float(np.abs(mu).max())
        sampled_rate = float(np.log(max_mod) / period)
    paper_lam, gap = None, float('nan')
    if all(g.law == 'velocity_feedback' for g in laws):
        paper_lam = np.linalg.eigvals(paper_state_matrix(p, [g.k_v for g in laws]))
        gap = float(max(np.abs(lam - pl).min() for pl in paper_lam))
    return StabilityReport(
        op=op, states=states, eigenvalues=lam, max_real=max_real, stable=stable,
        verdict=verdict, lyapunov=lyapunov_test(A_cl, eigenvalues=lam),
        cases=axis_cases(p, laws),
        sampled_max_modulus=max_mod, sampled_max_rate=sampled_rate,
        paper_eigenvalues=paper_lam, paper_gap=gap,
        decoupling_residual=decoupling_residual(p),
        pitch_stiffness=p.k2 - p.inertia_difference * op.omega ** 2, mode_rates=modes)


def gate(p: GimbalParams, op: OperatingPoint, laws: Sequence[Gains], period: float,
         model: str = 'paper', *, min_phase_margin_deg: float = 0.0,
         min_gain_margin_db: float = 0.0,
         hardware: LoopHardware = LoopHardware()) -> str | None:
    """Return why these gains are refused (predicted unstable, or too fragile), or None
    to accept them.

    Marginal (case I) loops are accepted: they neither grow nor decay. Both the
    continuous and the sampled-data loop must not grow. With a robustness floor
    (``min_phase_margin_deg`` in deg, ``min_gain_margin_db`` in dB; 0 is off), every
    closed axis' sampled-data loop must also keep a phase margin and a gain margin
    (in magnitude: a loop whose gain may only shrink has a negative one) of at least
    that much; the reason then names the axis and its margins. ``hardware``: the
    plant's lags and gyro delay, in both tests.
    """
    report = analyse(p, op, laws, period, model, hardware)
    if report.verdict == 'unstable':
        return f'predicted closed loop is unstable: {report.summary()}; ' \
               f'set allow_unstable to true to accept it'
    if report.sampled_max_modulus > 1.0 + 1e-9:
        return (f'stable in continuous time but unstable when sampled every {period:g} s '
                f'(|mu| = {report.sampled_max_modulus:.6g}, rate '
                f'{report.sampled_max_rate:.4g} 1/s); set allow_unstable to true to accept it')
    if min_phase_margin_deg > 0.0 or min_gain_margin_db > 0.0:
        from irst_ros.core.margins import axis_margins
        margins = axis_margins(p, op, laws, period=period, model=model,
                               hardware=hardware).sampled
        for axis, m in margins.items():
            if (abs(m.phase_margin_deg) < min_phase_margin_deg
                    or abs(m.gain_margin_db) < min_gain_margin_db):
                return (f'stable but fragile: the {axis} loop has {m.summary()}, below the '
                        f'floors min_phase_margin_deg = {min_phase_margin_deg:g}, '
                        f'min_gain_margin_db = {min_gain_margin_db:g}; lower them (0 is off) '
                        f'or set allow_unstable to true to accept it')
    return None


__all__ = ['AXES', 'LyapunovResult', 'StabilityReport', 'analyse', 'axis_cases', 'gate',
           'lyapunov_test', 'net_damping']
