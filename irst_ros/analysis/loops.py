"""``irst loops``: each axis' loop as a servo engineer reads it, from the plan alone.

For a scenario (its gimbal, its laws, the operating point its setpoints hold) this
writes, per axis: Bode plots of L (coupled and SISO, continuous and sampled), the
Nyquist plot, the gang of four (S, T, PS, CS); the MIMO view (singular values of
the 3 x 3 return ratio and of its sensitivity); and ``report.md`` with the margins
table, python-control's own figures for the continuous loops beside ours, and what
the gyroscopic coupling does to each axis. No stack is started.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from irst_ros.analysis.figures import save, use_agg
from irst_ros.config import defaults_file, parameters_for
from irst_ros.core.control import OPEN_LOOP, Gains
from irst_ros.core.linearize import OperatingPoint
from irst_ros.core.loops import (
    LoopHardware, broken_loop, frequency_grid, linear_plant, loop_hardware, return_ratio)
from irst_ros.core.margins import MARGIN_FIELDS, AxisMargins, Margins, axis_margins
from irst_ros.core.params import GimbalParams
from irst_ros.core.plant_config import period_ns
from irst_ros.core.state import ANGLE, AXES, RATE
from irst_ros.errors import ConfigError
from irst_ros.names import CONTROLLER_NAMES, PLANT, controller_name, fqn


@dataclass(frozen=True)
class LoopSetup:
    """Everything the loop analysis of a scenario needs (SI)."""

    name: str
    gimbal: GimbalParams
    laws: tuple[Gains, Gains, Gains]
    op: OperatingPoint
    period: float
    model: str
    delay_periods: int = 0
    hardware: LoopHardware = LoopHardware()
    """The plant's motor and gyro lags and gyro delay, from its parameters."""


def setup_from_scenario(scenario: Any, *, overrides: dict[str, dict[str, Any]] | None = None,
                        omega: float | None = None, delay_periods: int = 0) -> LoopSetup:
    """The gimbal, laws and operating point of ``scenario`` (a :class:`Scenario`).

    The operating point is where the laws hold the gimbal: the azimuth rate of a
    ``rate_pi`` azimuth law (``omega`` overrides it), the pitch and roll setpoints of
    ``position_pd`` laws, else the plant's initial state. An axis without a controller
    in the scenario is open loop. ``overrides`` as ``irst up --set`` gives them.
    """
    overrides = overrides or {}
    files = [defaults_file(), scenario.path]

    def values(label: str) -> dict[str, Any]:
        return {**parameters_for(files, fqn(label)), **overrides.get('*', {}),
                **overrides.get(label, {})}

    plant = values(PLANT)
    gimbal = GimbalParams.from_mapping({k: v for k, v in plant.items()
                                        if k.startswith('gimbal.')})
    laws = tuple(Gains.from_mapping(values(controller_name(a)))
                 if controller_name(a) in scenario.nodes else OPEN_LOOP for a in AXES)
    q0, qd0 = list(plant['initial_position']), list(plant['initial_velocity'])

    def held(i: int) -> float:
        return laws[i].setpoint if laws[i].law == 'position_pd' else float(q0[i])
    if omega is None:
        omega = laws[0].rate_setpoint if laws[0].law == 'rate_pi' else float(qd0[0])
    if delay_periods < 0:
        raise ConfigError(f'--delay-periods must be >= 0, got {delay_periods}')
    from irst_ros.core.motor import Motor
    from irst_ros.core.sensors import Sensors
    return LoopSetup(name=scenario.name, gimbal=gimbal, laws=laws,  # type: ignore[arg-type]
                     op=OperatingPoint(theta=held(1), phi=held(2), omega=float(omega)),
                     period=period_ns(float(plant['rate_hz'])) * 1e-9,
                     model=str(plant['model']), delay_periods=delay_periods,
                     hardware=loop_hardware(Motor.from_values(plant),
                                            Sensors.from_values(plant)))


