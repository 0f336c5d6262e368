"""Robustness margins of each axis loop: what a servo engineer tunes by.

For each axis the loop is opened at its torque input with the others closed
(:func:`irst_ros.core.loops.broken_loop`), continuous or sampled-data, and this
module reads off its frequency response: gain and phase margin, delay margin, their
crossover frequencies, the closed-loop bandwidth, the peaks of the sensitivity
S = 1/(1 + L) and of the complementary sensitivity T = L/(1 + L), and the symmetric
disk margin (skew 0: Seiler, Packard and Gahinet, "An introduction to disk
margins", 2020).

Why not python-control's ``stability_margins`` here (measured, 0.10.2): on a loop
sampled at 1 kHz its polynomial method returns phase margins of 0.003 deg where
the loop has 65-78 deg, then falls back to its frequency-data method, which takes
about 90 ms per loop and reported a stability margin above 1 (Ms < 1, which no
proper loop has). The monitor needs the six loops in about a millisecond. So the
crossings are found here on a dense grid and refined by root finding on the exact
response; the tests hold the figures to python-control on continuous loops, to
closed forms, and to a brute-force computation from the state-space matrices.

:data:`MARGIN_FIELDS` is the one statement of the figures and their order: the
``stability/margins`` topic, the monitor's diagnostics and the reports follow it.
A margin that does not exist (no crossover) is ``inf``; a figure that means nothing
for a closed loop that is unstable (the peaks) is ``nan``.
"""

from __future__ import annotations

import cmath
import functools
import math
from dataclasses import astuple, dataclass, fields
from typing import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from irst_ros.core.control import Gains
from irst_ros.core.linearize import OperatingPoint
from irst_ros.core.loops import (
    LoopHardware, StateSpace, _open_at, broken_loop, frequency_grid, linear_plant,
    modal_residues)
from irst_ros.core.params import GimbalParams
from irst_ros.core.state import AXES

LOOP_KINDS = ('continuous', 'sampled')
"""The two views of every axis: the continuous loop and the sampled-data one (ZOH)."""

GRID_POINTS = 800
"""Frequencies of the grid the crossings and peaks are first located on."""


@dataclass(frozen=True)
class Margins:
    """Robustness figures of one loop (frequencies in rad/s, gains in dB, angles in deg).

    Attributes
    ----------
    gain_margin_db : float
        At the phase crossover nearest to instability, the gain change (dB) that
        reaches -1: positive if the gain may grow, negative if it may only shrink;
        inf without a phase crossover.
    phase_margin_deg : float
        The smallest 180 + arg L (deg, in (-180, 180]) over the gain crossovers;
        inf without one.
    delay_margin_s : float
        Extra pure delay (s) the loop tolerates: min over gain crossovers of the
        phase margin (rad, taken in [0, 2 pi)) over the crossover frequency.
    phase_crossover_rad_s, gain_crossover_rad_s : float
        Where the gain and the phase margin are read; nan where there is none.
    bandwidth_rad_s : float
        Where |T| last falls through 1/sqrt(2) (-3 dB); 0 if |T| never reaches it on the
        grid, the grid's top if it is still above there.
    peak_sensitivity : float
        Ms = max |S|; 1/Ms is the smallest distance of L to -1.
    peak_complementary : float
        Mt = max |T|.
    disk_gain_margin_db, disk_phase_margin_deg : float
        Symmetric disk margin: gain (dB) and phase (deg) changes tolerated together.
    closed_loop_stable : bool
        Whether the loop, closed, is stable. The margins of an unstable loop are
        distances to a boundary already crossed; its peaks are nan.
    """

    gain_margin_db: float
    phase_margin_deg: float
    delay_margin_s: float
    phase_crossover_rad_s: float
    gain_crossover_rad_s: float
    bandwidth_rad_s: float
    peak_sensitivity: float
    peak_complementary: float
    disk_gain_margin_db: float
    disk_phase_margin_deg: float
    closed_loop_stable: bool

    def values(self) -> tuple[float, ...]:
        """The figures in :data:`MARGIN_FIELDS` order (stability as 1.0 / 0.0)."""
        return tuple(float(v) for v in astuple(self))

    @classmethod
    def from_values(cls, values: Sequence[float]) -> Margins:
        """Inverse of :meth:`values` (e.g. for one loop's slice of ``stability/margins``)."""
        if len(values) != len(MARGIN_FIELDS):
            raise ValueError(f'need {len(MARGIN_FIELDS)} figures ({", ".join(MARGIN_FIELDS)}), '
                             f'got {len(values)}')
        *figures, stable = (float(v) for v in values)
        return cls(*figures, closed_loop_stable=bool(stable))

    def summary(self) -> str:
        """One line: gain and phase margin, delay margin, Ms."""
        return (f'GM {self.gain_margin_db:.3g} dB, PM {self.phase_margin_deg:.3g} deg, '
                f'delay margin {self.delay_margin_s:.3g} s, Ms {self.peak_sensitivity:.3g}')


