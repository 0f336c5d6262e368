"""A single-threaded executor with a fast path for a node's per-step entities.

rclpy's executors rebuild a wait set from every entity of every node (parameter
services, clients, guard conditions, ...) for each callback they run, which costs
more than the work of a control step. :class:`LoopExecutor` keeps that general
path, run every ``slow_period`` seconds, and between those waits only on the
entities a node registered with :func:`make_hot` (the state and command
subscriptions, the realtime step timer), taking every message that is ready at each
wake-up. After a pass that ran callbacks it takes again at once, without waiting: what
those callbacks published to readers in the same process is already there (Fast DDS
delivers in-process during the publish), so a composed loop's step is one pass and no
wait. Messages come before timers, across passes too: the timers of a pass that took
messages wait for the next pass (at most :data:`MAX_DEFERRALS` in a row), so a realtime
tick that falls due while a controller answers runs after the plant has taken the
answer. Callbacks run on one thread, as with
:class:`rclpy.executors.SingleThreadedExecutor`.

A node off the loop's critical path (the recorder, an asynchronous monitor) sets a
batch period with :func:`set_batch_period`: after each wake-up the executor sleeps
that long, so messages gather in the KEEP_ALL reader queues and are taken many at a
time. A wake-up costs far more than taking one message, and on a loaded machine those
wake-ups are CPU that the loop itself needs. The sleep is skipped while a topic's
messages come so fast that they would fill a sixteenth of its writer's history
(irst_ros.ros.qos) in one batch period: a reliable KEEP_LAST writer drops what a reader
has not acknowledged, so a flood must be taken as it comes. In a process shared with a
node that does not batch (a loop node), nobody sleeps.

:meth:`LoopExecutor.request_stop` ends a spin between two callbacks, never inside one:
a process's signal handler calls it (:mod:`irst_ros.ros.runtime`), so Ctrl-C cannot cut a
callback in half (a recorder's bag write, say, leaving a half-written MCAP record).

The fast path uses rclpy internals (:data:`PRIVATE_API`); :func:`check_rclpy` says at
once, naming them, if an rclpy release has changed one.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any
from weakref import WeakKeyDictionary

from rclpy.executors import (
    ExternalShutdownException, SingleThreadedExecutor, TimeoutException)
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.subscription import Subscription
from rclpy.timer import Timer

from irst_ros.ros.qos import STATE_HISTORY


@dataclass
class _Registration:
    entities: list[Subscription | Timer] = field(default_factory=list)
    every_subscription: bool = False
    batch_period: float = 0.0


_REGISTRY: WeakKeyDictionary[Node, _Registration] = WeakKeyDictionary()


def _registration(node: Node) -> _Registration:
    if not isinstance(node, Node):
        raise TypeError(f'need an rclpy Node, got {type(node).__name__}')
    return _REGISTRY.setdefault(node, _Registration())


def make_hot(node: Node, *entities: Subscription | Timer, first: bool = False) -> None:
    """Put ``entities`` (subscriptions or timers of ``node``) on the fast path, after those
    registered before (``first``: before them). In one wake-up, messages are taken in
    registration order, then the timers run.

    Raises ValueError for an entity that is not ``node``'s own (it would never run).
    """
    reg = _registration(node)
    for entity in entities:
        own = (node.subscriptions if isinstance(entity, Subscription) else
               node.timers if isinstance(entity, Timer) else None)
        if own is None:
            raise TypeError(f'only subscriptions and timers can be hot, got '
                            f'{type(entity).__name__}')
        if entity not in own:
            raise ValueError(f'{entity!r} is not an entity of node {node.get_name()!r}: '
                             'register it with the node that created it')
    if first:
        reg.entities[:0] = entities
    else:
        reg.entities.extend(entities)


def make_cold(node: Node, entity: Subscription | Timer) -> None:
    """Take ``entity`` off the fast path (before destroying it, say)."""
    reg = _registration(node)
    if entity in reg.entities:
        reg.entities.remove(entity)


def make_all_hot(node: Node) -> None:
    """Put every subscription ``node`` has, now or later, on the fast path (a follower
    that reads everything it subscribes, such as the runner or a test harness)."""
    _registration(node).every_subscription = True


def set_batch_period(node: Node, seconds: float) -> None:
    """Let the executor sleep ``seconds`` after each wake-up while ``node`` is alone with
    other batching nodes in it (0: never); see the module's notes."""
    if not seconds >= 0.0:
        raise ValueError(f'a batch period is >= 0 s, got {seconds}')
    _registration(node).batch_period = float(seconds)


PRIVATE_API: dict[str, tuple[str, ...]] = {
    'rclpy_implementation.WaitSet': ('clear_entities', 'add_subscription', 'add_timer',
                                     'add_guard_condition', 'wait', 'get_ready_entities'),
    'rclpy_implementation.Timer': ('call_timer', 'is_timer_ready'),
    'rclpy_implementation.Subscription': ('take_message',),
    'Executor': ('_guard', '_sigint_gc', '_is_shutdown', '_context'),
    'Subscription': ('_callback_type', 'handle', 'msg_type', 'raw', 'callback'),
}
"""The rclpy internals the fast path uses: attributes of each class (the Executor's and a
Subscription's are those of an instance), checked by :func:`check_rclpy`."""


