"""``irst analyze --frf``: the measured frequency response of a recorded sweep, overlaid
on the prediction of the same loop.

The bag gives the injected torque (``disturbance``), the states and the applied
torques (``joint_states``: state k carries the torque applied since state k-1). The
prediction is the sampled-data loop of :mod:`irst_ros.core.loops` at the operating
point the bag recorded (the mean pitch, roll and azimuth rate over the sweep), with
the gimbal and laws of the scenario that made the bag.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from irst_ros.analysis.figures import save, use_agg
from irst_ros.analysis.loops import LoopSetup
from irst_ros.bag.errors import BagError
from irst_ros.bag.reader import bag_namespace, info, read_joint_states
from irst_ros.core.disturbance import SWEEPS
from irst_ros.core.frf import (
    FrfError, MeasuredResponse, agreement, h1_response, stepped_response)
from irst_ros.core.linearize import OperatingPoint
from irst_ros.core.loops import broken_loop, linear_plant
from irst_ros.core.state import AXES
from irst_ros.core.inputs import DISTURBANCE_INPUT
from irst_ros.names import STATE_TOPIC, fqn

MARGIN_S = 3.0
"""Seconds of the record kept before and after the sweep: Welch's Hann windows taper the
ends of the record, and the sweep's ends must not sit under that taper."""

MIN_COHERENCE = 0.9
"""Where the comparison with the prediction counts (the issue's criterion)."""


@dataclass(frozen=True)
class SweepRecord:
    """The aligned samples of one swept axis (SI), shape (n,) each; see :func:`h1_response`."""

    axis: str
    t: np.ndarray
    d: np.ndarray
    regulated: np.ndarray
    law_torque: np.ndarray
    applied: np.ndarray
    op: OperatingPoint


def sweep_record(states: dict[str, np.ndarray], disturbance_t: np.ndarray,
                 disturbance: np.ndarray, setup: LoopSetup, axis: str | None = None,
                 window: tuple[float, float] | None = None) -> SweepRecord:
    """Align the injected torque with the states: d_k at t_k, applied torque from state
    k + 1's effort, the law's torque as applied - d (the injection is not limited).

    ``states``: t (n,), x (n, 6), effort (n, 3); ``disturbance``: (m, 3) at
    ``disturbance_t``. ``axis`` defaults to the one whose injection has the most power;
    ``window`` (s) to the sweep with :data:`MARGIN_S` either side (as far as the
    record goes), so that the response's decay after the sweep is in it too.
    """
    t, x, effort = states['t'], states['x'], states['effort']
    index = {round(v * 1e9): k for k, v in enumerate(t)}
    pairs = [(index[round(s * 1e9)], j) for j, s in enumerate(disturbance_t)
             if round(s * 1e9) in index and index[round(s * 1e9)] + 1 < len(t)]
    if len(pairs) < 16:
        raise FrfError('the bag holds no disturbance answers matching its states: record '
                       'a run with the disturbance node (scenario frf)')
    k = np.array([p[0] for p in pairs])
    d3 = disturbance[np.array([p[1] for p in pairs])]
    i = int(np.argmax((d3 ** 2).sum(axis=0))) if axis is None else AXES.index(axis)
    d = d3[:, i]
    if window is None:
        live = np.nonzero(d != 0.0)[0]
        if not live.size:
            raise FrfError(f'no torque was injected on {AXES[i]}: enable a sweep component '
                           f'({", ".join(SWEEPS)}) on it, or choose the axis that has one')
        window = (float(t[k[live[0]]]) - MARGIN_S, float(t[k[live[-1]]]) + MARGIN_S)
    sel = (t[k] >= window[0]) & (t[k] <= window[1])
    k, d = k[sel], d[sel]
    applied = effort[k + 1, i]
    regulated = x[k, i] if setup.laws[i].law == 'position_pd' else x[k, 3 + i]
    op = OperatingPoint(theta=float(np.mean(x[k, 1])), phi=float(np.mean(x[k, 2])),
                        omega=float(np.mean(x[k, 3])))
    return SweepRecord(AXES[i], t[k], d, regulated, applied - d, applied, op)


