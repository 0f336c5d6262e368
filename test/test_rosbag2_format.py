"""Bags as rosbag2 (Jazzy) writes and reads them: the project's bags pass rosbag2's own
decoding rules, and bags written by others (the rosbags library's rosbag2 writer, and
one made by hand from rosbag2's format) read in every irst tool."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from irst_ros.bag.qos import parse_profiles, profile
from irst_ros.bag.reader import info, iter_raw, read_joint_states
from irst_ros.bag.writer import BagWriter

from rosbag2_rules import check_mcap, check_metadata_yaml

REPO = Path(__file__).resolve().parent.parent
JS = '/irst/joint_states'
CMD = '/irst/pitch/torque_cmd'
SHARE = Path(sys.prefix) / 'share'


def joint_state(k: int) -> JointState:
    m = JointState(name=['azimuth', 'pitch', 'roll'], position=[0.1 * k, 1e-3 * k, -0.3],
                   velocity=[6.28, -0.01 * k, 0.5], effort=[1.0, 2.0, float(k)])
    m.header.stamp.sec, m.header.stamp.nanosec = k // 1000, (k % 1000) * 1_000_000
    return m


def ours(path: Path, n: int = 50) -> None:
    qos = [profile(depth=400, durability='transient_local')]
    with BagWriter(path) as bag:
        bag.add_topic(JS, 'sensor_msgs/msg/JointState', qos)
        bag.add_topic(CMD, 'std_msgs/msg/Float64', qos)
        bag.add_topic('/irst/roll/torque_cmd', 'std_msgs/msg/Float64', qos)
        for k in range(n):
            bag.write(JS, serialize_message(joint_state(k)), k * 1_000_000, k * 1_000_000 + 7)
            bag.write(CMD, serialize_message(Float64(data=0.5 * k)), k * 1_000_000 + 1)


def test_our_bags_pass_rosbag2s_decoder(tmp_path):
    ours(tmp_path / 'bag')
    meta = check_metadata_yaml((tmp_path / 'bag' / 'metadata.yaml').read_text())
    inner = check_mcap(str(tmp_path / 'bag' / 'bag_0.mcap'))
    assert inner['topics_with_message_count'] == meta['topics_with_message_count']
    topic = {t['topic_metadata']['name']: t['topic_metadata']
             for t in meta['topics_with_message_count']}
    # The offered QoS is a YAML sequence in metadata.yaml: what Jazzy's decoder requires.
    assert topic[JS]['offered_qos_profiles'][0]['durability'] == 'transient_local'


def test_type_hashes_agree_with_an_independent_rihs01(tmp_path):
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    ours(tmp_path / 'bag')
    meta = check_metadata_yaml((tmp_path / 'bag' / 'metadata.yaml').read_text())
    for t in meta['topics_with_message_count']:
        tm = t['topic_metadata']
        assert tm['type_description_hash'] == store.hash_rihs01(tm['type'])
    from mcap.reader import make_reader
    with open(tmp_path / 'bag' / 'bag_0.mcap', 'rb') as f:
        for channel in make_reader(f).get_summary().channels.values():
            schema_type = 'sensor_msgs/msg/JointState' if channel.topic == JS \
                else 'std_msgs/msg/Float64'
            assert channel.metadata['topic_type_hash'] == store.hash_rihs01(schema_type)


def test_schemas_are_rosbag2s_local_message_definitions_one_per_type(tmp_path):
    ours(tmp_path / 'bag')
    from mcap.reader import make_reader
    with open(tmp_path / 'bag' / 'bag_0.mcap', 'rb') as f:
        summary = make_reader(f).get_summary()
    by_name = {s.name: s.data.decode() for s in summary.schemas.values()}
    assert sorted(by_name) == ['sensor_msgs/msg/JointState', 'std_msgs/msg/Float64']
    assert len(summary.channels) == 3
    # rosbag2_cpp: the installed file as it is, then each dependency (sorted, as written in
    # the file, depth first): "\n" + 80 "=" + "\nMSG: <type>\n" + its text.
    bar = '=' * 80
    assert by_name['std_msgs/msg/Float64'] == (SHARE / 'std_msgs/msg/Float64.msg').read_text()
    js = ((SHARE / 'sensor_msgs/msg/JointState.msg').read_text()
          + f'\n{bar}\nMSG: std_msgs/Header\n' + (SHARE / 'std_msgs/msg/Header.msg').read_text()
          + f'\n{bar}\nMSG: builtin_interfaces/Time\n'
          + (SHARE / 'builtin_interfaces/msg/Time.msg').read_text())
    assert by_name['sensor_msgs/msg/JointState'] == js


def test_publish_time_is_the_senders_and_independent_readers_agree(tmp_path):
    from rosbags.rosbag2 import Reader
    ours(tmp_path / 'bag')
    from mcap.reader import make_reader
    with open(tmp_path / 'bag' / 'bag_0.mcap', 'rb') as f:
        msgs = [(c.topic, m.log_time, m.publish_time)
                for _, c, m in make_reader(f).iter_messages()]
    js = [(log, pub) for topic, log, pub in msgs if topic == JS]
    assert js[3] == (3_000_000, 3_000_007)
    with Reader(tmp_path / 'bag') as reader:
        assert reader.message_count == 100
        assert {c.topic: c.msgcount for c in reader.connections}[JS] == 50


# -- bags written by others -------------------------------------------------------------

def rosbags_bag(path: Path, n: int = 300) -> None:
    """A rosbag2 v9 MCAP bag from the rosbags library's writer."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.metadata import Qos  # noqa: F401 - the type add_connection takes
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        js = writer.add_connection(JS, 'sensor_msgs/msg/JointState', typestore=store)
        cmd = writer.add_connection(CMD, 'std_msgs/msg/Float64', typestore=store)
        for k in range(n):
            writer.write(js, k * 1_000_000, serialize_message(joint_state(k)))
            writer.write(cmd, k * 1_000_000 + 1, serialize_message(Float64(data=0.5 * k)))


