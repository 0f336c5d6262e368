"""``irst analyze``: a report from a bag alone (states, torques, the monitor's view)."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from irst_ros.analysis.report import (
    base_section, friction_section, friction_shares, metrics, monitor_table, motor_section,
    plot_eigenvalues, plot_los, plot_run, sensor_section)
from irst_ros.bag.errors import BagError
from irst_ros.bag.cdr import joint_state_row, read_float64
from irst_ros.bag.reader import bag_namespace, info, iter_raw
from irst_ros.core.base import BASE_TOPIC, INERTIAL_TOPIC
from irst_ros.core.friction import FRICTION_TOPIC
from irst_ros.core.motor import CURRENT_TOPIC
from irst_ros.core.sensors import MEASURED_TOPIC
from irst_ros.core.inputs import (
    EIGENVALUES_TOPIC, LAWS_TOPIC, MARGINS_TOPIC, STATUS_TOPIC, torque_topic)
from irst_ros.core.control import Gains
from irst_ros.core.monitor_status import LAW_FIELDS, MonitorStatus, laws_from_values
from irst_ros.core.state import AXES
from irst_ros.names import PLANT, STATE_TOPIC, controller_name, fqn



def _progress(done: int, total: int, state: dict[str, int]) -> None:
    pct = int(100 * done / max(total, 1))
    if pct >= state['next']:
        bar = '#' * (pct // 5)
        print(f'\r  reading [{bar:<20}] {pct:3d}%', end='' if pct < 100 else '\n',
              file=sys.stderr, flush=True)
        state['next'] = pct + 5


@dataclass(frozen=True)
class BagLoop:
    """What a bag says of its loop besides the arrays."""

    status: MonitorStatus | None
    """The monitor's last ``stability/status``; None without a monitor."""
    laws: dict[str, Gains]
    """The laws the monitor analysed last (``stability/laws``), by axis; empty without one."""
    figures: dict[str, Any]
    """Plain figures for ``metrics.json``: the status and laws by name,
    ``azimuth_rate_setpoint`` (rad/s, with a rate PI azimuth law) and
    ``saturation_share.<axis>`` (of the torque commands at the limit)."""


