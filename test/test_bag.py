"""Bags: written by irst_ros, read back with independent readers (rosbags, mcap)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from irst_ros.bag.errors import BagError
from irst_ros.bag.reader import info, iter_raw, read_joint_states
from irst_ros.bag.recover import recover
from irst_ros.bag.writer import BagWriter
from irst_ros.procs import node_command, ros_env

from rosbag2_rules import check_mcap, check_metadata_yaml
from rosutil import fresh_domain_id

REPO = Path(__file__).resolve().parent.parent
JS = '/irst/joint_states'


def joint_state(k: int) -> JointState:
    m = JointState(name=['azimuth', 'pitch', 'roll'], position=[0.1 * k, 0.2, -0.3],
                   velocity=[6.28, -0.01 * k, 0.5], effort=[1.0, 2.0, float(k)])
    m.header.stamp.sec, m.header.stamp.nanosec = k // 1000, (k % 1000) * 1_000_000
    return m


def write_bag(path: Path, n: int = 500, **kwargs) -> None:
    with BagWriter(path, **kwargs) as bag:
        bag.add_topic(JS, 'sensor_msgs/msg/JointState')
        bag.add_topic('/irst/pitch/torque_cmd', 'std_msgs/msg/Float64')
        for k in range(n):
            bag.write(JS, serialize_message(joint_state(k)), k * 1_000_000)
            bag.write('/irst/pitch/torque_cmd', serialize_message(Float64(data=k * 0.5)),
                      k * 1_000_000 + 1)


@pytest.mark.parametrize('compression', ['zstd', 'lz4', 'none'])
def test_round_trip_with_rosbags_and_mcap(tmp_path, compression):
    from mcap_ros2.reader import read_ros2_messages
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore
    path = tmp_path / 'bag'
    write_bag(path, compression=compression)
    assert dict((n, c) for n, _, c in info(path).topics) == {JS: 500,
                                                             '/irst/pitch/torque_cmd': 500}
    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(path) as reader:
        assert reader.message_count == 1000
        got = [store.deserialize_cdr(raw, c.msgtype) for c, _, raw in reader.messages()
               if c.topic == JS]
    assert [list(m.position) for m in got] == [joint_state(k).position.tolist() for k in
                                               range(500)]
    decoded = [m.ros_msg for m in read_ros2_messages(str(path / 'bag_0.mcap'), topics=[JS])]
    assert [list(m.effort) for m in decoded] == [joint_state(k).effort.tolist() for k in
                                                 range(500)]
    ours = read_joint_states(path)
    np.testing.assert_array_equal(ours['effort'][:, 2], np.arange(500.0))
    np.testing.assert_allclose(ours['t'], np.arange(500) * 1e-3)


def test_splitting_by_size_gives_files_every_reader_follows(tmp_path):
    """Files of about ``max_size`` whatever the chunk size asked and however fast the
    messages come (no flush here: the file grows only as chunks close)."""
    from rosbags.rosbag2 import Reader
    path = tmp_path / 'bag'
    write_bag(path, n=3000, max_size=20_000, flush_period=1e9)
    files = sorted(path.glob('*.mcap'), key=lambda p: int(p.stem.split('_')[-1]))
    assert len(info(path).files) == len(files) > 3
    for file in files[:-1]:   # past max_size by at most a chunk and the summary
        assert 20_000 <= file.stat().st_size <= 20_000 * 1.25 + 4096, file
    with Reader(path) as reader:
        assert sum(1 for c, _, _ in reader.messages() if c.topic == JS) == 3000
    assert len(read_joint_states(path)['t']) == 3000


def test_splitting_by_duration(tmp_path):
    path = tmp_path / 'bag'
    write_bag(path, n=1000, max_duration=0.25)   # 1 s of messages
    files = info(path).files
    assert len(files) == 4, files
    assert len(read_joint_states(path)['t']) == 1000


def test_export_to_csv_and_npz(tmp_path):
    path = tmp_path / 'bag'
    write_bag(path, n=20)
    for name in ('out.csv', 'out.npz'):
        done = subprocess.run([sys.executable, '-m', 'irst_ros.cli', 'bag', 'export', str(path),
                               str(tmp_path / name)], cwd=REPO, capture_output=True, text=True,
                              timeout=60)
        assert done.returncode == 0, done.stderr
    table = np.loadtxt(tmp_path / 'out.csv', delimiter=',', skiprows=1)
    assert table.shape == (20, 10) and table[5, 9] == 5.0 and table[5, 1] == pytest.approx(0.5)
    with np.load(tmp_path / 'out.npz') as data:
        np.testing.assert_array_equal(data['x'], table[:, 1:7])


def test_a_bag_is_never_overwritten_and_bad_paths_are_named(tmp_path):
    path = tmp_path / 'bag'
    write_bag(path, n=3)
    with pytest.raises(BagError, match='never overwritten'):
        BagWriter(path)
    with pytest.raises(BagError, match='no such directory'):
        info(tmp_path / 'nothing')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagError, match='no metadata.yaml'):
        info(tmp_path / 'empty')
    with pytest.raises(BagError, match='compression must be one of'):
        BagWriter(tmp_path / 'b2', compression='gzip')


def test_recover_after_a_crash_keeps_everything_flushed(tmp_path):
    path = tmp_path / 'bag'
    bag = BagWriter(path, flush_period=1e9)
    bag.add_topic(JS, 'sensor_msgs/msg/JointState')
    for k in range(400):
        bag.write(JS, serialize_message(joint_state(k)), k * 1_000_000)
    bag.flush()
    for k in range(400, 450):   # written after the last flush: may be lost
        bag.write(JS, serialize_message(joint_state(k)), k * 1_000_000)
    # A crash: no summary, a torn tail.
    mcap = path / 'bag_0.mcap'
    bag._stream.flush()
    with open(mcap, 'ab') as f:
        f.write(b'\x05\x99torn record')
    with pytest.raises(BagError, match='damaged'):
        list(iter_raw(path))
    kept, _ = recover(path)
    assert 400 <= kept <= 450
    assert np.all(np.diff(read_joint_states(path)['t']) > 0)
    assert dict((n, c) for n, _, c in info(path).topics)[JS] == kept
    check_metadata_yaml((path / 'metadata.yaml').read_text())
    check_mcap(str(mcap))


def test_cli_gives_one_line_for_a_path_that_is_not_a_bag(tmp_path):
    for cmd in (['bag', 'info', str(tmp_path / 'x')], ['bag', 'recover', str(tmp_path)],
                ['bag', 'export', str(tmp_path), str(tmp_path / 'o.npz')]):
        done = subprocess.run([sys.executable, '-m', 'irst_ros.cli', *cmd], cwd=REPO,
                              capture_output=True, text=True, timeout=60)
        assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
        assert 'Traceback' not in done.stderr


@pytest.mark.ros
@pytest.mark.slow
def test_a_lockstep_run_records_every_state_once(tmp_path):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore
    out = tmp_path / 'run'
    done = subprocess.run([sys.executable, '-m', 'irst_ros.cli', 'up', 'case2', '--duration',
                           '2.0', '--no-report', '--output', str(out)], cwd=REPO,
                          capture_output=True, text=True, timeout=300,
                          env=ros_env(fresh_domain_id()))
    assert done.returncode == 0, done.stderr
    bag = read_joint_states(out / 'bag')
    assert len(bag['t']) == 2001
    assert np.all(np.round(np.diff(bag['t']) * 1e9) == 1_000_000)   # none missing or repeated
    with np.load(out / 'run.npz') as seen:   # what the runner received, deserialized by rclpy
        np.testing.assert_array_equal(bag['x'], seen['x'])
        np.testing.assert_array_equal(bag['effort'], seen['effort'])
    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(out / 'bag') as reader:
        torques = [store.deserialize_cdr(raw, c.msgtype).data for c, _, raw in
                   reader.messages() if c.topic == '/irst/pitch/torque_cmd']
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts[JS] == 2001
    # What rosbag2 itself checks when it opens the bag (ros2 bag info / play).
    check_metadata_yaml((out / 'bag' / 'metadata.yaml').read_text())
    for name in info(out / 'bag').files:
        check_mcap(str(out / 'bag' / name))
    # Each torque answered one state (the last one too): effort of state k+1 = command
    # sent for state k. Under load the recorder may match a controller late and miss its
    # first few answers (states are complete), so align from the end.
    offset = 2001 - len(torques)
    assert 0 <= offset < 1000
    np.testing.assert_array_equal(np.array(torques[:-1]), bag['effort'][offset + 1:, 1])


def data_section_bytes(path: Path) -> int:
    """Where an MCAP file's summary starts (its footer says): the bytes before it."""
    import struct
    tail = path.read_bytes()[-37:-8]   # the footer record, before the closing magic
    assert tail[0] == 0x02, f'{path} has no footer'
    return struct.unpack_from('<Q', tail, 9)[0]


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize('split', ['max_bag_size=60000', 'max_bag_duration=0.5'])
def test_a_live_recorder_splits_its_bag_and_every_reader_follows_the_files(tmp_path, split):
    """The recorder node's ``max_bag_size`` / ``max_bag_duration`` in a lockstep run:
    several files, each as rosbag2 opens it, in time order, together every state once."""
    from mcap.reader import make_reader
    from rosbags.rosbag2 import Reader
    out = tmp_path / 'run'
    done = subprocess.run([sys.executable, '-m', 'irst_ros.cli', 'up', 'case2', '--duration',
                           '2.0', '--no-report', '--set', f'recorder.{split}', '--output',
                           str(out)], cwd=REPO, capture_output=True, text=True, timeout=300,
                          env=ros_env(fresh_domain_id()))
    assert done.returncode == 0, done.stdout + done.stderr
    bag = out / 'bag'
    meta = check_metadata_yaml((bag / 'metadata.yaml').read_text())
    files = meta['files']
    assert len(files) >= 3, files
    if split.startswith('max_bag_size'):
        # Each but the last split once its data passed the size asked, within a chunk (a
        # quarter of it), then closed with the rosbag2 metadata record (the YAML of
        # metadata.yaml, about) before its summary.
        closing = len((bag / 'metadata.yaml').read_bytes())
        sizes = [data_section_bytes(bag / f['path']) for f in files[:-1]]
        assert all(60_000 <= n <= 75_000 + closing for n in sizes), (sizes, closing)
    assert meta['relative_file_paths'] == [f['path'] for f in files]
    assert sorted(p.name for p in bag.glob('*.mcap')) == sorted(meta['relative_file_paths'])
    last_end = -1
    for entry in files:
        check_mcap(str(bag / entry['path']))
        with open(bag / entry['path'], 'rb') as stream:
            times = [m.log_time for _, _, m in make_reader(stream).iter_messages()]
        assert len(times) == entry['message_count'] > 0, entry
        start = entry['starting_time']['nanoseconds_since_epoch']
        assert (start, start + entry['duration']['nanoseconds']) == (min(times), max(times))
        assert min(times) >= last_end, 'the files overlap in time'
        last_end = max(times)
        if split.startswith('max_bag_duration'):
            assert max(times) - min(times) < 500_000_000, entry
    assert sum(f['message_count'] for f in files) == meta['message_count']
    states = read_joint_states(bag)
    assert len(states['t']) == 2001
    assert np.all(np.round(np.diff(states['t']) * 1e9) == 1_000_000)
    with np.load(out / 'run.npz') as seen:
        np.testing.assert_array_equal(states['x'], seen['x'])
    with Reader(bag) as reader:
        assert reader.message_count == meta['message_count']
        assert sum(1 for c, _, _ in reader.messages() if c.topic == JS) == 2001
    report = subprocess.run([sys.executable, '-m', 'irst_ros.cli', 'analyze', str(bag),
                             '--output', str(tmp_path / 'report')], cwd=REPO,
                            capture_output=True, text=True, timeout=300)
    assert report.returncode == 0, report.stdout + report.stderr
    assert (tmp_path / 'report' / 'report.md').is_file()