MARGIN_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(Margins))
"""Names of the figures of one loop, in topic order."""


_Kind = tuple[float | None, NDArray[np.complex128], NDArray[np.complex128],
              NDArray[np.complex128]]
"""One kind of loop for :class:`_Loops`: (dt, lam (n,), residue (rows, n), offset (rows,))."""


class _Loops:
    """The return ratios L_r of several loops (rows r) at any frequency, each row from a
    modal form ``v_r(x) = offset_r + sum_n residue[r, n] / (x - lam_r[n])`` of its own
    kind (continuous, x = j omega; or sampled every ``dt_r`` s, x = e^{j omega dt_r}),
    and ``L_r = v_r`` or, for ``inverse``, ``L_r = 1 / v_r - 1`` (``v`` a sensitivity).

    :meth:`grid` gives every row's sensitivity on its kind's grid in one evaluation;
    :meth:`at` gives any mix of rows and frequencies with the first three derivatives,
    so each step of :func:`_refine` on every loop of both kinds is one evaluation too.
    """

    def __init__(self, kinds: Sequence[_Kind], inverse: bool) -> None:
        """``kinds``: per kind ``(dt, lam (n,), residue (rows, n), offset (rows,))``."""
        self.inverse, self.kinds = inverse, list(kinds)
        self.kind_rows = [residue.shape[0] for _, _, residue, _ in kinds]
        self.rows = sum(self.kind_rows)
        width = max(lam.size for _, lam, _, _ in kinds)
        # Per row: its kind's modes, padded to one width with modes of residue 0 at 2 (never
        # on the imaginary axis nor the unit circle: they add exactly nothing).
        self.lam = np.full((self.rows, width), 2.0 + 0.0j)
        self.residue = np.zeros((self.rows, width), dtype=complex)
        self.offset = np.empty(self.rows, dtype=complex)
        self.dt = np.zeros(self.rows)                          # 0: continuous, x = j omega
        first = 0
        for dt, lam, residue, offset in kinds:
            at = slice(first, first + residue.shape[0])
            self.lam[at, :lam.size], self.residue[at, :lam.size] = lam, residue
            self.offset[at], self.dt[at] = offset, dt or 0.0
            first = at.stop
        self.sampled = any(dt is not None for dt, _, _, _ in kinds)

    def grid(self, grids: Sequence[NDArray[np.float64]]) -> NDArray[np.complex128]:
        """The sensitivity S = 1 / (1 + L) of every row on its kind's grid (``grids[kind]``,
        rad/s, shape (k,)): shape (rows, k). Rows of one kind share one resolvent."""
        out = []
        with np.errstate(divide='ignore', invalid='ignore'):
            for (dt, lam, residue, offset), omega in zip(self.kinds, grids):
                resolvent = 1.0 / (_points(omega, dt)[None, :] - lam[:, None])    # (n, k)
                out.append(residue @ resolvent + offset[:, None])
            v = np.concatenate(out) if len(out) > 1 else out[0]
            return v if self.inverse else 1.0 / (1.0 + v)

    def at(self, rows: NDArray[np.intp]) -> Callable[[NDArray[np.float64]], _Response]:
        """The response of rows ``rows`` (shape (m,)) as a function of one frequency per
        row (rad/s, shape (m,)): see :data:`_Response`. The rows' modes are gathered
        once, for every call."""
        lam, residue, offset = self.lam[rows], self.residue[rows][:, :, None], self.offset[rows]
        dt = self.dt[rows]
        continuous = dt == 0.0
        j_dt = 1j * dt

        def response(omega: NDArray[np.float64]) -> _Response:
            with np.errstate(divide='ignore', invalid='ignore'):
                s = 1j * omega
                if self.sampled:    # x = e^{j omega dt}: its k-th derivative is (j dt)^k x
                    z = np.exp(s * dt)
                    x, dx = np.where(continuous, s, z), np.where(continuous, 1j, j_dt * z)
                    ddx, dddx = j_dt * j_dt * z, j_dt * j_dt * j_dt * z
                else:               # x = j omega
                    x, dx, ddx, dddx = s, 1j, 0.0, 0.0
                resolvent = 1.0 / (x[:, None] - lam)                            # (m, n)
                square = resolvent * resolvent
                # sums[p] = sum_n residue / (x - lam)^(p+1) = (-1)^p d^p v/dx^p / p!
                sums = (np.stack((resolvent, square, square * resolvent, square * square),
                                 axis=1) @ residue)[:, :, 0].T                  # (4, m)
                v_x, v_xx, v_xxx = -sums[1], 2.0 * sums[2], -6.0 * sums[3]
                return _response(np.stack((
                    sums[0] + offset, v_x * dx, v_xx * dx * dx + v_x * ddx,
                    v_xxx * dx * dx * dx + 3.0 * v_xx * dx * ddx + v_x * dddx)), self.inverse)
        return response


