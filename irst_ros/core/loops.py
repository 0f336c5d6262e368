"""Loop transfer functions of the linearized closed loop, broken at a torque input.

A servo engineer judges a loop by its return ratio ``L``: the loop opened at one
axis' torque input with every other axis closed, at the live operating point. This
module builds ``L`` in state-space form from the linearization of
:mod:`irst_ros.core.linearize` (so the gyroscopic and centrifugal terms of a spinning
gimbal are in it), continuous or sampled-data, and evaluates frequency responses
directly from the matrices. :mod:`irst_ros.core.margins` reads the margins off
them; this module stays numpy/scipy.

Sign convention: negative feedback. Opening axis ``i`` gives an injected torque
``w`` (N m) and the torque ``y`` the law computes (N m); the loop closes with
``w = y``, so ``L = -G_wy`` and the closed loop is stable when ``1 + L`` has no
zeros in the right half plane (the Nyquist criterion in its usual form). A
velocity-feedback law ``torque = k_v q'`` is then ``L = -k_v s / (I s^2 + c s + k)``:
its gain margin is ``c / k_v``, the factor that takes it to the paper's case I.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import expm

from irst_ros.core.control import Gains
from irst_ros.core.linearize import (
    STATE_NAMES, OperatingPoint, controller_matrices, plant_linearization)
from irst_ros.core.params import GimbalParams
from irst_ros.core.state import AXES, N_AXES, N_STATE, axis_index

Array = NDArray[np.float64]


@dataclass(frozen=True)
class StateSpace:
    """``x' = A x + B u, y = C x + D u`` (continuous, ``dt`` None) or its sampled form
    ``x[k+1] = A x[k] + B u[k]`` with sample period ``dt`` (s).

    Shapes: A (n, n), B (n, m), C (p, n), D (p, m); inputs and outputs in N m.
    """

    A: Array
    B: Array
    C: Array
    D: Array
    dt: float | None
    states: tuple[str, ...]

    def frequency_response(self, omega: ArrayLike) -> NDArray[np.complex128]:
        """Return ``G(j omega)`` (or ``G(exp(j omega dt))``), shape (len(omega), p, m).

        ``omega`` in rad/s, shape (k,). Through the modal form of :func:`modal_residues`
        (one division per mode and frequency), or a linear solve per frequency where
        A's eigenvectors are too close to dependent for that to be accurate.
        """
        omega = np.asarray(omega, dtype=float).reshape(-1)
        if not omega.size:
            return np.zeros((0, self.C.shape[0], self.B.shape[1]), dtype=complex)
        s = 1j * omega if self.dt is None else np.exp(1j * omega * self.dt)
        modal = modal_residues(self.A, self.B, self.C)
        if modal is not None:
            lam, residue = modal
            resolvent = 1.0 / (s[:, None] - lam[None, :])          # (k, n)
            return np.einsum('pmn,kn->kpm', residue, resolvent) + self.D
        eye = np.eye(self.A.shape[0])
        return np.stack([self.C @ np.linalg.solve(sk * eye - self.A, self.B) + self.D
                         for sk in s])

    def siso_response(self, omega: ArrayLike) -> NDArray[np.complex128]:
        """Return a one-input, one-output system's response, shape (len(omega),)."""
        if self.B.shape[1] != 1 or self.C.shape[0] != 1:
            raise ValueError(f'not a SISO system: {self.C.shape[0]} outputs x '
                             f'{self.B.shape[1]} inputs')
        return self.frequency_response(omega)[:, 0, 0]


MODAL_CONDITION = 1e8
"""Largest condition number (1-norm) of A's eigenvectors for which the modal form is used."""