def by_hand_bag(path: Path, n: int = 300) -> None:
    """A bag laid out from rosbag2's source alone: uncompressed chunks, sequence 0,
    yaml-cpp's layout, as ``ros2 bag record -s mcap`` leaves it."""
    from mcap.writer import CompressionType, Writer
    path.mkdir()
    qos = ('- history: unknown\n  depth: 0\n  reliability: reliable\n  durability: volatile\n'
           '  deadline:\n    sec: 9223372036\n    nsec: 854775807\n'
           '  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n'
           '  liveliness: automatic\n'
           '  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n'
           '  avoid_ros_namespace_conventions: false')
    hashes = {t: next(h['hash_string'] for h in __import__('json').loads(
        (SHARE / f'{t.split("/")[0]}/msg/{t.split("/")[2]}.json').read_text())['type_hashes']
        if h['type_name'] == t) for t in ('sensor_msgs/msg/JointState', 'std_msgs/msg/Float64')}
    topics = [(JS, 'sensor_msgs/msg/JointState'), (CMD, 'std_msgs/msg/Float64')]
    with open(path / 'recorded_0.mcap', 'wb') as stream:
        writer = Writer(stream, compression=CompressionType.NONE, enable_crcs=False)
        writer.start(profile='ros2', library='libmcap 1.4.1')
        channels = {}
        for topic, msgtype in topics:
            pkg, _, name = msgtype.split('/')
            schema = writer.register_schema(msgtype, 'ros2msg',
                                            (SHARE / f'{pkg}/msg/{name}.msg').read_bytes())
            channels[topic] = writer.register_channel(topic, 'cdr', schema, {
                'offered_qos_profiles': qos, 'topic_type_hash': hashes[msgtype]})
        for k in range(n):
            writer.add_message(channels[JS], k * 1_000_000, serialize_message(joint_state(k)),
                               k * 1_000_000, 0)
            writer.add_message(channels[CMD], k * 1_000_000 + 1,
                               serialize_message(Float64(data=0.5 * k)), k * 1_000_000, 0)
        writer.finish()
    end = (n - 1) * 1_000_000 + 1
    topic_entries = ''.join(
        f'    - topic_metadata:\n        name: {topic}\n        type: {msgtype}\n'
        f'        serialization_format: cdr\n        offered_qos_profiles:\n'
        + ''.join(f'          {line}\n' for line in qos.splitlines())
        + f'        type_description_hash: {hashes[msgtype]}\n      message_count: {n}\n'
        for topic, msgtype in topics)
    (path / 'metadata.yaml').write_text(
        'rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n'
        f'  duration:\n    nanoseconds: {end}\n  starting_time:\n'
        f'    nanoseconds_since_epoch: 0\n  message_count: {2 * n}\n'
        f'  topics_with_message_count:\n{topic_entries}'
        '  compression_format: ""\n  compression_mode: ""\n'
        '  relative_file_paths:\n    - recorded_0.mcap\n'
        '  files:\n    - path: recorded_0.mcap\n      starting_time:\n'
        f'        nanoseconds_since_epoch: 0\n      duration:\n        nanoseconds: {end}\n'
        f'      message_count: {2 * n}\n  custom_data: ~\n  ros_distro: jazzy\n')


