"""``irst paper``: the paper's figures 2-7 and eigenvalue tables, each set against its claim."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from irst_ros.analysis.figures import save, use_agg
from irst_ros.analysis.report import load_record
from irst_ros.core.control import Gains
from irst_ros.core.linearize import OperatingPoint, paper_eigenvalues
from irst_ros.core.metrics import envelope_rate
from irst_ros.core.params import GimbalParams
from irst_ros.core.stability import analyse
from irst_ros.core.state import ANGLE

PAPER_SCENARIOS = ('fig2', 'case1', 'case2', 'case3')


def _plot(records: Sequence[tuple[str, dict[str, np.ndarray]]], title: str, path: Path) -> None:
    plt = use_agg()
    fig, axes = plt.subplots(2, 1, figsize=(6.5, 4.8), sharex=True)
    for label, rec in records:
        axes[0].plot(rec['t'], np.degrees(rec['x'][:, ANGLE['pitch']]), label=label)
        axes[1].plot(rec['t'], np.degrees(rec['x'][:, ANGLE['roll']]), label=label)
    axes[0].set_ylabel('q2 pitch (deg)')
    axes[1].set_ylabel('q3 roll (deg)')
    axes[1].set_xlabel('simulated time (s)')
    for ax in axes:
        ax.grid(True, alpha=0.3)
    if len(records) > 1:
        axes[0].legend(fontsize=8)
    save(fig, path, title=title, dpi=72,
         margins=dict(left=0.13, right=0.97, bottom=0.11, top=0.9, hspace=0.12))


def _fmt(z: complex) -> str:
    return f'{z.real:+.4f}{z.imag:+.4f}j'


def _eigen_table(p: GimbalParams, f: float, period: float) -> list[str]:
    k = [f * c for c in p.damping]
    eq34 = np.sort_complex(paper_eigenvalues(p, k))
    rest = np.sort_complex(analyse(p, OperatingPoint(), [Gains(
        'velocity_feedback', kk, 0, 0, 0, 0, 0, 0) for kk in k], period).eigenvalues)
    laws = [Gains('velocity_feedback', p.c1, 0, 0, 0, 0, 0, 0)] + [Gains(
        'velocity_feedback', kk, 0, 0, 0, 0, 0, 0) for kk in k[1:]]
    spin = np.sort_complex(analyse(p, OperatingPoint(omega=2 * math.pi), laws,
                                   period).eigenvalues)
    rows = ['| eq 34 (lambda1 with In3) | live linearization at rest | live at 1 Hz spin '
            '(k_a = c1, eq 35) |', '|---|---|---|']
    rows += [f'| {_fmt(a)} | {_fmt(b)} | {_fmt(c)} |' for a, b, c in zip(eq34, rest, spin)]
    return rows


def write_paper_report(out: Path, results: dict[str, list[Any]], p: GimbalParams,
                       period: float) -> Path:
    """Write ``paper.md`` with figures and tables from the runs in ``results``."""
    lines = ['# The paper, reproduced', '',
             'Runs of `irst paper`: every node its own process, lockstep at '
             f'{1 / period:g} Hz, the default gimbal of `config/gimbal.yaml`. Where the paper '
             'is wrong, the text says which erratum of DESIGN.md section 1 applies.', '']
    fig2 = [(f'q2(0) = {r.run.get("q2_deg", 0):g} deg', load_record(r.record))
            for r in results.get('fig2', [])]
    if fig2:
        _plot(fig2, 'Figs 2-3: open loop, M_A = 10 N*m, no damping or stiffness',
              out / 'fig2_3.png')
        swings = [float(np.ptp(rec['x'][:, ANGLE['pitch']])) for _, rec in fig2]
        rolls = [float(np.ptp(rec['x'][:, ANGLE['roll']])) for _, rec in fig2]
        lines += ['## Figures 2 and 3', '', '![figs 2-3](fig2_3.png)', '',
                  'The paper says that from q2(0) = 0 the pitch does not respond to M_A, and '
                  'that a larger initial pitch gives larger fluctuations of q2 and q3. '
                  'Measured peak-to-peak over the run: q2 '
                  + ', '.join(f'{math.degrees(s):.3g} deg' for s in swings) + '; q3 '
                  + ', '.join(f'{math.degrees(s):.3g} deg' for s in rolls)
                  + f' for q2(0) = 0, 10, 30 deg. This agrees with the paper'
                  f'{"" if swings[0] < 1e-9 < swings[1] < swings[2] else " NOT"}.', '']
    cases = [('case1', 'I', 'fig 4', 1.0), ('case2', 'II', 'fig 5', 0.5),
             ('case3', 'III', 'figs 6-7', 1.5)]
    for name, case, fig, f in cases:
        if name not in results:
            continue
        rec = load_record(results[name][0].record)
        _plot([('', rec)], f'Case {case} ({fig}): velocity feedback k = {f:g} c',
              out / f'{name}.png')
        t, x = rec['t'], rec['x']
        pitch, roll = (envelope_rate(t, x[:, ANGLE['pitch']]),
                       envelope_rate(t, x[:, ANGLE['roll']]))
        pred_p = -(p.c2 - f * p.c2) / (2 * p.pitch_inertia) + 0.0   # + 0.0: no '-0'
        pred_r = -(p.c3 - f * p.c3) / (2 * p.I1C) + 0.0
        lines += [f'## Case {case} ({fig})', '', f'![case {case}]({name}.png)', '',
                  f'Measured envelope rates: pitch {pitch:.4g} 1/s (predicted {pred_p:+.4g}), '
                  f'roll {roll:.4g} 1/s (predicted {pred_r:+.4g}). ']

        def agrees(measured: float, predicted: float) -> bool:
            if not math.isfinite(measured):
                return False
            if predicted == 0.0:
                return abs(measured) < 5e-3
            return abs(measured - predicted) <= 0.05 * abs(predicted)
        ok = agrees(pitch, pred_p) and agrees(roll, pred_r)
        verdict = ('Both agree with the prediction (within 5 %, or within 0.005 1/s of a zero '
                   'rate), as the paper says.' if ok else
                   'This run does NOT show it: ' + ('it is too short to measure a rate.'
                                                    if not (math.isfinite(pitch)
                                                            and math.isfinite(roll))
                                                    else 'the rates differ from the prediction.'))
        claim = {'I': 'The paper says the amplitude neither grows nor decays (rate 0). ',
                 'II': 'The paper says the motion converges. ',
                 'III': 'The paper says the motion diverges. '}[case]
        lines[-1] += claim + verdict
        if case == 'I':
            lines[-1] += (' The Lyapunov equation has no unique solution for this loop '
                          '(eigenvalues on the imaginary axis), so no P certifies it; the '
                          "paper's section 3.2 mixes two statements here (erratum 6).")
        if case == 'III':
            lines[-1] += (' Its figs 6 and 7 tell apart "positive" and "negative imaginary '
                          'part" cases, but complex eigenvalues come in conjugate pairs: the '
                          'sign of the divergent q3 is set by the initial state, not by the '
                          'eigenvalues.')
        lines.append('')
    lines += ['## Eigenvalues (eq 33/34 against the live linearization)', '',
              "The paper says the spinning equilibrium (q1' = Omega, k_a = c1) has the same "
              'eigenvalues as the resting one. This is not so (erratum 7). Spinning adds the '
              'centrifugal pitch stiffness of eq 21, k2 + (I3B + I3C - I1B - I1C) Omega^2, '
              "and a gyroscopic coupling +/- I1C Omega between pitch and roll rates. Eq 34's "
              'lambda1 is computed with In3 = I3A + I3B + I3C, as eq 33 implies; the paper '
              'prints I3B + I3C (erratum 5).', '']
    for f, case in ((1.0, 'I'), (0.5, 'II'), (1.5, 'III')):
        lines += [f'### k = {f:g} c (case {case})', '', *_eigen_table(p, f, period), '']
    path = out / 'paper.md'
    path.write_text('\n'.join(lines))
    return path
