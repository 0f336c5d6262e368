"""The checks rosbag2 (Jazzy) applies when it opens a bag, written out from its source.

``rosbag2_storage/yaml.hpp`` and ``src/rosbag2_storage/qos.cpp`` decode
``metadata.yaml`` (and the MCAP ``rosbag2`` record's ``serialized_metadata``) with
yaml-cpp's ``as<T>()``, which throws on a missing key or a value of the wrong kind;
``rosbag2_storage_mcap/src/mcap_storage.cpp`` reads the statistics record, each
channel's schema, and the channel metadata. Each function here raises AssertionError
where rosbag2 would throw, naming the field. Independent of irst_ros's writer on
purpose: it is what the writer is tested against.
"""

from __future__ import annotations

from typing import Any

import yaml

RMW_POLICIES = {
    'history': {'system_default', 'keep_last', 'keep_all', 'unknown'},
    'reliability': {'system_default', 'reliable', 'best_effort', 'unknown', 'best_available'},
    'durability': {'system_default', 'transient_local', 'volatile', 'unknown', 'best_available'},
    'liveliness': {'system_default', 'automatic', 'manual_by_topic', 'unknown',
                   'best_available'},
}


def _uint(node: Any, where: str) -> int:
    assert isinstance(node, int) and not isinstance(node, bool) and node >= 0, \
        f'{where}: {node!r} is not an unsigned integer'
    return node


def _str(node: Any, where: str) -> str:
    # yaml-cpp's as<std::string>() takes any scalar; a map or sequence throws.
    assert node is not None and not isinstance(node, (dict, list)), \
        f'{where}: {node!r} is not a scalar'
    return str(node)


def _map(node: Any, keys: tuple[str, ...], where: str) -> dict[str, Any]:
    assert isinstance(node, dict), f'{where}: not a map ({type(node).__name__})'
    missing = [k for k in keys if k not in node]
    assert not missing, f'{where}: no {", ".join(missing)}'
    return node


def check_qos(node: Any, where: str) -> None:
    """convert<rclcpp::QoS>::decode for a version-9 profile."""
    _map(node, ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
                'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions'),
         where)
    assert not isinstance(node['history'], int), f'{where}: integer policies are version 8'
    for key, names in RMW_POLICIES.items():
        assert node[key] in names, f'{where}.{key}: {node[key]!r} is not an rmw policy name'
    assert isinstance(node['depth'], int), f'{where}.depth: not an int'
    for key in ('deadline', 'lifespan', 'liveliness_lease_duration'):
        d = _map(node[key], ('sec', 'nsec'), f'{where}.{key}')
        _uint(d['sec'], f'{where}.{key}.sec')
        _uint(d['nsec'], f'{where}.{key}.nsec')
    assert isinstance(node['avoid_ros_namespace_conventions'], bool), \
        f'{where}.avoid_ros_namespace_conventions: not a bool'


def check_qos_sequence(node: Any, where: str) -> None:
    """convert<std::vector<rclcpp::QoS>>::decode: returns false (decode fails) unless a
    sequence."""
    assert isinstance(node, list), f'{where}: not a YAML sequence ({type(node).__name__})'
    for i, profile in enumerate(node):
        check_qos(profile, f'{where}[{i}]')


