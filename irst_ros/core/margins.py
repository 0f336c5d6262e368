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


class _Loops:
    """The return ratios L_r of several loops (rows r) at any frequency, from one modal
    form shared by all of them: ``v_r(s) = offset_r + sum_n residue[r, n] / (s - lam_n)``,
    and ``L_r = v_r`` or, for ``inverse``, ``L_r = 1 / v_r - 1`` (``v`` a sensitivity).

    One call evaluates any mix of rows and frequencies, so the grid, each refinement
    round and the final crossings of every loop cost one numpy evaluation each.
    """

    def __init__(self, dt: float | None, lam: NDArray[np.complex128],
                 residue: NDArray[np.complex128], offset: NDArray[np.complex128],
                 inverse: bool) -> None:
        self.dt, self.lam, self.residue, self.offset, self.inverse = \
            dt, lam, residue, offset, inverse
        self.rows = residue.shape[0]

    def _s(self, omega: NDArray[np.float64]) -> NDArray[np.complex128]:
        return 1j * omega if self.dt is None else np.exp(1j * omega * self.dt)

    def _from(self, v: NDArray[np.complex128]) -> NDArray[np.complex128]:
        if not self.inverse:
            return v
        with np.errstate(divide='ignore', invalid='ignore'):
            return 1.0 / v - 1.0

    def grid(self, omega: NDArray[np.float64]) -> NDArray[np.complex128]:
        """L of every row on ``omega`` (rad/s, shape (k,)): shape (rows, k)."""
        with np.errstate(divide='ignore', invalid='ignore'):
            resolvent = 1.0 / (self._s(omega)[:, None] - self.lam[None, :])   # (k, n)
            return self._from(self.residue @ resolvent.T + self.offset[:, None])

    def __call__(self, omega: NDArray[np.float64],
                 rows: NDArray[np.intp]) -> NDArray[np.complex128]:
        """L of row ``rows[m]`` at ``omega[m, j]`` (rad/s); omega (m,) or (m, z), rows (m,)."""
        with np.errstate(divide='ignore', invalid='ignore'):
            resolvent = 1.0 / (self._s(omega)[..., None] - self.lam)      # (m[, z], n)
            residue = self.residue[rows]
            if omega.ndim == 2:
                v = (resolvent @ residue[:, :, None])[:, :, 0] + self.offset[rows][:, None]
            else:
                v = np.einsum('mn,mn->m', resolvent, residue) + self.offset[rows]
            return self._from(v)


class _Solved:
    """The same interface for loops whose A is defective: a linear solve per frequency
    (slower, exact where the modal sum is not)."""

    def __init__(self, loops: Sequence[StateSpace]) -> None:
        for loop in loops:
            if loop.B.shape[1] != 1 or loop.C.shape[0] != 1:
                raise ValueError(f'margins need a SISO loop, got {loop.C.shape[0]} outputs x '
                                 f'{loop.B.shape[1]} inputs')
        self.loops, self.rows = list(loops), len(loops)

    def _one(self, loop: StateSpace, omega: NDArray[np.float64]) -> NDArray[np.complex128]:
        out = np.empty(omega.size, dtype=complex)
        for j, w in enumerate(omega):
            try:
                out[j] = loop.siso_response(np.array([w]))[0]
            except np.linalg.LinAlgError:   # a pole there (an integrator at 0 rad/s)
                out[j] = np.nan
        return out

    def grid(self, omega: NDArray[np.float64]) -> NDArray[np.complex128]:
        return np.stack([loop.siso_response(omega) for loop in self.loops])

    def __call__(self, omega: NDArray[np.float64],
                 rows: NDArray[np.intp]) -> NDArray[np.complex128]:
        out = np.empty(omega.shape, dtype=complex)
        for r in np.unique(rows):
            at = rows == r
            out[at] = self._one(self.loops[r], omega[at].reshape(-1)).reshape(omega[at].shape)
        return out


def _loops_of(loop: StateSpace) -> _Loops | _Solved:
    """The evaluator of one SISO return ratio."""
    if loop.B.shape[1] != 1 or loop.C.shape[0] != 1:
        raise ValueError(f'margins need a SISO loop, got {loop.C.shape[0]} outputs x '
                         f'{loop.B.shape[1]} inputs')
    modal = modal_residues(loop.A, loop.B, loop.C)
    if modal is None:
        return _Solved([loop])
    lam, residue = modal
    return _Loops(loop.dt, lam, residue[0], loop.D[0].astype(complex), inverse=False)


def _stable(mu: NDArray[np.complex128], dt: float | None) -> bool:
    return bool(np.all(mu.real < 0.0)) if dt is None else bool(np.all(np.abs(mu) < 1.0))


def _input_sensitivity(rr: StateSpace) -> tuple[_Loops | None, bool]:
    """Every axis' return ratio from one eigendecomposition of the closed loop, and
    whether that closed loop is stable.

    With the MIMO return ratio G (all torque inputs opened; state-space F, G_in, H),
    the loop of axis i opened alone, the others closed, has 1 + L_i = 1 / S_ii, where
    S = (I + G)^-1 = I - H (zI - F_cl)^-1 G_in is the input sensitivity and
    F_cl = F - G_in H the closed loop. The six loops of :func:`axis_margins` then cost
    two eigendecompositions instead of six loop builds and six. None (with the
    stability) when F_cl is defective.
    """
    closed = rr.A - rr.B @ rr.C
    modal = modal_residues(closed, rr.B, rr.C)
    if modal is None:
        return None, _stable(np.linalg.eigvals(closed), rr.dt)
    lam, residue = modal
    diagonal = np.einsum('iin->in', residue)                   # (3, n): S_ii's residues
    return _Loops(rr.dt, lam, -diagonal, np.ones(diagonal.shape[0], dtype=complex),
                  inverse=True), _stable(lam, rr.dt)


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
    return _margins_of(_loops_of(loop), omega, loop.dt, _closed_loop_stable(loop))[0]