@pytest.mark.slow
@pytest.mark.parametrize('make', [rosbags_bag, by_hand_bag], ids=['rosbags', 'by_hand'])
def test_bags_written_by_others_read_in_every_irst_tool(tmp_path, make):
    path = tmp_path / 'bag'
    make(path)
    check_metadata_yaml((path / 'metadata.yaml').read_text())
    summary = info(path)
    assert {name: n for name, _, n in summary.topics} == {JS: 300, CMD: 300}
    assert summary.offered_qos[JS] == [] or summary.offered_qos[JS][0]['reliability']
    assert sum(1 for _ in iter_raw(path, {CMD})) == 300
    states = read_joint_states(path)
    np.testing.assert_array_equal(states['effort'][:, 2], np.arange(300.0))
    np.testing.assert_allclose(states['x'][:, 1], 1e-3 * np.arange(300))
    out = tmp_path / 'out.csv'
    for cmd in (['bag', 'info', str(path)], ['bag', 'export', str(path), str(out)],
                ['analyze', str(path), '--output', str(tmp_path / 'report')]):
        done = subprocess.run([sys.executable, '-m', 'irst_ros.cli', *cmd], cwd=REPO,
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, (cmd, done.stdout, done.stderr)
        assert 'Traceback' not in done.stderr
    assert np.loadtxt(out, delimiter=',', skiprows=1).shape == (300, 10)
    assert (tmp_path / 'report' / 'report.md').is_file()


def test_bags_of_earlier_versions_still_read(tmp_path):
    """Before rosbag2-exact writing: offered QoS as a YAML string, no hashes."""
    path = tmp_path / 'bag'
    ours(path)
    meta_path = path / 'metadata.yaml'
    doc = yaml.safe_load(meta_path.read_text())
    for t in doc['rosbag2_bagfile_information']['topics_with_message_count']:
        tm = t['topic_metadata']
        tm['offered_qos_profiles'] = yaml.safe_dump(tm['offered_qos_profiles'], sort_keys=False)
        tm['type_description_hash'] = ''
    meta_path.write_text(yaml.safe_dump(doc, sort_keys=False))
    summary = info(path)
    assert summary.offered_qos[JS][0]['depth'] == 400
    assert len(read_joint_states(path)['t']) == 50


def test_version_8_integer_policies_parse():
    old = ('- history: 1\n  depth: 10\n  reliability: 1\n  durability: 1\n'
           '  deadline: {sec: 0, nsec: 0}\n  lifespan: {sec: 0, nsec: 0}\n  liveliness: 1\n'
           '  liveliness_lease_duration: {sec: 0, nsec: 0}\n'
           '  avoid_ros_namespace_conventions: false\n')
    (p,) = parse_profiles(old)
    assert (p['history'], p['reliability'], p['durability'], p['liveliness']) == (
        'keep_last', 'reliable', 'transient_local', 'automatic')
