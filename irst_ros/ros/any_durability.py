"""Input readers that the standard tools' default QoS meets, without giving up lockstep.

The stack's own writers are transient-local, and so must the plant's input readers be:
a controller restarted mid-run answers the state the plant waits on, and that answer
may leave before the plant's reader has matched the new writer; only a transient-local
reader is sent it then. But ``ros2 topic pub`` offers volatile at its default QoS, which
a transient-local reader refuses. So each input has two readers on the same topic: the
transient-local one, and a volatile twin that also matches volatile writers. A sample
of a transient-local writer reaches both; the sample's identity (the writer's source
timestamp and publication sequence number) lets only the first copy through, whichever
reader delivers it first.
"""

from __future__ import annotations

from collections import deque
from typing import Any, Callable

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.subscription import Subscription

SEEN = 256
"""Sample identities remembered per topic: far more than can be in flight at once."""


def subscribe_any_durability(node: Node, msg_type: Any, topic: str,
                             callback: Callable[[Any], None],
                             profile: QoSProfile) -> list[Subscription]:
    """Subscribe ``callback`` to ``topic`` for writers of any durability; each sample is
    handed over once. Returns both subscriptions (for the executor's hot list)."""
    seen: set[tuple[int, int]] = set()
    order: deque[tuple[int, int]] = deque()

    def once(msg: Any, info: dict[str, Any]) -> None:
        key = (info['source_timestamp'], info['publication_sequence_number'])
        if key in seen:
            return
        seen.add(key)
        order.append(key)
        if len(order) > SEEN:
            seen.discard(order.popleft())
        callback(msg)

    volatile = QoSProfile(history=profile.history, depth=profile.depth,
                          reliability=profile.reliability,
                          durability=DurabilityPolicy.VOLATILE)
    # A volatile writer is refused by the transient-local reader and served by its twin:
    # no warning for that.
    quiet = SubscriptionEventCallbacks(incompatible_qos=lambda _event: None)
    return [node.create_subscription(msg_type, topic, once, profile, event_callbacks=quiet),
            node.create_subscription(msg_type, topic, once, volatile)]
