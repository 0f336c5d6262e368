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

import math
from dataclasses import astuple, dataclass, fields
from typing import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from irst_ros.core.control import Gains
from irst_ros.core.linearize import OperatingPoint
from irst_ros.core.loops import StateSpace, _open_at, broken_loop, frequency_grid, linear_plant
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


class _Response:
    """L at any frequency, through A's eigendecomposition (cheap to evaluate often)."""

    def __init__(self, loop: StateSpace) -> None:
        if loop.B.shape[1] != 1 or loop.C.shape[0] != 1:
            raise ValueError(f'margins need a SISO loop, got {loop.C.shape[0]} outputs x '
                             f'{loop.B.shape[1]} inputs')
        self.loop = loop
        lam, V = np.linalg.eig(loop.A)
        self.modal = np.linalg.cond(V) < 1e8
        if self.modal:
            self.lam = lam
            self.residue = (loop.C @ V)[0] * np.linalg.solve(V, loop.B)[:, 0]
        self.d = float(loop.D[0, 0])

    def __call__(self, omega: NDArray[np.float64]) -> NDArray[np.complex128]:
        omega = np.asarray(omega, dtype=float).reshape(-1)
        if not self.modal:
            return self.loop.siso_response(omega)
        s = 1j * omega if self.loop.dt is None else np.exp(1j * omega * self.loop.dt)
        return (self.residue[None, :] / (s[:, None] - self.lam[None, :])).sum(axis=1) + self.d



MAX_LOOP_GAIN = 1e6
"""Phase crossovers where |L| exceeds this are ignored (rounding, not margins)."""

ZOOM_POINTS = 24
"""Points of each refinement round between two grid neighbours (two rounds)."""


_ZOOM = np.linspace(0.0, 1.0, ZOOM_POINTS)


def _zoom(lo: NDArray[np.float64], hi: NDArray[np.float64]) -> NDArray[np.float64]:
    """Log-spaced points spanning each [lo, hi] (rad/s), shape (len(lo), ZOOM_POINTS)."""
    return lo[:, None] * (hi / lo)[:, None] ** _ZOOM[None, :]


def _roots(f: Callable[[NDArray[np.float64]], NDArray[np.float64]],
           omega: NDArray[np.float64], values: NDArray[np.float64]) -> NDArray[np.float64]:
    """Every root of ``f`` bracketed by a sign change of ``values`` (= f(omega)) on the
    grid: two zooms into each bracket, then linear interpolation (relative error of
    order (grid step / ZOOM_POINTS^2)^2). Vectorized over all brackets."""
    k = np.nonzero(np.signbit(values[:-1]) != np.signbit(values[1:]))[0]
    lo, hi = omega[k], omega[k + 1]
    for _ in range(2):
        if not lo.size:
            break
        w = _zoom(lo, hi)
        v = f(w.reshape(-1)).reshape(w.shape)
        j = np.argmax(np.signbit(v[:, :-1]) != np.signbit(v[:, 1:]), axis=1)
        rows = np.arange(lo.size)
        lo, hi = w[rows, j], w[rows, j + 1]
        f_lo, f_hi = v[rows, j], v[rows, j + 1]
    if not lo.size:
        return lo
    return lo + (hi - lo) * f_lo / (f_lo - f_hi)


_PEAKS: tuple[Callable[[NDArray[np.complex128]], NDArray[np.float64]], ...] = (
    lambda S: np.abs(S),          # Ms
    lambda S: np.abs(1.0 - S),    # Mt: T = 1 - S
    lambda S: np.abs(S - 0.5),    # the skew-0 disk margin's 1 / alpha
)


def _peaks(L: Callable[[NDArray[np.float64]], NDArray[np.complex128]], omega: NDArray[np.float64],
           S: NDArray[np.complex128]) -> list[float]:
    """The maxima of :data:`_PEAKS` over frequency: located on the grid, then refined by
    two zooms around each, all three evaluated in one call of L per zoom."""
    windows, best = [], []
    for g in _PEAKS:
        v = g(S)
        k = int(np.argmax(v))
        best.append(float(v[k]))
        windows.append((omega[max(k - 1, 0)], omega[min(k + 1, omega.size - 1)]))
    for _ in range(2):
        lo, hi = (np.array(b) for b in zip(*windows))
        w = _zoom(lo, np.maximum(hi, lo * (1 + 1e-12)))
        s_zoom = 1.0 / (1.0 + L(w.reshape(-1)).reshape(w.shape))
        for i, g in enumerate(_PEAKS):
            v = g(s_zoom[i])
            j = int(np.argmax(v))
            best[i] = max(best[i], float(v[j]))
            windows[i] = (w[i, max(j - 1, 0)], w[i, min(j + 1, ZOOM_POINTS - 1)])
    return best