def modal_residues(A: Array, B: Array, C: Array) -> tuple[NDArray[np.complex128],
                                                          NDArray[np.complex128]] | None:
    """The modal form of ``C (sI - A)^-1 B = sum_n residue[:, :, n] / (s - lam[n])``.

    Returns ``(lam, residue)``, shapes (n,) and (p, m, n), or None when A's
    eigenvectors are too close to dependent (condition above :data:`MODAL_CONDITION`)
    for the sum to be accurate: then solve per frequency instead. Stacks of systems
    of one size (A (k, n, n), B (k, n, m), C (k, p, n)) go in one call, giving shapes
    (k, n) and (k, p, m, n), or None if any of them is too close to dependent.
    """
    lam, V = np.linalg.eig(A)
    try:
        inverse = np.linalg.inv(V)
    except np.linalg.LinAlgError:   # eigenvectors exactly dependent
        return None
    # The 1-norm condition number, from the inverse the residues need anyway (an SVD for
    # the 2-norm one cost as much again as the decomposition).
    condition = (np.abs(V).sum(axis=-2).max(axis=-1)
                 * np.abs(inverse).sum(axis=-2).max(axis=-1))
    if not np.all(condition < MODAL_CONDITION):
        return None
    cv, vb = C @ V, inverse @ B                              # (p, n), (n, m)
    return lam, cv[..., :, None, :] * np.swapaxes(vb, -1, -2)[..., None, :, :]


def _coupling_removed(A: Array, B: Array) -> tuple[Array, Array]:
    """Each axis alone: drop every term through which one axis drives another."""
    A, B = A.copy(), B.copy()
    for i in range(N_AXES):
        for j in range(N_AXES):
            if i != j:
                A[3 + i, j] = A[3 + i, 3 + j] = 0.0
                B[3 + i, j] = 0.0
    return A, B


def _sampled(A: Array, B: Array, period: float) -> tuple[Array, Array]:
    """Zero-order-hold discretization (Van Loan): Phi = e^{A T}, Gamma = int e^{A s} B ds."""
    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = A, B
    e = expm(block * period)
    return e[:n, :n], e[:n, n:]


@dataclass(frozen=True)
class LoopHardware:
    """The linear parts of the servo hardware, as the loop analysis takes them.

    ``motor_bandwidth_hz`` (3,): each axis' current loop, a first-order lag between the
    law's torque and the motor's (0: none). ``gyro_bandwidth_hz`` (3,): each axis'
    gyro lag (0: none); continuous, 1/(1 + s/(2 pi f)); sampled, the gyro's own discrete
    filter y[k] = a y[k-1] + (1 - a) rate[k], a = exp(-2 pi f T)
    (:mod:`irst_ros.core.sensors`). ``gyro_delay_periods``: whole periods between a rate
    and its reading (sampled loops only). Friction, the current limit, noise and counts
    are not linear, and not here.
    """

    motor_bandwidth_hz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gyro_bandwidth_hz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gyro_delay_periods: int = 0

    @property
    def enabled(self) -> bool:
        return bool(any(self.motor_bandwidth_hz) or any(self.gyro_bandwidth_hz)
                    or self.gyro_delay_periods)

    @classmethod
    def from_values(cls, values: Any) -> LoopHardware:
        """From a node's ``hardware.*`` parameters (the plan sets them from the plant's);
        raise ParameterError."""
        from irst_ros.core.params import ParameterError, axis_vector
        motor = axis_vector('hardware.motor_bandwidth_hz', values['hardware.motor_bandwidth_hz'])
        gyro = axis_vector('hardware.gyro_bandwidth_hz', values['hardware.gyro_bandwidth_hz'])
        delay = values['hardware.gyro_delay_periods']
        if any(v < 0.0 for v in (*motor, *gyro)):
            raise ParameterError(f'hardware bandwidths must be >= 0 Hz, got {motor}, {gyro}')
        if (isinstance(delay, bool) or not isinstance(delay, (int, float))
                or not float(delay).is_integer() or delay < 0):
            raise ParameterError(f'hardware.gyro_delay_periods must be a whole number >= 0, '
                                 f'got {delay!r}')
        return cls(motor_bandwidth_hz=motor, gyro_bandwidth_hz=gyro,
                   gyro_delay_periods=int(delay))


def loop_hardware(motor: Any, sensors: Any) -> LoopHardware:
    """The linear parts of a :class:`irst_ros.core.motor.Motor` and of
    :class:`irst_ros.core.sensors.Sensors` (their gyros only when they are enabled)."""
    on = bool(sensors.enabled)
    return LoopHardware(motor_bandwidth_hz=tuple(motor.bandwidth_hz),
                        gyro_bandwidth_hz=tuple(sensors.bandwidth_hz) if on else (0.0,) * 3,
                        gyro_delay_periods=int(sensors.delay_periods) if on else 0)


