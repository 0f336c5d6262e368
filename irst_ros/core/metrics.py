"""Measurements on recorded signals: envelope rates, settling, RMS, LOS spectra, stick-slip."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike


def envelope_rate(t: ArrayLike, y: ArrayLike, min_peaks: int = 4) -> float:
    """Return the exponential rate sigma (1/s) of an oscillation's envelope, |y| ~ e^(sigma t).

    Fits a line to log|y| at the local maxima of |y| (least squares); a decaying
    oscillation gives sigma < 0, a growing one sigma > 0, a sustained one ~ 0.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times (s), increasing.
    y : array_like, shape (n,)
        The signal (any unit), oscillating about zero.
    min_peaks : int
        Fewest peaks to fit; fewer gives NaN.

    Returns
    -------
    float
        sigma (1/s), or NaN when there are too few peaks.
    """
    t = np.asarray(t, dtype=float)
    a = np.abs(np.asarray(y, dtype=float))
    if a.size < 3:
        return float('nan')
    inner = (a[1:-1] > a[:-2]) & (a[1:-1] >= a[2:]) & (a[1:-1] > 0.0)
    idx = np.flatnonzero(inner) + 1
    if idx.size < min_peaks:
        return float('nan')
    slope, _ = np.polyfit(t[idx], np.log(a[idx]), 1)
    return float(slope)


def rms(y: ArrayLike) -> float:
    """Return the root mean square of ``y`` (same unit as y)."""
    y = np.asarray(y, dtype=float)
    return float(np.sqrt(np.mean(y * y))) if y.size else float('nan')


def settling_time(t: ArrayLike, y: ArrayLike, target: float, tolerance: float) -> float:
    """Return the first time (s) after which |y - target| <= tolerance for good, or NaN."""
    t = np.asarray(t, dtype=float)
    outside = np.abs(np.asarray(y, dtype=float) - target) > tolerance
    if not outside.any():
        return float(t[0]) if t.size else float('nan')
    last = int(np.flatnonzero(outside)[-1])
    return float(t[last + 1]) if last + 1 < t.size else float('nan')


class LatencyHistogram:
    """Latencies (s) in fixed 1 us bins up to ``limit`` s: constant memory for a run of
    any length, percentiles exact to the bin width. Larger values go in an overflow
    count (and make percentiles above them ``inf``)."""

    BIN_S = 1e-6

    def __init__(self, limit: float = 0.1) -> None:
        self.counts = np.zeros(int(round(limit / self.BIN_S)), dtype=np.int64)
        self.overflow = 0
        self.total = 0
        self.max = 0.0

    def add(self, latency: float) -> None:
        """Count one latency (s, >= 0)."""
        i = int(latency / self.BIN_S)
        if i < self.counts.shape[0]:
            self.counts[max(i, 0)] += 1
        else:
            self.overflow += 1
        self.total += 1
        self.max = max(self.max, latency)

    def percentile(self, q: float) -> float:
        """The ``q`` percentile (0..100) in seconds (upper edge of its bin), NaN if empty."""
        if self.total == 0:
            return float('nan')
        rank = q / 100.0 * self.total
        cumulative = np.cumsum(self.counts)
        i = int(np.searchsorted(cumulative, rank, side='left'))
        return float('inf') if i >= self.counts.shape[0] else (i + 1) * self.BIN_S


URAD = 1e-6
"""One microradian (rad): line-of-sight figures are read in it."""


def los_spectrum(t: ArrayLike, error: ArrayLike, *, segment_s: float = 4.0
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Power spectral density of a line-of-sight error and its cumulative RMS.

    Parameters
    ----------
    t : array_like, shape (n,)
        Evenly spaced sample times (s).
    error : array_like, shape (n,)
        Pointing error (rad).
    segment_s : float
        Welch segment length (s): the frequency resolution is 1 / segment_s.

    Returns
    -------
    frequency_hz : ndarray, shape (k,)
    psd : ndarray, shape (k,)
        One-sided PSD (rad^2/Hz), mean removed.
    cumulative_rms : ndarray, shape (k,)
        RMS (rad) of the error's content from 0 Hz up to each frequency: the curve that
        shows which band the jitter comes from; its last value is the total RMS.
    """
    from scipy import signal
    t = np.asarray(t, dtype=float)
    e = np.asarray(error, dtype=float)
    if t.size < 8:
        raise ValueError(f'{t.size} samples: too few for a spectrum')
    fs = 1.0 / float(np.median(np.diff(t)))
    nperseg = int(min(e.size, max(8, round(segment_s * fs))))
    f, psd = signal.welch(e, fs=fs, nperseg=nperseg, detrend='constant', window='hann')
    df = f[1] - f[0] if f.size > 1 else 0.0
    return f, psd, np.sqrt(np.cumsum(psd) * df)


def stick_slip(t: ArrayLike, rate: ArrayLike, friction_torque: ArrayLike | None = None
               ) -> dict[str, float]:
    """Stick-slip figures of one axis whose plant models friction.

    ``t`` (n,) s, ``rate`` (n,) rad/s: an axis with friction is stuck exactly where its
    rate is 0 (the plant holds it there). ``friction_torque`` (n,) N m, optional.

    Returns the stuck share (0-1), the slips (stuck to moving), their rate (Hz) over
    the span of ``t``, and with the torques their RMS and peak (N m) and the work the
    friction did, sum f q' dt over the samples (J; negative, an estimate at the
    sample rate).
    """
    t = np.asarray(t, dtype=float)
    rate = np.asarray(rate, dtype=float)
    stuck = rate == 0.0
    slips = int(np.count_nonzero(stuck[:-1] & ~stuck[1:]))
    span = float(t[-1] - t[0]) if t.size > 1 else 0.0
    out = {'stuck_share': float(stuck.mean()) if t.size else math.nan, 'slips': float(slips),
           'stick_slip_hz': slips / span if span > 0.0 else math.nan}
    if friction_torque is not None:
        f = np.asarray(friction_torque, dtype=float)
        out['friction_rms'] = rms(f)
        out['friction_peak'] = float(np.abs(f).max()) if f.size else math.nan
        dt = np.diff(t, append=t[-1])
        out['friction_work_j'] = float(np.sum(f * rate * dt))
    return out
