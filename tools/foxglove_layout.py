"""Write the layouts of a running stack: ``python tools/foxglove_layout.py`` after a change here.

- docs/foxglove/irst.json, for Foxglove, with the SDK's layout types (foxglove.layouts);
- docs/lichtblick/irst.json, the same panels in the layout format of Foxglove Studio that
  Lichtblick (its open-source continuation) reads: panels by id (``configById``), a binary
  split tree (``layout``) and the scripts as ``userNodes`` (:func:`lichtblick`).

A test checks both files are this script's output and that they name only what the
viewer serves.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import foxglove.layouts as fl

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from irst_ros.core.monitor_status import LAW_FIELDS  # noqa: E402 - the repository's own
from irst_ros.core.state import AXES  # noqa: E402

RATE_SETPOINT = AXES.index('azimuth') * len(LAW_FIELDS) + LAW_FIELDS.index('rate_setpoint')
"""Where ``stability/laws`` ([axis][field], the monitor's) holds the azimuth rate setpoint."""

NS = '/irst'
STATE = f'{NS}/joint_states'
MONITOR = f'{NS}/stability_monitor'
LOOP = '/studio_script/irst_loop'
EIGEN = '/studio_script/irst_eigenvalues'

LOOP_SCRIPT = f"""import {{ Input }} from "./types";

type Output = {{
  pitch_urad: number;
  roll_urad: number;
  limit: number[];
  low: number[];
  rate_setpoint: number;
}};

let limit: number[] = [];
let rateSetpoint = NaN;

export const inputs = ["{STATE}", "{NS}/robot_description", "{NS}/stability/laws"];
export const output = "{LOOP}";

export default function script(
  event: Input<"{STATE}"> | Input<"{NS}/robot_description"> | Input<"{NS}/stability/laws">,
): Output | undefined {{
  if (event.topic === "{NS}/robot_description") {{
    limit = [...event.message.data.matchAll(/effort="([^"]+)"/g)].map((m) => Number(m[1]));
    return undefined;
  }}
  if (event.topic === "{NS}/stability/laws") {{
    rateSetpoint = event.message.data[{RATE_SETPOINT}] ?? NaN;
    return undefined;
  }}
  const q = event.message.position;
  return {{
    pitch_urad: (q[1] ?? NaN) * 1e6,
    roll_urad: (q[2] ?? NaN) * 1e6,
    limit,
    low: limit.map((v) => -v),
    rate_setpoint: rateSetpoint,
  }};
}}
"""

EIGEN_SCRIPT = f"""import {{ Input }} from "./types";

type Output = {{ real: number[]; imag: number[] }};

export const inputs = ["{NS}/stability/eigenvalues"];
export const output = "{EIGEN}";

export default function script(event: Input<"{NS}/stability/eigenvalues">): Output {{
  const data = Array.from(event.message.data);
  const n = data.length / 2;
  return {{ real: data.slice(0, n), imag: data.slice(n) }};
}}
"""


CAMERA = fl.ThreeDeeCameraState(
    distance=1.2, perspective=True, phi=60.0, theta_offset=45.0, target=(0.0, 0.0, 0.0),
    target_offset=(0.0, 0.0, 0.1), target_orientation=(0.0, 0.0, 0.0, 1.0), fovy=45.0,
    near=0.01, far=100.0)
"""The 3D view's camera: the gimbal (a turret 0.32 m across) filling the panel, from above
and aside."""


WINDOW_S = 10.0
"""The time plots follow the last this many seconds."""


def plot(title: str, series: list[tuple[str, str]], *, show_line: bool = True,
         **config: object) -> fl.PlotPanel:
    # Each follows its own window: synced plots share one x range, which overrides it.
    config = {'following_view_width': WINDOW_S, 'is_synced': False} | config
    return fl.PlotPanel(title=title, config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=v, label=label, show_line=show_line) for v, label in series],
        show_legend=True, **config))


def item(content: object, proportion: float = 1.0) -> fl.SplitItem:
    return fl.SplitItem(proportion=proportion, content=content)


def column(*contents: object) -> fl.SplitContainer:
    return fl.SplitContainer(direction='column', items=[item(c) for c in contents])


