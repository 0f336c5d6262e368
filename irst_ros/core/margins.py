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
from typing import Sequence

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
        Highest grid frequency at which |T| >= 1/sqrt(2); 0 if |T| never reaches it.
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
    modal form ``v_r(s) = offset_r + sum_n residue[r, n] / (s - lam_r[n])`` of its own
    kind (continuous, s = j omega; or sampled every ``dt_r`` s, s = e^{j omega dt_r}),
    and ``L_r = v_r`` or, for ``inverse``, ``L_r = 1 / v_r - 1`` (``v`` a sensitivity).

    One call evaluates any mix of rows and frequencies, so the grid, each refinement
    round and the final crossings of every loop of both kinds cost one numpy
    evaluation each.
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
        self.dt = np.zeros(self.rows)                          # 0: continuous, s = j omega
        first = 0
        for dt, lam, residue, offset in kinds:
            at = slice(first, first + residue.shape[0])
            self.lam[at, :lam.size], self.residue[at, :lam.size] = lam, residue
            self.offset[at], self.dt[at] = offset, dt or 0.0
            first = at.stop
        self.sampled = any(dt is not None for dt, _, _, _ in kinds)

    def _from(self, v: NDArray[np.complex128]
              ) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
        """(L, S = 1 / (1 + L)) from the modal sums ``v``."""
        if not self.inverse:
            return _with_sensitivity(v)
        with np.errstate(divide='ignore', invalid='ignore'):
            return 1.0 / v - 1.0, v

    def grid(self, grids: Sequence[NDArray[np.float64]]
             ) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
        """(L, S) of every row on its kind's grid (``grids[kind]``, rad/s, shape (k,)):
        shapes (rows, k). Rows of one kind share one resolvent."""
        out = []
        with np.errstate(divide='ignore', invalid='ignore'):
            for (dt, lam, residue, offset), omega in zip(self.kinds, grids):
                resolvent = 1.0 / (_points(omega, dt)[:, None] - lam[None, :])    # (k, n)
                out.append(residue @ resolvent.T + offset[:, None])
        return self._from(np.concatenate(out) if len(out) > 1 else out[0])

    def __call__(self, omega: NDArray[np.float64], rows: NDArray[np.intp]
                 ) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
        """(L, S) of row ``rows[m]`` at ``omega[m, j]`` (rad/s); omega (m,) or (m, z),
        rows (m,)."""
        with np.errstate(divide='ignore', invalid='ignore'):
            s = 1j * omega
            if self.sampled:
                dt = self.dt[rows] if omega.ndim == 1 else self.dt[rows][:, None]
                s = np.where(dt > 0.0, np.exp(s * dt), s)
            lam, residue = self.lam[rows], self.residue[rows]
            if omega.ndim == 2:
                resolvent = 1.0 / (s[:, :, None] - lam[:, None, :])             # (m, z, n)
                v = (resolvent @ residue[:, :, None])[:, :, 0] + self.offset[rows][:, None]
            else:
                v = np.einsum('mn,mn->m', 1.0 / (s[:, None] - lam), residue) \
                    + self.offset[rows]
        return self._from(v)


def _points(omega: NDArray[np.float64], dt: float | None) -> NDArray[np.complex128]:
    """s = j omega (dt None) or z = e^{j omega dt} on ``omega`` (rad/s, shape (k,))."""
    if omega is _grid(dt):          # every gain change evaluates the default grid again
        return _grid_points(dt)
    return _s_or_z(omega, dt)


def _s_or_z(omega: NDArray[np.float64], dt: float | None) -> NDArray[np.complex128]:
    return 1j * omega if dt is None else np.exp(1j * omega * dt)