class Plant:
    """The plant linearized at one operating point, with the servo hardware's linear
    parts: x' = A x + B u (continuous), what the laws read y = C x, and the sampled
    forms cached per period. Shapes: A (n, n), B (n, 3), C (6, n) with n = 6 for the
    ideal plant (C = I); read-only."""

    def __init__(self, A: Array, B: Array, hardware: LoopHardware = LoopHardware()) -> None:
        self.A, self.B = _frozen(A), _frozen(B)
        self.hardware = hardware
        self._held: dict[float, tuple[Array, Array, Array, tuple[str, ...]]] = {}
        self._delayed: dict[tuple[float, int], tuple[Array, Array, Array, tuple[str, ...]]] = {}
        if not hardware.enabled:
            self.Ac, self.Bc, self.Cc = self.A, self.B, _frozen(np.eye(N_STATE))
            self.names: tuple[str, ...] = tuple(STATE_NAMES)
            return
        # Continuous: motor states tau_i' = w_m (u_i - tau_i); gyro states r_i' = w_g
        # (q_i' - r_i), which the laws read for the rate of a lagged gyro.
        motor = [i for i in range(N_AXES) if hardware.motor_bandwidth_hz[i] > 0.0]
        gyro = [i for i in range(N_AXES) if hardware.gyro_bandwidth_hz[i] > 0.0]
        n = N_STATE + len(motor) + len(gyro)
        Ac, Bc, Cc = np.zeros((n, n)), np.zeros((n, N_AXES)), np.zeros((N_STATE, n))
        Ac[:N_STATE, :N_STATE] = A
        Cc[:, :N_STATE] = np.eye(N_STATE)
        names = list(STATE_NAMES)
        for i in range(N_AXES):
            if i not in motor:
                Bc[:N_STATE, i] = B[:, i]
        for k, i in enumerate(motor):
            row, w = N_STATE + k, 2.0 * np.pi * hardware.motor_bandwidth_hz[i]
            Ac[:N_STATE, row] = B[:, i]
            Ac[row, row], Bc[row, i] = -w, w
            names.append(f'motor_{AXES[i]}')
        for k, i in enumerate(gyro):
            row, w = N_STATE + len(motor) + k, 2.0 * np.pi * hardware.gyro_bandwidth_hz[i]
            Ac[row, 3 + i], Ac[row, row] = w, -w
            Cc[3 + i, 3 + i], Cc[3 + i, row] = 0.0, 1.0
            names.append(f'gyro_{AXES[i]}')
        self.Ac, self.Bc, self.Cc = _frozen(Ac), _frozen(Bc), _frozen(Cc)
        self.names = tuple(names)
        self._motor, self._gyro = motor, gyro

    def sampled(self, period: float) -> tuple[Array, Array]:
        """(Phi, Gamma) of the ideal plant with its torque held for ``period`` s."""
        return self.held(period)[:2]

    def held(self, period: float) -> tuple[Array, Array, Array, tuple[str, ...]]:
        """(Phi, Gamma, C, state names) of the plant and its hardware sampled every
        ``period`` s, torque held: the motors' lags inside the hold, the gyros' discrete
        filters and delays after it; C (6, n) gives what the laws read at a sample."""
        if period in self._held:
            return self._held[period]
        if not self.hardware.enabled:
            phi, gamma = _sampled(self.A, self.B, period)
            out = (_frozen(phi), _frozen(gamma), self.Cc, self.names)
            self._held[period] = out
            return out
        hw = self.hardware
        # The mechanical plant and the motors, continuous, held together.
        n_m = N_STATE + len(self._motor)
        phi_m, gamma_m = _sampled(self.Ac[:n_m, :n_m], self.Bc[:n_m], period)
        # Then per lagged gyro a filter state g (its last output), and per delayed
        # period a register of the three rates read.
        gyro = [i for i in range(N_AXES) if hw.gyro_bandwidth_hz[i] > 0.0]
        d = int(hw.gyro_delay_periods)
        n = n_m + len(gyro) + N_AXES * d
        phi, gamma, C = np.zeros((n, n)), np.zeros((n, N_AXES)), np.zeros((N_STATE, n))
        phi[:n_m, :n_m], gamma[:n_m] = phi_m, gamma_m
        names = list(self.names[:n_m])
        # The rate a gyro reads at sample k, as a row over the states: (1 - a) q_i' + a g.
        reading = np.zeros((N_AXES, n))
        for i in range(N_AXES):
            reading[i, 3 + i] = 1.0
        for k, i in enumerate(gyro):
            row = n_m + k
            a = float(np.exp(-2.0 * np.pi * hw.gyro_bandwidth_hz[i] * period))
            reading[i, 3 + i], reading[i, row] = 1.0 - a, a
            phi[row] = reading[i]          # g[k+1] = y[k]
            names.append(f'gyro_{AXES[i]}')
        C[:N_AXES, :N_AXES] = np.eye(N_AXES)
        if d == 0:
            C[N_AXES:] = reading
        else:
            # r_1[k+1] = reading[k], r_j+1[k+1] = r_j[k]; the laws read r_d.
            base = n_m + len(gyro)
            phi[base:base + N_AXES] = reading
            for j in range(1, d):
                rows = base + N_AXES * j
                phi[rows:rows + N_AXES, rows - N_AXES:rows] = np.eye(N_AXES)
            C[N_AXES:, base + N_AXES * (d - 1):base + N_AXES * d] = np.eye(N_AXES)
            names += [f'gyro_delay{j + 1}_{a}' for j in range(d) for a in AXES]
        out = (_frozen(phi), _frozen(gamma), _frozen(C), tuple(names))
        self._held[period] = out
        return out

    def delayed(self, period: float, delay_periods: int
                ) -> tuple[Array, Array, Array, tuple[str, ...]]:
        """(Phi, Gamma, C, state names) of :meth:`held` with ``delay_periods`` whole
        periods of computation delay after it: every axis' torque takes effect that
        many periods after the state it was computed from. Cached: a gain change needs
        only the laws redone."""
        key = (period, delay_periods)
        if key in self._delayed:
            return self._delayed[key]
        # x[k+1] = Phi x[k] + Gamma r_d[k]; r_1[k+1] = u[k], r_j+1[k+1] = r_j[k].
        phi, gamma, reads, held_names = self.held(period)
        d = int(delay_periods)
        n_p = phi.shape[0]
        n = n_p + N_AXES * d
        PF, PG = np.zeros((n, n)), np.zeros((n, N_AXES))
        PF[:n_p, :n_p] = phi
        if d == 0:
            PG[:n_p] = gamma
        else:
            PF[:n_p, n - N_AXES:] = gamma
            PG[n_p:n_p + N_AXES] = np.eye(N_AXES)
            for j in range(1, d):
                rows = n_p + N_AXES * j
                PF[rows:rows + N_AXES, rows - N_AXES:rows] = np.eye(N_AXES)
        reads = np.hstack([reads, np.zeros((N_STATE, n - n_p))])
        names = tuple(held_names) + tuple(f'delay{j + 1}_{a}' for j in range(d) for a in AXES)
        out = (_frozen(PF), _frozen(PG), _frozen(reads), names)
        self._delayed[key] = out
        return out