def layout() -> fl.Layout:
    errors = plot('LOS error (urad): pitch and roll',
                  [(f'{LOOP}.pitch_urad', 'pitch'), (f'{LOOP}.roll_urad', 'roll')])
    rate = plot('Azimuth rate and its setpoint (rad/s)',
                [(f'{STATE}.velocity[0]', 'azimuth rate'), (f'{LOOP}.rate_setpoint', 'setpoint')])
    torques = plot('Torques (N*m) and their limit', [
        (f'{STATE}.effort[0]', 'azimuth'), (f'{STATE}.effort[1]', 'pitch'),
        (f'{STATE}.effort[2]', 'roll'), (f'{LOOP}.limit[1]', 'pitch limit'),
        (f'{LOOP}.low[1]', '-pitch limit')])
    max_real = plot('Largest real part of the closed-loop eigenvalues (1/s)',
                    [(f'{NS}/stability/max_real.data', 'max real')])
    scatter = plot('Closed-loop eigenvalues (imaginary vs real, 1/s)',
                   [(f'{EIGEN}.imag[:]', 'eigenvalues')], show_line=False,
                   x_axis_val='currentCustom', following_view_width=None,
                   x_axis_path=fl.PlotXAxisPath(value=f'{EIGEN}.real[:]'))
    gimbal = fl.ThreeDeePanel(title='Gimbal', config=fl.ThreeDeeConfig(
        fixed_frame='world', follow_tf='world', camera_state=CAMERA,
        scene=fl.BaseRendererSceneSettings(transforms=fl.BaseRendererTransforms(
            show_label=False)),   # the links' names would cover the gimbal
        layers={'gimbal': fl.BaseRendererUrdfLayerSettings(
            source_type='topic', topic=f'{NS}/robot_description', label='IRST gimbal')}))
    status = f'{MONITOR}'
    verdict = fl.StateTransitionsPanel(title='Stability case and verdict',
                                       config=fl.StateTransitionsConfig(paths=[
        fl.StateTransitionsSeries(
            value=f'/diagnostics.status[:]{{name=="{status}"}}.values[:]{{key=="{key}"}}.value',
            label=key) for key in ('verdict', 'case.azimuth', 'case.pitch', 'case.roll')]))
    return fl.Layout(
        user_scripts={
            'irst_loop': fl.UserScript(name='irst: LOS error and torque limits',
                                       source_code=LOOP_SCRIPT),
            'irst_eigenvalues': fl.UserScript(name='irst: eigenvalues',
                                              source_code=EIGEN_SCRIPT)},
        content=fl.SplitContainer(direction='row', items=[
            item(column(errors, rate, torques), 2.0),
            item(column(gimbal, max_real, scatter), 2.0),
            item(column(verdict, fl.ParametersPanel(title="Gains (the controllers' "
                                                          'parameters)'),
                        fl.DiagnosticsSummaryPanel(config=fl.DiagnosticsSummaryConfig())),
                 1.2)]))


WATCHED = (STATE, '/tf', f'{NS}/robot_description', f'{NS}/stability/max_real',
           f'{NS}/stability/eigenvalues', f'{NS}/stability/laws', '/diagnostics')
"""The topics the layout's panels and scripts read (the benchmark's watcher subscribes
to these; the test finds them in the file independently)."""


_LICHTBLICK_PANELS = {'ThreeDee': '3D', 'DiagnosticsSummary': 'DiagnosticSummary'}
"""Panel types Lichtblick names otherwise; the rest are the same."""


def lichtblick(doc: dict[str, Any]) -> dict[str, Any]:
    """The Foxglove layout ``doc`` (:func:`layout`'s JSON, parsed) in Lichtblick's format.

    Each panel gets the id ``<type>!irst<n>`` (n in reading order) and the fields
    Lichtblick requires and Foxglove leaves implicit (a series' ``enabled`` and
    ``timestampMethod``, a layer's ``instanceId``); an n-way split becomes nested
    two-way splits with the same proportions.
    """
    config_by_id: dict[str, Any] = {}

    def panel(node: dict[str, Any]) -> str:
        kind = _LICHTBLICK_PANELS.get(node['panelType'], node['panelType'])
        panel_id = f'{kind}!irst{len(config_by_id) + 1}'
        config = dict(node.get('config') or {})
        if 'title' in node:
            config['lichtblickPanelTitle'] = node['title']
        if kind in ('Plot', 'StateTransitions'):
            config['paths'] = [{'enabled': True, 'timestampMethod': 'receiveTime'} | path
                               for path in config['paths']]
        if 'xAxisPath' in config:
            config['xAxisPath'] = {'enabled': True} | config['xAxisPath']
        if 'layers' in config:
            config['layers'] = {key: {'instanceId': key, 'visible': True} | layer
                                for key, layer in config['layers'].items()}
        config_by_id[panel_id] = config
        return panel_id

    def split(node: dict[str, Any]) -> str | dict[str, Any]:
        if node['type'] == 'panel':
            return panel(node)
        first, *rest = node['items']
        total = sum(item['proportion'] for item in node['items'])
        head = split(first['content'])
        tail = split(rest[0]['content'] if len(rest) == 1 else
                     {'type': 'split', 'direction': node['direction'], 'items': rest})
        return {'first': head, 'second': tail, 'direction': node['direction'],
                'splitPercentage': round(100.0 * first['proportion'] / total, 3)}

    tree = split(doc['content'])
    return {'configById': config_by_id, 'globalVariables': {},
            'userNodes': doc.get('userScripts', {}), 'playbackConfig': {'speed': 1.0},
            'layout': tree}


def files() -> dict[str, str]:
    """Each layout file's path in the repository and its text."""
    text = layout().to_json()
    return {'docs/foxglove/irst.json': text + '\n',
            'docs/lichtblick/irst.json': json.dumps(lichtblick(json.loads(text)), indent=2) + '\n'}


def main() -> None:
    root = Path(__file__).resolve().parent.parent
    for name, text in files().items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(text)
        print(f'wrote {root / name}', file=sys.stderr)


if __name__ == '__main__':
    main()
