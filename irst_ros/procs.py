"""Starting and stopping node processes with their own ROS domain (no rclpy here).

Used by the ``irst`` command and by the tests: every node is its own process,
started as ``python -m irst_ros.entry <exe> --ros-args ...``, and stopped by its
PID with SIGINT, then SIGTERM, then SIGKILL, each with a bound.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

from irst_ros.config import defaults_file, use_dds_defaults, write_overrides
from irst_ros.entry import MODULES as _MODULES
from irst_ros.errors import IrstError
from irst_ros.names import NAMESPACE

NODE_MODULES = {exe: m for exe, m in _MODULES.items() if exe != 'container'}
"""Executable name -> node module, for the executables that are one node."""


def ros_env(domain_id: int, base: dict[str, str] | None = None) -> dict[str, str]:
    """Return an environment for a run isolated on ``domain_id`` and on localhost."""
    env = dict(os.environ if base is None else base)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    use_dds_defaults(env)
    env['PYTHONUNBUFFERED'] = '1'
    return env


def pick_domain_id() -> int:
    """Return the domain id of a run not told one: ``ROS_DOMAIN_ID`` when the environment
    sets it (as any ROS 2 tool would), else one in 1..100 unlikely to be used by another
    run on this machine."""
    given = os.environ.get('ROS_DOMAIN_ID', '').strip()
    if given:
        try:
            domain = int(given)
        except ValueError:
            raise IrstError(f'ROS_DOMAIN_ID={given!r} is not a whole number; set it to one '
                            'in 0..101, or unset it for a random domain') from None
        if not 0 <= domain <= 101:
            raise IrstError(f'ROS_DOMAIN_ID={domain} is outside 0..101 (what Fast DDS can '
                            'map to ports here); set one inside it, or unset it')
        return domain
    return random.Random(os.getpid() ^ time.time_ns()).randint(1, 100)


def nth_domain_id(domain: int, n: int) -> int:
    """The domain of the ``n``-th of several runs that start from ``domain`` (n = 0 is
    ``domain`` itself): each run its own, since a stopped run's readers linger in DDS
    discovery until their lease expires and the next plant would count them."""
    return domain if n == 0 else 1 + (domain - 1 + n) % 100


def ros_args(*, name: str, namespace: str, params_files: Sequence[str | Path],
             remaps: Sequence[str] = ()) -> list[str]:
    """Return the ``--ros-args`` of one node named ``name`` in ``namespace``, with exactly
    these parameter files (as ``ros2 run`` / ``ros2 launch`` would pass them)."""
    args = ['--ros-args', '-r', f'__ns:={namespace}', '-r', f'__node:={name}']
    for remap in remaps:
        args += ['-r', remap]
    for path in params_files:
        args += ['--params-file', str(path)]
    return args


def node_argv(exe: str, **kwargs: Any) -> list[str]:
    """Return the argv of node ``exe`` in its own process; ``kwargs`` as :func:`ros_args`."""
    return process_argv([(exe, ros_args(**kwargs))])


def container_arguments(nodes: Sequence[tuple[str, Sequence[str]]]) -> list[str]:
    """Return the arguments of :mod:`irst_ros.container` for ``nodes`` =
    ``[(exe, its ros_args)]``: ``EXE ARGS -- EXE ARGS ...``."""
    out: list[str] = []
    for exe, args in nodes:
        out += (['--'] if out else []) + [exe, *args]
    return out


def process_argv(nodes: Sequence[tuple[str, Sequence[str]]]) -> list[str]:
    """Return the argv of one process running ``nodes`` = ``[(exe, its ros_args)]``: the
    node's own executable for one, a container (:func:`container_arguments`) for more."""
    if len(nodes) == 1:
        ((exe, args),) = nodes
        return [sys.executable, '-m', 'irst_ros.entry', exe, *args]
    return [sys.executable, '-m', 'irst_ros.entry', 'container', *container_arguments(nodes)]


def node_command(exe: str, *, work_dir: Path, params_files: Sequence[str | Path] = (),
                 overrides: dict[str, Any] | None = None, namespace: str = NAMESPACE,
                 name: str | None = None, remaps: Sequence[str] = ()) -> list[str]:
    """Return the argv that runs node ``exe`` with parameter files and overrides.

    The defaults file comes first, then ``params_files``, then ``overrides`` written
    to ``work_dir`` as a section for exactly this node, so they win over every file
    (a ``-p`` would lose to a node-specific file section).
    """
    node_name = name or exe
    files = [defaults_file(), *params_files]
    if overrides:
        fqn = f'{namespace.rstrip("/")}/{node_name}'
        path = Path(work_dir) / f'{fqn.strip("/").replace("/", ".")}.overrides.yaml'
        files.append(write_overrides(path, fqn, overrides))
    return node_argv(exe, name=node_name, namespace=namespace, params_files=files,
                     remaps=remaps)


@dataclass
class NodeProcess:
    """One running node: its name, the Popen, where its output goes."""

    label: str
    popen: subprocess.Popen[bytes]
    log_path: Path | None = None
    _log: Any = field(default=None, repr=False)

    @property
    def pid(self) -> int:
        return self.popen.pid

    def poll(self) -> int | None:
        return self.popen.poll()

    def stop(self, interrupt_s: float = 5.0, terminate_s: float = 3.0) -> int:
        """Stop the process by its PID: SIGINT, then SIGTERM, then SIGKILL; return the code."""
        for sig, bound in ((signal.SIGINT, interrupt_s), (signal.SIGTERM, terminate_s),
                           (signal.SIGKILL, 5.0)):
            if self.popen.poll() is not None:
                break
            try:
                self.popen.send_signal(sig)
            except ProcessLookupError:
                break
            try:
                self.popen.wait(timeout=bound)
            except subprocess.TimeoutExpired:
                continue
        code = self.popen.wait()
        if self._log is not None:
            self._log.close()
            self._log = None
        return code

    def output(self) -> str:
        """Return what the process wrote so far (when it logs to a file)."""
        if self.log_path is None or not self.log_path.exists():
            return ''
        return self.log_path.read_text(errors='replace')


def start_node(label: str, argv: list[str], env: dict[str, str],
               log_path: Path | None = None) -> NodeProcess:
    """Start ``argv`` as its own process group, output to ``log_path`` (or inherited)."""
    log = open(log_path, 'wb') if log_path is not None else None
    popen = subprocess.Popen(argv, env=env, stdin=subprocess.DEVNULL,
                             stdout=log if log else None,
                             stderr=subprocess.STDOUT if log else None,
                             start_new_session=True)
    return NodeProcess(label, popen, log_path, log)
