"""Plant input handling as pure functions: refusing garbage, saturation, lockstep gating."""

from __future__ import annotations

import math
from typing import Iterable, Sequence

from irst_ros.core.state import AXES

def torque_topic(axis: str) -> str:
    """The std_msgs/Float64 topic (N m) of ``axis``' controller, relative to the stack
    namespace: ``pitch/torque_cmd``."""
    return f'{axis}/torque_cmd'


TORQUE_INPUTS: tuple[str, ...] = tuple(torque_topic(a) for a in AXES)
"""The controllers' std_msgs/Float64 topics, one per axis (N m), in :data:`AXES` order."""

DISTURBANCE_INPUT = 'disturbance'
"""The disturbance topic: sensor_msgs/JointState whose ``effort`` holds the torque (N m)
of each axis in ``name``, stamped with the state it answers (one message per state
for all three axes, where three Float64 topics would cost three deliveries)."""

ALL_INPUTS: tuple[str, ...] = TORQUE_INPUTS + (DISTURBANCE_INPUT,)
"""The plant's four input topics, relative to the stack namespace."""

RECORDER_READY = 'recorder/ready'
"""std_msgs/Empty, transient-local: the recorder says once that each topic it expects
has matched a publisher, so that a plant told to (``lockstep.wait_ready``) starts at
once, not after a fixed delay."""

MAX_REAL_TOPIC = 'stability/max_real'
"""The monitor's std_msgs/Float64: the largest real part of the closed-loop eigenvalues."""

EIGENVALUES_TOPIC = 'stability/eigenvalues'
"""The monitor's std_msgs/Float64MultiArray: real parts, then imaginary parts."""

MARGINS_TOPIC = 'stability/margins'
"""The monitor's std_msgs/Float64MultiArray of every axis' margins."""

STATUS_TOPIC = 'stability/status'
"""The monitor's std_msgs/Float64MultiArray: its newest analysis and how far it has
followed the states (:data:`irst_ros.core.monitor_status.STATUS_FIELDS`), a few times a
second of wall time."""

LAWS_TOPIC = 'stability/laws'
"""The monitor's std_msgs/Float64MultiArray: the laws it analyses, whenever one changes
(:func:`irst_ros.core.monitor_status.laws_values`)."""

SYNC_TOPICS: tuple[str, ...] = (MAX_REAL_TOPIC,)
"""Answers the plant may wait for in lockstep without applying them: with the monitor
in the loop, its eigenvalues for a state arrive before the next state is made."""


def check_input(value: float, max_magnitude: float) -> str | None:
    """Return why a torque input (N m) is refused, or None if it may be applied."""
    if not math.isfinite(value):
        return f'non-finite torque {value}'
    if abs(value) > max_magnitude:
        return f'torque {value:.6g} N*m exceeds the sanity bound {max_magnitude:g} N*m'
    return None


def disturbance_torques(names: Sequence[str], efforts: Sequence[float],
                        current: Sequence[float], max_magnitude: float
                        ) -> tuple[list[float], str | None]:
    """Apply one ``disturbance`` message to the current disturbance torques.

    Parameters
    ----------
    names, efforts : the message's ``name`` and ``effort``: the axes it sets and their
        torques (N m). Axes it does not name keep their torque.
    current : sequence of float, shape (3,)
        Disturbance torques (N m) of azimuth, pitch, roll until now.
    max_magnitude : float
        Sanity bound (N m), as for the torque commands.

    Returns
    -------
    torques : list of float, shape (3,)
        The new torques; zero on every axis when the message is refused (as a refused
        torque command applies 0 N m for its step).
    reason : str or None
        Why the whole message is refused, or None.
    """
    refused = [0.0, 0.0, 0.0]
    names, efforts = list(names), list(efforts)
    unknown = [n for n in names if n not in AXES]
    if unknown:
        return refused, (f'unknown axis name(s) {", ".join(map(repr, unknown))}; '
                         f'name some of {", ".join(AXES)}')
    if len(set(names)) != len(names):
        return refused, f'an axis is named twice in {names}'
    if len(efforts) != len(names):
        return refused, (f'{len(names)} names but {len(efforts)} efforts: give one torque '
                         'per named axis in effort')
    for name, value in zip(names, efforts):
        reason = check_input(float(value), max_magnitude)
        if reason is not None:
            return refused, f'{name}: {reason}'
    torques = [float(v) for v in current]
    for name, value in zip(names, efforts):
        torques[AXES.index(name)] = float(value)
    return torques, None