def read_bag(path: Path, torque_limit: float, namespace: str | None = None
             ) -> tuple[dict[str, np.ndarray], BagLoop]:
    """Return the record arrays (as ``run.npz`` holds them) and what the bag says of the
    loop, for the stack in ``namespace`` (default: the one the bag recorded)."""
    from rclpy.serialization import deserialize_message
    from rcl_interfaces.msg import ParameterEvent
    from rclpy.parameter import parameter_value_to_python
    from std_msgs.msg import Float64, Float64MultiArray
    bag = info(path)
    ns = namespace if namespace is not None else bag_namespace(path)
    # The stack's topics as the bag names them.
    ours = {name: fqn(name, ns) for name in (
        STATE_TOPIC, INERTIAL_TOPIC, BASE_TOPIC, CURRENT_TOPIC, MEASURED_TOPIC, FRICTION_TOPIC,
        EIGENVALUES_TOPIC, MARGINS_TOPIC, STATUS_TOPIC, LAWS_TOPIC)}
    torques = {fqn(torque_topic(a), ns): a for a in AXES}   # this stack's commands only
    total = bag.message_count
    tick = {'next': 0}
    t, x, effort, eig, eig_index = [], [], [], [], []
    margins: list[list[float]] = []
    friction_t: list[float] = []
    friction: list[list[float]] = []     # the plant's friction torques, with friction on
    measured_t: list[float] = []
    current_t: list[float] = []
    moving: dict[str, list[tuple[float, list[float]]]] = {   # on a moving base
        ours[INERTIAL_TOPIC]: [], ours[BASE_TOPIC]: []}
    current: list[list[float]] = []      # the motor currents, with the motor model on
    measured: list[list[float]] = []     # what the sensors read, with the sensors on
    commands: dict[str, list[float]] = {}
    status: MonitorStatus | None = None   # the monitor's last stability/status
    laws: dict[str, Any] = {}             # the laws it analysed last (stability/laws)
    unread: dict[str, str] = {}           # a topic this version cannot read: why
    azimuth: dict[str, Any] = {}   # the azimuth controller's law, from /parameter_events
    show = total > 50_000
    for i, (topic, _type, data, _) in enumerate(iter_raw(path)):
        if show and i % 5000 == 0:
            _progress(i, total, tick)
        if topic == ours[STATE_TOPIC]:
            stamp_s, row, e = joint_state_row(data)
            t.append(stamp_s)
            x.append(row)
            effort.append(e)
        elif topic in (ours[INERTIAL_TOPIC], ours[BASE_TOPIC]):
            stamp_s, row, _ = joint_state_row(data)
            moving[topic].append((stamp_s, row))
        elif topic == ours[CURRENT_TOPIC]:
            stamp_s, _, e = joint_state_row(data)
            current_t.append(stamp_s)
            current.append(e)
        elif topic == ours[MEASURED_TOPIC]:
            stamp_s, row, _ = joint_state_row(data)
            measured_t.append(stamp_s)
            measured.append(row)
        elif topic == ours[FRICTION_TOPIC]:
            stamp_s, _, e = joint_state_row(data)
            friction_t.append(stamp_s)
            friction.append(e)
        elif topic == ours[EIGENVALUES_TOPIC]:
            eig.append(list(deserialize_message(data, Float64MultiArray).data))
            eig_index.append(len(t))
        elif topic == ours[MARGINS_TOPIC]:
            margins.append(list(deserialize_message(data, Float64MultiArray).data))
        elif topic in (ours[STATUS_TOPIC], ours[LAWS_TOPIC]):
            values = deserialize_message(data, Float64MultiArray).data
            try:
                if topic == ours[STATUS_TOPIC]:
                    status = MonitorStatus.from_values(values)
                else:
                    laws = laws_from_values(values)
            except ValueError as exc:   # a bag of another version, or garbage
                unread[topic] = str(exc)
        elif topic in torques:
            try:
                value = read_float64(data)   # 1 us against rclpy's 8, for every command
            except BagError:                 # another encapsulation (big-endian, say)
                value = deserialize_message(data, Float64).data
            commands.setdefault(torques[topic], []).append(value)
        elif topic == '/parameter_events':
            event = deserialize_message(data, ParameterEvent)
            if event.node == fqn(controller_name('azimuth'), ns):
                for p in [*event.new_parameters, *event.changed_parameters]:
                    if p.name in ('law', 'rate_setpoint'):
                        azimuth[p.name] = parameter_value_to_python(p.value)
    if show:
        _progress(total, total, tick)
    if not t:
        raise BagError(f'{path} holds no {ours[STATE_TOPIC]}: nothing to analyse')
    n = max((len(e) for e in eig), default=0)
    eigenvalues = np.full((len(eig), n), np.nan)  # a bag without the monitor: (0, 0)
    for row, e in zip(eigenvalues, eig):
        row[:len(e)] = e
    rec = {'t': np.array(t), 'x': np.array(x), 'effort': np.array(effort),
           'eigenvalues': eigenvalues,
           'eigenvalues_state_index': np.array(eig_index, dtype=int),
           'margins': np.array(margins[-1] if margins else []),
           'friction_t': np.array(friction_t), 'friction_effort': np.array(friction),
           'measured_t': np.array(measured_t), 'measured_x': np.array(measured),
           'current_t': np.array(current_t), 'current': np.array(current)}
    for key, topic in (('inertial', INERTIAL_TOPIC), ('base', BASE_TOPIC)):
        samples = moving[ours[topic]]
        rec[f'{key}_t'] = np.array([t for t, _ in samples])
        rec[f'{key}_x'] = np.array([v for _, v in samples])
    for topic, why in unread.items():
        print(f'  {topic} not read: {why}', file=sys.stderr)
    monitor: dict[str, Any] = {} if status is None else status.to_json()
    monitor.pop('paper_eq33_eigenvalues', None)
    for axis, g in laws.items():
        monitor.update({f'law.{axis}': g.law,
                        **{f'{name}.{axis}': getattr(g, name) for name in LAW_FIGURES[g.law]}})
    # The monitor's laws where it ran; else the azimuth controller's parameter events.
    if 'azimuth' in laws:
        azimuth = {'law': laws['azimuth'].law, 'rate_setpoint': laws['azimuth'].rate_setpoint}
    if azimuth.get('law') == 'rate_pi' and 'rate_setpoint' in azimuth:
        monitor['azimuth_rate_setpoint'] = float(azimuth['rate_setpoint'])
    for axis, values in commands.items():
        monitor[f'saturation_share.{axis}'] = float(np.mean(np.abs(values) >= torque_limit))
    return rec, BagLoop(status, laws, monitor)