@pytest.mark.ros
@pytest.mark.slow
def test_a_recorded_run_with_the_motor_model_holds_every_states_current(tmp_path):
    """The plant's volatile streams other than the states: state 0 waits until the
    recorder, which expects motor/current, has matched it, so the bag holds the current
    of every state, none missing or repeated."""
    out = tmp_path / 'run'
    done = subprocess.run([sys.executable, '-m', 'irst_ros.cli', 'up', 'case2', '--duration',
                           '1.0', '--no-report', '--set',
                           'plant.motor.current_limit=[5.0,5.0,5.0]', '--output', str(out)],
                          cwd=REPO, capture_output=True, text=True, timeout=300,
                          env=ros_env(fresh_domain_id()))
    assert done.returncode == 0, done.stdout + done.stderr
    states = read_joint_states(out / 'bag')
    currents = read_joint_states(out / 'bag', '/irst/motor/current')
    assert len(states['t']) == 1001
    np.testing.assert_array_equal(currents['t'], states['t'])


@pytest.mark.ros
@pytest.mark.slow
def test_after_kill_9_the_recovered_bag_holds_all_but_the_last_second(tmp_path):
    out = tmp_path / 'run'
    proc = subprocess.Popen([sys.executable, '-m', 'irst_ros.cli', 'up', 'case2', '--duration',
                             '60', '--output', str(out)], cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=ros_env(fresh_domain_id()),
                            start_new_session=True)
    deadline = time.monotonic() + 60
    while not (out / 'processes.json').exists():
        assert time.monotonic() < deadline and proc.poll() is None
        time.sleep(0.1)
    time.sleep(0.5)
    pids = json.loads((out / 'processes.json').read_text())
    started = time.monotonic()
    first: tuple[float, int] | None = None   # (when, count) of the first flushed states
    while True:   # well into the run: the flushed metadata counts 1000 states
        try:
            counts = {n: c for n, _, c in info(out / 'bag').topics}
        except BagError:
            counts = {}
        if first is None and counts.get(JS, 0) > 0:
            first = (time.monotonic(), counts[JS])
        if counts.get(JS, 0) >= 1000:
            break
        assert time.monotonic() - started < 120 and proc.poll() is None
        time.sleep(0.2)
    os.kill(pids['recorder'], signal.SIGKILL)
    killed_at = time.monotonic()
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 3 and 'recorder' in stderr
    with np.load(out / 'run.npz') as seen:
        n_seen, t_seen = len(seen['t']), seen['t']
    kept, _ = recover(out / 'bag')
    bag = read_joint_states(out / 'bag')
    # The runner stopped the stack right after the recorder died; at most the last second
    # of states (at the run's pace, plus the runner's reaction time) is missing. The pace
    # is taken from the first flush on: before it the plant waits for its readers and
    # for the recorder's start delay, and counting that time would understate it.
    assert first is not None
    rate = (n_seen - first[1]) / (killed_at - first[0])
    assert len(bag['t']) >= n_seen - 1.5 * rate
    np.testing.assert_array_equal(bag['t'], t_seen[:len(bag['t'])])


