"""Answer only the newest state of the history a late-joining reader is sent."""

from __future__ import annotations

from typing import Any, Callable

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from irst_ros.ros.types import stamp_ns

FIRST_STATE_SETTLE_S = 0.05
"""Wall time a node that answers states waits after its first state before answering.

The ``joint_states`` writer keeps recent history for reliability (irst_ros.ros.qos),
so a controller restarted mid-run is sent the last states at once. They arrive
within microseconds of each other; after this pause the newest is the one the plant
is waiting on, and only it is answered. At start-up it delays state 0's answer once.
"""


def settled(node: Node, callback: Callable[[Any], None],
            settle_s: float = FIRST_STATE_SETTLE_S) -> Callable[[Any], None]:
    """Wrap a ``joint_states`` callback: hold states for ``settle_s`` after the first
    one, then pass on the newest held (by stamp) and every later state unchanged."""
    held: list[Any] = []
    steady = Clock(clock_type=ClockType.STEADY_TIME)
    state = {'open': False, 'timer': None}

    def release() -> None:
        state['timer'].cancel()
        node.destroy_timer(state['timer'])
        state['open'] = True
        if held:
            newest = max(held, key=stamp_ns)
            held.clear()
            callback(newest)

    def on_state(msg: Any) -> None:
        if state['open']:
            callback(msg)
            return
        held.append(msg)
        if state['timer'] is None:
            state['timer'] = node.create_timer(settle_s, release, clock=steady)
    return on_state
