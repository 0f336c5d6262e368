"""Recovering a bag whose recorder died: rebuild each MCAP file and metadata.yaml.

The recorder flushes whole chunks at least every second, so a killed recording
leaves MCAP files whose tail (an unfinished chunk, no summary) is unreadable. This
reads each file front to back up to the first damaged record, rewrites what it
read as a complete MCAP (summary and indexes included), and rewrites metadata.yaml
from what the files now hold.
"""

from __future__ import annotations

import re
from pathlib import Path


from mcap.exceptions import McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import Writer

from irst_ros.bag.errors import BagError
from irst_ros.bag.msgdefs import type_hash
from irst_ros.bag.qos import parse_profiles, profiles_yaml
from irst_ros.bag.writer import COMPRESSION, TopicInfo, bag_metadata, write_metadata
from irst_ros import yaml_io


def _mcap_files(path: Path) -> list[Path]:
    def index(p: Path) -> int:
        m = re.search(r'_(\d+)\.mcap$', p.name)
        return int(m.group(1)) if m else 0
    return sorted(path.glob('*.mcap'), key=index)


def _decompression_errors() -> tuple[type[BaseException], ...]:
    """What the ``mcap`` reader raises for a chunk whose bytes do not decompress: zstd's
    ZstdError, and lz4's RuntimeError."""
    import zstandard
    return zstandard.ZstdError, RuntimeError


def recover(path: str | Path, compression: str = 'zstd') -> tuple[int, int]:
    """Rebuild the bag at ``path`` in place; return (messages kept, files).

    Raises
    ------
    BagError
        If ``path`` is not a directory holding MCAP files.
    """
    path = Path(path)
    files = _mcap_files(path) if path.is_dir() else []
    if not files:
        raise BagError(f'{path} is not a bag directory with MCAP files')
    topics: dict[str, TopicInfo] = {}
    table = []
    read = []
    for file in files:
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        messages: list[Message] = []
        with open(file, 'rb') as stream:
            try:
                for record in StreamReader(stream, skip_magic=False).records:
                    if isinstance(record, Schema):
                        schemas[record.id] = record
                    elif isinstance(record, Channel):
                        channels[record.id] = record
                    elif isinstance(record, Message):
                        messages.append(record)
            except (McapError, EOFError, ValueError, OSError, IndexError, KeyError,
                    *_decompression_errors()):
                pass  # the damaged tail, or a chunk that does not decompress: keep what
                # came before it
        messages = [m for m in messages if m.channel_id in channels]
        for c in channels.values():
            if c.topic not in topics:
                msgtype = schemas[c.schema_id].name if c.schema_id in schemas else ''
                try:
                    offered = parse_profiles(c.metadata.get('offered_qos_profiles', ''))
                except BagError:
                    offered = []  # what a profile said is lost; the messages are not
                digest = c.metadata.get('topic_type_hash', '')
                if not digest:  # a bag written before type hashes were
                    try:
                        digest = type_hash(msgtype)
                    except BagError:
                        pass
                topics[c.topic] = TopicInfo(c.topic, msgtype, offered, digest)
        for m in messages:
            topics[channels[m.channel_id].topic].message_count += 1
        times = [m.log_time for m in messages]
        table.append((file.name, min(times) if times else None, max(times) if times else None,
                      len(times)))
        read.append((file, schemas, channels, messages))
    metadata = bag_metadata(list(topics.values()), table, compression)
    for file, schemas, channels, messages in read:
        tmp = file.with_suffix('.mcap.tmp')
        with open(tmp, 'wb') as out:
            writer = Writer(out, compression=COMPRESSION[compression])
            writer.start(profile='ros2', library='irst_ros recover')
            schema_ids = {sid: writer.register_schema(s.name, s.encoding, s.data)
                          for sid, s in schemas.items()}
            channel_ids = {cid: writer.register_channel(
                c.topic, c.message_encoding, schema_ids.get(c.schema_id, 0),
                {**c.metadata,
                 'offered_qos_profiles': profiles_yaml(topics[c.topic].offered_qos_profiles),
                 'topic_type_hash': topics[c.topic].type_description_hash})
                for cid, c in channels.items()}
            for m in messages:
                writer.add_message(channel_ids[m.channel_id], m.log_time, m.data,
                                   m.publish_time, m.sequence)
            writer.add_metadata('rosbag2', {'serialized_metadata': yaml_io.dump(
                metadata, sort_keys=False)})
            writer.finish()
        tmp.replace(file)
    write_metadata(path, metadata)
    return sum(n for *_, n in table), len(files)
