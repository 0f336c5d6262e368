"""Several nodes of the stack in one process (ROS 2 composition, the rclpy way).

``ros2 run irst_ros container EXE [--ros-args ...] [-- EXE [--ros-args ...]] ...``
(or ``python -m irst_ros.container ...``) starts each executable's node in one rclpy
context, each with its own ``--ros-args`` (name, namespace, parameter files, remaps):
they stay separate nodes, with their own names, parameters, services and topics, and
still talk over DDS, but share one process, one DDS participant (Fast DDS delivers
between them in-process) and one :class:`~irst_ros.ros.executor.LoopExecutor`. When a
node has done its job (the plant has run ``stop_after``) or on Ctrl-C, every node of
the container stops, cleanly, as a single node does.
"""

from __future__ import annotations

import sys

from irst_ros.procs import NODE_MODULES


def segments(argv: list[str]) -> list[tuple[str, list[str]]]:
    """Split ``EXE ARGS... -- EXE ARGS...`` into ``[(exe, args)]``.

    Raises
    ------
    ValueError
        Naming an unknown executable, or an empty list.
    """
    out: list[tuple[str, list[str]]] = []
    current: list[str] = []
    for token in [*argv, '--']:
        if token != '--':
            current.append(token)
            continue
        if not current:
            continue
        exe, *args = current
        if exe not in NODE_MODULES:
            raise ValueError(f'unknown executable {exe!r}; a container runs '
                             f'{", ".join(sorted(NODE_MODULES))}')
        out.append((exe, args))
        current = []
    if not out:
        raise ValueError('name at least one executable: container EXE [--ros-args ...] '
                         '[-- EXE ...]')
    return out


USAGE = ('usage: ros2 run irst_ros container EXE [--ros-args ...] [-- EXE [--ros-args ...]]'
         ' ...\n\nRuns several nodes of the stack in one process; EXE is one of '
         + ', '.join(sorted(NODE_MODULES)) + '.')


def main(args: list[str] | None = None) -> None:
    argv = sys.argv[1:] if args is None else list(args)
    if not argv or argv[0] in ('-h', '--help'):
        print(USAGE)
        sys.exit(0 if argv else 2)
    try:
        parts = segments(argv)
    except ValueError as exc:
        print(f'container: {exc}', file=sys.stderr)
        sys.exit(2)
    from irst_ros.ros.runtime import factory_for, run_many
    sys.exit(run_many([factory_for(exe, node_args) for exe, node_args in parts], 'container'))


if __name__ == '__main__':
    main()