_Response = tuple[NDArray[np.complex128], NDArray[np.complex128]]
"""(L, (S, dS/d omega, d^2 S/d omega^2, d^3 S/d omega^3)): shapes (m,) and (4, m), the
derivatives per rad/s to the power of their order."""


def _response(v: NDArray[np.complex128], inverse: bool) -> _Response:
    """:data:`_Response` from v and its first three derivatives (shape (4, m)), v being S
    (``inverse``) or L."""
    if inverse:
        with np.errstate(divide='ignore', invalid='ignore'):
            return 1.0 / v[0] - 1.0, v
    with np.errstate(divide='ignore', invalid='ignore'):
        S = 1.0 / (1.0 + v[0])            # S = 1/u, u = 1 + L
        S2 = S * S
        u1, u2, u3 = v[1], v[2], v[3]
        return v[0], np.stack((S, -u1 * S2, (2.0 * u1 * u1 * S - u2) * S2,
                               (6.0 * (u1 * u2 - u1 * u1 * u1 * S) * S - u3) * S2))


def _points(omega: NDArray[np.float64], dt: float | None) -> NDArray[np.complex128]:
    """x = j omega (dt None) or z = e^{j omega dt} on ``omega`` (rad/s, shape (k,))."""
    if omega is _grid(dt):          # every gain change evaluates the default grid again
        return _grid_points(dt)
    return _s_or_z(omega, dt)


def _s_or_z(omega: NDArray[np.float64], dt: float | None) -> NDArray[np.complex128]:
    return 1j * omega if dt is None else np.exp(1j * omega * dt)


class _Solved:
    """The same interface for loops whose A is defective: linear solves per frequency
    (slower, exact where the modal sum is not)."""

    def __init__(self, loops: Sequence[StateSpace]) -> None:
        for loop in loops:
            if loop.B.shape[1] != 1 or loop.C.shape[0] != 1:
                raise ValueError(f'margins need a SISO loop, got {loop.C.shape[0]} outputs x '
                                 f'{loop.B.shape[1]} inputs')
        self.loops, self.rows = list(loops), len(loops)
        self.kind_rows = [self.rows]   # one kind, one grid

    def grid(self, grids: Sequence[NDArray[np.float64]]) -> NDArray[np.complex128]:
        """S of every loop on the one grid ``grids[0]`` (rad/s): shape (rows, k)."""
        with np.errstate(divide='ignore', invalid='ignore'):
            return 1.0 / (1.0 + np.stack([loop.siso_response(grids[0]) for loop in self.loops]))

    def at(self, rows: NDArray[np.intp]) -> Callable[[NDArray[np.float64]], _Response]:
        """As :meth:`_Loops.at`."""
        def response(omega: NDArray[np.float64]) -> _Response:
            v = np.full((4, omega.size), np.nan + 0.0j)
            for j, (r, w) in enumerate(zip(rows.tolist(), omega.tolist())):
                loop = self.loops[r]
                if loop.dt is None:
                    x, dx, ddx, dddx = 1j * w, 1j, 0.0, 0.0
                else:
                    x = cmath.exp(1j * w * loop.dt)
                    dx, ddx, dddx = (1j * loop.dt * x, (1j * loop.dt) ** 2 * x,
                                     (1j * loop.dt) ** 3 * x)
                resolvent = x * np.eye(loop.A.shape[0]) - loop.A
                try:   # d^p v/dx^p = (-1)^p p! C R^(p+1) B, R = (xI - A)^-1
                    powers = [np.linalg.solve(resolvent, loop.B)]
                    for _ in range(3):
                        powers.append(np.linalg.solve(resolvent, powers[-1]))
                except np.linalg.LinAlgError:   # a pole there (an integrator at 0 rad/s)
                    continue
                c_r = [(loop.C @ power)[0, 0] for power in powers]
                v_x, v_xx, v_xxx = -c_r[1], 2.0 * c_r[2], -6.0 * c_r[3]
                v[:, j] = (c_r[0] + loop.D[0, 0], v_x * dx, v_xx * dx * dx + v_x * ddx,
                           v_xxx * dx * dx * dx + 3.0 * v_xx * dx * ddx + v_x * dddx)
            return _response(v, inverse=False)
        return response


