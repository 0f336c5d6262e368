"""Message types by name, and stamps from simulated nanoseconds."""

from __future__ import annotations

import importlib
from typing import Any

from builtin_interfaces.msg import Time


def message_class(type_name: str) -> Any:
    """Return the Python class of ``pkg/msg/Type``.

    Raises ImportError, AttributeError or ValueError for a name that is not one.
    """
    package, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


def stamp(ns: int) -> Time:
    """Return a builtin_interfaces/Time for ``ns`` nanoseconds."""
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
