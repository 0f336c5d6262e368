"""Reading one topic of an MCAP bag fast: chunks parsed directly, states decoded at once.

The general reader (:func:`irst_ros.bag.reader.iter_raw`, the ``mcap`` library) builds
Python objects for every record. For analysis of long runs this module reads the
summary's chunk index, decompresses only the chunks that hold the topic, walks their
records with ``struct`` and decodes all ``JointState`` messages of one layout in one
NumPy operation. Files without a summary (a recorder killed before closing; see
``irst bag recover``) fall back to the general reader.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from irst_ros.bag.errors import BagError
from irst_ros.bag.cdr import joint_state_layout

MESSAGE = 0x05
CHUNK = 0x06
_RECORD = struct.Struct('<BQ')
_MESSAGE = struct.Struct('<HIQQ')


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == '':
        return data
    if compression == 'zstd':
        import zstandard
        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == 'lz4':
        import lz4.frame
        return lz4.frame.decompress(data)
    raise BagError(f'unsupported MCAP chunk compression {compression!r}')


def channel_messages(file: Path, topic: str) -> tuple[list[bytes], list[int]] | None:
    """CDR payloads and log times (ns) of ``topic`` in one MCAP file, in file order;
    None when the file has no summary to find its chunks by."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    with open(file, 'rb') as stream:
        try:
            summary = make_reader(stream).get_summary()
        except (McapError, struct.error, EOFError, OSError):
            return None
        if summary is None or not summary.chunk_indexes:
            return None
        ids = {cid for cid, ch in summary.channels.items() if ch.topic == topic}
        data: list[bytes] = []
        times: list[int] = []
        if not ids:
            return data, times
        for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            if not ids & set(index.message_index_offsets):
                continue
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
                        data.append(records[pos + 22:pos + length])
                        times.append(log_time)
                pos += length
    return data, times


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