def recorded_gain_changes(bag: Path, namespace: str | None = None
                          ) -> dict[str, dict[str, Any]]:
    """Every controller parameter a bag's ``/parameter_events`` set, the last value of
    each: ``{'pitch_controller': {'k_v': 0.3}, ...}`` (as ``--set`` overrides), for the
    controllers of the stack in ``namespace`` (default: the one the bag recorded,
    :func:`~irst_ros.bag.reader.bag_namespace`)."""
    from rcl_interfaces.msg import ParameterEvent
    from rclpy.parameter import parameter_value_to_python
    from rclpy.serialization import deserialize_message

    from irst_ros.bag.reader import bag_namespace, iter_raw
    ns = namespace if namespace is not None else bag_namespace(bag)
    mine = {fqn(label, ns): label for label in CONTROLLER_NAMES}
    out: dict[str, dict[str, Any]] = {}
    for _, _, data, _ in iter_raw(bag, {'/parameter_events'}):
        event = deserialize_message(data, ParameterEvent)
        label = mine.get(event.node)
        if label is not None:
            for p in [*event.new_parameters, *event.changed_parameters]:
                out.setdefault(label, {})[p.name] = parameter_value_to_python(p.value)
    return out


def setup_from_bag(bag: Path, scenario: Any, *,
                   overrides: dict[str, dict[str, Any]] | None = None,
                   namespace: str | None = None) -> LoopSetup:
    """The loops as a bag recorded them: the scenario's gimbal and laws, with every gain
    change the bag's ``/parameter_events`` hold applied, at the operating point of the
    last quarter of its states (mean pitch, roll and azimuth rate); of the stack in
    ``namespace`` (default: the one the bag recorded)."""
    from dataclasses import replace

    from irst_ros.bag.reader import read_joint_states
    merged = {k: dict(v) for k, v in (overrides or {}).items()}
    for label, values in recorded_gain_changes(bag, namespace).items():
        merged.setdefault(label, {}).update(values)
    setup = setup_from_scenario(scenario, overrides=merged)
    states = read_joint_states(bag, namespace=namespace)
    late = states['x'][3 * len(states['t']) // 4:]
    op = OperatingPoint(theta=float(late[:, ANGLE['pitch']].mean()),
                        phi=float(late[:, ANGLE['roll']].mean()),
                        omega=float(late[:, RATE['azimuth']].mean()))
    return replace(setup, name=f'{Path(bag).name} ({scenario.name})', op=op)


def margins_of(setup: LoopSetup, *, coupled: bool = True) -> AxisMargins:
    """:func:`axis_margins` of the setup."""
    return axis_margins(setup.gimbal, setup.op, setup.laws, period=setup.period,
                        model=setup.model, delay_periods=setup.delay_periods, coupled=coupled,
                        hardware=setup.hardware)


def python_control_margins(setup: LoopSetup) -> dict[str, tuple[float, float, float, float]]:
    """python-control's (gain margin dB, phase margin deg, disk gain margin dB, disk phase
    margin deg) of each continuous loop: the field's library, as a check on ours."""
    import control
    out = {}
    omega = frequency_grid(period=None, points=4000)
    for axis in AXES:
        loop = broken_loop(setup.gimbal, setup.op, setup.laws, axis, model=setup.model,
                           hardware=setup.hardware)
        sys = control.ss(loop.A, loop.B, loop.C, loop.D)
        with warnings.catch_warnings():
            warnings.simplefilter('ignore')
            gm, pm, *_ = control.stability_margins(sys)
            _, dgm, dpm = control.disk_margins(sys, omega)
        out[axis] = (20 * math.log10(gm) if math.isfinite(gm) and gm > 0 else math.inf,
                     float(pm), float(dgm), float(dpm))
    return out


def _fmt(v: float) -> str:
    return 'inf' if v == math.inf else ('-inf' if v == -math.inf else
                                        ('n/a' if math.isnan(v) else f'{v:.4g}'))


def margins_table(margins: AxisMargins) -> list[str]:
    """Markdown rows of every axis' margins, continuous and sampled."""
    return _table([(a, kind, getattr(margins, kind)[a]) for a in AXES
                   for kind in ('continuous', 'sampled')])


def _table(rows: Sequence[tuple[str, str, Margins]]) -> list[str]:
    shown = [f for f in MARGIN_FIELDS]
    out = ['| axis | loop | ' + ' | '.join(shown) + ' |',
           '|---|---|' + '---|' * len(shown)]
    for axis, kind, m in rows:
        out.append(f'| {axis} | {kind} | ' + ' | '.join(
            _fmt(v) if f != 'closed_loop_stable' else ('yes' if v else 'NO')
            for f, v in zip(MARGIN_FIELDS, m.values())) + ' |')
    return out


def _responses(setup: LoopSetup, axis: str, omega: np.ndarray, **kw: Any) -> dict[str, np.ndarray]:
    p, op, laws = setup.gimbal, setup.op, setup.laws
    plant = linear_plant(p, op, model=setup.model, coupled=kw.get('coupled', True),
                         hardware=setup.hardware)
    L = broken_loop(p, op, laws, axis, model=setup.model, plant=plant, **kw).siso_response(omega)
    P = broken_loop(p, op, laws, axis, model=setup.model, plant=plant, measured=True,
                    **kw).siso_response(omega)
    S = 1.0 / (1.0 + L)
    return {'L': L, 'P': P, 'S': S, 'T': L * S, 'PS': P * S, 'CS': (L / P) * S}


def _save(fig: Any, path: Path, **margins: float) -> None:
    """Every loop figure: laid out by hand (``tight_layout`` took half the report's time);
    ``margins`` override the defaults (fractions of the figure)."""
    save(fig, path, margins=dict(dict(left=0.07, right=0.98, bottom=0.08, top=0.9,
                                      wspace=0.25, hspace=0.35), **margins))


FIGURES = ('bode', 'nyquist', 'gang_of_four', 'singular_values')
"""The loop report's figures (``<name>.png``), every axis in each."""


def write_loops_report(setup: LoopSetup, out: Path, *, cross_check: bool = True,
                       title: str | None = None,
                       figures: tuple[str, ...] = FIGURES) -> Path:
    """Write the plots and ``report.md`` of ``setup`` into ``out``; return the report.

    ``figures``: which of :data:`FIGURES` to draw (each takes about a second).
    ``cross_check`` adds python-control's figures for the continuous loops beside ours
    (about 3 s, mostly its import).
    """
    plt = use_agg()
    out.mkdir(parents=True, exist_ok=True)
    coupled, siso = margins_of(setup), margins_of(setup, coupled=False)
    omega = frequency_grid(period=setup.period, points=800)
    sampled_kw = dict(period=setup.period, delay_periods=setup.delay_periods)
    views = {axis: {'coupled, continuous': _responses(setup, axis, omega),
                    'coupled, sampled': _responses(setup, axis, omega, **sampled_kw),
                    'SISO (coupling dropped)': _responses(setup, axis, omega, coupled=False)}
             for axis in AXES}

    def draw_bode() -> None:
        fig, grid = plt.subplots(2, 3, figsize=(14, 6.5), sharex=True)
        for col, axis in enumerate(AXES):
            mag, ph = grid[0, col], grid[1, col]
            for label, r in views[axis].items():
                mag.semilogx(omega, 20 * np.log10(np.abs(r['L'])), label=label)
                ph.semilogx(omega, np.degrees(np.unwrap(np.angle(r['L']))), label=label)
            mag.axhline(0.0, color='k', lw=0.5)
            ph.axhline(-180.0, color='k', lw=0.5)
            mag.set_title(f'{axis}: {coupled.sampled[axis].summary()}', fontsize=8)
            ph.set_xlabel('frequency (rad/s)')
            mag.grid(True, lw=0.3)
            ph.grid(True, lw=0.3)
        grid[0, 0].set_ylabel('|L| (dB)')
        grid[1, 0].set_ylabel('arg L (deg)')
        grid[0, 0].legend(fontsize=7)
        fig.suptitle(f'{title or setup.name}: each loop opened at its torque input (Bode)')
        _save(fig, out / 'bode.png')

    def draw_nyquist() -> None:
        fig, row = plt.subplots(1, 3, figsize=(14, 4.8))
        t = np.linspace(0, 2 * np.pi, 200)
        for ax, axis in zip(row, AXES):
            for label, r in views[axis].items():
                L = r['L']
                ax.plot(L.real, L.imag, label=label)
                ax.plot(L.real, -L.imag, ls=':', color=ax.lines[-1].get_color())
            ax.plot(np.cos(t), np.sin(t), color='0.7', lw=0.5)
            m = coupled.sampled[axis]
            if math.isfinite(m.peak_sensitivity):
                radius = 1.0 / m.peak_sensitivity
                ax.plot(-1 + radius * np.cos(t), radius * np.sin(t), color='r', lw=0.7,
                        label='1/Ms about -1')
            ax.plot([-1], [0], 'r+', ms=12)
            ax.set_xlim(-3, 2)
            ax.set_ylim(-2.5, 2.5)
            ax.set_aspect('equal')
            ax.set_xlabel('Re L')
            ax.set_title(f'{axis}', fontsize=9)
        row[0].set_ylabel('Im L')
        row[0].legend(fontsize=7)
        fig.suptitle(f'{title or setup.name}: Nyquist')
        _save(fig, out / 'nyquist.png')

    def draw_gang_of_four() -> None:
        fig, grid = plt.subplots(4, 3, figsize=(14, 9), sharex=True)
        for col, axis in enumerate(AXES):
            # Continuous: a law reads both angle and rate, so C = L/P is only defined where
            # P is not ~0, and the held plant has a zero at the Nyquist frequency.
            r = views[axis]['coupled, continuous']
            unit = 'rad' if setup.laws[col].law == 'position_pd' else 'rad/s'
            for row_i, (key, label) in enumerate((
                    ('S', 'S = 1/(1+L)'), ('T', 'T = L/(1+L)'),
                    ('PS', f'PS: torque disturbance -> {unit} per N m'),
                    ('CS', 'CS: measurement -> torque'))):
                a = grid[row_i, col]
                a.loglog(omega, np.abs(r[key]))
                a.set_title(f'{axis}: {label}', fontsize=8)
                a.grid(True, lw=0.3)
            grid[3, col].set_xlabel('frequency (rad/s)')
        fig.suptitle(f'{title or setup.name}: gang of four (coupled, continuous)')
        _save(fig, out / 'gang_of_four.png')

    def draw_singular_values() -> None:
        # MIMO: singular values of L and of S = (I + L)^-1, at this point and at rest.
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.5), sharex=True)
        for op, style in ((setup.op, '-'), (OperatingPoint(theta=setup.op.theta,
                                                           phi=setup.op.phi), '--')):
            G = return_ratio(setup.gimbal, op, setup.laws, model=setup.model,
                             hardware=setup.hardware).frequency_response(omega)
            sv_l = np.linalg.svd(G, compute_uv=False)
            sv_s = np.linalg.svd(np.linalg.inv(np.eye(3)[None] + G), compute_uv=False)
            tag = f'omega = {op.omega:.3g} rad/s'
            for k in range(3):
                a1.loglog(omega, sv_l[:, k], style, label=f'sigma_{k + 1}, {tag}')
                a2.loglog(omega, sv_s[:, k], style, label=f'sigma_{k + 1}, {tag}')
        a1.set_title('singular values of the 3 x 3 return ratio L')
        a2.set_title('singular values of S = (I + L)^-1')
        for a in (a1, a2):
            a.set_xlabel('frequency (rad/s)')
            a.grid(True, lw=0.3)
        a1.legend(fontsize=7)
        # A shorter figure than the others: more of it under the axes for their label.
        _save(fig, out / 'singular_values.png', bottom=0.12, top=0.92)

    draw = {'bode': draw_bode, 'nyquist': draw_nyquist, 'gang_of_four': draw_gang_of_four,
            'singular_values': draw_singular_values}
    for name in figures:
        if name not in draw:
            raise ValueError(f'unknown figure {name!r}; choose among {", ".join(FIGURES)}')
        draw[name]()

    op = setup.op
    lines = [f'# Loops of {setup.name}', '',
             f'Operating point: pitch {op.theta:.4g} rad, roll {op.phi:.4g} rad, azimuth rate '
             f'{op.omega:.4g} rad/s; model {setup.model}; controller period '
             f'{setup.period:g} s, computation delay {setup.delay_periods} period(s).', '',
             'Each loop is opened at its torque input with the other two closed '
             '(negative-feedback convention, L = -G from injected to commanded torque). '
             '"sampled" is the sampled-data loop: torque held for one period.', '',
             '## Margins', '',
             *margins_table(coupled), '',
             '## Margins with the coupling dropped (each axis as a SISO designer sees it)', '',
             *margins_table(siso), '',
             '## What the coupling does', '']
    for a in AXES:
        c, s = coupled.continuous[a], siso.continuous[a]
        lines.append(f'- {a}: phase margin {_fmt(c.phase_margin_deg)} deg coupled against '
                     f'{_fmt(s.phase_margin_deg)} deg alone; gain margin '
                     f'{_fmt(c.gain_margin_db)} against {_fmt(s.gain_margin_db)} dB; Ms '
                     f'{_fmt(c.peak_sensitivity)} against {_fmt(s.peak_sensitivity)}; '
                     f'bandwidth {_fmt(c.bandwidth_rad_s)} against {_fmt(s.bandwidth_rad_s)} '
                     f'rad/s.')
    lines += ['', f'At {op.omega:.3g} rad/s of azimuth rate the gyroscopic term I1C omega '
              f'cos(theta) = {setup.gimbal.I1C * op.omega * math.cos(op.theta):.3g} N m s/rad '
              'couples the pitch and roll rates, and the centrifugal stiffness changes pitch '
              'by -D omega^2 (eq 21): the loops are not SISO at spin. The singular values '
              'show it in the MIMO view (solid: this point; dashed: at rest).', '',
              *(['![singular values](singular_values.png)'] if 'singular_values' in figures
                else []), '']
    if cross_check:
        ref = python_control_margins(setup)
        lines += ['## Cross-check: python-control on the continuous loops', '',
                  '| axis | GM (dB) ours | python-control | PM (deg) ours | python-control | '
                  'disk GM (dB) ours | python-control | disk PM (deg) ours | python-control |',
                  '|---|---|---|---|---|---|---|---|---|']
        for a in AXES:
            m = coupled.continuous[a]
            gm, pm, dgm, dpm = ref[a]
            lines.append(f'| {a} | {_fmt(m.gain_margin_db)} | {_fmt(gm)} | '
                         f'{_fmt(m.phase_margin_deg)} | {_fmt(pm)} | '
                         f'{_fmt(m.disk_gain_margin_db)} | {_fmt(dgm)} | '
                         f'{_fmt(m.disk_phase_margin_deg)} | {_fmt(dpm)} |')
        lines.append('')
    lines += ['## Plots', '', *(f'![{name}]({name}.png)' for name in figures
                                 if name != 'singular_values'), '']
    report = out / 'report.md'
    report.write_text('\n'.join(lines) + '\n')
    np.savez_compressed(out / 'margins.npz', fields=np.array(MARGIN_FIELDS),
                        axes=np.array(AXES), coupled=np.array(coupled.values()),
                        siso=np.array(siso.values()),
                        operating_point=np.array([op.theta, op.phi, op.omega]))
    return report
