"""CDR by hand: the few messages the stack writes without a ROS type support, and the
JointState and stamp reading that the bag tools, the recorder and the runner do on raw
bytes without deserializing.

On the loop's hot path the nodes read and write their JointState, Float64 and Clock
messages as CDR bytes too (:class:`JointStateReader`, :class:`JointStateWriter`,
:func:`float64_cdr`): rclpy's conversion between a message object and its C struct cost
far more than the message (taking a JointState 26 us as an object against 4 us as bytes
and 2 us to decode them: ``./irst bench messages``), and a step moves several.

tf2_msgs has no wheel on PyPI, so rclpy cannot publish ``/tf``; the recorder and the
Foxglove bridge write it themselves, as bytes, in the layout rmw_fastrtps gives any
ROS 2 message: little-endian plain CDR behind the 4-byte encapsulation header
``00 01 00 00``, each primitive aligned to its size counted from the end of that header,
a string as uint32 length (its NUL included), its bytes and the NUL, a sequence as a
uint32 count and its elements.
"""

from __future__ import annotations

import struct
from typing import NamedTuple, Sequence

from irst_ros.bag.errors import BagError
from irst_ros.core.frames import FrameTransform, frame_transforms

ENCAPSULATION = b'\x00\x01\x00\x00'
"""CDR_LE: little-endian plain CDR."""


_STAMP = struct.Struct('<iI')
"""A builtin_interfaces/Time: int32 sec, uint32 nanosec."""


def cdr_stamp_ns(buf: bytes) -> int:
    """The builtin_interfaces/Time (ns) that opens a CDR message: a Header's stamp, or a
    rosgraph_msgs/Clock. Raises BagError if ``buf`` is not little-endian CDR."""
    if len(buf) < 12 or buf[1] != 1:
        raise BagError('not a little-endian CDR message')
    sec, nsec = _STAMP.unpack_from(buf, 4)
    return sec * 1_000_000_000 + nsec


def joint_state_layout(buf: bytes) -> list[tuple[int, int]]:
    """(offset, count) of position, velocity and effort in a CDR sensor_msgs/JointState.

    Little-endian CDR with the 4-byte encapsulation header; alignment counts from
    the end of that header. Raises BagError where a length runs past the buffer.
    """
    return _walk_joint_state(buf)[2]


def _walk_joint_state(buf: bytes) -> tuple[list[tuple[int, int]], list[int],
                                           list[tuple[int, int]]]:
    """A CDR JointState's layout: (offset, length, its NUL included) of each name's
    bytes, the offsets of the three arrays' count words, and (offset, count) of the
    arrays. Raises BagError as :func:`joint_state_layout`."""
    size = len(buf)

    def count(off: int) -> int:
        if off + 4 > size:
            raise BagError(f'JointState CDR truncated at byte {off} of {size}')
        return int(struct.unpack_from('<I', buf, off)[0])

    off = _aligned(12 + 4 + count(12), 4)         # after frame_id
    n = count(off)                                # name: sequence<string>
    off += 4
    if n > size:
        raise BagError(f'JointState CDR names {n} joints in {size} bytes')
    names = []
    for _ in range(n):
        length = count(off)
        names.append((off + 4, length))
        off = _aligned(off + 4 + length, 4)
    counts, arrays = [], []
    for _ in range(3):
        off = _aligned(off, 4)
        counts.append(off)
        m = count(off)
        off += 4
        if m:
            off = _aligned(off, 8)
        if off + 8 * m > size:
            raise BagError(f'JointState CDR holds {m} doubles past its {size} bytes')
        arrays.append((off, m))
        off += 8 * m
    return names, counts, arrays


def _aligned(off: int, n: int) -> int:
    """``off`` (from the start of the buffer) rounded up to ``n`` counted from the end of
    the encapsulation header."""
    return 4 + ((off - 4 + n - 1) & ~(n - 1))


def decode_joint_state(buf: bytes) -> tuple[int, list[float], list[float], list[float]]:
    """Decode a CDR sensor_msgs/JointState: (stamp ns, position, velocity, effort)."""
    if len(buf) < 16:
        raise BagError('not a little-endian CDR message')
    stamp = cdr_stamp_ns(buf)
    arrays = [list(struct.unpack_from(f'<{m}d', buf, off)) for off, m in joint_state_layout(buf)]
    return stamp, arrays[0], arrays[1], arrays[2]


