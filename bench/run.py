"""Run the benchmarks and print their figures: ``./irst bench [NAME ...] [--quick]``.

Prints a Markdown table per benchmark as it finishes, then writes every figure with
the machine it was measured on to ``bench/results.json`` (or ``--json``). Figures
are compared with a reference measured in the same run; ratios travel between
machines better than absolute times.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import time
from pathlib import Path

from common import ROOT, machine, table

BENCHES = ('plant_core', 'monitor', 'messages', 'report', 'bags', 'lockstep', 'realtime', 'atlas',
           'montecarlo', 'viewer')
LONG = ('endurance',)  # run only when named


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('names', nargs='*', help=f'benchmarks to run (default all: '
                        f'{", ".join(BENCHES)})')
    parser.add_argument('--quick', action='store_true', help='smaller sizes, for a smoke run')
    parser.add_argument('--json', type=Path, default=ROOT / 'bench' / 'results.json')
    parser.add_argument('--minutes', type=float, default=None,
                        help='length of the endurance run (default 10)')
    args = parser.parse_args()
    unknown = [n for n in args.names if n not in BENCHES + LONG]
    if unknown:
        parser.error(f'unknown benchmark(s) {", ".join(unknown)}; choose among '
                     f'{", ".join(BENCHES + LONG)}')
    if args.minutes is not None:
        import os
        os.environ['IRST_ENDURANCE_MINUTES'] = str(args.minutes)
    rows = []
    info = machine()
    print(f'machine: {info["cpu"]}, {info["cores"]} cores; Python {info["python"]}, '
          f'numpy {info["numpy"]}, scipy {info["scipy"]}', flush=True)
    for name in args.names or BENCHES:
        start = time.monotonic()
        got = importlib.import_module(name).run(quick=args.quick)
        print(f'\n## {name} ({time.monotonic() - start:.0f} s)\n\n{table(got)}', flush=True)
        rows += got
    args.json.write_text(json.dumps({'machine': info, 'quick': args.quick,
                                     'date': time.strftime('%Y-%m-%d %H:%M'),
                                     'rows': [r.as_dict() for r in rows]}, indent=1))
    print(f'\nfigures: {args.json}')
    missed = [r for r in rows if r.met is False]
    if missed:
        print('targets missed: ' + '; '.join(f'{r.bench}: {r.metric}' for r in missed))
    return 0


if __name__ == '__main__':
    sys.exit(main())