def _loops_of(loop: StateSpace) -> _Loops | _Solved:
    """The evaluator of one SISO return ratio."""
    if loop.B.shape[1] != 1 or loop.C.shape[0] != 1:
        raise ValueError(f'margins need a SISO loop, got {loop.C.shape[0]} outputs x '
                         f'{loop.B.shape[1]} inputs')
    modal = modal_residues(loop.A, loop.B, loop.C)
    if modal is None:
        return _Solved([loop])
    lam, residue = modal
    return _Loops([(loop.dt, lam, residue[0], loop.D[0].astype(complex))], inverse=False)


def _stable(mu: NDArray[np.complex128], dt: float | None) -> bool:
    return bool(np.all(mu.real < 0.0)) if dt is None else bool(np.all(np.abs(mu) < 1.0))


def _input_sensitivity(loops: Sequence[StateSpace]) -> list[tuple[_Kind | None, bool]]:
    """Every axis' return ratio from one eigendecomposition of the closed loop (as the
    sensitivities' modal form, for :class:`_Loops` with ``inverse``), and whether that
    closed loop is stable: per MIMO return ratio of ``loops``.

    With the MIMO return ratio G (all torque inputs opened; state-space F, G_in, H),
    the loop of axis i opened alone, the others closed, has 1 + L_i = 1 / S_ii, where
    S = (I + G)^-1 = I - H (zI - F_cl)^-1 G_in is the input sensitivity and
    F_cl = F - G_in H the closed loop. The six loops of :func:`axis_margins` then cost
    two eigendecompositions instead of six loop builds and six, and one call when the
    two closed loops have the same size. The kind is None when F_cl is defective.
    """
    if len(loops) > 1 and len({rr.A.shape for rr in loops}) == 1:
        A, B, C = (np.stack(m) for m in zip(*((rr.A, rr.B, rr.C) for rr in loops)))
        modal = modal_residues(A - B @ C, B, C)
        if modal is not None:
            return [_sensitivity_kind(rr.dt, lam, residue)
                    for rr, lam, residue in zip(loops, *modal)]
    out = []
    for rr in loops:
        closed = rr.A - rr.B @ rr.C
        modal = modal_residues(closed, rr.B, rr.C)
        out.append((None, _stable(np.linalg.eigvals(closed), rr.dt)) if modal is None
                   else _sensitivity_kind(rr.dt, *modal))
    return out


def _sensitivity_kind(dt: float | None, lam: NDArray[np.complex128],
                      residue: NDArray[np.complex128]) -> tuple[_Kind, bool]:
    diagonal = np.einsum('iin->in', residue)                   # (3, n): S_ii's residues
    return (dt, lam, -diagonal, np.ones(diagonal.shape[0], dtype=complex)), _stable(lam, dt)


MAX_LOOP_GAIN = 1e6
"""Phase crossovers where |L| exceeds this are ignored (rounding, not margins)."""

NEWTON_STEPS = 6
"""At most this many evaluations refine the crossings and peaks found on the grid; one
suffices on the gimbal's loops, two near a lightly damped mode."""

ROOT_TOLERANCE = 1e-10
"""A crossing is done when the error term of Halley's method, |(f''/2f')^2 - f'''/6f'|
step^3, puts the frequency its next step reaches within this (relative) of the root.
That step is then taken on S's Taylor series instead of by another evaluation."""

PEAK_TOLERANCE = 1e-10
"""A peak is done when |S - c|^2 at the frequency its next Newton step reaches is within
this (relative) of the maximum, by Newton's error term |f''/2f'| step^2."""

_PHASE, _GAIN, _BAND, _PEAK, _END = range(5)
"""What :func:`_refine` solves for, per target: Im S = 0 (a phase crossover, Im L = 0),
Re S = 1/2 (a gain crossover, |L| = 1), |1 - S|^2 = 1/2 (the bandwidth, |T| = 1/sqrt 2),
d|S - c|^2/d omega = 0 (a peak), or nothing (an end of the band: evaluated only)."""

_TARGET_A = np.array([-1j, 1.0, 0.0, 0.0, 0.0])
_TARGET_TERMS = np.array([[0.0, 0.0, 1.0, 0.0, 0.0],     # alpha
                          [0.0, 0.0, 0.0, 1.0, 0.0],     # beta
                          [0.0, 0.0, -0.5, 0.0, 0.0]])   # gamma
