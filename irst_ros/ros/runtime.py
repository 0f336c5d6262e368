"""Running one node as a process: Jazzy start-up and shutdown, one-line errors, --help.

Shutdown is clean under any signal pattern. While the nodes spin, the first SIGINT or
SIGTERM asks the executor to stop (:meth:`~irst_ros.ros.executor.LoopExecutor.request_stop`;
rclpy's own handler is not installed): the callback running then completes, so no
callback is ever cut in half (a recorder's bag write, interrupted inside an MCAP record,
once left a bag whose last chunk could not be read). Only a signal that comes more than
:data:`STUCK_S` after the first, with a callback still running, interrupts it
(KeyboardInterrupt), so a callback that never returns cannot hold the process. From the
end of the spin both signals are ignored while the node flushes what it published and
is destroyed, so a second signal (``ros2 launch`` forwards Ctrl-C to a process group
that the terminal already signalled) cannot interrupt the clean-up with a traceback. The
flush is bounded (:data:`FLUSH_S`), within launch's SIGTERM-to-SIGKILL grace, and so is
the teardown after it (:data:`TEARDOWN_S`), once every bag is closed. During
start-up, before any callback runs, a signal is a KeyboardInterrupt.
"""

from __future__ import annotations

import faulthandler
import importlib
import re
import signal
import sys
import time
import traceback
from typing import Any, Callable, Sequence
from weakref import WeakKeyDictionary

import rclpy
from rclpy.exceptions import (
    InvalidParameterTypeException, InvalidParameterValueException,
    ParameterUninitializedException)
from rclpy.executors import ExternalShutdownException
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

from irst_ros.config import defaults_file, parameters_for
from irst_ros.entry import HELD
from irst_ros import names
from irst_ros.errors import IrstError
from irst_ros.procs import NODE_MODULES
from irst_ros.ros import deadline
from irst_ros.ros.executor import LoopExecutor
from irst_ros.core.schema import ParamSpec

STARTUP_ERRORS = (IrstError, InvalidParameterValueException, InvalidParameterTypeException,
                  ParameterUninitializedException)

EXIT_CONFIG = 2
RCLError = _rclpy.RCLError


def startup_message(exc: Exception) -> str:
    """The line a refused start-up prints: the error, and for rclpy's refusal of a value's
    type (``-p rate_hz:=250`` is an integer to ROS) how to write it."""
    text = str(exc)
    if isinstance(exc, InvalidParameterTypeException):
        found = re.search(r"to '(.*)' of type '(\w+)', expecting type '(?:Type\.)?(\w+)'",
                          text)
        if found and found[2] == 'INTEGER' and found[3] == 'DOUBLE':
            return f'{text}; write it with a decimal point ({found[1]}.0)'
        if found:
            return (f'{text}; give it as a {found[3].lower().replace("_", " ")} (--help lists '
                    'every parameter and its type)')
    return text


class NodeFinished(Exception):
    """Raised from a callback when a node has done its job and the process should end."""