def predicted(setup: LoopSetup, axis: str, op: OperatingPoint, frequency_hz: np.ndarray,
              *, coupled: bool = True) -> dict[str, np.ndarray]:
    """The sampled-data loop's L and PS = P / (1 + L) at ``frequency_hz``, at ``op``."""
    w = 2 * np.pi * np.asarray(frequency_hz)
    plant = linear_plant(setup.gimbal, op, model=setup.model, coupled=coupled,
                         hardware=setup.hardware)
    kw = dict(model=setup.model, period=setup.period, delay_periods=setup.delay_periods,
              coupled=coupled, plant=plant)
    L = broken_loop(setup.gimbal, op, setup.laws, axis, **kw).siso_response(w)
    P = broken_loop(setup.gimbal, op, setup.laws, axis, measured=True, **kw).siso_response(w)
    return {'loop': L, 'ps': P / (1.0 + L)}


def measure(rec: SweepRecord, setup: LoopSetup, torque_limit: float, *,
            band_hz: tuple[float, float] | None = None,
            stepped: dict[str, float] | None = None) -> MeasuredResponse:
    """H1 (or stepped-sine) estimates of the record over ``band_hz`` (the sweep's band;
    by default every line the injection excites, below 0.45 of the sample rate)."""
    if stepped is not None:
        return stepped_response(rec.t, rec.d, rec.regulated, rec.law_torque, rec.applied,
                                torque_limit=torque_limit, stepped=stepped)
    return h1_response(rec.t, rec.d, rec.regulated, rec.law_torque, rec.applied,
                       torque_limit=torque_limit,
                       band_hz=band_hz or (0.0, 0.45 / setup.period))