@pytest.mark.ros
@pytest.mark.slow
def test_analyze_a_case2_bag_reports_the_predicted_decay(tmp_path, recorded_run):
    from conftest import default_gimbal
    out = recorded_run('case2', 12.0)   # shared with test_closed_loop's case II rates
    env = ros_env(fresh_domain_id())
    # One analysis with the loops as the bag recorded them (case II's gains at the
    # recorded point), beside the report of the bag alone.
    done = subprocess.run([sys.executable, '-m', 'irst_ros.cli', 'analyze', str(out / 'bag'),
                           '--output', str(tmp_path / 'analysis'), '--loops', '--scenario',
                           'case2'], cwd=REPO, capture_output=True, text=True, timeout=300,
                          env=env)
    assert done.returncode == 0, done.stderr
    m = json.loads((tmp_path / 'analysis' / 'metrics.json').read_text())
    p = default_gimbal()
    assert m['pitch_envelope_rate'] == pytest.approx(-(p.c2 - 0.5 * p.c2) / (2 * p.pitch_inertia),
                                                     rel=0.05)
    assert m['roll_envelope_rate'] == pytest.approx(-(p.c3 - 0.5 * p.c3) / (2 * p.I1C), rel=0.05)
    assert m['predicted_rate.pitch'] == pytest.approx(m['pitch_envelope_rate'], rel=0.05)
    # The laws, as the monitor published them (stability/laws): case II's k = c/2.
    assert [m[f'law.{a}'] for a in ('azimuth', 'pitch', 'roll')] == ['velocity_feedback'] * 3
    assert m['k_v.pitch'] == pytest.approx(0.5 * p.c2)
    assert m['verdict'] == 'asymptotically stable'
    assert 'azimuth_settling_1pct_s' not in m   # case2 holds no azimuth rate (no rate_pi)
    assert (tmp_path / 'analysis' / 'states.png').stat().st_size > 1000
    assert (tmp_path / 'analysis' / 'eigenvalues.png').stat().st_size > 1000
    report = (tmp_path / 'analysis' / 'report.md').read_text()
    assert 'Measured beside predicted' in report
    # The margins the monitor recorded (typed, from stability/margins): case II's velocity
    # feedback at k = c/2 has a gain margin of 20 log10(2) dB on every axis.
    assert '## Margins (the last the monitor published)' in report
    assert f'| pitch | continuous | {20 * np.log10(2):.4g} |' in report
    loops = (tmp_path / 'analysis' / 'loops' / 'report.md').read_text()
    assert f'| pitch | continuous | {20 * np.log10(2):.4g} |' in loops
    rec = np.load(out / 'run.npz')
    late = rec['t'] >= 0.25 * rec['t'][-1]
    assert m['pitch_los_rms_urad'] == pytest.approx(
        np.sqrt(np.mean(rec['x'][late, 1] ** 2)) * 1e6, rel=1e-6)