def _ignore_signals() -> None:
    """From here on SIGINT and SIGTERM no longer interrupt: the node is already ending."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)


def run(factory: Callable[[], Node], name: str, args: list[str] | None = None) -> int:
    """Create the node with ``factory`` and spin it until shutdown; return the exit code.

    A configuration error while the node starts prints one line naming it and
    returns 2, never a traceback. Ctrl-C or SIGTERM, at any moment and any number of
    times, ends quietly with 0.
    """
    return run_many([factory], name, args)


def factory_for(exe: str, cli_args: list[str]) -> Callable[[], Node]:
    """Return a factory of executable ``exe``'s node with its own ``--ros-args``
    (``cli_args``), for a process that holds several nodes."""
    module = importlib.import_module(NODE_MODULES[exe])

    def make() -> Node:
        return module.node_factory(cli_args=list(cli_args), use_global_arguments=False)
    return make


def run_many(factories: Sequence[Callable[[], Node]], name: str,
             args: list[str] | None = None) -> int:
    """Create every node, spin them together in one LoopExecutor until shutdown or until
    one has done its job (:class:`NodeFinished`); return the exit code. Errors and
    signals as :func:`run`. At the end every node is flushed before any is destroyed,
    so a recorder among them writes what the others sent last."""
    # SIGTERM as Ctrl-C: launch escalates to it, systemd and CI runners send it.
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    nodes: list[Node] = []
    try:
        return _run_many(factories, name, args, nodes)
    except KeyboardInterrupt:  # between two steps of start-up or shutdown
        return _end(nodes)


TEARDOWN_S = 3.0
"""Longest the nodes' destruction and rclpy's shutdown may take, once every node has
closed what it writes. Fast DDS 2.14 can hang there, rarely, when the peers leave at the
same moment, in the destruction of the process's participant (rmw_fastrtps does it in
the last node's ``destroy_node``: ``destroy_participant`` first waits in
``DomainParticipant::set_listener`` for the discovery callbacks under way): for minutes
in a bench follower, past the bound in a follower process at a ``ros2 launch`` Ctrl-C
in CI, each time inside rcl, holding the GIL. Past the bound the process writes every
thread's traceback to stderr (faulthandler's ``Timeout (0:00:03)!``) and ends with the
status it was going to end with: everything it wrote is closed and flushed by then, and
only the middleware's clean-up is cut (its peers drop it when its lease expires). Both
watchdogs are C threads that need no GIL (:mod:`irst_ros.ros.deadline`; without glibc's
timers, faulthandler ends it, with 1). 3 s plus the flush keeps the whole stop within
``ros2 launch``'s 5 s from SIGINT to SIGTERM."""


_CLOSERS: WeakKeyDictionary[Node, Callable[[Node], None]] = WeakKeyDictionary()


def close_before_teardown(node: Node, close: Callable[[Node], None]) -> None:
    """Register what ``node`` writes and must close at exit (a recorder's bag, a server):
    the process calls ``close(node)`` before it destroys any node, outside the teardown's
    bound (:data:`TEARDOWN_S`), so that bound never cuts a file short. ``close`` must be
    safe to call again (``destroy_node`` calls it too, for nodes run elsewhere)."""
    _CLOSERS[node] = close


def _end(nodes: list[Node], status: int = 0) -> int:
    """Close what the nodes write (:func:`close_before_teardown`), then destroy them and
    shut rclpy down, bounded by :data:`TEARDOWN_S`; return ``status``, the process's exit
    status, which a teardown past the bound ends it with. Signals are ignored from here
    on."""
    _ignore_signals()
    for node in nodes:
        close = _CLOSERS.get(node)
        if close is not None:
            close(node)
    for stream in (sys.stdout, sys.stderr):  # an exit past the bound skips Python's flush
        stream.flush()
    try:
        stop: deadline.ExitDeadline | None = deadline.ExitDeadline(
            seconds=TEARDOWN_S + DUMP_S, status=status)
    except OSError:  # no glibc timers here: faulthandler ends it, with 1
        stop = None
    faulthandler.dump_traceback_later(TEARDOWN_S, exit=stop is None)
    try:
        for node in nodes:
            node.destroy_node()
        nodes.clear()
        rclpy.try_shutdown()
    finally:
        faulthandler.cancel_dump_traceback_later()
        if stop is not None:
            stop.cancel()
    return status


DUMP_S = 0.25
"""Time the tracebacks get to be written between the teardown's bound and the exit."""


