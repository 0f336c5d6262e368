"""Answers held until their readers are there: the volatile answers' start-up guarantee.

An answer (``torque_cmd``, ``disturbance``) is reliable and volatile (see
:mod:`irst_ros.ros.qos`), so a sample written before its writer has matched a reader
never reaches that reader. DDS matches each pair of endpoints on its own: a controller
may hear state 0 before its writer has matched the plant's reader, and a lost answer
would leave a lockstep plant waiting. So an answering node holds what it publishes,
serialized and in order, until its writer has matched ``readers`` readers (the stack's
plan gives the number: the plant, and the recorder when there is one), then sends the
held answers and publishes straight through from then on. Once open it stays open: a
reader that leaves later changes nothing.

The count cannot say which readers matched: one outside the plan's count (an echo of
the topic started before the stack) can fill it while the plant's reader has not
matched yet, and the first answers then miss the plant, which sends the state again.
So for its first :data:`YOUNG_ANSWERS` answers the node notes how many readers its
writer had when each left, and when the state it answered comes again
(:meth:`HeldPublisher.resend_if_joined`) it sends that answer once more if a reader has
matched since: only then can one have missed it. (A copy the plant did have would reach
it as a second answer to the same state, dropped, unless another input was missing at
that moment too.)
"""

from __future__ import annotations

from collections import deque
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import QoSProfile, qos_policy_name_from_kind
from rclpy.serialization import serialize_message

HOLD_POLL_S = 0.005
"""Wall seconds between looks at the writer's matched readers while answers are held (a
timer of the node's: under :class:`irst_ros.ros.executor.LoopExecutor`, which runs a
node's timers that are not on its fast path every ``slow_period``, 0.1 s, the release
comes within that; once, at start-up)."""

HOLD_WARN_S = 5.0
"""Wall seconds of holding after which the node warns, every as many, naming the count."""

YOUNG_ANSWERS = 100
"""Answers for which the node notes its writer's readers (about 6 us each): the start-up,
when readers are still matching."""


class HeldPublisher:
    """A publisher that holds its samples until ``readers`` readers have matched.

    ``readers`` 0 publishes at once, as a plain publisher does. At most ``depth`` samples
    (the profile's history depth) are held; older ones are dropped, as the writer's own
    history would drop them."""

    def __init__(self, node: Node, msg_type: Any, topic: str, profile: QoSProfile, *,
                 readers: int) -> None:
        self._node = node
        self.publisher = node.create_publisher(msg_type, topic, profile)
        self._readers = readers
        self._held: deque[bytes] = deque(maxlen=max(profile.depth, 1))
        self._open = readers <= 0
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._since = self._steady.now()
        self._warned = 0.0       # s of holding when it last warned
        self._timer = None if self._open else node.create_timer(
            HOLD_POLL_S, self._release, clock=self._steady)
        self._sent = 0                  # answers sent, up to YOUNG_ANSWERS
        self._last: bytes | None = None   # the last of those, serialized
        self._readers_at_last = 0       # the writer's matched readers when it left

    @property
    def held(self) -> int:
        """Samples waiting for their readers."""
        return len(self._held)

    def publish(self, msg: Any) -> None:
        """Publish ``msg``, a message (the node may reuse it at once) or its CDR bytes, or
        hold a copy of it."""
        if self._open:
            self.publisher.publish(msg)
            if self._sent < YOUNG_ANSWERS:
                self._note(msg if isinstance(msg, bytes) else serialize_message(msg))
            return
        self._held.append(msg if isinstance(msg, bytes) else serialize_message(msg))
        self._release()

    def resend_if_joined(self) -> bool:
        """Send the last answer again if a reader has matched since it left (and it was
        one of the first :data:`YOUNG_ANSWERS`); return whether it was sent. For a node
        that sees the state it last answered come again."""
        if self._last is None:
            return False
        now = self.publisher.get_subscription_count()
        if now <= self._readers_at_last:
            return False
        self._readers_at_last = now
        self.publisher.publish(self._last)
        return True

    def _note(self, sample: bytes) -> None:
        self._sent += 1
        self._last = sample if self._sent < YOUNG_ANSWERS else None
        self._readers_at_last = self.publisher.get_subscription_count()

    def _release(self) -> None:
        if self._open:
            return
        matched = self.publisher.get_subscription_count()
        if matched < self._readers:
            waited = (self._steady.now() - self._since).nanoseconds * 1e-9
            if self._held and waited - self._warned >= HOLD_WARN_S:
                self._warned = waited
                self._node.get_logger().warning(
                    f'holding {len(self._held)} samples of {self.publisher.topic_name} for '
                    f'{waited:.0f} s: {matched} of {self._readers} readers matched '
                    f'(answer_readers; the stack plan counts the plant and the recorder)')
            return
        self._open = True
        if self._timer is not None:
            self._timer.cancel()
            self._node.destroy_timer(self._timer)
            self._timer = None
        while self._held:
            sample = self._held.popleft()
            self.publisher.publish(sample)
            self._note(sample)


def refused_writers(node: Node, topic: str) -> SubscriptionEventCallbacks:
    """Event callbacks for a reader of answers that warn, naming the fix, when a writer
    offers QoS it cannot match (a best-effort ``ros2 topic pub``, say)."""
    def incompatible(event: Any) -> None:
        node.get_logger().warning(
            f'{topic}: a writer offering incompatible QoS '
            f'({qos_policy_name_from_kind(event.last_policy_kind)}) is not heard; publish '
            'reliable (ros2 topic pub does at its defaults)')
    return SubscriptionEventCallbacks(incompatible_qos=incompatible)
