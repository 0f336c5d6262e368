"""CDR serialization of the few messages the stack writes without a ROS type support.

tf2_msgs has no wheel on PyPI, so rclpy cannot publish ``/tf``; the recorder and the
Foxglove bridge write it themselves, as bytes, in the layout rmw_fastrtps gives any
ROS 2 message: little-endian plain CDR behind the 4-byte encapsulation header
``00 01 00 00``, each primitive aligned to its size counted from the end of that header,
a string as uint32 length (its NUL included), its bytes and the NUL, a sequence as a
uint32 count and its elements.
"""

from __future__ import annotations

import struct
from typing import Sequence

from irst_ros.bag.errors import BagError
from irst_ros.core.frames import FrameTransform, frame_transforms

ENCAPSULATION = b'\x00\x01\x00\x00'
"""CDR_LE: little-endian plain CDR."""


class _Buffer:
    def __init__(self) -> None:
        self.parts = bytearray(ENCAPSULATION)

    def align(self, n: int) -> None:
        pad = -(len(self.parts) - len(ENCAPSULATION)) % n
        self.parts += b'\x00' * pad

    def uint32(self, v: int) -> None:
        self.align(4)
        self.parts += struct.pack('<I', v)

    def time(self, ns: int) -> None:
        self.align(4)
        self.parts += struct.pack('<iI', ns // 1_000_000_000, ns % 1_000_000_000)

    def string(self, text: str) -> None:
        data = text.encode('utf-8')
        self.uint32(len(data) + 1)
        self.parts += data + b'\x00'

    def doubles(self, values: Sequence[float]) -> None:
        self.align(8)
        self.parts += struct.pack(f'<{len(values)}d', *values)


def tf_message(stamp_ns: int, transforms: Sequence[FrameTransform]) -> bytes:
    """A tf2_msgs/msg/TFMessage of ``transforms``, each stamped ``stamp_ns`` (ns)."""
    buf = _Buffer()
    buf.uint32(len(transforms))
    for tf in transforms:
        buf.time(stamp_ns)                    # header.stamp
        buf.string(tf.parent)                 # header.frame_id
        buf.string(tf.child)                  # child_frame_id
        buf.doubles((*tf.translation, *tf.rotation))   # transform: Vector3, Quaternion
    return bytes(buf.parts)


TF_TYPE = 'tf2_msgs/msg/TFMessage'


class FrameSampler:
    """The gimbal's frames (a CDR TFMessage) from CDR states, at a simulated rate.

    Feed it every state (sensor_msgs/JointState: q in ``position``) and, on a moving
    base, every base motion (the plant's ``base/motion``, sent after the state of the
    same stamp); it returns ``(stamp ns, TFMessage bytes)`` when a frame is due: on
    the first state at or past each multiple of the period, on a moving base once that
    state's base motion has come too. Deterministic in simulated time.
    """

    def __init__(self, period_ns: int, *, moving_base: bool) -> None:
        if period_ns <= 0:
            raise ValueError(f'the frame period must be > 0 ns, got {period_ns}')
        self.period_ns = period_ns
        self.moving_base = moving_base
        self._next_ns = 0
        self._base: list[float] | None = None
        self._state: tuple[int | None, list[float]] = (None, [])

    def state(self, data: bytes) -> tuple[int, bytes] | None:
        """A state arrived; raises BagError for one that does not decode."""
        from irst_ros.bag.reader import decode_joint_state
        stamp, q = decode_joint_state(data)[:2]
        if len(q) < 3:
            raise BagError(f'a state with {len(q)} positions has no frames')
        self._state = (stamp, q[:3])
        return None if self.moving_base else self._due(stamp)

    def base(self, data: bytes) -> tuple[int, bytes] | None:
        """A base motion arrived (angles in ``position``); raises BagError as state()."""
        from irst_ros.bag.reader import decode_joint_state
        stamp, angles = decode_joint_state(data)[:2]
        if len(angles) < 3:
            raise BagError(f'a base motion with {len(angles)} angles has no frames')
        self._base = angles[:3]
        return self._due(stamp) if stamp == self._state[0] else None

    def _due(self, stamp: int) -> tuple[int, bytes] | None:
        if stamp < self._next_ns:
            return None
        self._next_ns = stamp - stamp % self.period_ns + self.period_ns
        return stamp, tf_message(stamp, frame_transforms(self._state[1], self._base))