def _frozen(a: Array) -> Array:
    a.flags.writeable = False
    return a


def linear_plant(p: GimbalParams, op: OperatingPoint, *, model: str = 'paper',
                 coupled: bool = True, hardware: LoopHardware = LoopHardware()) -> Plant:
    """The plant linearized at ``op`` (``coupled=False``: cross-axis terms dropped), with
    the linear parts of ``hardware``.

    Remembered for the last few (gimbal, operating point, model) asked for: a gain
    change alters the laws, not the plant, so the monitor's margins after one reuse
    the linearization and its zero-order holds.
    """
    return _linear_plant(p, op, model, coupled, hardware)


@functools.lru_cache(maxsize=16)
def _linear_plant(p: GimbalParams, op: OperatingPoint, model: str, coupled: bool,
                  hardware: LoopHardware) -> Plant:
    A, B = plant_linearization(p, op, model)
    return Plant(*((A, B) if coupled else _coupling_removed(A, B)), hardware)


def _open_at(p: GimbalParams, op: OperatingPoint, laws: Sequence[Gains], opened: Sequence[int],
             model: str, period: float | None, delay_periods: int,
             coupled: bool, plant: Plant | None = None, measured: bool = False) -> StateSpace:
    """The plant and laws with the torque inputs ``opened`` (axis indices) cut.

    ``plant``: the linearized plant at ``op`` when the caller has it already."""
    if len(laws) != N_AXES:
        raise ValueError(f'need one law per axis ({", ".join(AXES)}), got {len(laws)}')
    if period is not None and not period > 0.0:
        raise ValueError(f'period must be positive (s), got {period}')
    if delay_periods < 0 or int(delay_periods) != delay_periods:
        raise ValueError(f'delay_periods must be a whole number >= 0, got {delay_periods}')
    if delay_periods and period is None:
        raise ValueError('a computation delay (delay_periods) needs a sample period')
    plant = plant or linear_plant(p, op, model=model, coupled=coupled)
    c = controller_matrices(laws)
    nz = len(c.integrating)
    d = int(delay_periods)
    if period is None:
        PF, PG, reads, held = plant.Ac, plant.Bc, plant.Cc, plant.names
    else:
        PF, PG, reads, held = plant.delayed(period, d)
    names = list(held)
    n = PF.shape[0]
    # The laws read y = C x: the state itself, or what lagged or delayed gyros give.
    Kx = c.Kx @ reads
    Zx = c.Zx @ reads
    cut = list(opened)
    closed_in = PG.copy()
    closed_in[:, cut] = 0.0                            # the torque inputs still closed
    # x' (or x[k+1]) = (PF + PG_closed Kx) x + PG_closed Kz z + PG_cut w; the integrators
    # z' = Zx x, or z[k+1] = z[k] + period Zx x[k].
    F = np.zeros((n + nz, n + nz))
    F[:n, :n] = PF + closed_in @ Kx
    F[:n, n:] = closed_in @ c.Kz
    F[n:, :n] = Zx if period is None else period * Zx
    if period is not None:
        F[n:, n:] = np.eye(nz)
    G = np.zeros((n + nz, len(cut)))
    G[:n] = PG[:, cut]
    names += [f'z_{a}' for a in c.integrating]
    H = np.empty((len(cut), n + nz))                    # L = -G_wy
    H[:, :n], H[:, n:] = -Kx[cut], -c.Kz[cut]
    if measured:  # the quantity each opened axis' law regulates, instead of its torque
        H = np.zeros((len(opened), F.shape[0]))
        for row, i in enumerate(opened):
            H[row, :n] = reads[i if laws[i].law == 'position_pd' else 3 + i]
    D = np.zeros((len(opened), len(opened)))
    # q1 is cyclic: unless a law reads it, it is a pole at 0 (or 1) that no input
    # reaches the output through; drop it, as the closed-loop analysis does.
    if not H[:, 0].any() and not F[1:, 0].any() and not Kx[:, 0].any():
        F, G, H, names = F[1:, 1:], G[1:], H[:, 1:], names[1:]
    return StateSpace(F, G, H, D, period, tuple(names))