def check_rclpy(executor: Any = None, subscription: Any = None) -> None:
    """Raise RuntimeError naming every private rclpy API of :data:`PRIVATE_API` that the
    installed rclpy no longer has, so the fast path fails loudly at once and not in a
    confusing way later. ``executor``, ``subscription``: instances to check too."""
    owners = {'rclpy_implementation.WaitSet': _rclpy.WaitSet,
              'rclpy_implementation.Timer': _rclpy.Timer,
              'rclpy_implementation.Subscription': _rclpy.Subscription,
              'Executor': executor, 'Subscription': subscription}
    missing = [f'{owner}.{name}' for owner, names in PRIVATE_API.items()
               if owners[owner] is not None
               for name in names if not hasattr(owners[owner], name)]
    if subscription is not None and not hasattr(Subscription, 'CallbackType'):
        missing.append('Subscription.CallbackType')
    if missing:
        raise RuntimeError('irst_ros.ros.executor relies on rclpy internals that this rclpy '
                           'has changed: ' + ', '.join(missing) + '. Use rclpy of ROS 2 '
                           'Jazzy, or update LoopExecutor.')


MAX_DEFERRALS = 3
"""Passes in a row that may take messages before the timers that are due run."""

BATCH_MARGIN = STATE_HISTORY // 16
"""Messages of one topic a batch period may gather: a sixteenth of its writer's history."""

RATE_SMOOTHING = 0.2
"""Weight of the newest wake-up in the per-topic message rate a batching node tracks."""


