"""Metrics and a report (Markdown with PNG plots) for one or more runs of a scenario."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from irst_ros.analysis.figures import save, use_agg
from irst_ros.core.metrics import (
    URAD, envelope_rate, los_spectrum, rms, settling_time, stick_slip)
from irst_ros.core.monitor_status import MonitorStatus
from irst_ros.core.state import ANGLE, AXES, RATE
from irst_ros.errors import IrstError


def load_record(path: Path) -> dict[str, np.ndarray]:
    """Return the arrays of a ``run.npz`` (t (n,), x (n, 6), effort (n, 3), eigenvalues)."""
    try:
        with np.load(path) as data:
            return {k: data[k] for k in data.files}
    except (OSError, ValueError) as exc:
        raise IrstError(f'{path} is not a run record: {exc}') from None


def metrics(rec: dict[str, np.ndarray], rate_setpoint: float | None,
            setpoints: dict[str, float] | None = None) -> dict[str, float]:
    """Return the run's figures: rates (1/s), RMS and peaks (rad, N m), settling (s), and
    the line-of-sight error of pitch and roll against their ``setpoints`` (rad; default
    0) in microradians over the last three quarters."""
    t, x, effort = rec['t'], rec['x'], rec['effort']
    if t.size < 2:
        raise IrstError('the run recorded fewer than two states')
    late = t >= t[0] + 0.25 * (t[-1] - t[0])
    out: dict[str, float] = {
        'duration_s': float(t[-1] - t[0]), 'states': float(t.size),
        'azimuth_rate_final': float(np.mean(x[-max(1, t.size // 10):, RATE['azimuth']])),
    }
    for name, col in ((a, ANGLE[a]) for a in ('pitch', 'roll')):
        out[f'{name}_rms'] = rms(x[late, col])
        out[f'{name}_peak'] = float(np.abs(x[late, col]).max())
        out[f'{name}_envelope_rate'] = envelope_rate(t, x[:, col])
        error = x[late, col] - (setpoints or {}).get(name, 0.0)
        out[f'{name}_los_rms_urad'] = rms(error) / URAD
        out[f'{name}_los_peak_urad'] = float(np.abs(error).max()) / URAD
    for i, axis in enumerate(AXES):
        out[f'{axis}_torque_rms'] = rms(effort[1:, i])
        out[f'{axis}_torque_peak'] = float(np.abs(effort[1:, i]).max())
    if rate_setpoint:
        out['azimuth_rate_error_rms'] = rms(x[late, RATE['azimuth']] - rate_setpoint)
        out['azimuth_settling_1pct_s'] = settling_time(t, x[:, RATE['azimuth']], rate_setpoint,
                                                       0.01 * abs(rate_setpoint))
    return out


def plot_run(rec: dict[str, np.ndarray], title: str, path: Path) -> Path:
    """Write q2 and q3 over time (as the paper's figures 2-7) and the azimuth rate."""
    plt = use_agg()
    t, x = rec['t'], rec['x']
    fig, axes = plt.subplots(3, 1, figsize=(7, 6.5), sharex=True)
    axes[0].plot(t, np.degrees(x[:, ANGLE['pitch']]), color='tab:blue')
    axes[0].set_ylabel('pitch q2 (deg)')
    axes[1].plot(t, np.degrees(x[:, ANGLE['roll']]), color='tab:red')
    axes[1].set_ylabel('roll q3 (deg)')
    axes[2].plot(t, x[:, RATE['azimuth']], color='tab:green')
    axes[2].set_ylabel("azimuth q1' (rad/s)")
    axes[2].set_xlabel('simulated time (s)')
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return save(fig, path, title=title, margins=dict(left=0.13, right=0.97, bottom=0.08,
                                                     top=0.93, hspace=0.12))


def plot_los(rec: dict[str, np.ndarray], setpoints: dict[str, float] | None, title: str,
             path: Path) -> Path | None:
    """Write the pitch and roll line-of-sight error's PSD and cumulative RMS (µrad) over
    the last three quarters of the run; None when it is too short for a spectrum."""
    t, x = rec['t'], rec['x']
    late = t >= t[0] + 0.25 * (t[-1] - t[0])
    if late.sum() < 64:
        return None
    plt = use_agg()
    fig, (a_psd, a_cum) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    span = float(t[late][-1] - t[late][0])
    for name, col, color in (('pitch', 1, 'tab:blue'), ('roll', 2, 'tab:red')):
        error = x[late, col] - (setpoints or {}).get(name, 0.0)
        if not np.any(error):   # held exactly (a stuck axis): nothing to draw on log axes
            a_cum.plot([], [], color=color, label=f'{name}: exactly 0 (held)')
            continue
        f, psd, cum = los_spectrum(t[late], error, segment_s=min(4.0, span / 2))
        a_psd.loglog(f[1:], psd[1:] / URAD ** 2, color=color, label=name)
        a_cum.semilogx(f[1:], cum[1:] / URAD, color=color,
                       label=f'{name}: {cum[-1] / URAD:.4g} µrad RMS')
    a_psd.set_ylabel('PSD (µrad²/Hz)')
    a_cum.set_ylabel('cumulative RMS (µrad)')
    a_cum.set_xlabel('frequency (Hz)')
    for a in (a_psd, a_cum):
        a.grid(True, alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=8)
    return save(fig, path, title=f'{title}: line-of-sight error',
                margins=dict(left=0.12, right=0.97, bottom=0.09, top=0.92, hspace=0.15))


def friction_metrics(rec: dict[str, np.ndarray], friction: dict[str, np.ndarray] | None,
                     rate_setpoint: float | None, axes: Sequence[str] | None = None
                     ) -> dict[str, dict[str, float]]:
    """Per axis with friction, :func:`irst_ros.core.metrics.stick_slip` over the last
    three quarters of the run, and for a rate-held azimuth its rate error (rad/s, RMS
    and peak). ``friction``: the plant's ``friction`` topic as read from the bag (t (m,),
    effort (m, 3)), aligned to the states by stamp. ``axes``: those with friction; by
    default those that ever stuck or felt a friction torque."""
    t, x = rec['t'], rec['x']
    late = t >= t[0] + 0.25 * (t[-1] - t[0])
    torque = None
    if friction is not None and friction['t'].size:
        torque = _aligned(rec, friction, 'effort')
    out: dict[str, dict[str, float]] = {}
    for i, axis in enumerate(AXES):
        f_axis = None if torque is None else torque[late, i]
        if axes is not None:
            has = axis in axes
        else:
            has = bool(np.any(x[:, 3 + i] == 0.0)) or (
                torque is not None and bool(np.nanmax(np.abs(torque[:, i])) > 0.0))
        if not has:
            continue
        keep = np.ones(int(late.sum()), dtype=bool) if f_axis is None else np.isfinite(f_axis)
        figures = stick_slip(t[late][keep], x[late, 3 + i][keep],
                             None if f_axis is None else f_axis[keep])
        if axis == 'azimuth' and rate_setpoint:
            error = x[late, RATE['azimuth']] - rate_setpoint
            figures['rate_error_rms'] = rms(error)
            figures['rate_error_peak'] = float(np.abs(error).max())
        out[axis] = figures
    return out


def plot_friction(rec: dict[str, np.ndarray], friction: dict[str, np.ndarray] | None,
                  rate_setpoint: float | None, title: str, path: Path) -> Path:
    """Write the azimuth rate against its setpoint with the stuck spans shaded, and the
    friction torque of every axis (N m) when the bag holds it."""
    plt = use_agg()
    t, x = rec['t'], rec['x']
    rows = 2 if friction is not None and friction['t'].size else 1
    fig, axes = plt.subplots(rows, 1, figsize=(8, 3 + 2.5 * (rows - 1)), sharex=True,
                             squeeze=False)
    a_rate = axes[0, 0]
    a_rate.plot(t, x[:, RATE['azimuth']], color='tab:blue', lw=0.8, label='azimuth rate')
    if rate_setpoint:
        a_rate.axhline(rate_setpoint, color='k', lw=0.8, ls='--', label='setpoint')
    stuck = x[:, RATE['azimuth']] == 0.0
    a_rate.fill_between(t, 0, 1, where=stuck, transform=a_rate.get_xaxis_transform(),
                        color='tab:red', alpha=0.15, lw=0, label='azimuth stuck')
    a_rate.set_ylabel('rate (rad/s)')
    a_rate.legend(fontsize=8, loc='upper right')
    if rows == 2:
        a_f = axes[1, 0]
        for i, (axis, color) in enumerate(zip(AXES,
                                              ('tab:blue', 'tab:green', 'tab:red'))):
            a_f.plot(friction['t'], friction['effort'][:, i], color=color, lw=0.8, label=axis)
        a_f.set_ylabel('friction torque (N m)')
        a_f.legend(fontsize=8, loc='upper right')
    axes[-1, 0].set_xlabel('t (s)')
    for a in axes[:, 0]:
        a.grid(True, alpha=0.3)
    return save(fig, path, title=f'{title}: friction')


SHARE_FIGURES = (('rate_error_rms_azimuth', 'azimuth rate error RMS', 'rad/s'),
                 ('los_rms_pitch', 'pitch LOS error RMS', 'rad'),
                 ('los_rms_roll', 'roll LOS error RMS', 'rad'))
"""The figures the friction section sets beside the same run without friction."""


def friction_shares(with_friction: dict[str, float], without: dict[str, float]
                    ) -> dict[str, dict[str, float]]:
    """``{figure: {with_friction, without, share}}`` for each of SHARE_FIGURES the run has
    (a finite figure); ``share`` = (with - without) / with, NaN where with is 0."""
    return {key: {'with_friction': with_friction[key], 'without': without[key],
                  'share': ((with_friction[key] - without[key]) / with_friction[key]
                            if with_friction[key] > 0 else math.nan)}
            for key, _, _ in SHARE_FIGURES if math.isfinite(with_friction.get(key, math.nan))}


def friction_section(rec: dict[str, np.ndarray], friction: dict[str, np.ndarray] | None,
                     rate_setpoint: float | None, title: str, directory: Path,
                     base: Path, axes: Sequence[str] | None = None,
                     shares: dict[str, dict[str, float]] | None = None
                     ) -> tuple[list[str], dict[str, dict[str, float]]]:
    """The report's friction lines (plot in ``directory``, linked relative to ``base``)
    and their figures (``axes``: as :func:`friction_metrics` takes them). ``shares``:
    :func:`friction_shares` of the run, for a table of friction's share of its errors."""
    figures = friction_metrics(rec, friction, rate_setpoint, axes)
    png = plot_friction(rec, friction, rate_setpoint, title, directory / 'friction.png')
    names = sorted({k for v in figures.values() for k in v}, key=FRICTION_FIELDS.index)
    lines = ['### Friction', '',
             'Over the last three quarters. An axis with friction is stuck where its rate is '
             "exactly 0; a slip is a breakaway from stuck. The stability monitor's "
             'eigenvalues and margins leave Coulomb friction and stiction out (they are not '
             'linear); the viscous damping c is in them.', '',
             f'![friction]({png.relative_to(base)})', '',
             '| axis | ' + ' | '.join(names) + ' |', '|---|' + '---|' * len(names)]
    lines += [f'| {a} | ' + ' | '.join(_fmt(v.get(k, math.nan)) for k in names) + ' |'
              for a, v in figures.items()]
    if shares is not None:
        lines += ['', "Friction's share of the tracking error: the run as recorded, beside "
                  "the same run re-simulated by the core's stack loop with the friction set "
                  "to 0 (the plant's own integrator, the same laws and disturbances; with "
                  "friction it equals the stack's run to the bit).", '',
                  "| figure | with friction | without | friction's share |", '|---|---|---|---|']
        lines += [f'| {name} ({unit}) | {_fmt(shares[key]["with_friction"])} | '
                  f'{_fmt(shares[key]["without"])} | '
                  + (f'{100 * shares[key]["share"]:.1f} % |'
                     if math.isfinite(shares[key]['share']) else '— |')
                  for key, name, unit in SHARE_FIGURES if key in shares]
    return lines + [''], figures


FRICTION_FIELDS = ('stuck_share', 'slips', 'stick_slip_hz', 'friction_rms', 'friction_peak',
                   'friction_work_j', 'rate_error_rms', 'rate_error_peak')
"""The friction table's columns, in order (units in :func:`friction_metrics`)."""


def _aligned(rec: dict[str, np.ndarray], other: dict[str, np.ndarray], key: str
             ) -> np.ndarray:
    """``other[key]`` (m, ...) at the states' stamps (n, ...), NaN where it has none."""
    ns = np.round(rec['t'] * 1e9).astype(np.int64)
    at = {v: i for i, v in enumerate(np.round(other['t'] * 1e9).astype(np.int64))}
    rows = np.array([at.get(v, -1) for v in ns])
    got = other[key][np.maximum(rows, 0)].astype(float)
    got[rows < 0] = np.nan
    return got


def sensor_metrics(rec: dict[str, np.ndarray], measured: dict[str, np.ndarray],
                   truth: dict[str, np.ndarray] | None = None) -> dict[str, dict[str, float]]:
    """Per axis, over the last three quarters: what the gyro and the encoder read against
    the truth, RMS and peak (rad/s, rad), and the gyro error's mean (its bias, rad/s).
    ``measured``: the plant's ``measured/joint_states`` as read from the bag (t, x);
    ``truth``: what they measure, by default the states (on a moving base, the line of
    sight in inertial space)."""
    t = rec['t']
    x = rec['x'] if truth is None else _aligned(rec, truth, 'x')
    late = t >= t[0] + 0.25 * (t[-1] - t[0])
    seen = _aligned(rec, measured, 'x')
    out: dict[str, dict[str, float]] = {}
    for i, axis in enumerate(AXES):
        rate_error = (seen[:, 3 + i] - x[:, 3 + i])[late]
        angle_error = (seen[:, i] - x[:, i])[late]
        rate_error, angle_error = rate_error[np.isfinite(rate_error)], \
            angle_error[np.isfinite(angle_error)]
        out[axis] = {'gyro_error_rms': rms(rate_error),
                     'gyro_error_peak': float(np.abs(rate_error).max()),
                     'gyro_error_mean': float(np.mean(rate_error)),
                     'encoder_error_rms': rms(angle_error),
                     'encoder_error_peak': float(np.abs(angle_error).max())}
    return out


SENSOR_FIELDS = ('gyro_error_rms', 'gyro_error_peak', 'gyro_error_mean', 'encoder_error_rms',
                 'encoder_error_peak')
"""The sensor table's columns, in order (units in :func:`sensor_metrics`)."""


def sensor_section(rec: dict[str, np.ndarray], measured: dict[str, np.ndarray],
                   title: str, directory: Path, base: Path,
                   truth: dict[str, np.ndarray] | None = None,
                   noise_jitter: tuple[float, float] | None = None
                   ) -> tuple[list[str], dict[str, dict[str, float]]]:
    """The report's sensor lines: the table of :func:`sensor_metrics`, the gyro error's
    amplitude spectral density (``sensors.png`` in ``directory``), and with
    ``noise_jitter`` (pitch, roll RMS, rad, of :func:`irst_ros.core.loops.noise_jitter`)
    the share of the line-of-sight error the gyro noise alone explains."""
    plt = use_agg()
    from scipy.signal import welch
    figures = sensor_metrics(rec, measured, truth)
    t = rec['t']
    x = rec['x'] if truth is None else _aligned(rec, truth, 'x')
    late = t >= t[0] + 0.25 * (t[-1] - t[0])
    seen = _aligned(rec, measured, 'x')
    fs = 1.0 / float(np.median(np.diff(t)))
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for i, (axis, color) in enumerate(zip(AXES,
                                          ('tab:blue', 'tab:green', 'tab:red'))):
        error = (seen[:, 3 + i] - x[:, 3 + i])[late]
        error = error[np.isfinite(error)]
        if error.size < 256 or not np.any(error):
            continue
        f, psd = welch(error - error.mean(), fs=fs, nperseg=min(4096, error.size // 4))
        ax.loglog(f[1:], np.sqrt(psd[1:]), color=color, lw=0.8, label=axis)
    ax.set_xlabel('frequency (Hz)')
    ax.set_ylabel('gyro error ASD (rad/s/√Hz)')
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    png = save(fig, directory / 'sensors.png',
               title=f'{title}: what the gyros read, less the true rate')
    lines = ['### Sensors', '',
             'The loops closed on `measured/joint_states` (gyro rates, encoder angles). '
             'Against the truth (`joint_states`; on a moving base the line of sight in '
             'inertial space, `inertial/joint_states`), over the last three quarters; the gyro '
             'error includes its lag and delay. The line-of-sight error above is the true '
             "angle's. The loop analysis (the margins above, the monitor, the gain gates) "
             "includes the gyro's lag and delay; noise, bias and the encoder's counts are "
             'left out.', '',
             f'![gyro error spectrum]({png.relative_to(base)})', '',
             '| axis | ' + ' | '.join(SENSOR_FIELDS) + ' |', '|---|' + '---|' * len(SENSOR_FIELDS)]
    lines += [f'| {a} | ' + ' | '.join(_fmt(v[k]) for k in SENSOR_FIELDS) + ' |'
              for a, v in figures.items()]
    if noise_jitter is not None:
        late = t >= t[0] + 0.25 * (t[-1] - t[0])
        total = [rms(x[late, ANGLE['pitch']]), rms(x[late, ANGLE['roll']])]
        lines += ['', f'The gyro noise alone, through the linear loop (lags and delay '
                  f'included), accounts for {noise_jitter[0] / URAD:.4g} µrad RMS of pitch '
                  f'and {noise_jitter[1] / URAD:.4g} of roll; the line of sight moved '
                  f'{total[0] / URAD:.4g} and {total[1] / URAD:.4g} µrad RMS. The rest is '
                  f'the bias and its walk, the counts, and what else moves the loop.']
        figures['noise_jitter'] = {'pitch_rms_rad': noise_jitter[0],
                                   'roll_rms_rad': noise_jitter[1]}
    return lines + [''], figures


def _base_series(rec: dict[str, np.ndarray], inertial: dict[str, np.ndarray],
                 base: dict[str, np.ndarray], setpoints: dict[str, float] | None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, float]]:
    """The states kept (last three quarters, both topics present), the line of sight
    and the base motion at every state, the line of sight of pitch and roll locked to
    the base at their setpoints at the kept states, and the setpoints (rad)."""
    from irst_ros.core.base import los_attitudes
    t, x = rec['t'], rec['x']
    late = t >= t[0] + 0.25 * (t[-1] - t[0])
    los, motion = _aligned(rec, inertial, 'x'), _aligned(rec, base, 'x')
    keep = late & np.all(np.isfinite(los), axis=1) & np.all(np.isfinite(motion), axis=1)
    sp = {'pitch': 0.0, 'roll': 0.0, **(setpoints or {})}
    locked = np.column_stack([x[:, ANGLE['azimuth']], np.full(t.size, sp['pitch']),
                              np.full(t.size, sp['roll'])])
    return keep, los, motion, los_attitudes(motion[keep, :3], locked[keep]), sp


def base_metrics(rec: dict[str, np.ndarray], inertial: dict[str, np.ndarray],
                 base: dict[str, np.ndarray], setpoints: dict[str, float] | None,
                 rate_setpoint: float | None) -> dict[str, float]:
    """A moving base's figures over the last three quarters: the line of sight's error
    in inertial space (elevation and roll against their setpoints, µrad RMS and peak);
    the same for a line of sight whose pitch and roll were locked to the base at their
    setpoints ("free"); the isolation, 20 log10 of the two RMS (dB); the base's RMS
    angles (rad); and with a rate-held azimuth the heading rate's error (rad/s RMS).
    ``inertial``, ``base``: the plant's topics as read from the bag (t, x)."""
    from irst_ros.core.base import BASE_AXES
    keep, los, motion, free, sp = _base_series(rec, inertial, base, setpoints)
    out: dict[str, float] = {}
    for name, col, key in (('elevation', 1, 'pitch'), ('roll', 2, 'roll')):
        error, free_error = los[keep, col] - sp[key], free[:, col] - sp[key]
        out[f'los_{name}_rms_urad'] = rms(error) / URAD
        out[f'los_{name}_peak_urad'] = float(np.abs(error).max()) / URAD
        out[f'free_{name}_rms_urad'] = rms(free_error) / URAD
        out[f'isolation_{name}_db'] = 20.0 * math.log10(rms(error) / rms(free_error))
    for i, axis in enumerate(BASE_AXES):
        out[f'base_{axis}_rms_rad'] = rms(motion[keep, i])
    if rate_setpoint:
        out['heading_rate_error_rms'] = rms(los[keep, 3] - rate_setpoint)
    return out


def base_section(rec: dict[str, np.ndarray], inertial: dict[str, np.ndarray],
                 base: dict[str, np.ndarray], setpoints: dict[str, float] | None,
                 rate_setpoint: float | None, title: str, directory: Path, root: Path
                 ) -> tuple[list[str], dict[str, float]]:
    """The report's moving-base lines: :func:`base_metrics` and ``isolation.png`` (in
    ``directory``): the line of sight's error spectrum beside the free one's, and
    their ratio against frequency."""
    plt = use_agg()
    from scipy.signal import welch

    figures = base_metrics(rec, inertial, base, setpoints, rate_setpoint)
    t = rec['t']
    keep, los, _, free, sp = _base_series(rec, inertial, base, setpoints)
    fs = 1.0 / float(np.median(np.diff(t)))
    span = float(t[keep][-1] - t[keep][0])
    nper = max(64, min(int(fs * min(20.0, span / 2)), int(keep.sum())))
    fig, (a_asd, a_iso) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for name, col, key, color in (('elevation', 1, 'pitch', 'tab:blue'),
                                  ('roll', 2, 'roll', 'tab:red')):
        f, held = welch(los[keep, col] - sp[key], fs=fs, nperseg=nper)
        _, loose = welch(free[:, col] - sp[key], fs=fs, nperseg=nper)
        a_asd.loglog(f[1:], np.sqrt(held[1:]) / URAD, color=color, label=f'{name}, held')
        a_asd.loglog(f[1:], np.sqrt(loose[1:]) / URAD, color=color, ls=':',
                     label=f'{name}, locked to the base')
        # Only where the base moves the free line of sight (not its spectral floor).
        moved = loose[1:] >= 1e-8 * loose[1:].max()
        with np.errstate(divide='ignore', invalid='ignore'):
            a_iso.semilogx(f[1:][moved], 10.0 * np.log10(held[1:][moved] / loose[1:][moved]),
                           color=color, lw=0.8,
                           label=f'{name}: {figures[f"isolation_{name}_db"]:.1f} dB RMS')
    a_asd.set_ylabel('LOS error ASD (µrad/√Hz)')
    a_iso.set_ylabel('isolation (dB)')
    a_iso.set_xlabel('frequency (Hz)')
    for a in (a_asd, a_iso):
        a.grid(True, alpha=0.3)
        a.legend(fontsize=8)
    png = save(fig, directory / 'isolation.png',
               title=f'{title}: line of sight in inertial space')
    lines = ['### Moving base', '',
             'The line of sight in inertial space (`inertial/joint_states`: elevation and '
             'roll of the camera), over the last three quarters, beside a line of sight '
             'whose pitch and roll were locked to the base at their setpoints; the '
             'isolation is the ratio of the two. The stability monitor linearizes about a '
             "fixed base: the base's motion is a disturbance to it.", '',
             f'![isolation]({png.relative_to(root)})', '', '| figure | value |', '|---|---|']
    lines += [f'| {k} | {_fmt(v)} |' for k, v in figures.items()]
    return lines + [''], figures


def motor_metrics(rec: dict[str, np.ndarray], currents: dict[str, np.ndarray],
                  current_limit: Sequence[float]) -> dict[str, dict[str, float]]:
    """Per axis over the last three quarters: the motor current's RMS and peak (A) and
    the share of states at the current limit (``current_limit`` (3,) A; 0: none, share
    nan). ``currents``: the plant's ``motor/current`` as read from the bag (t, effort)."""
    t = rec['t']
    late = t >= t[0] + 0.25 * (t[-1] - t[0])
    i_all = _aligned(rec, currents, 'effort')
    out: dict[str, dict[str, float]] = {}
    for k, axis in enumerate(AXES):
        i = i_all[late, k]
        i = i[np.isfinite(i)]
        limit = float(current_limit[k])
        out[axis] = {'current_rms_a': rms(i), 'current_peak_a': float(np.abs(i).max()),
                     'at_current_limit_share': (float(np.mean(np.abs(i) >= limit * (1 - 1e-12)))
                                                if limit > 0 else math.nan)}
    return out


def motor_section(rec: dict[str, np.ndarray], currents: dict[str, np.ndarray],
                  current_limit: Sequence[float]) -> tuple[list[str], dict[str, dict[str, float]]]:
    """The report's motor lines: the table of :func:`motor_metrics`."""
    figures = motor_metrics(rec, currents, current_limit)
    names = ('current_rms_a', 'current_peak_a', 'at_current_limit_share')
    lines = ['### Motor', '', 'The motor currents (`motor/current`), over the last three '
             'quarters. The loop analysis (the margins above, the monitor, the gain gates) '
             "includes the current loop's lag; the current limit is left out.", '',
             '| axis | ' + ' | '.join(names) + ' |', '|---|' + '---|' * len(names)]
    lines += [f'| {a} | ' + ' | '.join(_fmt(v[k]) for k in names) + ' |'
              for a, v in figures.items()]
    return lines + [''], figures


MONITOR_ROWS = ('max_real', 'predicted_rate.pitch', 'observed_rate.pitch',
                'predicted_rate.roll', 'observed_rate.roll', 'sampled_max_rate',
                'lyapunov_min_eig_P', 'pitch_stiffness_eq21', 'decoupling_residual_eq23',
                'paper_eq33_gap', 'operating_point.theta', 'operating_point.phi',
                'operating_point.omega')
"""The monitor's figures a report shows, in this order (units in the monitor's docs)."""


def monitor_table(status: MonitorStatus, rec: dict[str, np.ndarray]) -> list[str]:
    """The monitor's last status as a markdown table: verdict, cases, the figures of
    :data:`MONITOR_ROWS`, the last live eigenvalues (``rec``) and eq 33's."""
    lines = ['| monitor | value |', '|---|---|', f'| verdict | {status.verdict} |']
    lines += [f'| case.{a} | {c} |' for a, c in zip(AXES, status.cases or ())]
    lines += [f'| {k} | {_fmt(status.figures[k])} |' for k in MONITOR_ROWS
              if k in status.figures]
    eig = rec.get('eigenvalues')
    if eig is not None and eig.size:
        n = eig.shape[1] // 2
        lines.append(f'| eigenvalues | {_complex_text(eig[-1, :n] + 1j * eig[-1, n:])} |')
    if status.paper_eq33_eigenvalues is not None:
        lines.append(f'| paper_eq33_eigenvalues | '
                     f'{_complex_text(status.paper_eq33_eigenvalues)} |')
    return lines


def _complex_text(values: np.ndarray) -> str:
    return ', '.join(f'{z.real:.4g}{z.imag:+.4g}j' for z in values if np.isfinite(z))


def plot_eigenvalues(rec: dict[str, np.ndarray], paper: np.ndarray | None,
                     path: Path) -> Path | None:
    """Write the monitor's eigenvalues in the complex plane over the run, and eq 33's
    (``paper``: 1/s, complex, or None)."""
    eig = rec.get('eigenvalues')
    if eig is None or eig.size == 0:
        return None
    plt = use_agg()
    n = eig.shape[1] // 2
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    shown = eig[::max(1, eig.shape[0] // 400)]
    # One collection of every point (not one per sample: 400 collections drew 4x slower),
    # coloured by its sample's time.
    ax.scatter(shown[:, :n].ravel(), shown[:, n:].ravel(), s=6, cmap='viridis',
               c=np.repeat(np.linspace(0.0, 1.0, shown.shape[0]), n), vmin=0.0, vmax=1.0)
    ax.scatter(eig[-1, :n], eig[-1, n:], s=40, facecolors='none', edgecolors='k',
               label='live linearization (end)')
    if paper is not None:
        ax.scatter(paper.real, paper.imag, marker='x', color='tab:red', s=50,
                   label='paper eq 33')
    ax.axvline(0.0, color='grey', lw=0.8)
    ax.set_xlabel('real part (1/s)')
    ax.set_ylabel('imaginary part (rad/s)')
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    return save(fig, path, title='closed-loop eigenvalues (colour: time)',
                margins=dict(left=0.15, right=0.97, bottom=0.11, top=0.92))


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return 'n/a' if math.isnan(v) else f'{v:.5g}'
    return str(v)


def _loops_section(loops: Path, margins: Any, directory: Path) -> list[str]:
    """The plan's margins (an AxisMargins) and the Bode and Nyquist plots ``irst loops``'
    report wrote into ``loops``."""
    from irst_ros.analysis.loops import margins_table
    rel = loops.relative_to(directory)
    return ["## Loops (the plan's linearization at the scenario's operating point)", '',
            *margins_table(margins), '', f'Coupling and what it changes: '
            f'[{rel}/report.md]({rel}/report.md); `irst loops` adds the gang of four, the '
            f"MIMO view and python-control's figures.", '', f'![bode]({rel}/bode.png)', '',
            f'![nyquist]({rel}/nyquist.png)', '']


STEP_FIELDS = ('initial', 'target', 'rise_time_s', 'overshoot_pct', 'settling_time_s',
               'steady_state_error')
"""Figures of one step response (units of the stepped quantity; times in s)."""


def step_metrics(rec: dict[str, np.ndarray], targets: dict[str, tuple[int, float]]
                 ) -> dict[str, dict[str, float]]:
    """Rise time (10-90 %), overshoot, settling time (2 %) and steady-state error of each
    stepped axis, by python-control's ``step_info`` on the recorded response (nan where
    the response never reaches 90 % of the step in the run).

    ``targets``: ``{axis: (state column, target)}``; the step is from the recorded
    initial value to the target, at the start of the run.
    """
    import control
    t, x = rec['t'], rec['x']
    out = {}
    for axis, (col, target) in targets.items():
        y = x[:, col]
        y0 = float(y[0])
        if target == y0:
            continue
        span = (y - y0) / (target - y0)
        figures = {'rise_time_s': math.nan, 'overshoot_pct': math.nan,
                   'settling_time_s': math.nan}
        if np.any(span >= 0.9):  # python-control's step_info needs the 90 % crossing
            info = control.step_info(y - y0, t - t[0], yfinal=target - y0,
                                     SettlingTimeThreshold=0.02, RiseTimeLimits=(0.1, 0.9))
            figures = {'rise_time_s': float(info['RiseTime']),
                       'overshoot_pct': float(info['Overshoot']),
                       'settling_time_s': float(info['SettlingTime'])}
        out[axis] = {'initial': y0, 'target': float(target), **figures,
                     'steady_state_error': float(target - np.mean(y[-max(1, y.size // 20):]))}
    return out


def targets_of(laws: Sequence[Any], initial_position: Sequence[float],
               initial_velocity: Sequence[float]) -> tuple[dict[str, float],
                                                           dict[str, tuple[int, float]]]:
    """The pitch and roll angle setpoints (rad) the LOS error is measured from, and the
    steps the laws take at the start (a setpoint away from the initial state), as
    :func:`step_metrics` takes them."""
    axes = AXES
    setpoints = {a: g.setpoint for a, g in zip(axes, laws) if g.law == 'position_pd'}
    steps: dict[str, tuple[int, float]] = {}
    for i, (a, g) in enumerate(zip(axes, laws)):
        if g.law == 'position_pd' and g.setpoint != initial_position[i]:
            steps[a] = (i, g.setpoint)
        elif g.law == 'rate_pi' and g.rate_setpoint != initial_velocity[i]:
            steps[a] = (3 + i, g.rate_setpoint)
    return setpoints, steps


def _joint_states_of(bag: Path | None, topic: str) -> dict[str, np.ndarray] | None:
    """A JointState topic of a run's bag (t (m,), x (m, 6), effort (m, 3)), or None."""
    if bag is None:
        return None
    from irst_ros.bag.errors import BagError
    from irst_ros.bag.reader import read_joint_states
    try:
        return read_joint_states(bag, topic)
    except BagError:
        return None


def write_report(directory: Path, scenario: Any, runs: Sequence[Any],
                 rate_setpoint: float | None, *, loops: Path | None = None,
                 margins: Any = None, setpoints: dict[str, float] | None = None,
                 step_targets: dict[str, tuple[int, float]] | None = None,
                 friction_topic: str | None = None,
                 friction_axes: Sequence[str] = (), measured_topic: str | None = None,
                 base_topics: tuple[str, str] | None = None,
                 motor: tuple[str, Sequence[float]] | None = None,
                 noise_jitter: tuple[float, float] | None = None,
                 friction_share: tuple[dict[str, float], dict[str, float]] | None = None
                 ) -> Path:
    """Write ``report.md`` (and its PNGs) for the runs of ``scenario`` in ``directory``;
    ``loops`` and ``margins``: the loop report of the same plan and its AxisMargins;
    ``setpoints``: pitch and roll angle setpoints (rad) the LOS error is measured from;
    ``step_targets``: as :func:`step_metrics` takes them, for a step scenario;
    ``friction_topic``, ``friction_axes``: with friction on, the plant's friction topic
    (read from each run's bag) and the axes with friction, for a friction section;
    ``measured_topic``: with the sensors on, the plant's measured states, for a sensor
    section; ``base_topics``: on a moving base, the plant's inertial line of sight and
    base motion topics, for an isolation section; ``motor``: with the motor model on,
    the plant's current topic and the current limits (A), for a motor section;
    ``noise_jitter``: the gyro noise's predicted share of the pitch and roll jitter (rad
    RMS), for the sensor section; ``friction_share``: the run's figures of
    :data:`irst_ros.core.campaign.METRICS` beside those of the same run without friction
    (:func:`irst_ros.analysis.campaign.core_metrics`), for the friction section."""
    lines = [f'# irst_ros run: {scenario.name}', '', scenario.description, '']
    if loops is not None and margins is not None:
        lines += _loops_section(loops, margins, directory)
    for result in runs:
        rec = load_record(result.record)
        label = ', '.join(f'{k} = {v:g}' for k, v in result.run.items()) or 'single run'
        m = metrics(rec, rate_setpoint, setpoints)
        figure = plot_run(rec, f'{scenario.name} ({label})', result.directory / 'states.png')
        los = plot_los(rec, setpoints, f'{scenario.name} ({label})',
                       result.directory / 'los.png')
        steps = step_metrics(rec, step_targets) if step_targets else {}
        monitor = result.monitor
        eig_png = plot_eigenvalues(rec, monitor.paper_eq33_eigenvalues,
                                   result.directory / 'eigenvalues.png')
        rel = figure.relative_to(directory)
        lines += [f'## {label}', '',
                  f'{result.steps} states, {result.sim_s:.3f} s simulated in '
                  f'{result.wall_s:.1f} s of wall time (real-time factor '
                  f'{result.real_time_factor:.2f}).', '', f'![states]({rel})', '']
        if eig_png is not None:
            lines += [f'![eigenvalues]({eig_png.relative_to(directory)})', '']
        if los is not None:
            lines += [f'Line-of-sight error over the last three quarters: pitch '
                      f'{m["pitch_los_rms_urad"]:.4g} µrad RMS ({m["pitch_los_peak_urad"]:.4g} '
                      f'peak), roll {m["roll_los_rms_urad"]:.4g} µrad RMS '
                      f'({m["roll_los_peak_urad"]:.4g} peak).', '',
                      f'![line of sight]({los.relative_to(directory)})', '']
        if friction_topic is not None:
            torques = _joint_states_of(result.bag, friction_topic)
            shares = friction_shares(*friction_share) if friction_share else None
            friction_lines, figures = friction_section(
                rec, torques, rate_setpoint, f'{scenario.name} ({label})', result.directory,
                directory, friction_axes, shares=shares)
            lines += friction_lines
            (result.directory / 'friction.json').write_text(json.dumps(figures, indent=1))
            if shares is not None:
                (result.directory / 'friction_share.json').write_text(
                    json.dumps(shares, indent=1))
        if base_topics is not None:
            inertial, motion = (_joint_states_of(result.bag, tp) for tp in base_topics)
            if inertial is not None and motion is not None:
                base_lines, figures = base_section(
                    rec, inertial, motion, setpoints, rate_setpoint,
                    f'{scenario.name} ({label})', result.directory, directory)
                lines += base_lines
                (result.directory / 'base.json').write_text(json.dumps(figures, indent=1))
        if motor is not None:
            currents = _joint_states_of(result.bag, motor[0])
            if currents is not None:
                motor_lines, figures = motor_section(rec, currents, motor[1])
                lines += motor_lines
                (result.directory / 'motor.json').write_text(json.dumps(figures, indent=1))
        if measured_topic is not None:
            measured = _joint_states_of(result.bag, measured_topic)
            # On a moving base the sensors measure the line of sight in inertial space.
            truth = (_joint_states_of(result.bag, base_topics[0]) if base_topics is not None
                     else None)
            if measured is not None:
                sensor_lines, figures = sensor_section(
                    rec, measured, f'{scenario.name} ({label})', result.directory, directory,
                    truth, noise_jitter)
                lines += sensor_lines
                (result.directory / 'sensors.json').write_text(json.dumps(figures, indent=1))
        if steps:
            lines += ['Step response (python-control step_info on the recorded response):',
                      '', '| axis | ' + ' | '.join(STEP_FIELDS) + ' |',
                      '|---|' + '---|' * len(STEP_FIELDS)]
            lines += [f'| {a} | ' + ' | '.join(_fmt(v[f]) for f in STEP_FIELDS) + ' |'
                      for a, v in steps.items()]
            lines.append('')
            (result.directory / 'step.json').write_text(json.dumps(steps, indent=1))
        lines += ['| metric | value |', '|---|---|']
        lines += [f'| {k} | {_fmt(v)} |' for k, v in m.items()]
        if monitor.verdict is not None:
            lines += ['', '**Stability monitor** (at the end of the run): ' +
                      monitor.summary(), ''] + monitor_table(monitor, rec)
        lines.append('')
    path = directory / 'report.md'
    path.write_text('\n'.join(lines))
    return path
