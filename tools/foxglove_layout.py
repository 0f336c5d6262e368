"""Write docs/foxglove/irst.json, the Foxglove layout of a running stack, with the SDK's
layout types (foxglove.layouts): ``python tools/foxglove_layout.py`` after a change here.
A test checks the file is this script's output and that it names only what the viewer
serves.
"""

from __future__ import annotations

import sys
from pathlib import Path

import foxglove.layouts as fl

NS = '/irst'
STATE = f'{NS}/joint_states'
MONITOR = f'{NS}/stability_monitor'
LOOP = '/studio_script/irst_loop'
EIGEN = '/studio_script/irst_eigenvalues'

LOOP_SCRIPT = f"""import {{ Input }} from "./types.ts";

type Output = {{ pitch_urad: number; roll_urad: number; limit: number[] }};

let limit: number[] = [];

export const inputs = ["{STATE}", "{NS}/robot_description"];
export const output = "{LOOP}";

export default function script(
  event: Input<"{STATE}"> | Input<"{NS}/robot_description">,
): Output | undefined {{
  if (event.topic === "{NS}/robot_description") {{
    const text = (event.message as {{ data: string }}).data;
    limit = [...text.matchAll(/effort="([^"]+)"/g)].map((m) => Number(m[1]));
    return undefined;
  }}
  const q = (event.message as {{ position: number[] }}).position;
  return {{ pitch_urad: q[1] * 1e6, roll_urad: q[2] * 1e6, limit }};
}}
"""

EIGEN_SCRIPT = f"""import {{ Input }} from "./types.ts";

type Output = {{ real: number[]; imag: number[] }};

export const inputs = ["{NS}/stability/eigenvalues"];
export const output = "{EIGEN}";

export default function script(event: Input<"{NS}/stability/eigenvalues">): Output {{
  const data = (event.message as {{ data: number[] }}).data;
  const n = data.length / 2;
  return {{ real: data.slice(0, n), imag: data.slice(n) }};
}}
"""


def plot(title: str, series: list[tuple[str, str]], **config: object) -> fl.PlotPanel:
    return fl.PlotPanel(title=title, config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=v, label=label) for v, label in series],
        show_legend=True, **config))


def item(content: object, proportion: float = 1.0) -> fl.SplitItem:
    return fl.SplitItem(proportion=proportion, content=content)


def column(*contents: object) -> fl.SplitContainer:
    return fl.SplitContainer(direction='column', items=[item(c) for c in contents])


def layout() -> fl.Layout:
    errors = plot('LOS error (urad): pitch and roll',
                  [(f'{LOOP}.pitch_urad', 'pitch'), (f'{LOOP}.roll_urad', 'roll')])
    rate = plot("Azimuth rate (rad/s); its setpoint is the Parameters panel's rate_setpoint",
                [(f'{STATE}.velocity[0]', 'azimuth rate')])
    torques = plot('Torques (N*m) and their limit', [
        (f'{STATE}.effort[0]', 'azimuth'), (f'{STATE}.effort[1]', 'pitch'),
        (f'{STATE}.effort[2]', 'roll'), (f'{LOOP}.limit[1]', 'pitch limit'),
        (f'{LOOP}.limit[1].@negative', '-pitch limit')])
    max_real = plot('Largest real part of the closed-loop eigenvalues (1/s)',
                    [(f'{NS}/stability/max_real.data', 'max real')])
    scatter = plot('Closed-loop eigenvalues (imaginary vs real, 1/s)',
                   [(f'{EIGEN}.imag[:]', 'eigenvalues')], x_axis_val='currentCustom',
                   x_axis_path=fl.PlotXAxisPath(value=f'{EIGEN}.real[:]'))
    gimbal = fl.ThreeDeePanel(title='Gimbal', config=fl.ThreeDeeConfig(
        fixed_frame='world', follow_tf='world',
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
           f'{NS}/stability/eigenvalues', '/diagnostics')
"""The topics the layout's panels and scripts read (the benchmark's watcher subscribes
to these; the test finds them in the file independently)."""


def main() -> None:
    path = Path(__file__).resolve().parent.parent / 'docs' / 'foxglove' / 'irst.json'
    path.write_text(layout().to_json() + '\n')
    print(f'wrote {path}', file=sys.stderr)


if __name__ == '__main__':
    main()