def check_bag_metadata(node: Any, where: str = 'metadata') -> dict[str, Any]:
    """convert<rosbag2_storage::BagMetadata>::decode, version 9."""
    m = _map(node, ('version', 'storage_identifier', 'duration', 'starting_time',
                    'message_count', 'topics_with_message_count', 'relative_file_paths',
                    'compression_format', 'compression_mode', 'files', 'custom_data',
                    'ros_distro'), where)
    assert m['version'] == 9, f'{where}.version: {m["version"]!r}, not 9'
    _str(m['storage_identifier'], f'{where}.storage_identifier')
    _uint(_map(m['duration'], ('nanoseconds',), f'{where}.duration')['nanoseconds'],
          f'{where}.duration.nanoseconds')
    _uint(_map(m['starting_time'], ('nanoseconds_since_epoch',), f'{where}.starting_time')
          ['nanoseconds_since_epoch'], f'{where}.starting_time')
    _uint(m['message_count'], f'{where}.message_count')
    topics = m['topics_with_message_count']
    assert isinstance(topics, list), f'{where}.topics_with_message_count: not a sequence'
    for i, t in enumerate(topics):
        at = f'{where}.topics_with_message_count[{i}]'
        _map(t, ('topic_metadata', 'message_count'), at)
        tm = _map(t['topic_metadata'], ('name', 'type', 'serialization_format',
                                        'offered_qos_profiles', 'type_description_hash'), at)
        for key in ('name', 'type', 'serialization_format', 'type_description_hash'):
            _str(tm[key], f'{at}.{key}')
        check_qos_sequence(tm['offered_qos_profiles'], f'{at}.offered_qos_profiles')
        _uint(t['message_count'], f'{at}.message_count')
    assert isinstance(m['relative_file_paths'], list), f'{where}.relative_file_paths'
    for key in ('compression_format', 'compression_mode', 'ros_distro'):
        assert isinstance(m[key], str), f'{where}.{key}: {m[key]!r} is not a string'
    assert isinstance(m['files'], list), f'{where}.files: not a sequence'
    for i, f in enumerate(m['files']):
        at = f'{where}.files[{i}]'
        _map(f, ('path', 'starting_time', 'duration', 'message_count'), at)
        _uint(f['starting_time']['nanoseconds_since_epoch'], f'{at}.starting_time')
        _uint(f['duration']['nanoseconds'], f'{at}.duration')
        _uint(f['message_count'], f'{at}.message_count')
    custom = m['custom_data']
    assert custom is None or (isinstance(custom, dict) and all(
        isinstance(v, str) for v in custom.values())), f'{where}.custom_data: not a string map'
    return m


def check_metadata_yaml(text: str) -> dict[str, Any]:
    """MetadataIo::read_metadata on the text of ``metadata.yaml``."""
    doc = yaml.safe_load(text)
    assert isinstance(doc, dict) and 'rosbag2_bagfile_information' in doc, \
        'metadata.yaml: no rosbag2_bagfile_information'
    return check_bag_metadata(doc['rosbag2_bagfile_information'],
                              'rosbag2_bagfile_information')


def check_mcap(path: str) -> dict[str, Any]:
    """MCAPStorage::read_metadata on one MCAP file; returns the decoded metadata."""
    from mcap.reader import make_reader
    with open(path, 'rb') as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None, \
            f'{path}: no statistics record'
        records = [m for m in reader.iter_metadata() if m.name == 'rosbag2']
        assert records, f"{path}: no 'rosbag2' metadata record"
        assert 'serialized_metadata' in records[-1].metadata, \
            f"{path}: the 'rosbag2' record has no serialized_metadata"
        meta = check_bag_metadata(yaml.safe_load(records[-1].metadata['serialized_metadata']),
                                  f'{path} serialized_metadata')
        for channel in summary.channels.values():
            at = f'{path} channel {channel.topic}'
            assert channel.schema_id in summary.schemas, f'{at}: no schema'
            schema = summary.schemas[channel.schema_id]
            assert schema.encoding == 'ros2msg' and schema.data, f'{at}: schema {schema.name}'
            offered = channel.metadata.get('offered_qos_profiles')
            assert offered is not None, f'{at}: no offered_qos_profiles'
            check_qos_sequence(yaml.safe_load(offered), f'{at} offered_qos_profiles')
            assert 'topic_type_hash' in channel.metadata, f'{at}: no topic_type_hash'
        names = [s.name for s in summary.schemas.values()]
        assert len(names) == len(set(names)), f'{path}: more than one schema per type'
    return meta