class _InputSensitivity:
    """Every axis' return ratio from one eigendecomposition of the closed loop.

    With the MIMO return ratio G (all torque inputs opened; state-space F, G_in, H),
    the loop of axis i opened alone, the others closed, has 1 + L_i = 1 / S_ii, where
    S = (I + G)^-1 = I - H (zI - F_cl)^-1 G_in is the input sensitivity and
    F_cl = F - G_in H the closed loop. The six loops of :func:`axis_margins` then cost
    two eigendecompositions instead of six loop builds and six.
    """

    def __init__(self, rr: StateSpace) -> None:
        self.dt = rr.dt
        closed = rr.A - rr.B @ rr.C
        lam, V = np.linalg.eig(closed)
        self.modal = np.linalg.cond(V) < 1e8
        if rr.dt is None:
            self.stable = bool(np.all(lam.real < 0.0))
        else:
            self.stable = bool(np.all(np.abs(lam) < 1.0))
        if self.modal:
            self.lam = lam
            self.residue = (rr.C @ V) * np.linalg.solve(V, rr.B).T     # (3, n)

    def loop(self, i: int) -> Callable[[NDArray[np.float64]], NDArray[np.complex128]]:
        """L_i as a function of frequency (rad/s)."""
        lam, residue = self.lam, self.residue[i]

        def L(omega: NDArray[np.float64]) -> NDArray[np.complex128]:
            omega = np.asarray(omega, dtype=float).reshape(-1)
            s = 1j * omega if self.dt is None else np.exp(1j * omega * self.dt)
            S = 1.0 - (residue[None, :] / (s[:, None] - lam[None, :])).sum(axis=1)
            with np.errstate(divide='ignore', invalid='ignore'):
                return 1.0 / S - 1.0
        return L


def _nearest(margins: NDArray[np.float64]) -> int:
    """Index of the margin nearest to instability (smallest magnitude); of two as near
    (within 1e-6 of it, as for a resonance crossed twice), the negative one."""
    smallest = float(np.abs(margins).min())
    near = np.nonzero(np.abs(margins) <= smallest + 1e-6 * max(smallest, 1.0))[0]
    return int(near[np.argmin(margins[near])])


def _closed_loop_stable(loop: StateSpace) -> bool:
    # Negative feedback w = -y_L: the closed-loop matrix is A - B C (D = 0).
    mu = np.linalg.eigvals(loop.A - loop.B @ loop.C / (1.0 + loop.D[0, 0]))
    if loop.dt is None:
        return bool(np.all(mu.real < 0.0))
    return bool(np.all(np.abs(mu) < 1.0))


def loop_margins(loop: StateSpace, omega: NDArray[np.float64] | None = None) -> Margins:
    """Return the margins of a one-input, one-output return ratio ``loop``.

    ``omega``: the grid (rad/s) crossings and peaks are located on before they are
    refined; by default :data:`GRID_POINTS` points of :func:`frequency_grid`.
    """
    omega = frequency_grid(period=loop.dt, points=GRID_POINTS) if omega is None \
        else np.asarray(omega, dtype=float)
    return _margins_from(_Response(loop), omega, loop.dt, _closed_loop_stable(loop))


