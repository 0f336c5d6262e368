"""Running one node as a process: Jazzy start-up and shutdown, one-line errors."""

from __future__ import annotations

import sys
import time
from typing import Callable

import rclpy
from rclpy.exceptions import (
    InvalidParameterTypeException, InvalidParameterValueException,
    ParameterUninitializedException)
from rclpy.executors import ExternalShutdownException
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

from irst_ros.errors import IrstError
from irst_ros.ros.executor import LoopExecutor

STARTUP_ERRORS = (IrstError, InvalidParameterValueException, InvalidParameterTypeException,
                  ParameterUninitializedException)

EXIT_CONFIG = 2
RCLError = _rclpy.RCLError


class NodeFinished(Exception):
    """Raised from a callback when a node has done its job and the process should end."""


def run(factory: Callable[[], Node], name: str, args: list[str] | None = None) -> int:
    """Create the node with ``factory`` and spin it until shutdown; return the exit code.

    A configuration error while the node starts prints one line naming it and
    returns 2, never a traceback. Ctrl-C ends quietly with 0.
    """
    try:
        rclpy.init(args=args)
    except RCLError as exc:
        # A parameter file rcl cannot parse: its message names the file and the line.
        print(f'{name}: {str(exc).split(", at /")[0]}', file=sys.stderr)
        return EXIT_CONFIG
    try:
        node = factory()
    except STARTUP_ERRORS as exc:
        print(f'{name}: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return EXIT_CONFIG
    except (KeyboardInterrupt, ExternalShutdownException):
        rclpy.try_shutdown()
        return 0
    executor = LoopExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    except NodeFinished:
        pass
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        flush_publishers(node)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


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


def main_for(factory: Callable[[], Node], name: str) -> Callable[[list[str] | None], None]:
    """Return a console-script ``main(args=None)`` that runs ``factory``'s node."""
    def main(args: list[str] | None = None) -> None:
        sys.exit(run(factory, name, args))
    return main
