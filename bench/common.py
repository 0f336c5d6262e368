"""Shared by the benchmarks: result rows, the table, the machine they ran on."""

from __future__ import annotations

import os
import platform
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


@dataclass
class Row:
    """One measured figure, with what it is compared with in the same run."""

    bench: str
    metric: str
    value: float
    unit: str
    reference: str = ''          # what it is compared with
    reference_value: float = float('nan')
    target: str = ''             # the target, in words
    met: bool | None = None
    note: str = ''

    @property
    def ratio(self) -> float:
        return self.value / self.reference_value if self.reference_value else float('nan')

    def as_dict(self) -> dict:
        return {**asdict(self), 'ratio': self.ratio}


def machine() -> dict:
    """What the figures were measured on."""
    cpu = ''
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                cpu = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    import numpy
    import scipy
    return {'cpu': cpu, 'cores': os.cpu_count(), 'python': platform.python_version(),
            'numpy': numpy.__version__, 'scipy': scipy.__version__,
            'rmw': os.environ.get('RMW_IMPLEMENTATION', '')}


def fmt(value: float) -> str:
    if value != value:  # NaN
        return '-'
    if abs(value) >= 1e4 or (0 < abs(value) < 1e-2):
        return f'{value:.3g}'
    return f'{value:.4g}'


def table(rows: list[Row]) -> str:
    """A Markdown table of the rows."""
    lines = ['| bench | metric | value | unit | compared with | ratio | target | met | note |',
             '|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        ref = f'{r.reference} ({fmt(r.reference_value)})' if r.reference else ''
        met = '' if r.met is None else ('yes' if r.met else '**no**')
        lines.append(f'| {r.bench} | {r.metric} | {fmt(r.value)} | {r.unit} | {ref} | '
                     f'{fmt(r.ratio) if r.reference else ""} | {r.target} | {met} | '
                     f'{r.note} |')
    return '\n'.join(lines)