LAW_FIGURES = {'velocity_feedback': ('k_v', 'feedforward'),
               'rate_pi': ('kp', 'ki', 'rate_setpoint', 'feedforward'),
               'position_pd': ('kp', 'kd', 'ki', 'setpoint', 'feedforward')}
"""The figures of each law a report shows (the others are unused by it)."""


def _margins_table(values: np.ndarray) -> list[str]:
    """The last ``stability/margins`` the monitor published, as a table."""
    from irst_ros.core.margins import AxisMargins, MARGIN_FIELDS
    from irst_ros.core.state import AXES
    try:
        m = AxisMargins.from_values(list(values), op=None, period=float('nan'),
                                    delay_periods=0)
    except ValueError as exc:
        return [f'The recorded margins do not have the layout this version reads ({exc}).', '']
    out = ['## Margins (the last the monitor published)', '',
           '| axis | loop | ' + ' | '.join(MARGIN_FIELDS) + ' |',
           '|---|---|' + '---|' * len(MARGIN_FIELDS)]
    for kind in ('continuous', 'sampled'):
        for axis in AXES:
            out.append(f'| {axis} | {kind} | ' + ' | '.join(
                f'{v:.4g}' for v in getattr(m, kind)[axis].values()) + ' |')
    return out + ['']


def analyze(path: str | Path, output: str | Path | None = None,
            torque_limit: float | None = None,
            current_limit: Sequence[float] | None = None,
            noise_jitter: tuple[float, float] | None = None,
            friction_share: tuple[dict[str, float], dict[str, float]] | None = None,
            namespace: str | None = None) -> Path:
    """Write ``report.md`` and PNGs for the bag at ``path``; return the report's path.

    ``torque_limit`` (N m) defaults to the one in ``config/gimbal.yaml``, and so do the
    motor's ``current_limit`` (A, (3,)). ``noise_jitter``: the gyro noise's predicted
    share of the pitch and roll jitter (rad RMS), for the sensor section.
    ``friction_share``: as :func:`irst_ros.analysis.campaign.friction_share` gives it
    (``irst analyze --scenario``), for the friction section. ``namespace``: the stack
    to analyse (default: the one the bag recorded, :func:`~irst_ros.bag.reader.bag_namespace`).
    """
    if torque_limit is None:
        from irst_ros.config import defaults_file, parameters_for
        torque_limit = float(parameters_for([defaults_file()], fqn(PLANT))['torque_limit'])
    path = Path(path)
    out = Path(output) if output else path.parent / f'{path.name}_analysis'
    out.mkdir(parents=True, exist_ok=True)
    rec, loop = read_bag(path, torque_limit, namespace)
    status, laws, monitor = loop.status, loop.laws, loop.figures
    m = metrics(rec, monitor.get('azimuth_rate_setpoint'))
    plot_run(rec, f'{path.name}', out / 'states.png')
    los = plot_los(rec, None, path.name, out / 'los.png')
    eig_png = plot_eigenvalues(rec, None if status is None else status.paper_eq33_eigenvalues,
                               out / 'eigenvalues.png')
    lines = [f'# Analysis of {path}', '', f'{len(rec["t"])} states over '
             f'{m["duration_s"]:.3f} s of simulated time.', '', '![states](states.png)', '']
    if eig_png is not None:
        lines += ['![eigenvalues](eigenvalues.png)', '']
    if los is not None:
        lines += [f'Line-of-sight error over the last three quarters (against 0 rad): pitch '
                  f'{m["pitch_los_rms_urad"]:.4g} µrad RMS, roll {m["roll_los_rms_urad"]:.4g} '
                  f'µrad RMS.', '', '![line of sight](los.png)', '']
    if rec['margins'].size:
        lines += _margins_table(rec['margins'])
    if rec['friction_t'].size:
        friction_lines, figures = friction_section(
            rec, {'t': rec['friction_t'], 'effort': rec['friction_effort']},
            monitor.get('azimuth_rate_setpoint'), path.name, out, out,
            shares=friction_shares(*friction_share) if friction_share else None)
        lines += friction_lines
        m.update({f'{axis}_{k}': v for axis, f in figures.items() for k, v in f.items()})
    if rec['current_t'].size:
        from irst_ros.config import defaults_file, parameters_for
        from irst_ros.core.motor import Motor
        # The limits a bag does not record: the defaults', unless given.
        limits = current_limit if current_limit is not None else Motor.from_values(
            parameters_for([defaults_file()], fqn(PLANT))).current_limit
        motor_lines, figures = motor_section(
            rec, {'t': rec['current_t'], 'effort': rec['current']}, limits)
        lines += motor_lines
        m.update({f'{axis}_{k}': v for axis, f in figures.items() for k, v in f.items()})
    inertial = ({'t': rec['inertial_t'], 'x': rec['inertial_x']} if rec['inertial_t'].size
                else None)
    if inertial is not None and rec['base_t'].size:
        base_lines, figures = base_section(
            rec, inertial, {'t': rec['base_t'], 'x': rec['base_x']}, None,
            monitor.get('azimuth_rate_setpoint'), path.name, out, out,
            shares=friction_shares(*friction_share) if friction_share else None)
        lines += base_lines
        m.update(figures)
    if rec['measured_t'].size:
        sensor_lines, figures = sensor_section(
            rec, {'t': rec['measured_t'], 'x': rec['measured_x']}, path.name, out, out,
            inertial, noise_jitter)
        lines += sensor_lines
        m.update({f'{axis}_{k}': v for axis, f in figures.items() for k, v in f.items()})
    lines += ['| metric | value |', '|---|---|']
    lines += [f'| {k} | {v:.5g} |' for k, v in m.items()]
    if status is not None and status.verdict is not None:
        lines += ['', '## Measured beside predicted', '', '| axis | measured rate (1/s) | '
                  'predicted by the monitor (1/s) |', '|---|---|---|']
        for axis in ('pitch', 'roll'):
            lines.append(f'| {axis} | {m[f"{axis}_envelope_rate"]:.5g} | '
                         f'{status.figures[f"predicted_rate.{axis}"]:.5g} |')
        lines += ['', f"The monitor's last status in the bag: {status.summary()}.", '']
        lines += monitor_table(status, rec)
    if laws:
        lines += ['', "| law (the monitor's last) | " + ' | '.join(AXES) + ' |',
                  '|---|' + '---|' * len(AXES),
                  '| law | ' + ' | '.join(laws[a].law for a in AXES) + ' |']
        names = sorted({n for g in laws.values() for n in LAW_FIGURES[g.law]},
                       key=LAW_FIELDS.index)
        lines += [f'| {n} | ' + ' | '.join(f'{getattr(laws[a], n):.5g}' for a in AXES) + ' |'
                  for n in names]
    elif 'azimuth_rate_setpoint' in monitor:
        lines += ['', f"Azimuth rate setpoint (the controller's parameters): "
                  f'{monitor["azimuth_rate_setpoint"]:.5g} rad/s.']
    report = out / 'report.md'
    report.write_text('\n'.join(lines) + '\n')
    (out / 'metrics.json').write_text(json.dumps(
        {**m, **{k: v for k, v in monitor.items()}}, indent=1, default=str))
    return report
