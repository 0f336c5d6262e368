"""Reading bags: summary information, raw messages, and joint_states into numpy arrays."""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from irst_ros import yaml_io
from irst_ros.bag.cdr import joint_state_row
from irst_ros.bag.errors import BagError
from irst_ros.bag.fastread import channel_messages, decode_joint_states, log_ordered
from irst_ros.bag.qos import parse_profiles
from irst_ros.names import STATE_TOPIC, fqn


@dataclass(frozen=True)
class BagInfo:
    """What ``metadata.yaml`` says, plus the size on disk (bytes)."""

    path: Path
    storage: str
    files: tuple[str, ...]
    start_ns: int
    duration_ns: int
    message_count: int
    topics: tuple[tuple[str, str, int], ...]   # (name, type, count)
    size: int
    compression: str
    offered_qos: dict[str, list[dict[str, Any]]]   # topic -> profiles, see irst_ros.bag.qos


def info(path: str | Path) -> BagInfo:
    """Return the summary of the bag at ``path``.

    Raises
    ------
    BagError
        If ``path`` is not a bag directory or its metadata is unreadable.
    """
    path = Path(path)
    meta = path / 'metadata.yaml'
    if not path.is_dir():
        raise BagError(f'{path} is not a bag: no such directory')
    if not meta.is_file():
        raise BagError(f'{path} is not a bag: it has no metadata.yaml (if a recording was '
                       f'killed, try `irst bag recover {path}`)')
    try:
        doc = yaml_io.load(meta.read_text())['rosbag2_bagfile_information']
        topics = tuple((t['topic_metadata']['name'], t['topic_metadata']['type'],
                        int(t['message_count'])) for t in doc['topics_with_message_count'])
        files = tuple(doc['relative_file_paths'])
        size = sum((path / f).stat().st_size for f in files if (path / f).exists())
        qos = {t['topic_metadata']['name']: parse_profiles(t['topic_metadata'].get(
            'offered_qos_profiles', '')) for t in doc['topics_with_message_count']}
        return BagInfo(path, doc['storage_identifier'], files,
                       int(doc['starting_time']['nanoseconds_since_epoch']),
                       int(doc['duration']['nanoseconds']), int(doc['message_count']), topics,
                       size, str((doc.get('custom_data') or {}).get('mcap_chunk_compression',
                                                                     '')), qos)
    except (yaml_io.YAMLError, KeyError, TypeError, ValueError) as exc:
        raise BagError(f'{meta} is not rosbag2 metadata: {exc}') from None


def iter_raw(path: str | Path, topics: set[str] | None = None
             ) -> Iterator[tuple[str, str, bytes, int]]:
    """Yield ``(topic, type, cdr_bytes, log_time_ns)`` in log-time order per file (ties
    in file order)."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    bag = info(path)
    for name in bag.files:
        file = Path(path) / name
        try:
            ordered = log_ordered(file, topics)
            if ordered is not None:   # chunks apart in time: read one by one
                yield from ordered
                continue
            with open(file, 'rb') as stream:
                reader = make_reader(stream)
                for schema, channel, message in reader.iter_messages(
                        topics=list(topics) if topics else None, log_time_order=True):
                    yield (channel.topic, schema.name if schema else '', message.data,
                           message.log_time)
        except (McapError, OSError, struct.error, EOFError, ValueError) as exc:
            raise _damaged(file, path, exc) from None


def _damaged(file: Path, path: str | Path, exc: BaseException) -> BagError:
    return BagError(f'{file} is damaged ({exc}); `irst bag recover {path}` rebuilds what '
                    f'can be read')


JOINT_STATE_TYPE = 'sensor_msgs/msg/JointState'


def bag_namespace(path: str | Path) -> str:
    """The namespace of the stack a bag recorded (``/irst``, ``/g2``, ...): the N whose
    ``N/joint_states`` (names relative to the stack, as :mod:`irst_ros.names` gives them)
    the bag holds, a sub-namespace of another such N (``N/measured``) not counted.

    Raises
    ------
    BagError
        When the bag holds no stack's states, or several stacks' (then name one).
    """
    suffix = '/' + STATE_TOPIC
    found = {name[:-len(suffix)] or '/' for name, kind, _ in info(path).topics
             if name.endswith(suffix) and kind == JOINT_STATE_TYPE}
    stacks = sorted(n for n in found if not any(n.startswith(o.rstrip('/') + '/')
                                                for o in found if o != n))
    if not stacks:
        raise BagError(f'{path} holds no <namespace>/{STATE_TOPIC} of type '
                       f'{JOINT_STATE_TYPE}: no stack was recorded in it')
    if len(stacks) > 1:
        raise BagError(f'{path} holds the states of several stacks ({", ".join(stacks)}): '
                       f'say which with --namespace')
    return stacks[0]


def resolve_topic(path: str | Path, topic: str, namespace: str | None = None) -> str:
    """``topic`` as the bag names it: an absolute name as it is, a relative one in
    ``namespace`` (default: the bag's own, :func:`bag_namespace`)."""
    if topic.startswith('/'):
        return topic
    return fqn(topic, namespace if namespace is not None else bag_namespace(path))


def read_joint_states(path: str | Path, topic: str = STATE_TOPIC, *,
                      namespace: str | None = None) -> dict[str, np.ndarray]:
    """Return a bag's joint_states as arrays: t (n,) s, x (n, 6), effort (n, 3), log_time.

    ``topic``: absolute, or relative to ``namespace`` (default: the stack the bag
    recorded, :func:`bag_namespace`).

    In log-time order within each file. Chunks are read directly and states of one
    layout decoded at once (:mod:`irst_ros.bag.fastread`); a file without a summary
    is read message by message.
    """
    from mcap.exceptions import McapError

    topic = resolve_topic(path, topic, namespace)
    data: list[bytes] = []
    log: list[int] = []
    for name in info(path).files:
        file = Path(path) / name
        try:
            got = channel_messages(file, topic)
        except (McapError, OSError, struct.error, EOFError, ValueError) as exc:
            raise _damaged(file, path, exc) from None
        if got is None:
            got = ([], [])
            for _, _, payload, log_time in iter_raw(path, {topic}):
                got[0].append(payload)
                got[1].append(log_time)
            data, log = got
            break  # iter_raw has read every file
        order = np.argsort(np.array(got[1], dtype=np.int64), kind='stable')
        data += [got[0][i] for i in order]
        log += [got[1][i] for i in order]
    if not data:
        raise BagError(f'{path} holds no {topic} messages')
    fast = decode_joint_states(data)
    if fast is not None and fast['position'].shape[1] >= 3 and fast['velocity'].shape[1] >= 3:
        effort = (fast['effort'][:, :3] if fast['effort'].shape[1] >= 3
                  else np.full((len(data), 3), np.nan))
        return {'t': fast['stamp_ns'] * 1e-9,
                'x': np.hstack([fast['position'][:, :3], fast['velocity'][:, :3]]),
                'effort': effort, 'log_time': np.array(log, dtype=np.int64)}
    rows = [joint_state_row(payload) for payload in data]
    return {'t': np.array([t for t, _, _ in rows]),
            'x': np.array([x for _, x, _ in rows]).reshape(-1, 6),
            'effort': np.array([e for _, _, e in rows]).reshape(-1, 3),
            'log_time': np.array(log, dtype=np.int64)}
