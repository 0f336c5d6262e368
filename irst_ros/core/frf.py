"""Measured frequency response of the running loop, from its recorded signals.

A sweep torque ``d`` is injected at one axis' torque input (the disturbance node's
``log_chirp``, ``chirp`` or ``stepped`` component). From the recorded states and
torques this module estimates, against ``d`` as the reference:

- the closed-loop response from the injected torque to what the axis' law regulates
  (angle or rate), ``PS = P / (1 + L)``, by the H1 estimator ``S_dy / S_dd`` (Welch
  cross- and auto-spectra, scipy.signal) with its coherence;
- the return ratio ``L`` itself, from the same injection: with ``u`` the applied
  torque (law + injection) and ``c`` the law's torque, ``c = -L u``, so
  ``L = -H_dc / H_du`` (both estimated against ``d``, so unbiased by what is not
  correlated with it).

A stepped sine is read one dwell at a time instead: the Fourier coefficient at the
dwell's frequency over whole periods of its settled second half.

Times in s, frequencies in Hz unless named ``_rad_s``; arrays of samples shape (n,).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from irst_ros.core.disturbance import stepped_frequencies
from irst_ros.errors import IrstError

Array = NDArray[np.float64]


class FrfError(IrstError, ValueError):
    """A measurement that cannot give a frequency response (names the problem and fix)."""


@dataclass(frozen=True)
class MeasuredResponse:
    """Frequency response estimates of one swept axis.

    Attributes
    ----------
    frequency_hz : ndarray, shape (k,)
    ps : ndarray, complex, shape (k,)
        Injected torque -> regulated quantity (rad or rad/s per N m).
    loop : ndarray, complex, shape (k,)
        The return ratio L, measured.
    coherence : ndarray, shape (k,)
        Magnitude-squared coherence of d and the regulated quantity (1 for a stepped
        sine's noiseless dwell: there it is 1 - the share of power off its tone).
    saturation_share : float
        Share of samples at which the axis' motor command was at its limit.
    """

    frequency_hz: Array
    ps: NDArray[np.complex128]
    loop: NDArray[np.complex128]
    coherence: Array
    saturation_share: float


def _uniform(t: Array) -> float:
    if t.size < 16:
        raise FrfError(f'{t.size} samples: a frequency response needs a recorded sweep of '
                       f'many samples; record a longer run')
    dt = np.diff(t)
    fs = 1.0 / float(np.median(dt))
    if np.abs(dt * fs - 1.0).max() > 1e-6:
        raise FrfError('the samples are not evenly spaced in time (a gap or a restart in '
                       'the record); analyse one uninterrupted run')
    return fs


def h1_response(t: Array, d: Array, regulated: Array, law_torque: Array, applied: Array,
                *, torque_limit: float, band_hz: tuple[float, float],
                segment_s: float | None = None) -> MeasuredResponse:
    """H1 estimates of PS and L from a chirp (or any broadband) injection.

    Parameters
    ----------
    t : sample times (s); d : injected torque (N m); regulated : the law's measured
        quantity (rad or rad/s); law_torque : the law's torque c (N m); applied : the
        torque the axis felt, c + d (N m); all shape (n,), sample k of each at t[k].
    torque_limit : the motor limit (N m), for the saturation share.
    band_hz : (low, high) frequencies to keep.
    segment_s : Welch segment length (s); by default a quarter of the record (seven
        half-overlapping segments), fine enough for a sweep's lowest decade.

    Only lines where the injection carries power (within 40 dB of its peak) are kept:
    elsewhere the estimate is noise over noise.

    Raises
    ------
    FrfError
        For a band above the Nyquist frequency, a band with no spectral line, too few
        samples, or an injection that carries no power.
    """
    fs = _uniform(np.asarray(t, dtype=float))
    lo, hi = band_hz
    if not 0.0 <= lo < hi:
        raise FrfError(f'band {lo:g}-{hi:g} Hz: give low < high, both >= 0')
    if hi > fs / 2:
        raise FrfError(f'band up to {hi:g} Hz is above the Nyquist frequency {fs / 2:g} Hz '
                       f'of the {fs:g} Hz samples; keep it below')
    if not np.any(np.asarray(d) != 0.0):
        raise FrfError('the injected torque is zero throughout: enable a sweep component '
                       '(log_chirp, chirp or stepped) on the axis')
    n = len(t)
    # Half-overlapping segments that tile the record: scipy drops a tail shorter than a
    # step, and with it the end of the sweep.
    segments = 7 if segment_s is None else max(1, round(2 * n / (segment_s * fs)) - 1)
    nperseg = min(n, 2 * (n // (segments + 1)))   # even: scipy's step is nperseg // 2
    kw = dict(fs=fs, nperseg=nperseg, detrend='constant', window='hann')
    f, s_dd = signal.welch(d, **kw)
    _, s_dy = signal.csd(d, regulated, **kw)
    _, s_dc = signal.csd(d, law_torque, **kw)
    _, s_du = signal.csd(d, applied, **kw)
    _, coherence = signal.coherence(d, regulated, **kw)
    keep = (f >= lo) & (f <= hi) & (f > 0.0) & (s_dd > 1e-4 * s_dd.max())
    if not keep.any():
        raise FrfError(f'no spectral line of the injection in {lo:g}-{hi:g} Hz (lines every '
                       f'{fs / nperseg:.3g} Hz): widen the band or lengthen the sweep')
    return MeasuredResponse(
        frequency_hz=f[keep], ps=(s_dy / s_dd)[keep], loop=-(s_dc / s_du)[keep],
        coherence=coherence[keep],
        saturation_share=float(np.mean(np.abs(law_torque) >= torque_limit * (1 - 1e-12))))


def stepped_response(t: Array, d: Array, regulated: Array, law_torque: Array,
                     applied: Array, *, torque_limit: float,
                     stepped: Mapping[str, float]) -> MeasuredResponse:
    """Estimates of PS and L from a ``stepped`` component's dwells (its field values).

    Each dwell's settled second half is cut to whole periods of its tone, and every
    signal's Fourier coefficient at that frequency taken; ``coherence`` is the share of
    the regulated signal's (mean-removed) power at the tone.
    """
    t = np.asarray(t, dtype=float)
    fs = _uniform(t)
    freqs = stepped_frequencies(stepped)
    if freqs[-1] >= fs / 2:
        raise FrfError(f'stepped sine up to {freqs[-1]:g} Hz is at or above the Nyquist '
                       f'frequency {fs / 2:g} Hz of the samples')
    out_f, ps, loop, coh = [], [], [], []
    for k, f in enumerate(freqs):
        t0 = stepped['start'] + (k + 0.5) * stepped['dwell']
        cycles = math.floor(0.5 * stepped['dwell'] * f)
        if cycles < 1:
            raise FrfError(f'stepped sine at {f:.3g} Hz: half a dwell of {stepped["dwell"]:g} '
                           f's holds no whole period; lengthen the dwell')
        sel = (t >= t0 - 0.5 / fs) & (t < t0 + cycles / f - 0.5 / fs)
        if sel.sum() < 8:
            continue  # this dwell is not in the record
        tt = t[sel]
        e = np.exp(-2j * np.pi * f * tt)

        def coef(x: Array) -> complex:
            return complex(np.mean(np.asarray(x)[sel] * e))
        cd, cy = coef(d), coef(regulated)
        y = np.asarray(regulated)[sel]
        power = float(np.var(y))
        out_f.append(f)
        ps.append(cy / cd)
        loop.append(-coef(law_torque) / coef(applied))
        coh.append(min(1.0, 2 * abs(cy) ** 2 / power) if power > 0 else 0.0)
    if not out_f:
        raise FrfError('no dwell of the stepped sine lies in the record: record the whole '
                       'sweep (start + points x dwell)')
    return MeasuredResponse(np.array(out_f), np.array(ps), np.array(loop), np.array(coh),
                            float(np.mean(np.abs(law_torque) >= torque_limit * (1 - 1e-12))))


def agreement(measured: NDArray[np.complex128], predicted: NDArray[np.complex128],
              coherence: Array, *, min_coherence: float = 0.9) -> tuple[float, float, int]:
    """Largest magnitude (dB) and phase (deg) difference where coherence > min_coherence,
    and how many frequencies that is."""
    ok = coherence > min_coherence
    if not ok.any():
        return math.nan, math.nan, 0
    ratio = measured[ok] / predicted[ok]
    return (float(np.abs(20 * np.log10(np.abs(ratio))).max()),
            float(np.abs(np.degrees(np.angle(ratio))).max()), int(ok.sum()))


__all__ = ['FrfError', 'MeasuredResponse', 'agreement', 'h1_response', 'stepped_response']