"""Per target kind (columns in :data:`_PHASE` ... order), the constants of
:func:`_refine`'s f = Re(a (S - c)) + alpha |S - c|^2 + beta d|S - c|^2/2d omega + gamma:
Im S (a = -j), Re S - 1/2 (a = 1, c = 1/2), |1 - S|^2 - 1/2 (alpha = 1, c = 1, gamma =
-1/2), a peak's slope (beta = 1), or 0 (an end)."""

_PEAK_CENTRES = np.array([0.0, 1.0, 0.5])
"""The peaks are of |S - c|: Ms (c = 0), Mt (|T| = |1 - S|, c = 1) and the skew-0 disk
margin's 1 / alpha (c = 1/2)."""


def _refine(response: Callable[[NDArray[np.float64]], _Response],
            omega: NDArray[np.float64], lo: NDArray[np.float64], hi: NDArray[np.float64],
            target: NDArray[np.intp], centre: NDArray[np.float64], rising: NDArray[np.bool_]
            ) -> tuple[NDArray[np.float64], NDArray[np.complex128], NDArray[np.complex128]]:
    """Halley's method on every crossing and Newton's on every peak, all targets m at
    once, from ``omega[m]`` (rad/s), each kept inside its bracket [lo, hi] (rad/s) by
    bisecting where a step would leave it.

    ``target[m]`` says what is solved for (:data:`_PHASE` ...) on ``response``'s row m;
    its function's sign at ``lo`` is positive where ``rising`` (a peak's slope is taken
    as positive below it); ``centre[m]`` is the c below (a peak's |S - c|; 1/2 for a
    gain crossover, 1 for the bandwidth). Returns the frequencies (rad/s) and L and S
    there, shape (m,).
    """
    is_end, is_peak = target == _END, target == _PEAK
    # Each target's function from its kind's constants (:data:`_TARGET_TERMS`), so a step
    # costs a few elementwise operations whatever the mix of kinds.
    a, (alpha, beta, gamma) = _TARGET_A[target], _TARGET_TERMS[:, target]
    for step_no in range(NEWTON_STEPS):
        Lw, (S, S1, S2, S3) = response(omega)
        q = S - centre
        q_bar = q.conjugate()
        size = (q * q_bar).real                                    # |S - c|^2
        slope = (q_bar * S1).real                                  # and its derivatives, halved
        curvature = (S1 * S1.conjugate()).real + (q_bar * S2).real
        bend = 3.0 * (S1.conjugate() * S2).real + (q_bar * S3).real
        f = (a * q).real + alpha * size + beta * slope + gamma
        df = (a * S1).real + 2.0 * alpha * slope + beta * curvature
        ddf = (a * S2).real + 2.0 * alpha * curvature + beta * bend
        above = np.signbit(f) != rising                            # the target lies above omega
        lo, hi = np.where(above, omega, lo), np.where(above, hi, omega)
        with np.errstate(divide='ignore', invalid='ignore'):
            newton, bow = f / df, ddf / (2.0 * df)
            # Crossings take Halley's step (S's third derivative is at hand), peaks Newton's;
            # each with the leading term of its error after the step.
            halley = newton / (1.0 - newton * bow)
            dddf = (a * S3).real + 2.0 * alpha * bend
            step = np.where(is_end, 0.0, np.where(is_peak, newton, halley))
            error = np.where(is_peak, np.abs(bow) * step * step,
                             np.abs(bow * bow - dddf / (6.0 * df)) * np.abs(step) ** 3)
        landing = omega - step
        inside = (landing >= lo) & (landing <= hi)
        done = is_end | inside & np.where(
            is_peak, (df < 0.0) & (np.abs(df) * error * error <= PEAK_TOLERANCE * size),
            error <= ROOT_TOLERANCE * omega)
        if step_no == NEWTON_STEPS - 1 or np.all(done):
            d = np.where(done, -step, 0.0)
            S_d = S + d * (S1 + 0.5 * d * (S2 + d / 3.0 * S3))
            with np.errstate(divide='ignore', invalid='ignore'):
                return omega + d, np.where(d == 0.0, Lw, 1.0 / S_d - 1.0), S_d
        # A target that is done takes its (tiny) step wherever it leads.
        omega = np.where(done | inside, landing, 0.5 * (lo + hi))
    raise AssertionError('unreachable')


def _nearest(margins: list[tuple[float, float]]) -> tuple[float, float]:
    """Of (margin, frequency) pairs, the margin nearest to instability (smallest
    magnitude); of two as near (within 1e-6 of it, as for a resonance crossed twice),
    the negative one."""
    smallest = min(abs(m) for m, _ in margins)
    tie = smallest + 1e-6 * max(smallest, 1.0)
    return min((m, w) for m, w in margins if abs(m) <= tie)


