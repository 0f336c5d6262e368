"""Metrics and a report (Markdown with PNG plots) for one or more runs of a scenario."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from irst_ros.core.metrics import envelope_rate, rms, settling_time
from irst_ros.errors import IrstError


def load_record(path: Path) -> dict[str, np.ndarray]:
    """Return the arrays of a ``run.npz`` (t (n,), x (n, 6), effort (n, 3), eigenvalues)."""
    try:
        with np.load(path) as data:
            return {k: data[k] for k in data.files}
    except (OSError, ValueError) as exc:
        raise IrstError(f'{path} is not a run record: {exc}') from None


def metrics(rec: dict[str, np.ndarray], rate_setpoint: float | None) -> dict[str, float]:
    """Return the run's figures: rates (1/s), RMS and peaks (rad, N m), settling (s)."""
    t, x, effort = rec['t'], rec['x'], rec['effort']
    if t.size < 2:
        raise IrstError('the run recorded fewer than two states')
    late = t >= t[0] + 0.25 * (t[-1] - t[0])
    out: dict[str, float] = {
        'duration_s': float(t[-1] - t[0]), 'states': float(t.size),
        'azimuth_rate_final': float(np.mean(x[-max(1, t.size // 10):, 3])),
    }
    for name, col in (('pitch', 1), ('roll', 2)):
        out[f'{name}_rms'] = rms(x[late, col])
        out[f'{name}_peak'] = float(np.abs(x[late, col]).max())
        out[f'{name}_envelope_rate'] = envelope_rate(t, x[:, col])
    for i, axis in enumerate(('azimuth', 'pitch', 'roll')):
        out[f'{axis}_torque_rms'] = rms(effort[1:, i])
        out[f'{axis}_torque_peak'] = float(np.abs(effort[1:, i]).max())
    if rate_setpoint:
        out['azimuth_rate_error_rms'] = rms(x[late, 3] - rate_setpoint)
        out['azimuth_settling_1pct_s'] = settling_time(t, x[:, 3], rate_setpoint,
                                                       0.01 * abs(rate_setpoint))
    return out


def plot_run(rec: dict[str, np.ndarray], title: str, path: Path) -> Path:
    """Write q2 and q3 over time (as the paper's figures 2-7) and the azimuth rate."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    t, x = rec['t'], rec['x']
    fig, axes = plt.subplots(3, 1, figsize=(7, 6.5), sharex=True)
    axes[0].plot(t, np.degrees(x[:, 1]), color='tab:blue')
    axes[0].set_ylabel('pitch q2 (deg)')
    axes[1].plot(t, np.degrees(x[:, 2]), color='tab:red')
    axes[1].set_ylabel('roll q3 (deg)')
    axes[2].plot(t, x[:, 3], color='tab:green')
    axes[2].set_ylabel("azimuth q1' (rad/s)")
    axes[2].set_xlabel('simulated time (s)')
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def plot_eigenvalues(rec: dict[str, np.ndarray], paper: str | None, path: Path) -> Path | None:
    """Write the monitor's eigenvalues in the complex plane over the run, and eq 33's."""
    eig = rec.get('eigenvalues')
    if eig is None or eig.size == 0:
        return None
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    n = eig.shape[1] // 2
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    step = max(1, eig.shape[0] // 400)
    colors = np.linspace(0, 1, eig[::step].shape[0])
    for row, c in zip(eig[::step], colors):
        ax.scatter(row[:n], row[n:], s=6, color=plt.cm.viridis(c))
    ax.scatter(eig[-1, :n], eig[-1, n:], s=40, facecolors='none', edgecolors='k',
               label='live linearization (end)')
    if paper:
        z = np.array([complex(s.replace('j', 'j').replace(' ', '')) for s in paper.split(',')])
        ax.scatter(z.real, z.imag, marker='x', color='tab:red', s=50, label='paper eq 33')
    ax.axvline(0.0, color='grey', lw=0.8)
    ax.set_xlabel('real part (1/s)')
    ax.set_ylabel('imaginary part (rad/s)')
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    ax.set_title('closed-loop eigenvalues (colour: time)', fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return 'n/a' if math.isnan(v) else f'{v:.5g}'
    return str(v)


def write_report(directory: Path, scenario: Any, runs: Sequence[Any],
                 rate_setpoint: float | None) -> Path:
    """Write ``report.md`` (and its PNGs) for the runs of ``scenario`` in ``directory``."""
    lines = [f'# irst_ros run: {scenario.name}', '', scenario.description, '']
    for result in runs:
        rec = load_record(result.record)
        label = ', '.join(f'{k} = {v:g}' for k, v in result.run.items()) or 'single run'
        m = metrics(rec, rate_setpoint)
        figure = plot_run(rec, f'{scenario.name} ({label})', result.directory / 'states.png')
        monitor = json.loads((result.directory / 'monitor.json').read_text())
        eig_png = plot_eigenvalues(rec, monitor.get('paper_eq33_eigenvalues'),
                                   result.directory / 'eigenvalues.png')
        rel = figure.relative_to(directory)
        lines += [f'## {label}', '',
                  f'{result.steps} states, {result.sim_s:.3f} s simulated in '
                  f'{result.wall_s:.1f} s of wall time (real-time factor '
                  f'{result.real_time_factor:.2f}).', '', f'![states]({rel})', '']
        if eig_png is not None:
            lines += [f'![eigenvalues]({eig_png.relative_to(directory)})', '']
        lines += ['| metric | value |', '|---|---|']
        lines += [f'| {k} | {_fmt(v)} |' for k, v in m.items()]
        if monitor:
            lines += ['', '**Stability monitor** (at the end of the run): ' +
                      monitor.get('message', ''), '', '| monitor | value |', '|---|---|']
            for key in ('verdict', 'max_real', 'case.azimuth', 'case.pitch', 'case.roll',
                        'lyapunov', 'predicted_rate.pitch', 'observed_rate.pitch',
                        'predicted_rate.roll', 'observed_rate.roll', 'sampled_max_rate',
                        'pitch_stiffness_eq21', 'decoupling_residual_eq23', 'paper_eq33_gap',
                        'eigenvalues', 'paper_eq33_eigenvalues', 'operating_point.omega'):
                if key in monitor:
                    lines.append(f'| {key} | {monitor[key]} |')
        lines.append('')
    path = directory / 'report.md'
    path.write_text('\n'.join(lines))
    return path
