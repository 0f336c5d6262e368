"""Input readers that the standard tools' default QoS meets, without giving up lockstep.

The stack's own writers are transient-local, and so must the plant's input readers be:
a controller restarted mid-run answers the state the plant waits on, and that answer
may leave before the plant's reader has matched the new writer; only a transient-local
reader is sent it then. But ``ros2 topic pub`` offers volatile at its default QoS, which
a transient-local reader refuses. So an input gets a second reader on the same topic, a
volatile twin that matches volatile writers, as soon as one asks to match (the
transient-local reader's requested-incompatible-QoS event). Until then the twin does not
exist: a stack of transient-local writers is taken on one reader, since a twin would
take every one of their samples a second time (measured: 10–22 % of the composed
layout's no-logic floor, ``bench/lockstep_bare.py --twin``). Once the twin exists, a
sample of a transient-local writer reaches both readers; the sample's identity (the
writer's source timestamp and publication sequence number) lets only the first copy
through, whichever reader delivers it first. Until then the transient-local reader hands
its samples straight to the callback, without taking their identities.
"""

from __future__ import annotations

from collections import deque
from typing import Any, Callable

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSPolicyKind, QoSProfile, qos_policy_name_from_kind
from rclpy.subscription import Subscription

SEEN = 256
"""Sample identities remembered per topic: far more than can be in flight at once."""


def subscribe_any_durability(node: Node, msg_type: Any, topic: str,
                             callback: Callable[[Any], None], profile: QoSProfile, *,
                             on_twin: Callable[[Subscription], None] | None = None
                             ) -> Subscription:
    """Subscribe ``callback`` to ``topic`` for writers of any durability; each sample is
    handed over once. Returns the transient-local subscription; ``on_twin`` is handed
    the volatile twin when the first volatile writer makes one (to put it on the
    executor's hot list, say)."""
    seen: set[tuple[int, int]] = set()
    order: deque[tuple[int, int]] = deque()
    twin: list[Subscription] = []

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

    def incompatible(event: Any) -> None:
        # The transient-local reader refused a writer. A volatile one is taken by the
        # twin from now on (and, the twin being volatile, every other writer too); any
        # other mismatch (a best-effort writer, say) the twin would refuse as well.
        if event.last_policy_kind != QoSPolicyKind.DURABILITY:
            node.get_logger().warning(
                f'{topic}: a writer offering incompatible QoS '
                f'({qos_policy_name_from_kind(event.last_policy_kind)}) is not heard; '
                'publish reliable (ros2 topic pub does at its defaults)')
            return
        if twin:
            return
        # From now on a transient-local writer's samples come twice: both readers keep
        # to the first copy (the twin only gets samples written after it matched, which
        # the transient-local reader takes after this switch).
        latched.callback = once
        twin.append(node.create_subscription(msg_type, topic, once, volatile))
        node.get_logger().info(f'{topic}: a volatile writer (ros2 topic pub at its '
                               'defaults?) is taken by a volatile reader from now on')
        if on_twin is not None:
            on_twin(twin[0])

    latched = node.create_subscription(
        msg_type, topic, callback, profile,
        event_callbacks=SubscriptionEventCallbacks(incompatible_qos=incompatible))
    return latched