def _closed_loop_stable(loop: StateSpace) -> bool:
    # Negative feedback w = -y_L: the closed-loop matrix is A - B C (D = 0).
    return _stable(np.linalg.eigvals(loop.A - loop.B @ loop.C / (1.0 + loop.D[0, 0])), loop.dt)


def loop_margins(loop: StateSpace, omega: NDArray[np.float64] | None = None) -> Margins:
    """Return the margins of a one-input, one-output return ratio ``loop``.

    ``omega``: the grid (rad/s) crossings and peaks are located on before they are
    refined; by default :data:`GRID_POINTS` points of :func:`frequency_grid`.
    """
    omega = _grid(loop.dt) if omega is None else np.asarray(omega, dtype=float)
    return _margins_of(_loops_of(loop), [omega], [loop.dt], [_closed_loop_stable(loop)])[0]


def _margins_of(L: _Loops | _Solved, grids: Sequence[NDArray[np.float64]],
                dts: Sequence[float | None], stable: Sequence[bool]) -> list[Margins]:
    """The figures of every row r of ``L`` (a loop sampled every ``dts[r]`` s, None:
    continuous, whose closed loop is ``stable[r]``), located on its kind's grid
    (``grids[kind]``, rad/s, shape (k,)) and refined by :func:`_refine` with all the
    others: one evaluation per step, whatever the rows' kinds (one step on the gimbal's
    loops)."""
    n_rows = L.rows
    # omega[grid_of[r], k]: the k-th grid frequency of row r (the kinds' grids, stacked:
    # they have one length, GRID_POINTS, as axis_margins makes them).
    omega = np.stack(grids) if len(grids) > 1 else grids[0][None, :]
    grid_of = np.repeat(np.arange(len(grids)), L.kind_rows)
    n_grid = omega.shape[1]
    S = L.grid(grids)                                                  # (rows, k)
    re, im = S.real, S.imag
    size = re * re + im * im
    # |S - c|^2 on the grid for the three peaks (of every row: an unstable row's are
    # dropped at the end), and where each is largest.
    peaks = np.stack((size, size - 2.0 * re + 1.0, size - re + 0.25))  # (3, rows, k)
    at_max, best = peaks.argmax(axis=2), peaks.max(axis=2)
    # Brackets of the roots of Im S (phase crossovers: Im L = 0) and of Re S - 1/2 (gain
    # crossovers: |L| = 1) on the grid, and of the last fall of |T|^2 = |1 - S|^2 through
    # 1/2 (the bandwidth).
    f_grid = np.concatenate((im, re - 0.5))                             # (2 rows, k)
    negative = np.signbit(f_grid)
    branch, k = np.nonzero(negative[:, :-1] != negative[:, 1:])
    n_roots = branch.size
    root_row = branch % n_rows
    half_power = peaks[1] >= 0.5
    reaches = half_power.any(axis=1)
    above = n_grid - 1 - np.argmax(half_power[:, ::-1], axis=1)   # the last |T|^2 >= 1/2
    falls = reaches & (above < n_grid - 1)
    band_row = np.flatnonzero(falls)
    n_band = band_row.size
    f_lo = np.concatenate((f_grid[branch, k], peaks[1][band_row, above[band_row]] - 0.5))
    f_hi = np.concatenate((f_grid[branch, k + 1], peaks[1][band_row, above[band_row] + 1] - 0.5))
    lo_k = np.concatenate((k, above[band_row]))
    bracket_row = np.concatenate((root_row, band_row))
    lo = omega[grid_of[bracket_row], lo_k]
    hi = omega[grid_of[bracket_row], lo_k + 1]
    with np.errstate(divide='ignore', invalid='ignore'):
        start = lo + (hi - lo) * f_lo / (f_lo - f_hi)                   # the secant's root
    start = np.where((start > lo) & (start < hi), start, 0.5 * (lo + hi))
    # Windows [omega_k-1, omega_k+1] around each peak's grid maximum, from the vertex of
    # the parabola through the three points; a maximum at an end of the grid (|S| rising
    # to 1 at its top) is taken as it is.
    peak_row = np.arange(len(_PEAK_CENTRES) * n_rows) % n_rows
    peak_centre = np.repeat(_PEAK_CENTRES, n_rows)
    k_max = at_max.reshape(-1)
    interior = (k_max > 0) & (k_max < n_grid - 1)
    below, top = np.maximum(k_max - 1, 0), np.minimum(k_max + 1, n_grid - 1)
    y = peaks.reshape(-1, n_grid)                                       # (3 rows, k)
    y_lo, y_mid, y_hi = (y[np.arange(k_max.size), at] for at in (below, k_max, top))
    with np.errstate(divide='ignore', invalid='ignore'):
        vertex = np.clip(0.5 * (y_lo - y_hi) / (y_lo - 2.0 * y_mid + y_hi), -0.5, 0.5)
    vertex = np.where(np.isfinite(vertex), vertex, 0.0)
    peak_grid = grid_of[peak_row]
    w_mid, w_below, w_top = (omega[peak_grid, at] for at in (k_max, below, top))
    w_peak = w_mid * (np.where(vertex > 0.0, w_top, w_below) / w_mid) ** np.abs(vertex)
    # L is real at 0 rad/s (and at the Nyquist frequency of a sampled loop) wherever it
    # is finite: a phase crossover there too, evaluated only.
    ends = [[0.0] if dt is None else [0.0, math.pi / dt] for dt in dts]
    end_w = np.array([w_end for e in ends for w_end in e])
    end_row = np.array([r for r, e in enumerate(ends) for _ in e], dtype=np.intp)
    n_peaks = peak_row.size
    w, Lw, Sw = _refine(
        L.at(np.concatenate((bracket_row, peak_row, end_row))),
        omega=np.concatenate((start, w_peak, end_w)),
        lo=np.concatenate((lo, w_below, end_w)),
        hi=np.concatenate((hi, w_top, end_w)),
        target=np.concatenate((np.where(branch < n_rows, _PHASE, _GAIN),
                               np.full(n_band, _BAND), np.where(interior, _PEAK, _END),
                               np.full(end_w.size, _END))),
        centre=np.concatenate((np.where(branch < n_rows, 0.0, 0.5), np.ones(n_band),
                               peak_centre, np.zeros(end_w.size))),
        rising=np.concatenate((~np.signbit(f_lo), np.ones(n_peaks + end_w.size, dtype=bool))))
    at_peak = slice(n_roots + n_band, n_roots + n_band + n_peaks)
    refined = np.abs(Sw[at_peak] - peak_centre) ** 2
    best = np.sqrt(np.fmax(best, refined.reshape(best.shape)))          # (3, rows)
    bandwidth = np.where(reaches, omega[grid_of, -1], 0.0)
    bandwidth[band_row] = w[n_roots:n_roots + n_band]
    # The rest works on a few crossings per loop: Python scalars are faster than numpy.
    roots_w, L_list = w[:n_roots].tolist(), Lw.tolist()
    gain_rows, root_rows = (branch >= n_rows).tolist(), root_row.tolist()
    best_list, bandwidth_list = best.T.tolist(), bandwidth.tolist()
    L_ends = iter(L_list[n_roots + n_band + n_peaks:])
    out = []
    for r in range(n_rows):
        phase_x, gain_x = [], []
        for w_r, L_r, gain, rr in zip(roots_w, L_list, gain_rows, root_rows):
            if rr == r:
                (gain_x if gain else phase_x).append((w_r, L_r))
        for w_end in ends[r]:
            L_r = next(L_ends)
            if cmath.isfinite(L_r) and abs(L_r.imag) <= 1e-9 * max(abs(L_r), 1e-300):
                phase_x.append((w_end, L_r))
        # A "crossover" where |L| > MAX_LOOP_GAIN is rounding in an integrator's range,
        # not a margin anyone can use (below -120 dB).
        gms = [(-20.0 * math.log10(abs(L_r)), w_r) for w_r, L_r in phase_x
               if L_r.real < 0.0 and 0.0 < abs(L_r) < MAX_LOOP_GAIN]
        gain_margin, phase_crossover = _nearest(gms) if gms else (math.inf, math.nan)
        pms = []
        for w_r, L_r in gain_x:
            pm = (180.0 + math.degrees(cmath.phase(L_r)) + 180.0) % 360.0 - 180.0
            pms.append((180.0 if pm == -180.0 else pm, w_r))
        if pms:
            phase_margin, gain_crossover = _nearest(pms)
            delays = [math.radians(pm % 360.0) / w_r for pm, w_r in pms if w_r > 0.0]
            delay_margin = min(delays) if delays else math.inf
        else:
            phase_margin, gain_crossover, delay_margin = math.inf, math.nan, math.inf
        if stable[r]:
            ms, mt, half = best_list[r]
            # Skew 0: alpha = 1 / max |S - 1/2|; gains (2 +- alpha)/(2 -+ alpha), phase
            # +- 2 atan(alpha / 2).
            alpha = 1.0 / half
            disk_gm = 20.0 * math.log10((2.0 + alpha) / (2.0 - alpha)) if alpha < 2.0 \
                else math.inf
            disk_pm = math.degrees(2.0 * math.atan(alpha / 2.0))
        else:
            ms = mt = disk_gm = disk_pm = math.nan
        out.append(Margins(
            gain_margin_db=gain_margin, phase_margin_deg=phase_margin,
            delay_margin_s=delay_margin,
            phase_crossover_rad_s=phase_crossover, gain_crossover_rad_s=gain_crossover,
            bandwidth_rad_s=bandwidth_list[r],
            peak_sensitivity=ms, peak_complementary=mt,
            disk_gain_margin_db=disk_gm, disk_phase_margin_deg=disk_pm,
            closed_loop_stable=bool(stable[r])))
    return out