class _Solved:
    """The same interface for loops whose A is defective: a linear solve per frequency
    (slower, exact where the modal sum is not)."""

    def __init__(self, loops: Sequence[StateSpace]) -> None:
        for loop in loops:
            if loop.B.shape[1] != 1 or loop.C.shape[0] != 1:
                raise ValueError(f'margins need a SISO loop, got {loop.C.shape[0]} outputs x '
                                 f'{loop.B.shape[1]} inputs')
        self.loops, self.rows = list(loops), len(loops)
        self.kind_rows = [self.rows]   # one kind, one grid

    def _one(self, loop: StateSpace, omega: NDArray[np.float64]) -> NDArray[np.complex128]:
        out = np.empty(omega.size, dtype=complex)
        for j, w in enumerate(omega):
            try:
                out[j] = loop.siso_response(np.array([w]))[0]
            except np.linalg.LinAlgError:   # a pole there (an integrator at 0 rad/s)
                out[j] = np.nan
        return out

    def grid(self, grids: Sequence[NDArray[np.float64]]
             ) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
        """(L, S) of every loop on the one grid ``grids[0]`` (rad/s): shapes (rows, k)."""
        return _with_sensitivity(np.stack([loop.siso_response(grids[0]) for loop in self.loops]))

    def __call__(self, omega: NDArray[np.float64], rows: NDArray[np.intp]
                 ) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
        out = np.empty(omega.shape, dtype=complex)
        for r in np.unique(rows):
            at = rows == r
            out[at] = self._one(self.loops[r], omega[at].reshape(-1)).reshape(omega[at].shape)
        return _with_sensitivity(out)


def _with_sensitivity(L: NDArray[np.complex128]
                      ) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
    with np.errstate(divide='ignore', invalid='ignore'):
        return L, 1.0 / (1.0 + L)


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

ZOOM_POINTS = 24
"""Points of each refinement round between two grid neighbours (two rounds)."""

ZOOM_ROUNDS = 2
"""Refinement rounds around each crossing and peak found on the grid."""

_ZOOM = np.linspace(0.0, 1.0, ZOOM_POINTS)


def _zoom(lo: NDArray[np.float64], hi: NDArray[np.float64]) -> NDArray[np.float64]:
    """Log-spaced points spanning each [lo, hi] (rad/s), shape (len(lo), ZOOM_POINTS)."""
    return lo[:, None] * (hi / lo)[:, None] ** _ZOOM[None, :]


