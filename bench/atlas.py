"""Stability atlas: a (pitch k_v, azimuth rate) sweep, predicted and simulated."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from common import Row

NAME = 'atlas'


def run(quick: bool = False) -> list[Row]:
    from irst_ros.analysis.atlas import plot_atlas, stability_atlas
    from irst_ros.config import defaults_file, parameters_for
    from irst_ros.core.params import GimbalParams

    values = parameters_for([defaults_file()], '/irst/plant')
    p = GimbalParams.from_mapping({k: v for k, v in values.items() if k.startswith('gimbal.')})
    nx, ny = (11, 7) if quick else (26, 25)
    start = time.perf_counter()
    atlas = stability_atlas(p, np.linspace(-1.0, 1.5, nx), np.linspace(0.0, 12.0, ny),
                            duration=10.0, rate_hz=float(values['rate_hz']))
    elapsed = time.perf_counter() - start
    png = plot_atlas(atlas, Path(tempfile.mkdtemp(prefix='irst-atlas-')) / 'atlas.png')
    steps = nx * ny * 10.0 * float(values['rate_hz'])
    return [
        Row(NAME, f'{nx} x {ny} cells, 10 s simulated each, predicted and simulated',
            elapsed, 's', target='in seconds', met=elapsed < 60.0,
            note=f'{steps / elapsed / 1e6:.2f} M gimbal-steps/s with the laws; {png}'),
        Row(NAME, 'largest |simulated - predicted| growth rate', atlas.agreement, '1/s',
            note=f'unstable cells predicted {int((atlas.predicted > 0).sum())}, simulated '
                 f'{int((atlas.simulated > 0).sum())}'),
    ]