def broken_loop(p: GimbalParams, op: OperatingPoint, laws: Sequence[Gains], axis: str, *,
                model: str = 'paper', period: float | None = None, delay_periods: int = 0,
                coupled: bool = True, plant: Plant | None = None,
                measured: bool = False, hardware: LoopHardware = LoopHardware()
                ) -> StateSpace:
    """Return the return ratio L of ``axis``' loop, opened at its torque input.

    The other two axes stay closed through their laws; the plant is linearized at
    ``op`` (so at spin the pitch-roll gyroscopic coupling is in L).

    Parameters
    ----------
    p, op, laws
        Gimbal, operating point, and the laws of azimuth, pitch and roll.
    axis : {'azimuth', 'pitch', 'roll'}
    model : {'paper', 'exact'}
    period : float, optional
        Controller period (s): the sampled-data loop, torque held between samples.
        None gives the continuous loop.
    delay_periods : int
        Whole controller periods between a state and the torques computed from it, on
        every axis (0 in lockstep, where the plant waits for its commands).
    coupled : bool
        False drops every cross-axis term: the axis as a SISO designer sees it.
    plant : Plant, optional
        :func:`linear_plant` at ``op`` (with the same ``model`` and ``coupled``), to
        share one linearization between several loops.
    measured : bool
        True gives instead the plant P seen by the law through the same opened loop:
        from the injected torque (N m) to what the law regulates, the angle (rad) for
        ``position_pd`` and the rate (rad/s) otherwise; then L = C P for the law C.
    hardware : LoopHardware
        The motors' and gyros' lags and the gyros' delay (the ideal plant by default;
        ignored when ``plant`` is given, which carries its own).

    Returns
    -------
    StateSpace
        One input (injected torque, N m), one output (law torque, N m, or the measured
        quantity).
    """
    plant = plant or linear_plant(p, op, model=model, coupled=coupled, hardware=hardware)
    return _open_at(p, op, laws, [axis_index(axis)], model, period, delay_periods, coupled,
                    plant, measured)


