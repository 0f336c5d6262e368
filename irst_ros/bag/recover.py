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
from irst_ros.bag.writer import COMPRESSION, TopicInfo, write_metadata


def _mcap_files(path: Path) -> list[Path]:
    def index(p: Path) -> int:
        m = re.search(r'_(\d+)\.mcap$', p.name)
        return int(m.group(1)) if m else 0
    return sorted(path.glob('*.mcap'), key=index)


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
    kept = 0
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
            except (McapError, EOFError, ValueError, OSError, IndexError, KeyError):
                pass  # the damaged tail: keep what came before it
        tmp = file.with_suffix('.mcap.tmp')
        with open(tmp, 'wb') as out:
            writer = Writer(out, compression=COMPRESSION[compression])
            writer.start(profile='ros2', library='irst_ros recover')
            schema_ids = {sid: writer.register_schema(s.name, s.encoding, s.data)
                          for sid, s in schemas.items()}
            channel_ids = {}
            for cid, c in channels.items():
                channel_ids[cid] = writer.register_channel(
                    c.topic, c.message_encoding, schema_ids.get(c.schema_id, 0), c.metadata)
                topics.setdefault(c.topic, TopicInfo(
                    c.topic, schemas[c.schema_id].name if c.schema_id in schemas else '',
                    c.metadata.get('offered_qos_profiles', '')))
            for m in messages:
                if m.channel_id in channel_ids:
                    writer.add_message(channel_ids[m.channel_id], m.log_time, m.data,
                                       m.publish_time, m.sequence)
                    topics[channels[m.channel_id].topic].message_count += 1
            writer.finish()
        tmp.replace(file)
        times = [m.log_time for m in messages if m.channel_id in channel_ids]
        table.append((file.name, min(times) if times else None, max(times) if times else None,
                      len(times)))
        kept += len(times)
    write_metadata(path, list(topics.values()), table, compression)
    return kept, len(files)
