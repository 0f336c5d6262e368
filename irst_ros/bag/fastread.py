"""Reading MCAP bags fast: chunks parsed directly, states decoded at once.

The ``mcap`` library builds Python objects for every record and merges every message
of a file through a heap to give log-time order. This module reads the summary's
chunk index, decompresses only the chunks that hold the topics asked for and walks
their records with ``struct``: :func:`channel_messages` gives one topic in file order
(and :func:`decode_joint_states` all its ``JointState`` messages of one layout in one
NumPy operation); :func:`log_ordered` gives any topics in the library's log-time order,
chunk by chunk where the chunks do not overlap in time (:func:`irst_ros.bag.reader.iter_raw`
uses it: 12x faster on a recorded run). Files without a summary (a recorder killed
before closing; see ``irst bag recover``) or with overlapping chunks fall back to the
library.
"""

from __future__ import annotations

import struct
from operator import itemgetter
from pathlib import Path
from typing import Any, BinaryIO, Iterator

import numpy as np

from irst_ros.bag.errors import BagError
from irst_ros.bag.cdr import joint_state_layout

MESSAGE = 0x05
CHUNK = 0x06
_RECORD = struct.Struct('<BQ')
_MESSAGE = struct.Struct('<HIQQ')


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    """A chunk's records. BagError for an unknown compression; ValueError for a chunk
    that does not decompress, which the readers report as a damaged file."""
    if compression == '':
        return data
    if compression not in ('zstd', 'lz4'):
        raise BagError(f'unsupported MCAP chunk compression {compression!r}')
    try:
        if compression == 'zstd':
            import zstandard
            return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
        import lz4.frame
        return lz4.frame.decompress(data)
    except Exception as exc:   # zstandard.ZstdError, lz4's RuntimeError: the bytes are bad
        raise ValueError(f'a chunk does not decompress ({compression}: {exc})') from None


def _summary(stream: BinaryIO) -> Any:
    """The file's MCAP summary, or None without one (or without a chunk index)."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    try:
        summary = make_reader(stream).get_summary()
    except (McapError, struct.error, EOFError, OSError):
        return None
    return summary if summary is not None and summary.chunk_indexes else None


def _chunks(summary: Any, ids: set[int]) -> list[Any]:
    """The chunk indexes that may hold messages of channels ``ids``, in file order (a
    chunk written without message indexes may hold any)."""
    return [index for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
            if not index.message_index_offsets or ids & set(index.message_index_offsets)]


def _messages(stream: BinaryIO, file: Path, index: Any, ids: set[int]
              ) -> Iterator[tuple[int, int, bytes]]:
    """``(channel id, log time ns, CDR payload)`` of each message of channels ``ids`` in
    the chunk ``index`` points to, in record order."""
    stream.seek(index.chunk_start_offset)
    raw = stream.read(index.chunk_length)
    opcode, _ = _RECORD.unpack_from(raw, 0)
    if opcode != CHUNK:
        raise BagError(f'{file}: no chunk at offset {index.chunk_start_offset}')
    off = 9 + 8 + 8  # start and end times
    size, = struct.unpack_from('<Q', raw, off)
    off += 8 + 4  # uncompressed size and crc
    n, = struct.unpack_from('<I', raw, off)
    compression = raw[off + 4:off + 4 + n].decode()
    off += 4 + n
    length, = struct.unpack_from('<Q', raw, off)
    records = _decompress(compression, raw[off + 8:off + 8 + length], size)
    pos, end = 0, len(records)
    while pos < end:
        opcode, length = _RECORD.unpack_from(records, pos)
        pos += 9
        if opcode == MESSAGE:
            channel, _, log_time, _ = _MESSAGE.unpack_from(records, pos)
            if channel in ids:
                yield channel, log_time, records[pos + 22:pos + length]
        pos += length


def channel_messages(file: Path, topic: str) -> tuple[list[bytes], list[int]] | None:
    """CDR payloads and log times (ns) of ``topic`` in one MCAP file, in file order;
    None when the file has no summary to find its chunks by."""
    with open(file, 'rb') as stream:
        summary = _summary(stream)
        if summary is None:
            return None
        ids = {cid for cid, ch in summary.channels.items() if ch.topic == topic}
        data: list[bytes] = []
        times: list[int] = []
        for index in _chunks(summary, ids):
            for _, log_time, payload in _messages(stream, file, index, ids):
                data.append(payload)
                times.append(log_time)
    return data, times


def log_ordered(file: Path, topics: set[str] | None = None
                ) -> Iterator[tuple[str, str, bytes, int]] | None:
    """``(topic, type, CDR payload, log time ns)`` of every message of ``topics`` (None:
    all) in one MCAP file, in log-time order, ties in file order: the order of the
    ``mcap`` library's ``iter_messages(log_time_order=True)``, which merges every message
    through a heap of Python objects (2.45 s against 0.20 s for a 36 s frf run).

    Chunks whose log-time ranges do not overlap (what a recorder writes) are read one by
    one, each sorted on its own. Returns None when the file has no chunk index or two of
    its chunks overlap in time: then the general reader must merge them.
    """
    with open(file, 'rb') as stream:
        summary = _summary(stream)
    if summary is None:
        return None
    channels = {cid: ch for cid, ch in summary.channels.items()
                if topics is None or ch.topic in topics}
    names = {cid: (ch.topic, summary.schemas[ch.schema_id].name
                   if ch.schema_id in summary.schemas else '')
             for cid, ch in channels.items()}
    ids = set(channels)
    chunks = _chunks(summary, ids)
    if any(a.message_end_time > b.message_start_time for a, b in zip(chunks, chunks[1:])):
        return None

    def read() -> Iterator[tuple[str, str, bytes, int]]:
        with open(file, 'rb') as stream:
            for index in chunks:
                # A chunk's messages in record order, then stably by log time.
                for channel, log_time, payload in sorted(_messages(stream, file, index, ids),
                                                         key=itemgetter(1)):
                    topic, kind = names[channel]
                    yield topic, kind, payload, log_time
    return read()


def decode_joint_states(bufs: list[bytes]) -> dict[str, np.ndarray] | None:
    """Decode many CDR JointStates of one layout (same names and lengths) at once:
    ``stamp_ns`` (n,), ``position``, ``velocity``, ``effort`` (n, m). None if the
    layouts differ (then decode them one by one)."""
    if not bufs or bufs[0][:2] != b'\x00\x01' or any(len(b) != len(bufs[0]) for b in bufs):
        return None
    layout = joint_state_layout(bufs[0])
    rows = np.frombuffer(b''.join(bufs), dtype=np.uint8).reshape(len(bufs), -1)
    floats = np.zeros(rows.shape[1], dtype=bool)
    floats[4:12] = True  # the stamp
    for off, m in layout:
        floats[off:off + 8 * m] = True
    if not np.array_equal(rows[:, ~floats], np.broadcast_to(rows[0, ~floats],
                                                           (len(bufs), int((~floats).sum())))):
        return None
    sec = rows[:, 4:8].copy().view('<i4')[:, 0].astype(np.int64)
    nsec = rows[:, 8:12].copy().view('<u4')[:, 0].astype(np.int64)
    out = {'stamp_ns': sec * 1_000_000_000 + nsec}
    for name, (off, m) in zip(('position', 'velocity', 'effort'), layout):
        out[name] = rows[:, off:off + 8 * m].copy().view('<f8').reshape(len(bufs), m)
    return out