def _margins_of(L: _Loops | _Solved, omega: NDArray[np.float64], dt: float | None,
                stable: bool) -> list[Margins]:
    """The figures of every row of ``L`` (loops with sample period ``dt``, None:
    continuous, whose closed loop is ``stable``), all rows located on the grid
    ``omega`` (rad/s) and refined together: one evaluation of L per round."""
    n_rows = L.rows
    values = L.grid(omega)                                             # (rows, k)
    S = 1.0 / (1.0 + values)
    # Brackets of the roots of Im L (phase crossovers) and of |L| - 1 (gain crossovers)
    # on the grid, then windows around the grid maxima of the three peaks.
    f_grid = np.concatenate([values.imag, np.abs(values) - 1.0])      # (2 rows, k)
    branch, k = np.nonzero(np.signbit(f_grid[:, :-1]) != np.signbit(f_grid[:, 1:]))
    n_roots = branch.size
    is_gain = (branch >= n_rows)[:, None]
    row = branch % n_rows
    lo, hi = omega[k], omega[k + 1]
    centre = np.zeros(0)
    if stable:
        peaks = np.abs(S[None, :, :] - _PEAK_CENTRES[:, None, None])   # (3, rows, k)
        best = peaks.max(axis=2)
        at_max = peaks.argmax(axis=2).reshape(-1)
        centre = np.repeat(_PEAK_CENTRES, n_rows)
        row = np.concatenate([row, np.arange(len(_PEAK_CENTRES) * n_rows) % n_rows])
        lo = np.concatenate([lo, omega[np.maximum(at_max - 1, 0)]])
        hi = np.concatenate([hi, omega[np.minimum(at_max + 1, omega.size - 1)]])
    f_lo = f_hi = lo[:0]
    at = np.arange(row.size)
    back = np.where(at < n_roots, 0, 1)  # a bracket starts at its sign change, a window before
    for _ in range(ZOOM_ROUNDS if row.size else 0):
        w = _zoom(lo, np.maximum(hi, lo * (1 + 1e-12)))
        z = L(w, row)
        # Crossings: the first sign change in each bracket.
        f = np.where(is_gain, np.abs(z[:n_roots]) - 1.0, z[:n_roots].imag)
        j = np.argmax(np.signbit(f[:, :-1]) != np.signbit(f[:, 1:]), axis=1)
        f_lo, f_hi = f[at[:n_roots], j], f[at[:n_roots], j + 1]
        if stable:  # peaks: the largest value in each window
            v = np.abs(1.0 / (1.0 + z[n_roots:]) - centre[:, None])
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
    ends = [0.0] if dt is None else [0.0, math.pi / dt]
    z_all = L(np.concatenate([roots, np.repeat(ends, n_rows)]),
              np.concatenate([row[:n_roots], np.arange(len(ends) * n_rows) % n_rows]))
    bandwidth = [float(omega[above[-1]]) if above.size else 0.0 for above in
                 (np.nonzero(np.abs(v * s) >= 1.0 / math.sqrt(2.0))[0] for v, s in zip(values, S))]
    # The rest works on a few crossings per loop: Python scalars are faster than numpy.
    roots_w, z_list = roots.tolist(), z_all.tolist()
    gain_rows, root_rows = is_gain[:, 0].tolist(), row[:n_roots].tolist()
    out = []
    for r in range(n_rows):
        phase_x, gain_x = [], []
        for w_r, z_r, gain, rr in zip(roots_w, z_list, gain_rows, root_rows):
            if rr == r:
                (gain_x if gain else phase_x).append((w_r, z_r))
        for e, w_end in enumerate(ends):
            z_r = z_list[n_roots + e * n_rows + r]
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
        if stable:
            ms, mt, half = (float(b) for b in best[:, r])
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
            bandwidth_rad_s=bandwidth[r],
            peak_sensitivity=ms, peak_complementary=mt,
            disk_gain_margin_db=disk_gm, disk_phase_margin_deg=disk_pm,
            closed_loop_stable=stable))
    return out


@functools.lru_cache(maxsize=8)
def _grid(period: float | None) -> NDArray[np.float64]:
    """The default grid of a loop sampled every ``period`` s (None: continuous), read-only."""
    omega = frequency_grid(period=period, points=GRID_POINTS)
    omega.flags.writeable = False
    return omega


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
    kinds = []
    for period_of, delay in ((None, 0), (period, delay_periods)):
        loops, stable = _input_sensitivity(_open_at(p, op, laws, range(3), model, period_of,
                                                    delay, coupled, plant))
        if loops is None:  # a defective closed loop: each loop built on its own
            loops = _Solved([broken_loop(
                p, op, laws, a, model=model, period=period_of, delay_periods=delay,
                coupled=coupled, plant=plant) for a in AXES])
        omega = _grid(period_of)
        kinds.append(dict(zip(AXES, _margins_of(loops, omega, period_of, stable))))
    return AxisMargins(op, period, delay_periods, kinds[0], kinds[1])


__all__ = ['GRID_POINTS', 'LOOP_KINDS', 'MARGIN_FIELDS', 'AxisMargins', 'Margins',
           'axis_margins', 'loop_margins']