def joint_state_row(buf: bytes) -> tuple[float, list[float], list[float]]:
    """A CDR sensor_msgs/JointState as the stack's arrays hold it: the stamp (s, from
    whole nanoseconds), x = [q, q'] of the first three joints (6,), and their effort
    (3,); what a message lacks is NaN. Raises BagError as :func:`decode_joint_state`."""
    stamp, q, qd, e = decode_joint_state(buf)
    nan = float('nan')

    def three(v: list[float]) -> list[float]:
        return [*v[:3], *(nan,) * (3 - len(v[:3]))]
    return stamp * 1e-9, three(q) + three(qd), three(e)


class JointStateRow(NamedTuple):
    """A sensor_msgs/JointState as :class:`JointStateReader` reads it (stamp in ns)."""

    stamp_ns: int
    name: tuple[str, ...]
    position: tuple[float, ...]
    velocity: tuple[float, ...]
    effort: tuple[float, ...]


class JointStateReader:
    """Decodes CDR sensor_msgs/JointStates, fast when each one has the frame id, names
    and array lengths of the one before, as every message of a publisher of the stack
    has: the layout of the last is kept, and a message whose bytes that fix it (its
    size, the frame id, the names and the three counts) are the same is read at the
    same offsets; any other is decoded in full, and its layout kept in turn.

    The last message read by any reader of the process and its row are kept too: in a
    composed loop the three controllers and the disturbance node read the same state,
    which is then decoded once (the row is immutable, a function of the bytes alone).

    Raises BagError for bytes that are not a little-endian CDR JointState.
    """

    _last: tuple[bytes, JointStateRow | None] = (b'', None)

    def __init__(self) -> None:
        self._size = -1
        self._fixed_end = 0
        self._fixed = b''     # bytes 12 to the position data: frame id, names, count
        self._counts: tuple[tuple[int, bytes], ...] = ()   # velocity's, effort's
        self._name: tuple[str, ...] = ()
        self._arrays: tuple[tuple[struct.Struct, int], ...] = ()

    def read(self, buf: bytes) -> JointStateRow:
        """The message in ``buf`` (CDR with its encapsulation header)."""
        last, row = JointStateReader._last
        if row is not None and buf == last:
            return row
        (v_at, v_word), (e_at, e_word) = self._counts or ((0, b''), (0, b''))
        if (len(buf) != self._size or buf[12:self._fixed_end] != self._fixed
                or buf[:4] != ENCAPSULATION or buf[v_at:v_at + 4] != v_word
                or buf[e_at:e_at + 4] != e_word):
            self._learn(buf)
        sec, nsec = _STAMP.unpack_from(buf, 4)
        (p, p_at), (v, v_at), (e, e_at) = self._arrays
        row = JointStateRow(sec * 1_000_000_000 + nsec, self._name, p.unpack_from(buf, p_at),
                            v.unpack_from(buf, v_at), e.unpack_from(buf, e_at))
        JointStateReader._last = (bytes(buf), row)
        return row

    def _learn(self, buf: bytes) -> None:
        if len(buf) < 16 or buf[:4] != ENCAPSULATION:
            raise BagError('not a little-endian CDR message')
        names, (p_count, v_count, e_count), layout = _walk_joint_state(buf)
        decoded = []
        for at, length in names:
            raw = buf[at:at + length]
            if not raw or raw[-1] != 0:
                raise BagError('a JointState name is not a NUL-terminated string')
            try:
                decoded.append(raw[:-1].decode('utf-8'))
            except UnicodeDecodeError as exc:
                raise BagError(f'a JointState name is not UTF-8: {exc}') from None
        self._size = len(buf)
        self._fixed_end = p_count + 4
        self._fixed = buf[12:self._fixed_end]
        self._counts = ((v_count, buf[v_count:v_count + 4]), (e_count, buf[e_count:e_count + 4]))
        self._name = tuple(decoded)
        self._arrays = tuple((struct.Struct(f'<{n}d'), at) for at, n in layout)


