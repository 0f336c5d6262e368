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


def state_time(last_stamp_ns: int | None, node: Any) -> Time:
    """Return the simulated time a node has reached: the stamp of the newest state it
    handled, or its node clock before the first.

    The stack's nodes take time from the states, not from ``/clock``: a lockstep
    run then needs no ``/clock`` reader per node, and stays deterministic.
    """
    if last_stamp_ns is None:
        return node.get_clock().now().to_msg()
    return stamp(last_stamp_ns)


def labelled_layout(*dims: tuple[str, tuple[str, ...]]) -> Any:
    """Return a std_msgs/MultiArrayLayout of row-major ``dims`` (outermost first), each
    ``(name, entries)``: a dimension's label is ``name(entry,entry,...)``, so the message
    names its own numbers."""
    from std_msgs.msg import MultiArrayDimension, MultiArrayLayout
    strides = []
    stride = 1
    for _, items in reversed(dims):
        stride *= len(items)
        strides.append(stride)
    return MultiArrayLayout(dim=[
        MultiArrayDimension(label=f'{name}({",".join(items)})', size=len(items), stride=s)
        for (name, items), s in zip(dims, reversed(strides))])