class LoopExecutor(SingleThreadedExecutor):
    """Spin hot subscriptions and timers directly; everything else every ``slow_period`` s."""

    def __init__(self, *, slow_period: float = 0.1, context: Any = None) -> None:
        super().__init__(context=context)
        check_rclpy(executor=self)
        self._subscription_checked = False
        self.slow_period = slow_period
        self.batch_period = 0.0
        self._rate = 0.0  # smoothed messages per second of a batching node's busiest topic
        self._last_wake = time.monotonic()
        self.stop_requested = False
        # Whether the context has shut down, as its shutdown callbacks say: Context.ok()
        # takes two locks, and the fast path asked it twice per wake-up (2 % of a composed
        # loop process). The slow path still asks it, in case a context ends otherwise.
        self._context_down = not self._context.ok()
        self._context.on_shutdown(self._on_context_shutdown)

    def _on_context_shutdown(self) -> None:
        self._context_down = True

    def request_stop(self) -> None:
        """End :meth:`spin_for` once the callback running now has returned (for good: a
        stopped executor spins no more). Safe to call from a signal handler."""
        self.stop_requested = True

    def _hot(self) -> tuple[list[Subscription], list[Timer]]:
        subs: list[Subscription] = []
        timers: list[Timer] = []
        nodes = self.get_nodes()
        regs = [_REGISTRY.get(n) or _Registration() for n in nodes]
        # Batching only where every node follows: a loop node in the process must not wait.
        self.batch_period = min((r.batch_period for r in regs), default=0.0)
        for node, reg in zip(nodes, regs):
            if reg.every_subscription:
                subs.extend(node.subscriptions)
                continue
            for entity in reg.entities:
                if isinstance(entity, Subscription) and entity in node.subscriptions:
                    subs.append(entity)
                elif isinstance(entity, Timer) and entity in node.timers:
                    timers.append(entity)
        if subs and not self._subscription_checked:
            check_rclpy(subscription=subs[0])
            self._subscription_checked = True
        return subs, timers

    def _spin_slow(self, hot: set[int]) -> None:
        # Everything that is ready now, through rclpy's general path; bounded so a
        # flood of slow-path messages cannot starve the loop. rclpy's path sees the hot
        # entities too: once it has run one, back to the fast path, which takes them far
        # more cheaply (in lockstep the next state is always about to arrive, and this
        # loop took 39 % of a controller's time before it handed back).
        for _ in range(50):
            if self.stop_requested:
                return
            handler, entity, _node = self.wait_for_ready_callbacks(timeout_sec=0)
            handler()
            error = handler.exception()
            if error is not None:
                if isinstance(error, RuntimeError) and self._ended_by_signal(error):
                    raise ExternalShutdownException() from None
                raise error
            if id(entity) in hot:
                return

    def _ended_by_signal(self, error: RuntimeError) -> bool:
        """Whether a take's RuntimeError is a signal ending the process, not a fault.

        A signal that arrives inside rclpy's take surfaces as pybind11's "Unable to
        convert call argument": the KeyboardInterrupt raised by the signal handler in
        the middle of the argument's conversion. It can come before the context knows
        it is shutting down (seen under ros2 launch's SIGINT, on the fast path and on
        rclpy's general path alike): either way it is the end, not an error.
        """
        return (not self._context.ok() or self._is_shutdown
                or 'Unable to convert call argument' in str(error))

    def spin(self) -> None:
        self.spin_for(float('inf'))

    def spin_for(self, seconds: float) -> None:
        """Spin for ``seconds`` of wall time, until shutdown, or until
        :meth:`request_stop`."""
        end = time.monotonic() + seconds
        subs, timers = self._hot()
        wait_set = None
        hot_subs: list[tuple[Subscription, Any, int]] = []    # set on the first turn
        hot_timers: list[tuple[Timer, Any, int]] = []
        guards: tuple[Any, ...] = ()
        next_slow = 0.0
        repoll = False   # whether the next pass takes without waiting first
        deferrals = 0    # passes in a row whose timers waited for the messages' answers
        while not (self._context_down or self._is_shutdown or self.stop_requested):
            now = time.monotonic()
            if now >= end:
                return
            if now >= next_slow:
                if not self._context.ok():
                    self._context_down = True
                    break
                try:
                    self._spin_slow({id(e) for e in (*subs, *timers)})
                except TimeoutException:
                    pass
                subs, timers = self._hot()
                wait_set = _rclpy.WaitSet(len(subs), 2, len(timers), 0, 0, 0,
                                          self._context.handle)
                # The entities' handles, read once per slow period: each ``.handle`` is a
                # property and each ``.pointer`` a pybind11 call (3 % of a composed loop
                # process when read at every wake-up).
                hot_subs = [(sub, sub.handle, sub.handle.pointer) for sub in subs]
                hot_timers = [(tmr, tmr.handle, tmr.handle.pointer) for tmr in timers]
                guards = (self._guard.handle, self._sigint_gc.handle)
                next_slow = time.monotonic() + self.slow_period
                continue
            assert wait_set is not None
            if repoll:
                # The last pass ran callbacks: what they published to this process's own
                # hot readers is already there (Fast DDS delivers in-process during the
                # publish), so take it without a wait, and wait only once a pass finds
                # nothing. In the composed loop a step is then one pass: no wait at all.
                ready = ready_timers = None
            else:
                wait_set.clear_entities()
                for _, handle, _ in hot_subs:
                    wait_set.add_subscription(handle)
                for _, handle, _ in hot_timers:
                    wait_set.add_timer(handle)
                for guard in guards:
                    wait_set.add_guard_condition(guard)
                wait_set.wait(int((min(next_slow, end) - now) * 1e9))
                if self._is_shutdown or self._context_down:
                    raise ExternalShutdownException()
                ready = wait_set.get_ready_entities('subscription')
                ready_timers = wait_set.get_ready_entities('timer')
            # Messages before timers: a realtime step uses every input that has arrived.
            # A pass that took messages may have made more (an answer now waiting in a
            # reader this pass had already passed), so its timers wait for the next
            # pass, at most MAX_DEFERRALS passes in a row (a flood cannot starve them).
            taken = ran = 0
            try:
                for sub, _, pointer in hot_subs:
                    if ready is None or pointer in ready:
                        count = self._drain(sub)
                        taken, ran = max(taken, count), ran + count
                if ran and deferrals < MAX_DEFERRALS and hot_timers and self.batch_period == 0.0:
                    deferrals += 1
                else:
                    deferrals = 0
                    for tmr, handle, pointer in hot_timers:
                        if self.stop_requested:
                            return
                        # After a deferral the pass is a re-poll: readiness asked directly.
                        if (ready_timers is None or pointer in ready_timers) \
                                and handle.is_timer_ready():
                            handle.call_timer()
                            tmr.callback()
                            ran += 1
            except RuntimeError:
                # A signal shuts the context down under a running callback (rclpy's
                # handler, on its own thread): its next publish raises RCLError
                # "publisher's context is invalid". That is the end, not an error.
                if self._is_shutdown or not self._context.ok():
                    raise ExternalShutdownException() from None
                raise
            if self.batch_period > 0.0:   # a follower: gather messages, never re-poll
                now = time.monotonic()
                if taken:
                    self._rate += RATE_SMOOTHING * (
                        taken / max(now - self._last_wake, 1e-6) - self._rate)
                self._last_wake = now
                if self._rate * self.batch_period < BATCH_MARGIN:
                    time.sleep(min(self.batch_period, max(0.0, end - now)))
            else:
                repoll = ran > 0

    def _drain(self, sub: Subscription) -> int:
        """Take and handle every message ready on ``sub``; return how many."""
        take, msg_type, raw, callback = sub.handle.take_message, sub.msg_type, sub.raw, \
            sub.callback
        with_info = sub._callback_type is not Subscription.CallbackType.MessageOnly
        count = 0
        while not self.stop_requested:
            try:
                taken = take(msg_type, raw)
            except RuntimeError as exc:
                if self._ended_by_signal(exc):
                    raise ExternalShutdownException() from None
                raise
            if taken is None:
                return count
            count += 1
            if with_info:
                callback(*taken)
            else:
                callback(taken[0])
        return count
