"""Running one node as a process: Jazzy start-up and shutdown, one-line errors."""

from __future__ import annotations

import sys
from typing import Callable

import rclpy
from rclpy.exceptions import (
    InvalidParameterTypeException, InvalidParameterValueException,
    ParameterUninitializedException)
from rclpy.executors import ExternalShutdownException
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
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main_for(factory: Callable[[], Node], name: str) -> Callable[[list[str] | None], None]:
    """Return a console-script ``main(args=None)`` that runs ``factory``'s node."""
    def main(args: list[str] | None = None) -> None:
        sys.exit(run(factory, name, args))
    return main
