"""Writing rosbag2 (metadata version 9) bags with MCAP storage from serialized messages.

What is written is what ``ros2 bag record -s mcap`` writes on Jazzy, field for field:
``metadata.yaml`` as rosbag2_storage encodes it (offered QoS as a sequence of
profiles, the RIHS01 ``type_description_hash`` of each topic), one MCAP schema per
message type holding rosbag2's local message definition text, channels with
``offered_qos_profiles`` and ``topic_type_hash`` metadata, and a ``rosbag2`` metadata
record with the ``serialized_metadata`` that rosbag2's MCAP plugin reads back. Two
departures, both within the MCAP format: chunks are zstd-compressed by default
(rosbag2's ``compression: Zstd`` storage option), and each message carries its
per-topic sequence number where rosbag2 writes 0.

Messages arrive already serialized (CDR, as a raw subscription gives them) and are
written as they are. Chunks are closed and the file flushed at least every
``flush_period`` seconds of wall time, so after a crash everything up to the last
flush can be recovered (:func:`irst_ros.bag.recover.recover`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import IO, Any

from mcap.writer import CompressionType, Writer

from irst_ros import yaml_io
from irst_ros.bag.errors import BagError
from irst_ros.bag.msgdefs import full_definition, type_hash
from irst_ros.bag.qos import profiles_yaml

COMPRESSION = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
               'none': CompressionType.NONE}
METADATA_VERSION = 9
MIN_CHUNK = 1024
"""Smallest MCAP chunk, in bytes, a size limit makes."""
ROS_DISTRO = 'jazzy'


@dataclass
class TopicInfo:
    """One topic of a bag: its name, type, offered QoS profiles (see
    :mod:`irst_ros.bag.qos`), RIHS01 type hash and message count."""

    name: str
    type: str
    offered_qos_profiles: list[dict[str, Any]] = field(default_factory=list)
    type_description_hash: str = ''
    message_count: int = 0


@dataclass
class _File:
    path: Path
    start_ns: int | None = None
    end_ns: int | None = None
    count: int = 0


class BagWriter:
    """Write a bag directory; refuses to write into an existing one.

    Parameters
    ----------
    path : directory to create
    compression : 'zstd', 'lz4' or 'none' (MCAP chunk compression)
    max_size : split to a new MCAP file past this many bytes (0: never); a file ends
        within a quarter of it past it, plus its summary
    chunk_size : uncompressed bytes of an MCAP chunk (with ``max_size``, at most a
        quarter of it: the file grows a chunk at a time, so that bounds the overshoot
        whatever the wall time between flushes)
    max_duration : split past this many seconds of message time (0: never)
    flush_period : wall seconds between flushes to disk
    """

    def __init__(self, path: str | Path, *, compression: str = 'zstd', max_size: int = 0,
                 max_duration: float = 0.0, flush_period: float = 1.0,
                 chunk_size: int = 1 << 20) -> None:
        self.path = Path(path)
        if compression not in COMPRESSION:
            raise BagError(f'compression must be one of {", ".join(COMPRESSION)}, '
                           f'got {compression!r}')
        if self.path.exists():
            raise BagError(f'{self.path} exists; a bag is never overwritten: choose a new path')
        try:
            self.path.mkdir(parents=True)
        except OSError as exc:
            raise BagError(f'cannot create bag directory {self.path}: {exc.strerror}') from None
        self.compression = compression
        self.max_size = int(max_size)
        self.max_duration_ns = int(max_duration * 1e9)
        self.flush_period = flush_period
        self.chunk_size = (min(chunk_size, max(self.max_size // 4, MIN_CHUNK)) if self.max_size
                           else chunk_size)
        self.topics: dict[str, TopicInfo] = {}
        self._files: list[_File] = []
        self._stream: IO[bytes] | None = None
        self._writer: Writer | None = None
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._last_flush = time.monotonic()
        self.written = 0   # messages written, in every file
        self.pending = 0   # of them, written since the last flush
        self._written_at_look = 0   # written, at the last flush_if_idle
        self._open_file()

    def _open_file(self) -> None:
        index = len(self._files)
        path = self.path / f'{self.path.name}_{index}.mcap'
        try:
            self._stream = open(path, 'wb')
        except OSError as exc:
            raise BagError(f'cannot write {path}: {exc.strerror}') from None
        self._writer = Writer(self._stream, chunk_size=self.chunk_size,
                              compression=COMPRESSION[self.compression])
        self._writer.start(profile='ros2', library='irst_ros')
        self._channels = {}
        self._schemas = {}
        self._files.append(_File(path))
        for topic in self.topics.values():
            self._register(topic)
        self._write_metadata()

    def _register(self, topic: TopicInfo) -> None:
        assert self._writer is not None
        schema = self._schemas.get(topic.type)
        if schema is None:  # one schema per type, as rosbag2's MCAP plugin writes
            schema = self._schemas[topic.type] = self._writer.register_schema(
                name=topic.type, encoding='ros2msg',
                data=full_definition(topic.type).encode())
        self._channels[topic.name] = self._writer.register_channel(
            topic=topic.name, message_encoding='cdr', schema_id=schema,
            metadata={'offered_qos_profiles': profiles_yaml(topic.offered_qos_profiles),
                      'topic_type_hash': topic.type_description_hash})

    def add_topic(self, name: str, msgtype: str,
                  offered_qos_profiles: list[dict[str, Any]] | None = None) -> None:
        """Declare a topic before writing its messages (type ``pkg/msg/Type``).

        ``offered_qos_profiles``: the publishers' QoS, as :mod:`irst_ros.bag.qos` says.
        """
        if name in self.topics:
            return
        topic = TopicInfo(name, msgtype, list(offered_qos_profiles or []), type_hash(msgtype))
        self.topics[name] = topic
        self._register(topic)

    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Write one serialized message received at ``log_time_ns`` (ns)."""
        if self._writer is None:
            raise BagError('the bag is closed')
        current = self._files[-1]
        if self._should_split(current, log_time_ns):
            self._close_file()
            self._open_file()
            current = self._files[-1]
        channel = self._channels.get(topic)
        if channel is None:
            raise BagError(f'topic {topic!r} was not added to the bag')
        sent = log_time_ns if publish_time_ns is None else publish_time_ns
        self._writer.add_message(channel, log_time=log_time_ns, data=data, publish_time=sent,
                                 sequence=self.topics[topic].message_count)
        self.topics[topic].message_count += 1
        self.written += 1
        self.pending += 1
        current.count += 1
        current.start_ns = log_time_ns if current.start_ns is None else min(current.start_ns,
                                                                            log_time_ns)
        current.end_ns = log_time_ns if current.end_ns is None else max(current.end_ns,
                                                                        log_time_ns)
        if time.monotonic() - self._last_flush >= self.flush_period:
            self.flush()

    def _should_split(self, current: _File, log_time_ns: int) -> bool:
        if not current.count:
            return False
        if self.max_size and self._stream is not None and self._stream.tell() >= self.max_size:
            return True
        return bool(self.max_duration_ns and current.start_ns is not None
                    and log_time_ns - current.start_ns >= self.max_duration_ns)

    def flush(self) -> None:
        """Close the open chunk and push everything written so far to the disk."""
        if self._writer is not None:
            self._writer.flush()
            self._write_metadata()
        self._last_flush = time.monotonic()
        self.pending = 0

    def flush_if_idle(self) -> bool:
        """Flush if nothing was written since the previous call and something is unflushed;
        return whether it flushed. Called periodically, it puts a stream that has stopped
        on disk within two periods."""
        idle = self.written == self._written_at_look
        self._written_at_look = self.written
        if idle and self.pending:
            self.flush()
            return True
        return False

    def _close_file(self) -> None:
        if self._writer is not None:
            # What rosbag2's MCAP plugin writes at close (update_metadata) and reads back.
            self._writer.add_metadata('rosbag2', {'serialized_metadata': yaml_io.dump(
                self._metadata(), sort_keys=False)})
            self._writer.finish()
            assert self._stream is not None
            self._stream.close()
        self._writer = None
        self._stream = None

    def close(self) -> None:
        """Finish the MCAP summary and write the final metadata.yaml."""
        self._close_file()
        self._write_metadata()

    def _metadata(self) -> dict[str, Any]:
        return bag_metadata(list(self.topics.values()),
                            [(f.path.name, f.start_ns, f.end_ns, f.count) for f in self._files],
                            self.compression)

    def _write_metadata(self) -> None:
        write_metadata(self.path, self._metadata())

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def bag_metadata(topics: list[TopicInfo], files: list[tuple[str, int | None, int | None, int]],
                 compression: str) -> dict[str, Any]:
    """Return rosbag2's BagMetadata (version 9) for ``topics`` and ``files``
    (``(name, start_ns, end_ns, count)``), keys in rosbag2_storage's order."""
    starts = [s for _, s, _, _ in files if s is not None]
    ends = [e for _, _, e, _ in files if e is not None]
    start = min(starts) if starts else 0
    end = max(ends) if ends else 0
    return {
        'version': METADATA_VERSION,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': end - start},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': sum(t.message_count for t in topics),
        'topics_with_message_count': [
            {'topic_metadata': {'name': t.name, 'type': t.type, 'serialization_format': 'cdr',
                                'offered_qos_profiles': t.offered_qos_profiles,
                                'type_description_hash': t.type_description_hash},
             'message_count': t.message_count} for t in topics],
        # MCAP compresses inside the file, per chunk: no rosbag2 file compression.
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [name for name, _, _, _ in files],
        'files': [{'path': name, 'starting_time': {'nanoseconds_since_epoch': s or 0},
                   'duration': {'nanoseconds': (e or 0) - (s or 0)}, 'message_count': n}
                  for name, s, e, n in files],
        'custom_data': {'mcap_chunk_compression': compression},
        'ros_distro': ROS_DISTRO,
    }


def write_metadata(path: Path, info: dict[str, Any]) -> None:
    """Write ``metadata.yaml`` for the BagMetadata ``info`` (see :func:`bag_metadata`)."""
    tmp = path / 'metadata.yaml.tmp'
    tmp.write_text(yaml_io.dump({'rosbag2_bagfile_information': info}, sort_keys=False))
    tmp.replace(path / 'metadata.yaml')
