"""A single-threaded executor with a fast path for a node's per-step entities.

rclpy's executors rebuild a wait set from every entity of every node (parameter
services, clients, guard conditions, ...) for each callback they run, which costs
more than the work of a control step. :class:`LoopExecutor` keeps that general
path, run every ``slow_period`` seconds, and between those waits only on the
entities a node lists in its ``hot_entities`` attribute (the state and command
subscriptions, the realtime step timer), taking every message that is ready at each
wake-up. Callbacks run on one thread, as with
:class:`rclpy.executors.SingleThreadedExecutor`.

A node off the loop's critical path (the recorder, an asynchronous monitor) sets
``batch_period`` (s): after each wake-up the executor sleeps that long, so messages
gather in the KEEP_ALL reader queues and are taken many at a time. A wake-up costs
far more than taking one message, and on a loaded machine those wake-ups are CPU
that the loop itself needs. The sleep is skipped while a topic's messages come so
fast that they would fill a sixteenth of its writer's history (irst_ros.ros.qos) in
one batch period: a reliable KEEP_LAST writer drops what a reader has not
acknowledged, so a flood must be taken as it comes.
"""

from __future__ import annotations

import time
from typing import Any

from rclpy.executors import (
    ExternalShutdownException, SingleThreadedExecutor, TimeoutException)
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.subscription import Subscription
from rclpy.timer import Timer

from irst_ros.ros.qos import STATE_HISTORY


ALL_SUBSCRIPTIONS = 'all subscriptions'
"""``hot_entities`` value of a node whose every subscription is hot (a follower that
reads everything it subscribes, such as the runner or a test harness)."""


BATCH_MARGIN = STATE_HISTORY // 16
"""Messages of one topic a batch period may gather: a sixteenth of its writer's history."""

RATE_SMOOTHING = 0.2
"""Weight of the newest wake-up in the per-topic message rate a batching node tracks."""


class LoopExecutor(SingleThreadedExecutor):
    """Spin hot subscriptions and timers directly; everything else every ``slow_period`` s."""

    def __init__(self, *, slow_period: float = 0.1, context: Any = None) -> None:
        super().__init__(context=context)
        self.slow_period = slow_period
        self.batch_period = 0.0
        self._rate = 0.0  # smoothed messages per second of a batching node's busiest topic
        self._last_wake = time.monotonic()

    def _hot(self) -> tuple[list[Subscription], list[Timer]]:
        subs: list[Subscription] = []
        timers: list[Timer] = []
        nodes = self.get_nodes()
        # Batching only where every node follows: a loop node in the process must not wait.
        self.batch_period = min((getattr(n, 'batch_period', 0.0) for n in nodes), default=0.0)
        for node in nodes:
            hot = getattr(node, 'hot_entities', ())
            if hot == ALL_SUBSCRIPTIONS:
                subs.extend(node.subscriptions)
                continue
            for entity in hot:
                if isinstance(entity, Subscription) and entity in node.subscriptions:
                    subs.append(entity)
                elif isinstance(entity, Timer) and entity in node.timers:
                    timers.append(entity)
        return subs, timers

    def _spin_slow(self, hot: set[int]) -> None:
        # Everything that is ready now, through rclpy's general path; bounded so a
        # flood of slow-path messages cannot starve the loop. rclpy's path sees the hot
        # entities too: once it has run one, back to the fast path, which takes them far
        # more cheaply (in lockstep the next state is always about to arrive, and this
        # loop took 39 % of a controller's time before it handed back).
        for _ in range(50):
            handler, entity, _node = self.wait_for_ready_callbacks(timeout_sec=0)
            handler()
            if handler.exception() is not None:
                raise handler.exception()
            if id(entity) in hot:
                return

    def spin(self) -> None:
        self.spin_for(float('inf'))

    def spin_for(self, seconds: float) -> None:
        """Spin for ``seconds`` of wall time (or until shutdown)."""
        end = time.monotonic() + seconds
        subs, timers = self._hot()
        wait_set = None
        next_slow = 0.0
        while self._context.ok() and not self._is_shutdown:
            now = time.monotonic()
            if now >= end:
                return
            if now >= next_slow:
                try:
                    self._spin_slow({id(e) for e in (*subs, *timers)})
                except TimeoutException:
                    pass
                subs, timers = self._hot()
                wait_set = _rclpy.WaitSet(len(subs), 2, len(timers), 0, 0, 0,
                                          self._context.handle)
                next_slow = time.monotonic() + self.slow_period
                continue
            assert wait_set is not None
            wait_set.clear_entities()
            for sub in subs:
                wait_set.add_subscription(sub.handle)
            for tmr in timers:
                wait_set.add_timer(tmr.handle)
            wait_set.add_guard_condition(self._guard.handle)
            wait_set.add_guard_condition(self._sigint_gc.handle)
            wait_set.wait(int((min(next_slow, end) - now) * 1e9))
            if self._is_shutdown or not self._context.ok():
                raise ExternalShutdownException()
            # Messages before timers: a realtime step uses every input that has arrived.
            ready = wait_set.get_ready_entities('subscription')
            taken = 0
            for sub in subs:
                if sub.handle.pointer in ready:
                    taken = max(taken, self._drain(sub))
            ready_timers = wait_set.get_ready_entities('timer')
            for tmr in timers:
                if tmr.handle.pointer in ready_timers and tmr.handle.is_timer_ready():
                    tmr.handle.call_timer()
                    tmr.callback()
            if self.batch_period > 0.0:
                now = time.monotonic()
                if taken:
                    self._rate += RATE_SMOOTHING * (
                        taken / max(now - self._last_wake, 1e-6) - self._rate)
                self._last_wake = now
                if self._rate * self.batch_period < BATCH_MARGIN:
                    time.sleep(min(self.batch_period, max(0.0, end - now)))

    def _drain(self, sub: Subscription) -> int:
        """Take and handle every message ready on ``sub``; return how many."""
        take, msg_type, raw, callback = sub.handle.take_message, sub.msg_type, sub.raw, \
            sub.callback
        with_info = sub._callback_type is not Subscription.CallbackType.MessageOnly
        count = 0
        while True:
            try:
                taken = take(msg_type, raw)
            except RuntimeError as exc:
                # A signal that arrives inside rclpy's take surfaces as pybind11's
                # "Unable to convert call argument": the KeyboardInterrupt raised by the
                # signal handler in the middle of the argument's conversion. It can come
                # before the context knows it is shutting down (seen under ros2 launch's
                # SIGINT): either way it is the end, not an error.
                if (not self._context.ok() or self._is_shutdown
                        or 'Unable to convert call argument' in str(exc)):
                    raise ExternalShutdownException() from None
                raise
            if taken is None:
                return count
            count += 1
            if with_info:
                callback(*taken)
            else:
                callback(taken[0])
