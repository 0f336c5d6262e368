"""The entry point of every executable: Ctrl-C held until the node can take it cleanly.

A node process spends its first second importing numpy, scipy and rclpy and creating its
nodes; a SIGINT then (``ros2 launch`` stopped at once, Ctrl-C on a slow start) used to be
lost in an import and leave the process running. Here SIGINT and SIGTERM are blocked
before anything heavy is imported; :func:`irst_ros.ros.runtime.run_many` looks at the
pending signals once the nodes exist, ends cleanly if one came, and only then unblocks
them. ``python -m irst_ros.entry EXE [ARGS]`` runs executable ``EXE`` the same way.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys
from typing import Callable

HELD = {signal.SIGINT, signal.SIGTERM}

MODULES = {
    'plant': 'irst_ros.nodes.plant',
    'controller': 'irst_ros.nodes.controller',
    'disturbance': 'irst_ros.nodes.disturbance',
    'stability_monitor': 'irst_ros.nodes.stability_monitor',
    'recorder': 'irst_ros.nodes.recorder',
    'replay': 'irst_ros.nodes.replay',
    'viewer': 'irst_ros.nodes.viewer',
    'container': 'irst_ros.container',
}
"""Executable name -> the module whose ``main`` it runs (the one list; setup.py's console
scripts and the process commands are built from it)."""


SINGLE_THREADED = ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS')
"""Set to 1 in a node process (unless set already) before numpy loads: the nodes'
matrices are 6x6 to 12x12, and OpenBLAS worker threads spin after every call, taking a
core from the loop for nothing. Only the process's entry sets them; importing a node
module changes no environment."""


def main_of(exe: str) -> Callable[[list[str] | None], None]:
    """Return the console-script ``main`` of executable ``exe``."""
    def main(args: list[str] | None = None) -> None:
        signal.pthread_sigmask(signal.SIG_BLOCK, HELD)
        for var in SINGLE_THREADED:
            os.environ.setdefault(var, '1')
        # The stack's Fast DDS defaults, before rclpy loads the middleware (a user's own
        # profiles file wins).
        from irst_ros.config import use_dds_defaults
        use_dds_defaults()
        importlib.import_module(MODULES[exe]).main(args)
    return main


for _exe in MODULES:
    globals()[_exe] = main_of(_exe)


if __name__ == '__main__':
    if len(sys.argv) < 2 or sys.argv[1] not in MODULES:
        print(f'usage: python -m irst_ros.entry EXE [ARGS]; EXE is one of '
              f'{", ".join(MODULES)}', file=sys.stderr)
        sys.exit(2)
    exe = sys.argv.pop(1)
    main_of(exe)(None)