@pytest.mark.ros
@pytest.mark.slow
def test_a_second_gimbals_bag_is_read_in_its_own_namespace(tmp_path, recorded_run):
    from irst_ros.bag.reader import bag_namespace
    from irst_ros.scenario import Scenario
    # irst up case3 --namespace /g2 (shared with test_closed_loop's case III rates)
    out = recorded_run('case3', Scenario.load('case3').duration, '/g2')
    names = {name for name, _, _ in info(out / 'bag').topics}
    assert {'/g2/joint_states', '/g2/pitch/torque_cmd', '/g2/stability/status'} <= names
    assert not any(name.startswith('/irst/') for name in names)
    assert bag_namespace(out / 'bag') == '/g2'
    env = ros_env(fresh_domain_id())
    csv = tmp_path / 'states.csv'
    done = subprocess.run([sys.executable, '-m', 'irst_ros.cli', 'bag', 'export',
                           str(out / 'bag'), str(csv)], cwd=REPO, capture_output=True,
                          text=True, timeout=60, env=env)
    assert done.returncode == 0 and 'of joint_states written' in done.stdout, done.stderr
    rows = np.loadtxt(csv, delimiter=',', skiprows=1)
    np.testing.assert_array_equal(rows[:, 1:7], np.load(out / 'run.npz')['x'])