def _margins_from(L: Callable[[NDArray[np.float64]], NDArray[np.complex128]],
                  omega: NDArray[np.float64], dt: float | None, stable: bool) -> Margins:
    """The figures of the return ratio ``L`` (a function of frequency, rad/s) of a loop
    with sample period ``dt`` (None: continuous) whose closed loop is ``stable``."""
    values = L(omega)
    # Phase crossovers: Im L = 0 with Re L < 0; also at 0 rad/s (and at the Nyquist
    # frequency of a sampled loop), where L is real whenever it is finite.
    w_pc = _roots(lambda w: L(w).imag, omega, values.imag)
    ends = [0.0] if dt is None else [0.0, math.pi / dt]
    for w_end in ends:
        try:
            with np.errstate(divide='ignore', invalid='ignore'):
                z = L(np.array([w_end]))[0]
        except np.linalg.LinAlgError:  # a pole there (an integrator at 0 rad/s)
            continue
        if np.isfinite(z) and abs(z.imag) <= 1e-9 * max(abs(z), 1e-300):
            w_pc = np.append(w_pc, w_end)
    z_pc = L(w_pc)
    # A "crossover" where |L| > MAX_LOOP_GAIN is rounding in an integrator's range, not a
    # margin anyone can use (below -120 dB).
    keep = (z_pc.real < 0.0) & (np.abs(z_pc) > 0.0) & (np.abs(z_pc) < MAX_LOOP_GAIN)
    gms = -20.0 * np.log10(np.abs(z_pc[keep]))
    if gms.size:
        i = _nearest(gms)
        gain_margin, phase_crossover = float(gms[i]), float(w_pc[keep][i])
    else:
        gain_margin, phase_crossover = math.inf, math.nan
    # Gain crossovers: |L| = 1.
    w_gc = _roots(lambda w: np.abs(L(w)) - 1.0, omega, np.abs(values) - 1.0)
    pms = (180.0 + np.degrees(np.angle(L(w_gc))) + 180.0) % 360.0 - 180.0
    pms[pms == -180.0] = 180.0
    if pms.size:
        i = _nearest(pms)
        phase_margin, gain_crossover = float(pms[i]), float(w_gc[i])
        positive = w_gc > 0.0
        delay_margin = float(np.min(np.radians(pms[positive] % 360.0) / w_gc[positive])) \
            if positive.any() else math.inf
    else:
        phase_margin, gain_crossover, delay_margin = math.inf, math.nan, math.inf
    S = 1.0 / (1.0 + values)
    T = values * S
    above = np.nonzero(np.abs(T) >= 1.0 / math.sqrt(2.0))[0]
    if stable:
        ms, mt, half = _peaks(L, omega, S)
        # Skew 0: alpha = 1 / max |S - 1/2|; gains (2 +- alpha)/(2 -+ alpha), phase
        # +- 2 atan(alpha / 2).
        alpha = 1.0 / half
        disk_gm = 20.0 * math.log10((2.0 + alpha) / (2.0 - alpha)) if alpha < 2.0 else math.inf
        disk_pm = math.degrees(2.0 * math.atan(alpha / 2.0))
    else:
        ms = mt = disk_gm = disk_pm = math.nan
    return Margins(
        gain_margin_db=gain_margin, phase_margin_deg=phase_margin,
        delay_margin_s=delay_margin,
        phase_crossover_rad_s=phase_crossover, gain_crossover_rad_s=gain_crossover,
        bandwidth_rad_s=float(omega[above[-1]]) if above.size else 0.0,
        peak_sensitivity=ms, peak_complementary=mt,
        disk_gain_margin_db=disk_gm, disk_phase_margin_deg=disk_pm,
        closed_loop_stable=stable)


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
                 coupled: bool = True) -> AxisMargins:
    """Return every axis' margins at ``op``: the continuous loop, and the loop sampled
    every ``period`` s with ``delay_periods`` whole periods of computation delay.

    ``coupled=False`` gives each axis as a SISO designer sees it (cross-axis terms dropped).
    """
    plant = linear_plant(p, op, model=model, coupled=coupled)  # shared by the six loops
    kinds = []
    for period_of, delay in ((None, 0), (period, delay_periods)):
        sens = _InputSensitivity(_open_at(p, op, laws, range(3), model, period_of, delay,
                                          coupled, plant))
        omega = frequency_grid(period=period_of, points=GRID_POINTS)
        if sens.modal:
            kinds.append({a: _margins_from(sens.loop(i), omega, period_of, sens.stable)
                          for i, a in enumerate(AXES)})
        else:  # a defective closed loop: each loop on its own (slower, exact)
            kinds.append({a: loop_margins(broken_loop(
                p, op, laws, a, model=model, period=period_of, delay_periods=delay,
                coupled=coupled, plant=plant)) for a in AXES})
    return AxisMargins(op, period, delay_periods, kinds[0], kinds[1])


__all__ = ['GRID_POINTS', 'LOOP_KINDS', 'MARGIN_FIELDS', 'AxisMargins', 'Margins',
           'axis_margins', 'loop_margins']