def _run_many(factories: Sequence[Callable[[], Node]], name: str, args: list[str] | None,
              nodes: list[Node]) -> int:
    try:
        # No rclpy signal handler: it shuts the context down from its own thread while
        # this one may be inside rcl (a wait, a take, a publish), a race that ended a
        # process by SIGSEGV at Ctrl-C. Python's handler runs here, in the main thread,
        # between two calls (_stop_on_signals); the executor's waits last at most its
        # slow period (0.1 s), so a signal is taken within that.
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:
        # A parameter file rcl cannot parse: its message names the file and the line.
        print(f'{name}: {str(exc).split(", at /")[0]}', file=sys.stderr)
        return EXIT_CONFIG
    try:
        for factory in factories:
            nodes.append(factory())
    except STARTUP_ERRORS as exc:
        _ignore_signals()
        print(f'{name}: {startup_message(exc)}', file=sys.stderr)
        return _end(nodes, EXIT_CONFIG)
    except (KeyboardInterrupt, ExternalShutdownException):
        return _end(nodes)
    # Signals held since start-up (irst_ros.entry): one that came meanwhile ends it here.
    if signal.sigpending() & HELD:
        return _end(nodes)
    executor = LoopExecutor()
    for node in nodes:
        executor.add_node(node)
    _stop_on_signals(executor)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, HELD)
    status = 1
    try:
        executor.spin()
        status = 0
    except (NodeFinished, KeyboardInterrupt, ExternalShutdownException):
        status = 0
    except Exception:  # noqa: BLE001 - a callback's error: told now, before the teardown
        traceback.print_exc()
    finally:
        _ignore_signals()
        flush_by = time.monotonic() + FLUSH_S
        for node in nodes:
            flush_publishers(node, max(0.0, flush_by - time.monotonic()))
        executor.shutdown()
        _end(nodes, status)
    return status


STUCK_S = 2.0
"""Seconds after the first signal from which another one interrupts a running callback."""


def _stop_on_signals(executor: LoopExecutor) -> None:
    """Make SIGINT and SIGTERM stop ``executor`` between callbacks (see the module's notes)."""
    first: list[float] = []

    def on_signal(signum: int, frame: Any) -> None:
        if first and time.monotonic() - first[0] > STUCK_S:
            raise KeyboardInterrupt   # a callback has not returned since the first signal
        if not first:
            first.append(time.monotonic())
        executor.request_stop()
    for sig in HELD:
        signal.signal(sig, on_signal)


FLUSH_S = 3.5
"""Longest a node waits at exit for its readers to acknowledge what it published."""


def flush_publishers(node: Node, timeout_s: float = FLUSH_S) -> None:
    """Wait (bounded) until every reliable reader acknowledged every sample.

    A sample lost on the way is resent when the reader asks for it, but a reader
    learns of a loss only from a later sample or the writer's next heartbeat (every
    3 s in Fast DDS). The last samples before a node exits would be lost for good.
    """
    deadline = time.monotonic() + timeout_s
    for pub in list(node.publishers):
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return
        try:
            pub.wait_for_all_acked(Duration(nanoseconds=int(remaining * 1e9)))
        except Exception:  # noqa: BLE001 - a context already shut down by Ctrl-C
            return


def usage(name: str, summary: str, specs: Sequence[ParamSpec], fqn: str) -> str:
    """Return the ``--help`` text of executable ``name``: its parameters with type, range,
    default (from the package's ``config/gimbal.yaml`` for node ``fqn``) and meaning."""
    try:
        defaults = parameters_for([defaults_file()], fqn)
    except IrstError:
        defaults = {}
    lines = [f'usage: ros2 run irst_ros {name} [--ros-args -p NAME:=VALUE ... '
             f'--params-file FILE ...]', '', summary, '', 'parameters:']
    for spec in specs:
        bounds = (f' [{spec.lo:g}, {spec.hi:g}]' if spec.lo is not None and spec.hi is not None
                  else '')
        flags = ', read-only' if spec.read_only else ''
        lines.append(f'  {spec.name} ({spec.kind}{bounds}{flags}; default '
                     f'{defaults.get(spec.name, "none")!r})')
        lines.append(f'      {spec.description}')
    lines += ['', f'Defaults: {defaults_file()}; a scenario file or -p overrides them.']
    return '\n'.join(lines)


def main_for(factory: Callable[[], Node], name: str, *, specs: Sequence[ParamSpec] = (),
             summary: str = '', fqn: str = '') -> Callable[[list[str] | None], None]:
    """Return a console-script ``main(args=None)`` that runs ``factory``'s node.

    ``-h``/``--help`` before any ``--ros-args`` prints :func:`usage` and exits 0.
    """
    def main(args: list[str] | None = None) -> None:
        argv = sys.argv[1:] if args is None else list(args)
        ours = argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
        if '-h' in ours or '--help' in ours:
            print(usage(name, summary, specs, fqn or names.fqn(name)))
            sys.exit(0)
        sys.exit(run(factory, name, args))
    return main