@functools.lru_cache(maxsize=8)
def _grid(period: float | None) -> NDArray[np.float64]:
    """The default grid of a loop sampled every ``period`` s (None: continuous), read-only."""
    omega = frequency_grid(period=period, points=GRID_POINTS)
    omega.flags.writeable = False
    return omega


@functools.lru_cache(maxsize=8)
def _grid_points(period: float | None) -> NDArray[np.complex128]:
    """:func:`_points` of the default grid, read-only."""
    points = _s_or_z(_grid(period), period)
    points.flags.writeable = False
    return points


@dataclass(frozen=True)
class AxisMargins:
    """The margins of every axis, continuous and sampled-data, at one operating point."""

    op: OperatingPoint
    period: float
    delay_periods: int
    continuous: dict[str, Margins]
    sampled: dict[str, Margins]

    def values(self) -> list[float]:
        """Flattened for ``stability/margins``: [kind][axis][figure], in the orders of
        :data:`LOOP_KINDS`, :data:`AXES` and :data:`MARGIN_FIELDS`."""
        return [v for kind in (self.continuous, self.sampled) for a in AXES
                for v in kind[a].values()]

    @classmethod
    def from_values(cls, values: Sequence[float], *, op: OperatingPoint, period: float,
                    delay_periods: int) -> AxisMargins:
        """Inverse of :meth:`values`."""
        n = len(MARGIN_FIELDS)
        if len(values) != 2 * len(AXES) * n:
            raise ValueError(f'need {2 * len(AXES) * n} figures, got {len(values)}')
        kinds = [{a: Margins.from_values(values[(k * len(AXES) + i) * n:][:n])
                  for i, a in enumerate(AXES)} for k in range(2)]
        return cls(op, period, delay_periods, *kinds)