def applied_torque(torque_cmd: Sequence[float], disturbance: Sequence[float],
                   torque_limit: float | Sequence[float]) -> tuple[list[float], list[bool]]:
    """Return the torque the gimbal feels and which motors saturated.

    Plain floats: the plant calls this every step, and numpy's per-call overhead on
    three elements would cost more than the arithmetic.

    Parameters
    ----------
    torque_cmd : sequence of float, shape (3,)
        Motor torque commands (N m).
    disturbance : sequence of float, shape (3,)
        External torques (N m); not limited by the motors.
    torque_limit : float, or sequence of float, shape (3,)
        Motor limit (N m), of all axes or of each.

    Returns
    -------
    applied : list of float, shape (3,)
        clip(torque_cmd, -limit, limit) + disturbance (N m).
    saturated : list of bool, shape (3,)
    """
    limits = ((torque_limit,) * 3 if isinstance(torque_limit, (int, float))
              else torque_limit)
    applied = [min(max(float(c), -lim), lim) + float(d)
               for c, d, lim in zip(torque_cmd, disturbance, limits)]
    return applied, [abs(c) > lim for c, lim in zip(torque_cmd, limits)]


def check_wait_for(topics: Iterable[str]) -> tuple[str, ...]:
    """Return ``topics`` if each names a plant input, else raise ValueError."""
    if isinstance(topics, (str, bytes)) or not isinstance(topics, Iterable):
        raise ValueError(f'lockstep.wait_for must be a list of input topics, got {topics!r}')
    topics = tuple(topics)
    if not all(isinstance(t, str) for t in topics):
        raise ValueError(f'lockstep.wait_for must list topic names, got {list(topics)!r}')
    topics = tuple(t for t in topics if t != '')  # [''] is the parameter files' empty list
    bad = [t for t in topics if t not in ALL_INPUTS + SYNC_TOPICS]
    if bad:
        raise ValueError(f'lockstep.wait_for names unknown input(s) {", ".join(bad)}; '
                         f'choose among {", ".join(ALL_INPUTS + SYNC_TOPICS)}')
    if len(set(topics)) != len(topics):
        raise ValueError('lockstep.wait_for lists an input twice')
    return topics


class LockstepGate:
    """Collects one message per expected input for the current step.

    The first message on each expected topic after a step is opened is that
    step's input; further ones before the step closes are counted as duplicates
    and dropped (a stale answer, or a copy sent again).
    """

    def __init__(self, expected: Iterable[str]) -> None:
        self.expected = frozenset(expected)
        self._arrived: set[str] = set()
        self.duplicates = 0

    def offer(self, topic: str) -> bool:
        """Record a message on ``topic``; return True if it is this step's input."""
        if topic not in self.expected:
            return True
        if topic in self._arrived:
            self.duplicates += 1
            return False
        self._arrived.add(topic)
        return True

    @property
    def complete(self) -> bool:
        """True once every expected input has arrived for this step."""
        return self._arrived >= self.expected

    @property
    def missing(self) -> list[str]:
        """Expected inputs not yet received for this step, sorted."""
        return sorted(self.expected - self._arrived)

    def open_step(self) -> None:
        """Start collecting for the next step."""
        self._arrived.clear()


class StampFilter:
    """Decides whether a node answers a state, from its stamp (simulated ns).

    A controller answers each state exactly once: a repeated stamp is a duplicate
    (ignored); an older stamp means the plant restarted, so the answering law's
    state should be reset.
    """

    NEW, DUPLICATE, RESTART = 'new', 'duplicate', 'restart'
    MAX_GAP_PERIODS = 100

    def __init__(self) -> None:
        self.last: int | None = None

    def classify(self, stamp_ns: int, nominal_dt: float) -> tuple[str, float]:
        """Classify a state's stamp and return it with the time since the previous one.

        Returns
        -------
        kind : str
            NEW, DUPLICATE or RESTART.
        dt : float
            Seconds since the previous state, or ``nominal_dt`` for the first state,
            after a restart or after a gap of more than 100 periods.
        """
        last = self.last
        if last is not None and stamp_ns == last:
            return self.DUPLICATE, 0.0
        self.last = stamp_ns
        if last is not None and stamp_ns < last:
            return self.RESTART, nominal_dt
        if last is None or stamp_ns - last > self.MAX_GAP_PERIODS * nominal_dt * 1e9:
            return self.NEW, nominal_dt
        return self.NEW, (stamp_ns - last) * 1e-9


def check_joint_state(names: Sequence[str], position: Sequence[float],
                      velocity: Sequence[float], axis: str) -> str | None:
    """Return why a JointState cannot drive ``axis``'s law, or None if it can."""
    if axis not in names:
        return f'joint_states has no joint {axis!r} (names: {list(names)})'
    if len(position) != len(names) or len(velocity) != len(names):
        return (f'joint_states lengths disagree: {len(names)} names, {len(position)} '
                f'positions, {len(velocity)} velocities')
    i = names.index(axis)
    if not (math.isfinite(position[i]) and math.isfinite(velocity[i])):
        return f'joint_states {axis} is not finite (q={position[i]}, qd={velocity[i]})'
    return None
