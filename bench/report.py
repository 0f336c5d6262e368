"""What a run's report and a node's start-up spend on YAML and figures.

Each figure is compared, in the same run, with the way it was made before session 15:
the parameter files parsed by PyYAML's pure-Python loader, the line-of-sight figure laid
out by ``tight_layout``, the Bode figure with matplotlib's minor ticks on its log axes.
"""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path
from typing import Callable

import numpy as np

from common import Row

NAME = 'report'


def _best(fn: Callable[[], object], repeats: int) -> float:
    """The shortest of ``repeats`` runs of ``fn`` (s), after one to warm up."""
    fn()
    best = math.inf
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def _record(seconds: float) -> dict[str, np.ndarray]:
    """A scan-like record at 1 kHz: pitch and roll wobbling, the azimuth at 2 pi rad/s."""
    t = np.arange(int(seconds * 1000) + 1) * 1e-3
    x = np.zeros((t.size, 6))
    x[:, 1] = 1e-3 * np.sin(2 * np.pi * 3.0 * t) + 2e-4 * np.sin(2 * np.pi * 41.0 * t)
    x[:, 2] = 5e-4 * np.sin(2 * np.pi * 7.0 * t)
    x[:, 3] = 2 * np.pi
    eig = np.column_stack([np.full((200, 5), -1.5), np.linspace(-9, 9, 5)[None].repeat(200, 0)])
    return {'t': t, 'x': x, 'effort': np.zeros((t.size, 3)), 'eigenvalues': eig,
            'eigenvalues_state_index': np.linspace(0, t.size - 1, 200).astype(int)}


def run(quick: bool = False) -> list[Row]:
    import yaml

    from irst_ros import yaml_io
    from irst_ros.analysis import figures, report
    from irst_ros.analysis.loops import setup_from_scenario, write_loops_report
    from irst_ros.config import defaults_file
    from irst_ros.scenario import Scenario

    repeats = 2 if quick else 5
    rows = []
    text = defaults_file().read_text()
    fast = _best(lambda: yaml_io.load(text, unique_keys=True), repeats * 4)
    slow = _best(lambda: yaml.load(text, Loader=yaml.SafeLoader), repeats * 4)
    rows.append(Row(NAME, f'parse config/gimbal.yaml ({len(text)} bytes; each node reads '
                    'it and two more), libyaml (irst_ros.yaml_io)', 1e3 * fast, 'ms',
                    "PyYAML's pure-Python SafeLoader, same run", 1e3 * slow))
    doc = yaml.safe_load(text)
    fast = _best(lambda: yaml_io.dump(doc, sort_keys=False), repeats * 4)
    slow = _best(lambda: yaml.safe_dump(doc, sort_keys=False), repeats * 4)
    rows.append(Row(NAME, 'write it back (as the recorder rewrites metadata.yaml), libyaml',
                    1e3 * fast, 'ms', "PyYAML's pure-Python emitter, same run", 1e3 * slow,
                    note='the same text' if yaml_io.dump(doc, sort_keys=False)
                    == yaml.safe_dump(doc, sort_keys=False) else 'TEXT DIFFERS'))

    work = Path(tempfile.mkdtemp(prefix='irst-bench-report-'))
    setup = setup_from_scenario(Scenario.load('scan'))

    def loops() -> None:   # what irst up draws of the plan's loops
        write_loops_report(setup, work / 'loops', cross_check=False, figures=('bode',))
    thin = _best(loops, repeats)
    kept = figures.THIN_FROM_DECADES
    figures.THIN_FROM_DECADES = math.inf    # every log axis keeps matplotlib's ticks
    try:
        default = _best(loops, repeats)
    finally:
        figures.THIN_FROM_DECADES = kept
    rows.append(Row(NAME, "irst up's Bode figure (3 axes, 5.5 decades), minor ticks at 2 "
                    'and 5 (irst_ros.analysis.figures)', 1e3 * thin, 'ms',
                    "matplotlib's minor ticks, same run", 1e3 * default))

    rec = _record(20.0)
    los = _best(lambda: report.plot_los(rec, None, 'bench', work / 'los.png'), repeats)
    by_hand = report.save

    def tight(fig, path, **kw):  # type: ignore[no-untyped-def]
        kw.pop('margins', None)
        return by_hand(fig, path, **kw)
    report.save = tight
    try:
        los_tight = _best(lambda: report.plot_los(rec, None, 'bench', work / 'los.png'),
                          repeats)
    finally:
        report.save = by_hand
    rows.append(Row(NAME, 'line-of-sight figure of a 20 s run, laid out by hand', 1e3 * los,
                    'ms', 'tight_layout, same run', 1e3 * los_tight))
    eig = _best(lambda: report.plot_eigenvalues(rec, None, work / 'eig.png'), repeats)
    rows.append(Row(NAME, 'eigenvalue figure (200 samples of 5 pairs, one collection)',
                    1e3 * eig, 'ms'))
    states = _best(lambda: report.plot_run(rec, 'bench', work / 'states.png'), repeats)
    rows.append(Row(NAME, 'states figure of a 20 s run', 1e3 * states, 'ms'))
    import shutil
    shutil.rmtree(work, ignore_errors=True)
    return rows