def axis_margins(p: GimbalParams, op: OperatingPoint, laws: Sequence[Gains], *,
                 period: float, model: str = 'paper', delay_periods: int = 0,
                 coupled: bool = True, hardware: LoopHardware = LoopHardware()
                 ) -> AxisMargins:
    """Return every axis' margins at ``op``: the continuous loop, and the loop sampled
    every ``period`` s with ``delay_periods`` whole periods of computation delay.

    ``coupled=False`` gives each axis as a SISO designer sees it (cross-axis terms dropped);
    ``hardware``: the motors' and gyros' lags and the gyros' delay in the loops.
    """
    plant = linear_plant(p, op, model=model, coupled=coupled, hardware=hardware)  # shared
    views = ((None, 0), (period, delay_periods))
    solved = _input_sensitivity([_open_at(p, op, laws, range(3), model, period_of, delay,
                                          coupled, plant) for period_of, delay in views])
    grids = [_grid(period_of) for period_of, _ in views]
    dts = [period_of for period_of, _ in views for _ in AXES]
    stable = [ok for _, ok in solved for _ in AXES]
    if all(kind is not None for kind, _ in solved):
        # Both kinds in one pass: the six loops cost one evaluation per round.
        figures = _margins_of(_Loops([kind for kind, _ in solved], inverse=True), grids,
                              dts, stable)
    else:  # a defective closed loop: its kind's loops built on their own
        figures = []
        for (period_of, delay), (kind, _), grid, at in zip(views, solved, grids, (0, 3)):
            loops = _Loops([kind], inverse=True) if kind is not None else _Solved([
                broken_loop(p, op, laws, a, model=model, period=period_of,
                            delay_periods=delay, coupled=coupled, plant=plant) for a in AXES])
            figures += _margins_of(loops, [grid], dts[at:at + 3], stable[at:at + 3])
    kinds = [dict(zip(AXES, figures[:3])), dict(zip(AXES, figures[3:]))]
    return AxisMargins(op, period, delay_periods, kinds[0], kinds[1])


__all__ = ['GRID_POINTS', 'LOOP_KINDS', 'MARGIN_FIELDS', 'AxisMargins', 'Margins',
           'axis_margins', 'loop_margins']