def write_frf_report(bag: Path, out: Path, setup: LoopSetup, torque_limit: float, *,
                     axis: str | None = None, band_hz: tuple[float, float] | None = None,
                     stepped: dict[str, float] | None = None,
                     namespace: str | None = None) -> dict[str, Any]:
    """Write ``frf.png``, ``frf.md`` and ``frf.json`` into ``out``; return the figures.
    ``namespace``: the stack's in the bag (default: the one it recorded)."""
    plt = use_agg()
    names = {name for name, _, _ in info(bag).topics}
    ns = namespace if namespace is not None else bag_namespace(bag)
    for topic in (fqn(STATE_TOPIC, ns), fqn(DISTURBANCE_INPUT, ns)):
        if topic not in names:
            raise BagError(f'{bag} has no {topic}: a frequency response needs the states and '
                           f'the injected torque; record a run of scenario frf')
    states = read_joint_states(bag, namespace=ns)
    dist = read_joint_states(bag, DISTURBANCE_INPUT, namespace=ns)
    rec = sweep_record(states, dist['t'], dist['effort'], setup, axis)
    m = measure(rec, setup, torque_limit, band_hz=band_hz, stepped=stepped)
    pred = predicted(setup, rec.axis, rec.op, m.frequency_hz)
    siso = predicted(setup, rec.axis, rec.op, m.frequency_hz, coupled=False)
    ps_db, ps_deg, n_ok = agreement(m.ps, pred['ps'], m.coherence,
                                    min_coherence=MIN_COHERENCE)
    l_db, l_deg, _ = agreement(m.loop, pred['loop'], m.coherence, min_coherence=MIN_COHERENCE)
    unit = 'rad' if setup.laws[AXES.index(rec.axis)].law == 'position_pd' else 'rad/s'
    fig, (a_mag, a_ph, a_coh) = plt.subplots(3, 1, figsize=(8, 8), sharex=True,
                                             gridspec_kw={'height_ratios': [3, 2, 1]})
    f = m.frequency_hz
    for label, y, style in (('measured PS', m.ps, 'o'), ('predicted PS', pred['ps'], '-'),
                            ('measured L', m.loop, 's'), ('predicted L', pred['loop'], '-'),
                            ('predicted L, SISO', siso['loop'], ':')):
        kw = dict(ms=3, lw=0, alpha=0.6) if style in 'os' else dict(lw=1.2)
        a_mag.semilogx(f, 20 * np.log10(np.abs(y)), style, label=label, **kw)
        a_ph.semilogx(f, np.degrees(np.angle(y)), style, label=label, **kw)
    a_coh.semilogx(f, m.coherence, 'k.', ms=3)
    a_coh.axhline(MIN_COHERENCE, color='r', lw=0.5)
    a_mag.set_ylabel('dB')
    a_ph.set_ylabel('deg')
    a_coh.set_ylabel('coherence')
    a_coh.set_xlabel('frequency (Hz)')
    a_mag.set_title(f'{rec.axis}: measured and predicted (PS: N m -> {unit}; L: loop)\n'
                    f'saturation share {100 * m.saturation_share:.1f} %')
    a_mag.legend(fontsize=7)
    save(fig, out / 'frf.png', dpi=100)
    figures = {'axis': rec.axis, 'points': int(f.size), 'coherent_points': n_ok,
               'band_hz': [float(f[0]), float(f[-1])],
               'ps_max_error_db': ps_db, 'ps_max_error_deg': ps_deg,
               'loop_max_error_db': l_db, 'loop_max_error_deg': l_deg,
               'saturation_share': m.saturation_share,
               'operating_point': {'theta': rec.op.theta, 'phi': rec.op.phi,
                                   'omega': rec.op.omega}}
    (out / 'frf.json').write_text(json.dumps(figures, indent=1))
    np.savez_compressed(out / 'frf.npz', frequency_hz=f, ps=m.ps, loop=m.loop,
                        coherence=m.coherence, predicted_ps=pred['ps'],
                        predicted_loop=pred['loop'])
    linear = (n_ok > 0 and ps_db <= 1.0 and ps_deg <= 5.0)
    verdict = ('agrees with the linear prediction within 1 dB and 5 deg wherever coherence '
               f'exceeds {MIN_COHERENCE}' if linear else
               'departs from the linear prediction' + (
                   f' (the motor saturated {100 * m.saturation_share:.1f} % of the time: '
                   'reduce the sweep amplitude for a linear measurement)'
                   if m.saturation_share > 0 else ''))
    lines = [f'# Frequency response of {rec.axis}', '',
             f'{f.size} frequencies from {f[0]:.3g} to {f[-1]:.3g} Hz, {n_ok} with coherence '
             f'> {MIN_COHERENCE}; operating point pitch {rec.op.theta:.3g} rad, roll '
             f'{rec.op.phi:.3g} rad, azimuth rate {rec.op.omega:.4g} rad/s.', '',
             f'The measurement {verdict}.', '',
             '| response | largest error (dB) | largest error (deg) |', '|---|---|---|',
             f'| PS (injected torque -> {unit}) | {ps_db:.3g} | {ps_deg:.3g} |',
             f'| L (return ratio) | {l_db:.3g} | {l_deg:.3g} |', '',
             f'Saturation share of the {rec.axis} motor: {100 * m.saturation_share:.2f} %.',
             '', '![frf](frf.png)', '']
    (out / 'frf.md').write_text('\n'.join(lines))
    return figures


def stepped_values(scenario_values: dict[str, Any], axis: str) -> dict[str, float] | None:
    """The ``stepped`` component's fields of ``axis`` if it is enabled, else None."""
    prefix = f'{axis}.stepped.'
    if not scenario_values.get(f'{prefix}enabled'):
        return None
    return {k[len(prefix):]: float(v) for k, v in scenario_values.items()
            if k.startswith(prefix) and k != f'{prefix}enabled'}


__all__ = ['MIN_COHERENCE', 'SweepRecord', 'measure', 'predicted', 'stepped_values',
           'sweep_record', 'write_frf_report']