def return_ratio(p: GimbalParams, op: OperatingPoint, laws: Sequence[Gains], *,
                 model: str = 'paper', period: float | None = None,
                 delay_periods: int = 0, hardware: LoopHardware = LoopHardware()
                 ) -> StateSpace:
    """Return the 3 x 3 return ratio L with every torque input opened (MIMO view).

    Inputs and outputs in axis order (azimuth, pitch, roll), N m. Its singular values
    show how strongly the axes interact; ``L`` of :func:`broken_loop` is one loop of it
    closed around the other two.
    """
    return _open_at(p, op, laws, list(range(N_AXES)), model, period, delay_periods, True,
                    linear_plant(p, op, model=model, hardware=hardware))


def noise_jitter(p: GimbalParams, op: OperatingPoint, laws: Sequence[Gains], *,
                 period: float, noise_density: Sequence[float], model: str = 'paper',
                 hardware: LoopHardware = LoopHardware()) -> tuple[float, float]:
    """The pitch and roll angles' RMS (rad) that white gyro noise alone causes in the
    sampled loop, with the hardware's lags and the gyro's delay.

    ``noise_density`` (3,) rad/s/sqrt(Hz), as :class:`irst_ros.core.sensors.Sensors`
    takes it: each reading gets noise of variance density^2 / (2 period), and the laws
    read it (after the delay line when the gyro is late). The variance is the discrete
    Lyapunov equation's, P = F P F^T + G S G^T, of the closed loop (no computation
    delay, the azimuth's cyclic angle left out).
    """
    from scipy.linalg import solve_discrete_lyapunov
    plant = linear_plant(p, op, model=model, hardware=hardware)
    phi, gamma, reads, names = plant.held(period)
    c = controller_matrices(laws)
    n, nz = phi.shape[0], len(c.integrating)
    d = int(hardware.gyro_delay_periods)
    # Where the noise enters: the laws' rate readings, or the first delay register.
    noise_read = np.zeros((N_STATE, N_AXES))
    noise_state = np.zeros((n, N_AXES))
    if d == 0:
        noise_read[N_AXES:] = np.eye(N_AXES)
    else:
        first = n - N_AXES * d
        noise_state[first:first + N_AXES] = np.eye(N_AXES)
    Kx, Zx = c.Kx @ reads, c.Zx @ reads
    F = np.block([[phi + gamma @ Kx, gamma @ c.Kz], [period * Zx, np.eye(nz)]])
    G = np.vstack([gamma @ c.Kx @ noise_read + noise_state, period * c.Zx @ noise_read])
    keep = list(range(F.shape[0]))
    if not np.any(F[1:, 0]):        # q1 is cyclic: no law reads it (a pole at 1)
        keep = keep[1:]
    F, G = F[np.ix_(keep, keep)], G[keep]
    variance = np.diag([dens ** 2 / (2.0 * period) for dens in noise_density])
    P = solve_discrete_lyapunov(F, G @ variance @ G.T)
    pitch, roll = keep.index(1), keep.index(2)
    return float(np.sqrt(P[pitch, pitch])), float(np.sqrt(P[roll, roll]))


def frequency_grid(*, period: float | None, low: float = 1e-2, high: float | None = None,
                   points: int = 600) -> Array:
    """Log-spaced frequencies (rad/s), shape (points,): up to 1e4 rad/s, or just below the
    Nyquist frequency pi/period of a sampled loop."""
    if high is None:
        high = 1e4 if period is None else 0.999 * np.pi / period
    return np.logspace(np.log10(low), np.log10(high), points)


__all__ = ['MODAL_CONDITION', 'LoopHardware', 'Plant', 'StateSpace', 'broken_loop',
           'frequency_grid', 'linear_plant', 'loop_hardware', 'modal_residues', 'noise_jitter',
           'return_ratio']