def _merge(bags: list[Path], path: Path) -> None:
    """Every message of ``bags`` in one rosbag2 MCAP bag, written by rosbags (an
    independent writer): what recording two gimbals side by side leaves."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    from irst_ros.bag import msgdefs
    messages = sorted((t, topic, kind, data) for bag in bags
                      for topic, kind, data, t in iter_raw(bag))
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {}
        for _, topic, kind, _ in messages:
            if topic not in connections:
                known = kind in store.fielddefs
                connections[topic] = writer.add_connection(
                    topic, kind, typestore=store if known else None,
                    msgdef=None if known else msgdefs.full_definition(kind),
                    rihs01=None if known else msgdefs.type_hash(kind))
        for t, topic, _, data in messages:
            writer.write(connections[topic], t, data)


@pytest.mark.ros
@pytest.mark.slow
def test_a_bag_of_two_stacks_is_analyzed_and_exported_per_namespace(tmp_path, recorded_run):
    """Two gimbals recorded into one bag (case II as /irst, case III as /g2, the runs
    other tests share): each tool asks which stack, and with --namespace reads that one's
    topics only."""
    from irst_ros.scenario import Scenario
    first = recorded_run('case2', 12.0)
    second = recorded_run('case3', Scenario.load('case3').duration, '/g2')
    both = tmp_path / 'both'
    _merge([first / 'bag', second / 'bag'], both)
    env = ros_env(fresh_domain_id())

    def irst(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, '-m', 'irst_ros.cli', *args], cwd=REPO,
                              capture_output=True, text=True, timeout=120, env=env)
    asked = irst('analyze', str(both), '--output', str(tmp_path / 'unsaid'))
    assert asked.returncode != 0 and 'Traceback' not in asked.stderr, asked.stderr
    assert 'several stacks (/g2, /irst): say which with --namespace' in asked.stderr
    # with the loops at /g2's recorded operating point (its gains from the bag's
    # /parameter_events, its states alone)
    done = irst('analyze', str(both), '--namespace', '/g2', '--scenario', 'case3', '--loops',
                '--output', str(tmp_path / 'g2'))
    assert done.returncode == 0, done.stderr
    assert 'loops at the recorded operating point' in done.stdout
    assert (tmp_path / 'g2' / 'loops').is_dir()
    m = json.loads((tmp_path / 'g2' / 'metrics.json').read_text())
    assert m['verdict'] == 'unstable' and m['case.pitch'] == 'III'
    assert m['pitch_envelope_rate'] == pytest.approx(m['predicted_rate.pitch'], rel=0.05)
    assert m['law.pitch'] == 'velocity_feedback'
    for ns, run in (('/irst', first), ('/g2', second)):
        csv = tmp_path / f'{ns[1:]}.csv'
        done = irst('bag', 'export', str(both), str(csv), '--namespace', ns)
        assert done.returncode == 0, done.stderr
        rows = np.loadtxt(csv, delimiter=',', skiprows=1)
        np.testing.assert_array_equal(rows[:, 1:7], np.load(run / 'run.npz')['x'])
    # One /tf for both, and no frame of one named as the other's: /g2's are g2/...
    from rosbags.typesys import Stores, get_typestore
    from irst_ros.core.frames import BASE_FRAME, LINK_FRAMES
    store = get_typestore(Stores.ROS2_JAZZY)
    children = {t.child_frame_id for _, _, data, _ in iter_raw(both, {'/tf'})
                for t in store.deserialize_cdr(data, 'tf2_msgs/msg/TFMessage').transforms}
    frames = [BASE_FRAME, *LINK_FRAMES]
    assert children == {*frames, *(f'g2/{f}' for f in frames)}


def test_a_bag_names_its_stack_or_says_why_it_cannot(tmp_path):
    from irst_ros.bag.reader import bag_namespace
    one = tmp_path / 'one'
    with BagWriter(one) as bag:   # a second gimbal, with sensors: /g2/measured is its own
        for topic in ('/g2/joint_states', '/g2/measured/joint_states'):
            bag.add_topic(topic, 'sensor_msgs/msg/JointState')
            bag.write(topic, serialize_message(joint_state(0)), 0)
    assert bag_namespace(one) == '/g2'
    assert read_joint_states(one)['x'].shape == (1, 6)
    two = tmp_path / 'two'
    with BagWriter(two) as bag:
        for topic in ('/irst/joint_states', '/g2/joint_states'):
            bag.add_topic(topic, 'sensor_msgs/msg/JointState')
            bag.write(topic, serialize_message(joint_state(0)), 0)
    with pytest.raises(BagError, match=r'several stacks \(/g2, /irst\): say which with '
                                       r'--namespace'):
        bag_namespace(two)
    assert read_joint_states(two, namespace='/g2')['x'].shape == (1, 6)
    none = tmp_path / 'none'
    with BagWriter(none) as bag:
        bag.add_topic('/chatter', 'std_msgs/msg/Float64')
        bag.write('/chatter', serialize_message(Float64(data=1.0)), 0)
    with pytest.raises(BagError, match='no stack was recorded'):
        bag_namespace(none)


def test_a_stacks_saturation_share_counts_its_own_commands_only(tmp_path):
    """In a bag of two stacks, /g2's pitch share ignores /irst's saturated pitch."""
    from irst_ros.analysis.bag_report import read_bag
    path = tmp_path / 'two'
    with BagWriter(path) as bag:
        for ns, torque in (('/irst', 5.0), ('/g2', 0.5)):
            bag.add_topic(f'{ns}/joint_states', 'sensor_msgs/msg/JointState')
            bag.add_topic(f'{ns}/pitch/torque_cmd', 'std_msgs/msg/Float64')
            for k in range(10):
                bag.write(f'{ns}/joint_states', serialize_message(joint_state(k)), k)
                bag.write(f'{ns}/pitch/torque_cmd', serialize_message(Float64(data=torque)), k)
    for ns, share in (('/irst', 1.0), ('/g2', 0.0)):
        _, loop = read_bag(path, torque_limit=5.0, namespace=ns)
        assert loop.figures['saturation_share.pitch'] == share, ns


def test_analyze_a_corrupt_bag_gives_one_line(tmp_path):
    path = tmp_path / 'bag'
    write_bag(path, n=50)
    (path / 'bag_0.mcap').write_bytes(b'\x89MCAP0\r\n' + b'\x00garbage' * 10)
    done = subprocess.run([sys.executable, '-m', 'irst_ros.cli', 'analyze', str(path)],
                          cwd=REPO, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert 'damaged' in done.stderr and 'recover' in done.stderr


def test_the_fast_reader_equals_the_message_by_message_decoder(tmp_path):
    from sensor_msgs.msg import JointState

    from irst_ros.bag.fastread import decode_joint_states
    from irst_ros.bag.cdr import decode_joint_state
    states = [joint_state(k) for k in range(50)]
    odd = JointState(name=['azimuth', 'pitch', 'roll', 'extra'], position=[1.0, 2, 3, 4],
                     velocity=[5.0, 6, 7, 8], effort=[])
    bufs = [serialize_message(m) for m in states]
    fast = decode_joint_states(bufs)
    for k, buf in enumerate(bufs):
        stamp, q, qd, e = decode_joint_state(buf)
        assert fast['stamp_ns'][k] == stamp and list(fast['position'][k]) == q
        assert list(fast['velocity'][k]) == qd and list(fast['effort'][k]) == e
    # A different layout in the mix: not decoded in one go (the reader goes one by one).
    assert decode_joint_states(bufs + [serialize_message(odd)]) is None
    path = tmp_path / 'bag'
    with BagWriter(path) as bag:
        bag.add_topic(JS, 'sensor_msgs/msg/JointState')
        for k, m in enumerate(states + [odd]):
            bag.write(JS, serialize_message(m), k * 1_000_000)
    got = read_joint_states(path)
    assert got['x'].shape == (51, 6) and list(got['x'][-1]) == [1, 2, 3, 5, 6, 7]
    assert np.isnan(got['effort'][-1]).all()


def test_a_recorder_that_cannot_create_its_bag_stops_with_one_line(tmp_path):
    blocker = tmp_path / 'a_file'
    blocker.write_text('not a directory')
    argv = node_command('recorder', work_dir=tmp_path, overrides={'output': str(blocker / 'bag')})
    done = subprocess.run(argv, env=ros_env(fresh_domain_id()), capture_output=True, text=True,
                          timeout=60, stdin=subprocess.DEVNULL)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and str(blocker / 'bag') in lines[0] and 'cannot create' in lines[0]



def test_a_bag_is_flushed_once_the_messages_stop(tmp_path):
    """What the recorder's idle check does every 0.1 s: a finished or paused run is on
    disk at once, not at the next heartbeat."""
    path = tmp_path / 'bag'
    bag = BagWriter(path, flush_period=1e9)
    bag.add_topic(JS, 'sensor_msgs/msg/JointState')

    def on_disk() -> int:
        return {n: c for n, _, c in info(path).topics}.get(JS, 0)
    for k in range(10):
        bag.write(JS, serialize_message(joint_state(k)), k * 1_000_000)
    assert not bag.flush_if_idle()   # messages came since the last look: not idle
    assert on_disk() == 0
    assert bag.flush_if_idle() and on_disk() == 10 and bag.pending == 0
    assert not bag.flush_if_idle()   # nothing new to flush
    bag.write(JS, serialize_message(joint_state(10)), 10_000_000)
    assert not bag.flush_if_idle() and on_disk() == 10
    assert bag.flush_if_idle() and on_disk() == 11
    bag.close()
    assert len(read_joint_states(path)['t']) == 11


def _mcap_file(path: Path, times: list[int], *, chunk_size: int, indexed: bool = True) -> Path:
    """An MCAP file of two topics, message i at log time ``times[i]`` with payload i;
    ``indexed`` False: chunk indexes without message indexes."""
    from mcap.writer import IndexType, Writer
    with open(path, 'wb') as stream:
        writer = Writer(stream, chunk_size=chunk_size,
                        index_types=IndexType.ALL if indexed else IndexType.CHUNK)
        writer.start('ros2', 'irst test')
        schema = writer.register_schema('std_msgs/msg/Float64', 'ros2msg', b'float64 data')
        channels = [writer.register_channel(topic, 'cdr', schema)
                    for topic in ('/a', '/b')]
        for i, t in enumerate(times):
            writer.add_message(channels[i % 2], log_time=t, data=i.to_bytes(4, 'little'),
                               publish_time=t)
        writer.finish()
    return path


def _library_order(path: Path, topics: set[str] | None = None) -> list[tuple]:
    from mcap.reader import make_reader
    with open(path, 'rb') as stream:
        return [(c.topic, s.name, m.data, m.log_time) for s, c, m in
                make_reader(stream).iter_messages(topics=topics and list(topics),
                                                  log_time_order=True)]


@pytest.mark.parametrize('case', ['one chunk, shuffled', 'chunk per message, ties',
                                  'no message index'])
def test_the_chunk_by_chunk_reader_keeps_the_mcap_librarys_log_time_order(tmp_path, case):
    """fastread.log_ordered (iter_raw's fast path) against the mcap library's heap merge:
    the same messages in the same order, ties in file order, within a chunk out of order,
    across chunks that touch at one time."""
    from irst_ros.bag.fastread import log_ordered
    rng = np.random.default_rng(3)
    if case == 'chunk per message, ties':
        times = sorted(int(t) for t in rng.integers(0, 20, 60))   # touching chunks
    else:
        times = [int(t) for t in rng.integers(0, 20, 60)]         # repeats, out of order
    path = _mcap_file(tmp_path / 'f.mcap', times, chunk_size=1 if 'ties' in case else 1 << 20,
                      indexed=case != 'no message index')
    for topics in (None, {'/b'}):
        got = log_ordered(path, topics)
        assert got is not None
        assert list(got) == _library_order(path, topics)
    assert len(_library_order(path)) == 60


def test_chunks_that_overlap_in_time_go_to_the_librarys_merge(tmp_path):
    from irst_ros.bag.fastread import log_ordered
    path = _mcap_file(tmp_path / 'f.mcap', list(range(30, 0, -1)), chunk_size=1)
    assert log_ordered(path) is None
    # iter_raw over a bag of that file: merged by the library, in log-time order.
    bag = tmp_path / 'bag'
    with BagWriter(bag) as writer:
        writer.add_topic('/a', 'std_msgs/msg/Float64')
    (bag / 'bag_0.mcap').write_bytes(path.read_bytes())
    got = list(iter_raw(bag))
    assert got == _library_order(path) and [m[3] for m in got] == list(range(1, 31))


@pytest.mark.parametrize('compression', ['zstd', 'lz4'])
def test_a_chunk_that_does_not_decompress_is_named_and_recovered_up_to(tmp_path, compression):
    """A finished bag (with its summary) whose third chunk is overwritten: the readers
    give one line naming the file and `irst bag recover`, which keeps the chunks before
    it, after which the bag reads again."""
    from mcap.reader import make_reader
    path = tmp_path / 'bag'
    write_bag(path, n=2000, compression=compression, chunk_size=8192)
    mcap = path / 'bag_0.mcap'
    with open(mcap, 'rb') as stream:
        chunks = sorted(make_reader(stream).get_summary().chunk_indexes,
                        key=lambda c: c.chunk_start_offset)
    assert len(chunks) > 4
    bad = chunks[2]
    raw = bytearray(mcap.read_bytes())
    middle = bad.chunk_start_offset + bad.chunk_length // 2
    raw[middle:middle + 256] = b'\xa5' * 256
    mcap.write_bytes(bytes(raw))
    with pytest.raises(BagError, match='damaged.*recover'):
        read_joint_states(path)
    with pytest.raises(BagError, match='damaged.*recover'):
        list(iter_raw(path))
    done = subprocess.run([sys.executable, '-m', 'irst_ros.cli', 'bag', 'recover', str(path)],
                          cwd=REPO, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and 'Traceback' not in done.stderr, done.stderr
    states = read_joint_states(path)
    assert 0 < states['t'].size < 2000
    # Every state kept is the one written, in order, from the first on.
    np.testing.assert_array_equal(states['t'], np.arange(states['t'].size) * 1_000_000 * 1e-9)


def test_the_bags_yaml_is_the_text_pyyamls_own_emitter_writes(tmp_path):
    """metadata.yaml, the MCAP rosbag2 record's serialized_metadata and each channel's
    offered_qos_profiles go through libyaml (irst_ros.yaml_io); each must be the text
    PyYAML's pure-Python emitter writes for the same document, which the rosbag2 checks
    (rosbag2_rules) were written against."""
    import yaml
    from mcap.reader import make_reader

    from irst_ros.nodes.recorder import offered_profiles
    from irst_ros.ros import qos
    path = tmp_path / 'bag'
    with BagWriter(path) as bag:   # topics with the QoS profiles the recorder writes
        bag.add_topic(JS, 'sensor_msgs/msg/JointState', offered_profiles([qos.STATE]))
        bag.add_topic('/irst/pitch/torque_cmd', 'std_msgs/msg/Float64',
                      offered_profiles([qos.COMMAND, qos.COMMAND]))
        for k in range(20):
            bag.write(JS, serialize_message(joint_state(k)), k * 1_000_000)
            bag.write('/irst/pitch/torque_cmd', serialize_message(Float64(data=0.5)),
                      k * 1_000_000 + 1)
    text = (path / 'metadata.yaml').read_text()
    assert text == yaml.safe_dump(yaml.load(text, Loader=yaml.SafeLoader), sort_keys=False)
    with open(path / 'bag_0.mcap', 'rb') as stream:
        reader = make_reader(stream)
        records = list(reader.iter_metadata())
        channels = reader.get_summary().channels.values()
    serialized = next(r.metadata['serialized_metadata'] for r in records if r.name == 'rosbag2')
    assert serialized == yaml.safe_dump(yaml.load(serialized, Loader=yaml.SafeLoader),
                                        sort_keys=False)
    assert len(channels) == 2
    for channel in channels:
        profiles = channel.metadata['offered_qos_profiles']
        assert 'reliability' in profiles
        assert profiles == yaml.safe_dump(yaml.load(profiles, Loader=yaml.SafeLoader),
                                          sort_keys=False)


@pytest.mark.ros
@pytest.mark.slow
def test_every_nodes_diagnostics_are_stamped_on_the_stacks_time(recorded_run):
    """In lockstep the stack's time is the states' (simulated from 0): every node's
    /diagnostics header says it (the recorder's once said the wall clock's), read with
    rosbags."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    out = recorded_run('case2', 12.0)
    stamps: dict[str, list[float]] = {}
    with Reader(out / 'bag') as bag:
        conns = [c for c in bag.connections if c.topic == '/diagnostics']
        for conn, _, raw in bag.messages(connections=conns):
            msg = store.deserialize_cdr(raw, conn.msgtype)
            t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            for status in msg.status:
                stamps.setdefault(status.name, []).append(t)
    assert {'/irst/plant', '/irst/recorder', '/irst/stability_monitor',
            '/irst/pitch_controller'} <= set(stamps), set(stamps)
    for name, ts in stamps.items():
        later = ts[1:]   # the first of a node may come before the first state
        assert later and max(later) <= 12.0 + 1.0, (name, max(later))