_PEAK_CENTRES = np.array([0.0, 1.0, 0.5])
"""The peaks are of |S - c|: Ms (c = 0), Mt (|T| = |1 - S|, c = 1) and the skew-0 disk
margin's 1 / alpha (c = 1/2)."""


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
    (``grids[kind]``, rad/s, shape (k,)) and refined with all the others: one
    evaluation of L per round, whatever the rows' kinds."""
    n_rows = L.rows
    omega = np.concatenate([np.broadcast_to(g, (rows, g.size))
                            for g, rows in zip(grids, L.kind_rows, strict=True)])
    n_grid = omega.shape[1]
    values, S = L.grid(grids)                                          # (rows, k) each
    # Brackets of the roots of Im L (phase crossovers) and of |L| - 1 (gain crossovers)
    # on the grid, then windows around the grid maxima of the three peaks (of every row:
    # an unstable row's are dropped at the end).
    f_grid = np.concatenate([values.imag, np.abs(values) - 1.0])      # (2 rows, k)
    branch, k = np.nonzero(np.signbit(f_grid[:, :-1]) != np.signbit(f_grid[:, 1:]))
    n_roots = branch.size
    is_gain = (branch >= n_rows)[:, None]
    peaks = np.abs(S[None, :, :] - _PEAK_CENTRES[:, None, None])       # (3, rows, k)
    best = peaks.max(axis=2)
    at_max = peaks.argmax(axis=2).reshape(-1)
    centre = np.repeat(_PEAK_CENTRES, n_rows)
    peak_row = np.arange(len(_PEAK_CENTRES) * n_rows) % n_rows
    row = np.concatenate([branch % n_rows, peak_row])
    lo = np.concatenate([omega[row[:n_roots], k], omega[peak_row, np.maximum(at_max - 1, 0)]])
    hi = np.concatenate([omega[row[:n_roots], k + 1],
                         omega[peak_row, np.minimum(at_max + 1, n_grid - 1)]])
    at = np.arange(row.size)
    back = np.where(at < n_roots, 0, 1)  # a bracket starts at its sign change, a window before
    for _ in range(ZOOM_ROUNDS):
        w = _zoom(lo, np.maximum(hi, lo * (1 + 1e-12)))
        z, s_z = L(w, row)
        # Crossings: the first sign change in each bracket.
        f = np.where(is_gain, np.abs(z[:n_roots]) - 1.0, z[:n_roots].imag)
        j = np.argmax(np.signbit(f[:, :-1]) != np.signbit(f[:, 1:]), axis=1)
        f_lo, f_hi = f[at[:n_roots], j], f[at[:n_roots], j + 1]
        # Peaks: the largest value in each window.
        v = np.abs(s_z[n_roots:] - centre[:, None])
        jp = np.argmax(v, axis=1)
        best = np.fmax(best, v[at[:jp.size], jp].reshape(best.shape))
        j = np.concatenate([j, jp])
        lo = w[at, np.maximum(j - back, 0)]
        hi = w[at, np.minimum(j + 1, ZOOM_POINTS - 1)]
    # Linear interpolation in the last bracket: relative error of order
    # (grid step / ZOOM_POINTS^2)^2.
    roots = lo[:n_roots] + (hi[:n_roots] - lo[:n_roots]) * f_lo / (f_lo - f_hi)
    # L is real at 0 rad/s (and at the Nyquist frequency of a sampled loop) wherever it
    # is finite: a phase crossover there too.
    ends = [[0.0] if dt is None else [0.0, math.pi / dt] for dt in dts]
    end_w = [w_end for e in ends for w_end in e]
    end_row = [r for r, e in enumerate(ends) for _ in e]
    z_all, _ = L(np.concatenate([roots, end_w]),
                 np.concatenate([row[:n_roots], np.array(end_row, dtype=np.intp)]))
    half_power = np.abs(values * S) >= 1.0 / math.sqrt(2.0)            # |T| on the grid
    above = np.where(half_power.any(axis=1),
                     n_grid - 1 - np.argmax(half_power[:, ::-1], axis=1), -1)
    # The rest works on a few crossings per loop: Python scalars are faster than numpy.
    roots_w, z_list = roots.tolist(), z_all.tolist()
    gain_rows, root_rows = is_gain[:, 0].tolist(), row[:n_roots].tolist()
    best_list, above_list = best.T.tolist(), above.tolist()
    z_ends = iter(z_list[n_roots:])
    out = []
    for r in range(n_rows):
        phase_x, gain_x = [], []
        for w_r, z_r, gain, rr in zip(roots_w, z_list, gain_rows, root_rows):
            if rr == r:
                (gain_x if gain else phase_x).append((w_r, z_r))
        for w_end in ends[r]:
            z_r = next(z_ends)
            if cmath.isfinite(z_r) and abs(z_r.imag) <= 1e-9 * max(abs(z_r), 1e-300):
                phase_x.append((w_end, z_r))
        # A "crossover" where |L| > MAX_LOOP_GAIN is rounding in an integrator's range,
        # not a margin anyone can use (below -120 dB).
        gms = [(-20.0 * math.log10(abs(z_r)), w_r) for w_r, z_r in phase_x
               if z_r.real < 0.0 and 0.0 < abs(z_r) < MAX_LOOP_GAIN]
        gain_margin, phase_crossover = _nearest(gms) if gms else (math.inf, math.nan)
        pms = []
        for w_r, z_r in gain_x:
            pm = (180.0 + math.degrees(cmath.phase(z_r)) + 180.0) % 360.0 - 180.0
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
            bandwidth_rad_s=float(omega[r, above_list[r]]) if above_list[r] >= 0 else 0.0,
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