class JointStateWriter:
    """Encodes sensor_msgs/JointStates of fixed names, frame id and array lengths as CDR
    bytes, for rclpy's raw publish: one struct pack per message.

    ``counts``: the lengths of position, velocity and effort (default: one value per
    name in each)."""

    def __init__(self, names: Sequence[str], *, frame_id: str = '',
                 counts: Sequence[int] | None = None) -> None:
        n_p, n_v, n_e = counts if counts is not None else (len(names),) * 3
        self.counts = (n_p, n_v, n_e)
        buf = _Buffer()
        buf.time(0)
        mark = len(buf.parts)
        buf.string(frame_id)
        buf.uint32(len(names))
        for name in names:
            buf.string(name)
        fmt = ['<4siI']
        pieces: list[bytes] = []
        for n in self.counts:
            buf.uint32(n)
            if n:
                buf.align(8)
            fmt.append(f'{len(buf.parts) - mark}s{n}d')
            pieces.append(bytes(buf.parts[mark:]))
            buf.parts += b'\x00' * (8 * n)
            mark = len(buf.parts)
        self._struct = struct.Struct(''.join(fmt))
        self._pieces = pieces

    def encode(self, stamp_ns: int, position: Sequence[float], velocity: Sequence[float],
               effort: Sequence[float]) -> bytes:
        """The CDR bytes of the message stamped ``stamp_ns`` (ns, >= 0); each array of
        its length (``counts``), or struct.error."""
        a, b, c = self._pieces
        return self._struct.pack(ENCAPSULATION, stamp_ns // 1_000_000_000,
                                 stamp_ns % 1_000_000_000, a, *position, b, *velocity, c,
                                 *effort)


_FLOAT64 = struct.Struct('<4sd')


def float64_cdr(value: float) -> bytes:
    """The CDR bytes of a std_msgs/Float64."""
    return _FLOAT64.pack(ENCAPSULATION, value)


def read_float64(buf: bytes) -> float:
    """The value of a CDR std_msgs/Float64; BagError for bytes that are not one."""
    if len(buf) != 12 or buf[:4] != ENCAPSULATION:
        raise BagError(f'not a CDR std_msgs/Float64 ({len(buf)} bytes)')
    return _FLOAT64.unpack(buf)[1]


def clock_cdr(stamp_ns: int) -> bytes:
    """The CDR bytes of a rosgraph_msgs/Clock at ``stamp_ns`` (ns, >= 0)."""
    return ENCAPSULATION + _STAMP.pack(stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000)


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
        self.parts += _STAMP.pack(ns // 1_000_000_000, ns % 1_000_000_000)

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

    def __init__(self, period_ns: int, *, moving_base: bool, prefix: str = '') -> None:
        """``prefix``: of every frame name but world (:func:`irst_ros.names.frame_prefix`)."""
        if period_ns <= 0:
            raise ValueError(f'the frame period must be > 0 ns, got {period_ns}')
        self.period_ns = period_ns
        self.moving_base = moving_base
        self.prefix = prefix
        self._next_ns = 0
        self._base: Sequence[float] | None = None
        self._state: tuple[int | None, Sequence[float]] = (None, ())
        self._states, self._bases = JointStateReader(), JointStateReader()

    def state(self, data: bytes) -> tuple[int, bytes] | None:
        """A state arrived; raises BagError for one that does not decode."""
        stamp, _, q = self._states.read(data)[:3]
        if len(q) < 3:
            raise BagError(f'a state with {len(q)} positions has no frames')
        self._state = (stamp, q[:3])
        return None if self.moving_base else self._due(stamp)

    def base(self, data: bytes) -> tuple[int, bytes] | None:
        """A base motion arrived (angles in ``position``); raises BagError as state()."""
        stamp, _, angles = self._bases.read(data)[:3]
        if len(angles) < 3:
            raise BagError(f'a base motion with {len(angles)} angles has no frames')
        self._base = angles[:3]
        return self._due(stamp) if stamp == self._state[0] else None

    def _due(self, stamp: int) -> tuple[int, bytes] | None:
        if stamp < self._next_ns:
            return None
        self._next_ns = stamp - stamp % self.period_ns + self.period_ns
        return stamp, tf_message(stamp, frame_transforms(self._state[1], self._base,
                                                         prefix=self.prefix))
