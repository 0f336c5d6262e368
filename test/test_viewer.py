"""Issue 19: the stack in Foxglove — the bridge, tuning, the 3D gimbal, bag playback.

Against real processes and DDS, with a Foxglove protocol client written here from the
protocol (test/foxglove_client.py, on ``websockets``), the URDF read by an independent
parser (urdf_parser_py, ROS's own), and the CDR the stack writes read by ``rosbags``.
"""

from __future__ import annotations

import json
import math
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore
from scipy.spatial.transform import Rotation

from foxglove_client import FoxgloveClient
from irst_ros.bag import msgdefs
from irst_ros.bag.cdr import FrameSampler, tf_message
from irst_ros.bag.cdr import cdr_stamp_ns
from irst_ros.bag.reader import info, iter_raw
from irst_ros.core.base import camera_rotation
from irst_ros.core.frames import (
    JOINT_AXES, LINK_FRAMES, frame_transforms, urdf)
from irst_ros.core.state import AXES
from irst_ros.procs import ros_env
from rosutil import fresh_domain_id

REPO = Path(__file__).resolve().parent.parent
TYPES = get_typestore(Stores.ROS2_JAZZY)
STACK_TOPICS = ['/irst/joint_states', '/irst/azimuth/torque_cmd', '/irst/pitch/torque_cmd',
                '/irst/roll/torque_cmd', '/irst/disturbance', '/irst/stability/max_real',
                '/irst/stability/eigenvalues', '/irst/stability/margins', '/diagnostics',
                '/irst/robot_description', '/tf']


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def start_irst(*args: str, domain_id: int | None = None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-m', 'irst_ros.cli', *args], cwd=REPO,
                            env=ros_env(domain_id or fresh_domain_id()),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            stdin=subprocess.DEVNULL, start_new_session=True)


def finish(proc: subprocess.Popen, timeout: float = 120.0) -> str:
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        raise AssertionError(f'irst did not finish in {timeout:g} s:\n{out}') from None
    assert proc.returncode == 0, out
    return out


def bag_messages(bag: Path, topic: str) -> dict[int, bytes]:
    """{stamp ns: CDR} of a bag topic whose messages open with a stamp."""
    return {cdr_stamp_ns(data): data for _, _, data, _ in iter_raw(bag, {topic})}


# -- pure: the robot description, the frames, the CDR ---------------------------------------
def test_the_urdf_parses_and_its_joints_inertias_and_limits_are_the_models(gimbal):
    from urdf_parser_py.urdf import URDF
    robot = URDF.from_xml_string(urdf(gimbal, torque_limits=[20.0, 15.0, 5.0],
                                      max_rate=100.0).encode())
    joints = {j.name: j for j in robot.joints}
    assert [joints[a].child for a in AXES] == list(LINK_FRAMES)
    assert [joints[a].parent for a in AXES] == ['base_link', *LINK_FRAMES[:2]]
    for axis, direction, effort in zip(AXES, JOINT_AXES, [20.0, 15.0, 5.0]):
        j = joints[axis]
        assert j.type == 'continuous' and list(j.axis) == list(direction)
        assert j.limit.effort == effort and j.limit.velocity == 100.0
    links = {link.name: link for link in robot.links}
    g = gimbal   # the turret's transverse moments are a thin disc's (not in eq 13)
    for name, moments in (('azimuth_link', (g.I3A / 2, g.I3A / 2, g.I3A)),
                          ('pitch_link', (g.I1B, g.I2B, g.I3B)),
                          ('roll_link', (g.I1C, g.I2C, g.I3C))):
        i = links[name].inertial.inertia
        assert (i.ixx, i.iyy, i.izz) == moments and (i.ixy, i.ixz, i.iyz) == (0, 0, 0)
    # no safety stop: no velocity limit to state, so no <limit>
    free = URDF.from_xml_string(urdf(gimbal, torque_limits=[1, 1, 1], max_rate=0.0).encode())
    assert all(j.limit is None for j in free.joints)


def test_a_second_gimbals_frames_and_links_carry_its_name(gimbal):
    """/g2's frames are g2/...: in its URDF (parsed by urdf_parser_py) and its
    transforms alike, all under the one shared world, none named as the default
    stack's."""
    from urdf_parser_py.urdf import URDF
    from irst_ros.names import frame_prefix
    assert frame_prefix('/irst') == frame_prefix('/irst/') == frame_prefix('/') == ''
    assert frame_prefix('/g2') == 'g2/' and frame_prefix('/ship/g2') == 'ship/g2/'
    robot = URDF.from_xml_string(urdf(gimbal, torque_limits=[1, 1, 1], max_rate=1.0,
                                      prefix='g2/').encode())
    want = ['g2/base_link', *(f'g2/{f}' for f in LINK_FRAMES)]
    assert sorted(link.name for link in robot.links) == sorted(['world', *want])
    assert robot.get_root() == 'world'
    joints = {j.name: j for j in robot.joints}
    assert [joints[a].child for a in AXES] == want[1:]
    assert [joints[a].parent for a in AXES] == want[:3]
    tfs = frame_transforms([0.1, 0.2, 0.3], prefix='g2/')
    assert [(t.parent, t.child) for t in tfs] == list(zip(['world', *want[:3]], want))
    default = frame_transforms([0.1, 0.2, 0.3])
    assert [t.rotation for t in tfs] == [t.rotation for t in default]
    assert not {t.child for t in tfs} & {t.child for t in default}


def test_the_frames_compose_to_the_cameras_attitude():
    """The chain of /tf rotations world -> roll_link is the camera's attitude of the
    dynamics' kinematics (irst_ros.core.base.camera_rotation), base motion included,
    composed here by scipy from the quaternions."""
    rng = np.random.default_rng(19)
    for _ in range(200):
        q, base = rng.uniform(-math.pi, math.pi, 3), rng.uniform(-0.5, 0.5, 3)
        chain = Rotation.identity()
        for tf in frame_transforms(q, base):
            chain = chain * Rotation.from_quat(tf.rotation)
        np.testing.assert_allclose(chain.as_matrix(), camera_rotation(base, q)[0], atol=1e-12)


def test_the_cdr_written_by_hand_reads_with_rosbags_and_the_tf_hash_is_rosidls():
    q = [0.3, -0.2, 0.1]
    frames = frame_transforms(q, [0.01, 0.02, 0.03])
    msg = TYPES.deserialize_cdr(tf_message(1_234_567_890_123, frames), 'tf2_msgs/msg/TFMessage')
    assert [(t.header.frame_id, t.child_frame_id) for t in msg.transforms] == \
        [(f.parent, f.child) for f in frames]
    for got, want in zip(msg.transforms, frames):
        assert (got.header.stamp.sec, got.header.stamp.nanosec) == (1234, 567_890_123)
        r = got.transform.rotation
        assert (r.x, r.y, r.z, r.w) == want.rotation
        v = got.transform.translation
        assert (v.x, v.y, v.z) == want.translation
    assert msgdefs.type_hash('tf2_msgs/msg/TFMessage') == \
        TYPES.hash_rihs01('tf2_msgs/msg/TFMessage')
    # The hash function against rosidl's own hashes of installed types.
    for msgtype in ('sensor_msgs/msg/JointState', 'geometry_msgs/msg/TransformStamped',
                    'diagnostic_msgs/msg/DiagnosticArray'):
        package, _, name = msgtype.split('/')
        description = json.loads((msgdefs._share(package) / 'msg' / f'{name}.json')
                                 .read_text())['type_description_msg']
        assert msgdefs.rihs01(description) == msgdefs.type_hash(msgtype)


def _state(stamp_ns: int, q: list[float]) -> bytes:
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from irst_ros.ros.types import stamp
    msg = JointState(name=list(AXES), position=q, velocity=[0.0] * 3, effort=[0.0] * 3)
    msg.header.stamp = stamp(stamp_ns)
    return serialize_message(msg)


def test_frames_come_at_their_simulated_rate_and_wait_for_the_base_of_their_state():
    sampler = FrameSampler(20_000_000, moving_base=False)
    due = [sampler.state(_state(k * 1_000_000, [0.001 * k, 0.0, 0.0])) for k in range(100)]
    stamps = [d[0] for d in due if d is not None]
    assert stamps == [0, 20_000_000, 40_000_000, 60_000_000, 80_000_000]
    moving = FrameSampler(20_000_000, moving_base=True)
    assert moving.state(_state(0, [0.1, 0.2, 0.3])) is None     # its base motion is to come
    frame = moving.base(_state(0, [0.01, 0.02, 0.03]))
    msg = TYPES.deserialize_cdr(frame[1], 'tf2_msgs/msg/TFMessage')
    r = msg.transforms[0].transform.rotation
    np.testing.assert_allclose(Rotation.from_quat([r.x, r.y, r.z, r.w]).as_matrix(),
                               camera_rotation([0.01, 0.02, 0.03], [0, 0, 0])[0], atol=1e-12)
    assert moving.base(_state(1_000_000, [0.0, 0.0, 0.0])) is None   # no state of that stamp


# -- the live bridge over real processes ------------------------------------------------
@pytest.fixture(scope='module')
def viewed(tmp_path_factory):
    """``irst up scan --mode lockstep --view`` for 3 simulated s, with three clients: a
    reader, a vandal (garbage text, an unknown binary opcode, a subscription to no
    channel, a parameter of no node) and one that subscribes to everything and drops its
    connection without a close. (A parameter of the wrong type needs the controller's
    answer, which a 3 s run may end before: the tuning test sends it.)"""
    out = tmp_path_factory.mktemp('viewed') / 'run'
    port = free_port()
    proc = start_irst('up', 'scan', '--mode', 'lockstep', '--view', str(port), '--no-report',
                      '--duration', '3.0', '--output', str(out))
    url = f'ws://127.0.0.1:{port}'
    reader = FoxgloveClient(url, timeout=60)
    streams = ('/irst/joint_states', '/tf', '/irst/robot_description', '/irst/pitch/torque_cmd')
    reader.until(lambda r: set(streams) <= {c['topic'] for c in r.channels.values()}, 30,
                 'the stack advertised')
    for topic in streams:
        reader.subscribe(topic)
    vandal = FoxgloveClient(url)
    vandal.pump(0.2)
    vandal.send('{"op": "subscribe", "subscriptions": [{"id": 1, "channelId": 999999}]}')
    vandal.send('not json at all {')
    vandal.send(b'\x63\x00\x01')
    vandal.set_parameters({'/irst/nobody.kd': 1.0}, 'no-node')
    dropper = FoxgloveClient(url)
    dropper.pump(0.2)
    for cid in list(dropper.received.channels):
        dropper.send({'op': 'subscribe', 'subscriptions': [{'id': cid, 'channelId': cid}]})
    dropper.pump(0.3)
    dropper.ws.socket.shutdown(socket.SHUT_RDWR)   # gone, without a closing handshake
    dropper.ws.socket.close()
    # The viewer refuses the parameter of no node at once, while the stack runs.
    def refused() -> bool:
        return any('nobody.kd' in s['message'] for s in vandal.received.statuses)
    end = time.monotonic() + 30
    while not refused() and time.monotonic() < end:
        reader.pump(0.05)
        vandal.pump(0.01)
    assert refused(), [s['message'] for s in vandal.received.statuses]
    while proc.poll() is None:
        reader.pump(0.05)
        vandal.pump(0.01)
    reader.pump(0.5)
    vandal.pump(0.2)
    output = finish(proc)
    return {'out': out, 'reader': reader, 'vandal': vandal, 'output': output, 'port': port}


pytestmark = [pytest.mark.ros]


def test_the_viewer_advertises_the_stack_with_its_ros2_schemas(viewed):
    channels = {c['topic']: c for c in viewed['reader'].received.channels.values()}
    assert set(STACK_TOPICS) <= set(channels), sorted(channels)
    assert '/clock' not in channels      # time goes by the Time capability
    bag_types = {name: t for name, t, _ in info(viewed['out'] / 'bag').topics}
    for topic in STACK_TOPICS:
        c = channels[topic]
        assert c['encoding'] == 'cdr' and c['schemaEncoding'] == 'ros2msg'
        assert c['schemaName'] == bag_types[topic]
        assert c['schema'] == msgdefs.full_definition(c['schemaName'])
    server = viewed['reader'].received.server_info
    assert {'parameters', 'parametersSubscribe', 'time'} <= set(server['capabilities'])


def test_states_reach_foxglove_as_recorded_at_the_loops_rate(viewed):
    reader = viewed['reader']
    recorded = bag_messages(viewed['out'] / 'bag', '/irst/joint_states')
    got = reader.messages('/irst/joint_states')
    stamps = [cdr_stamp_ns(data) for _, data in got]
    assert got and all(recorded[s] == data for s, (_, data) in zip(stamps, got))
    assert all(log_time == s for s, (log_time, _) in zip(stamps, got))
    # every state from the first one the reader saw to the last (best effort, but a
    # reader that keeps up loses none here); at the loop's period of 1 ms
    window = [s for s in recorded if stamps[0] <= s <= stamps[-1]]
    coverage = len(set(stamps)) / len(window)
    print(f'states through Foxglove: {len(set(stamps))} of {len(window)} ({coverage:.1%})')
    assert coverage > 0.9 and stamps[-1] == max(recorded)
    assert np.median(np.diff(sorted(set(stamps)))) == 1_000_000
    # time: simulated, advancing, ending at the last state
    times = reader.received.times
    assert times == sorted(times) and times[-1] == max(recorded)
    # the commands (no stamp of their own): the bag's, in its order, none lost
    bag_commands = [d for _, _, d, _ in iter_raw(viewed['out'] / 'bag',
                                                 {'/irst/pitch/torque_cmd'})]
    commands = [data for _, data in reader.messages('/irst/pitch/torque_cmd')]
    assert len(commands) > 0.9 * len(window)
    position = iter(bag_commands)
    assert all(any(data == d for d in position) for data in commands)   # a subsequence


def test_frames_follow_the_states_live_and_in_the_bag(viewed):
    recorded = bag_messages(viewed['out'] / 'bag', '/irst/joint_states')
    for source in (viewed['reader'].messages('/tf'),
                   [(t, d) for _, _, d, t in iter_raw(viewed['out'] / 'bag', {'/tf'})]):
        assert len(source) > 50
        for _, data in source:
            msg = TYPES.deserialize_cdr(data, 'tf2_msgs/msg/TFMessage')
            stamp = msg.transforms[0].header.stamp
            state = TYPES.deserialize_cdr(recorded[stamp.sec * 10**9 + stamp.nanosec],
                                          'sensor_msgs/msg/JointState')
            want = frame_transforms(list(state.position))
            got = [(t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z,
                    t.transform.rotation.w) for t in msg.transforms]
            assert got == [f.rotation for f in want]
    # 50 Hz simulated: in the bag (every state recorded) one frame per 20 ms exactly
    stamps = [cdr_stamp_ns(d[:4] + d[8:]) for _, _, d, _ in   # past the sequence count
              iter_raw(viewed['out'] / 'bag', {'/tf'})]
    assert stamps == [k * 20_000_000 for k in range(3 * 50 + 1)]


def test_a_client_gets_the_gimbal_description(viewed):
    from urdf_parser_py.urdf import URDF
    (_, data), *_ = viewed['reader'].messages('/irst/robot_description')
    robot = URDF.from_xml_string(
        TYPES.deserialize_cdr(data, 'std_msgs/msg/String').data.encode())
    assert sorted(j.name for j in robot.joints if j.type == 'continuous') == sorted(AXES)


def test_garbage_and_a_dropped_client_are_answered_and_the_stack_runs_on(viewed):
    vandal = viewed['vandal']
    statuses = [s['message'] for s in vandal.received.statuses]
    assert any('Unknown channel ID' in s for s in statuses), statuses
    assert sum('Invalid message' in s for s in statuses) >= 2, statuses
    assert any('/irst/nobody.kd' in s and 'no such parameter' in s for s in statuses), statuses
    assert 'done: 3001 states' in viewed['output']


def test_the_run_with_a_viewer_attached_is_the_run_without_bit_for_bit(viewed, tmp_path):
    out = tmp_path / 'plain'
    finish(start_irst('up', 'scan', '--mode', 'lockstep', '--duration', '3.0', '--no-report',
                      '--output', str(out)))
    with np.load(out / 'run.npz') as plain, np.load(viewed['out'] / 'run.npz') as seen:
        np.testing.assert_array_equal(plain['x'], seen['x'])
        np.testing.assert_array_equal(plain['effort'], seen['effort'])
    for topic in ('/irst/joint_states', '/irst/pitch/torque_cmd', '/irst/disturbance', '/tf'):
        a = [d for _, _, d, _ in iter_raw(out / 'bag', {topic})]
        b = [d for _, _, d, _ in iter_raw(viewed['out'] / 'bag', {topic})]
        assert a == b, topic


# -- tuning from Foxglove ---------------------------------------------------------------
def test_a_gain_heard_of_by_its_event_before_the_graph_lists_it_can_be_set(tmp_path):
    """The mirror may learn a controller's value from /parameter_events before its
    discovery lists the node (the CI run of 72d6dd2 refused such a set as "no such
    parameter"); the set must still reach the controller's service."""
    import foxglove
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from irst_ros.nodes.viewer import ParameterMirror
    from rosutil import Harness
    h = Harness(tmp_path)
    controller = Node('pitch_controller', namespace='/irst', context=h.context)
    controller.declare_parameter('kd', 6.0)
    spinner = SingleThreadedExecutor(context=h.context)
    spinner.add_node(controller)
    thread = threading.Thread(target=spinner.spin, daemon=True)
    thread.start()
    mirror = ParameterMirror(h.context, '/irst', 'viewer_tuning')
    try:
        deadline = time.monotonic() + 30
        value = 6.0
        while not mirror.get(['/irst/pitch_controller.kd']):   # never discover(): events only
            assert time.monotonic() < deadline, 'no parameter event reached the mirror'
            value += 1.0
            controller.set_parameters([rclpy.parameter.Parameter('kd', value=value)])
            time.sleep(0.1)
        names, refusals = mirror.set([foxglove.Parameter('/irst/pitch_controller.kd',
                                                         value=2.5)])
        assert refusals == [] and names == ['/irst/pitch_controller.kd']
        assert controller.get_parameter('kd').value == 2.5
    finally:
        mirror.close()
        spinner.shutdown(timeout_sec=1.0)
        controller.destroy_node()
        h.close()


def test_tuning_from_foxglove_goes_through_the_gate_and_follows_changes_elsewhere(tmp_path):
    """``irst view`` beside a realtime ``irst up``: a gain set in Foxglove is the
    controller's ROS parameter, an unstable one is refused with the gate's reason, a
    change made by ROS shows in Foxglove, and the monitor's eigenvalues follow the gain.
    A second viewer on the same port is refused with a line saying what to do."""
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import GetParameters, SetParameters
    from rosutil import Harness
    domain = fresh_domain_id()
    port = free_port()
    proc = start_irst('up', 'scan', '--mode', 'realtime', '--duration', '30', '--no-report',
                      '--output',
                      str(tmp_path / 'run'), '--domain-id', str(domain), domain_id=domain)
    view = start_irst('view', '--domain-id', str(domain), '--port', str(port))
    h = Harness(tmp_path, domain_id=domain)
    try:
        kd = '/irst/pitch_controller.kd'
        c = FoxgloveClient(f'ws://127.0.0.1:{port}', timeout=60)
        c.until(lambda r: '/irst/stability/max_real' in {ch['topic'] for ch in
                                                         r.channels.values()}, 30)
        c.subscribe('/irst/stability/max_real')
        c.subscribe_parameters([kd])

        def listed(r):
            c.get_parameters([], f'all{len(r.parameters)}')
            c.pump(0.2)
            return any(p['name'] == kd for a in r.parameters for p in a['parameters'])
        c.until(listed, 30, 'the controllers mirrored')
        # A latched topic (the monitor's laws: sent at its start, transient local) reaches
        # a client that subscribes long after, and a second one while the first reads it.
        from irst_ros.core.monitor_status import LAW_FIELDS
        laws = '/irst/stability/laws'
        late = FoxgloveClient(f'ws://127.0.0.1:{port}', timeout=60)
        for client in (c, late):
            client.until(lambda r: laws in {ch['topic'] for ch in r.channels.values()}, 20,
                         'the laws advertised')
            client.subscribe(laws)
            client.until(lambda r, client=client: client.messages(laws), 15, 'the laws')
            values = TYPES.deserialize_cdr(client.messages(laws)[-1][1],
                                           'std_msgs/msg/Float64MultiArray').data
            # the azimuth law's rate setpoint: the scan's 1 Hz
            assert values[LAW_FIELDS.index('rate_setpoint')] == pytest.approx(2 * math.pi)
        late.close()
        # A value of the wrong type: the controller refuses it, and the answer gives the
        # value it left.
        c.set_parameters({kd: 'six'}, 'wrong-type')
        c.until(lambda r: c.answer('wrong-type') is not None, 15, 'the wrong type answered')
        assert [p['value'] for p in c.answer('wrong-type')['parameters']] == [6.0]
        wrong = [s['message'] for s in c.received.statuses if kd in s['message']]
        assert wrong and 'refused' in wrong[-1] and 'type' in wrong[-1].lower(), wrong
        c.until(lambda r: c.messages('/irst/stability/max_real'), 20, 'eigenvalues')
        before = TYPES.deserialize_cdr(c.messages('/irst/stability/max_real')[-1][1],
                                       'std_msgs/msg/Float64').data
        c.set_parameters({kd: 2.0}, 'stable')
        c.until(lambda r: c.answer('stable') is not None, 10, 'the answer to a stable set')
        assert c.answer('stable')['parameters'] == [{'name': kd, 'type': 'float64',
                                                     'value': 2.0}]
        get = h.node.create_client(GetParameters, '/irst/pitch_controller/get_parameters')
        assert h.call(get, GetParameters.Request(names=['kd'])).values[0].double_value == 2.0
        def max_real() -> float:
            return TYPES.deserialize_cdr(c.messages('/irst/stability/max_real')[-1][1],
                                         'std_msgs/msg/Float64').data
        # less damping: a slower decay, in the eigenvalues Foxglove shows
        c.until(lambda r: max_real() > before + 0.01, 20, 'the eigenvalues to follow')
        c.set_parameters({kd: 5000.0}, 'unstable')
        c.until(lambda r: c.answer('unstable') is not None, 10, 'the answer to an unstable set')
        assert c.answer('unstable')['parameters'][0]['value'] == 2.0
        refusal = [s['message'] for s in c.received.statuses if kd in s['message']]
        assert refusal and 'refused' in refusal[-1] and 'unstable' in refusal[-1], refusal
        assert h.call(get, GetParameters.Request(names=['kd'])).values[0].double_value == 2.0
        # set elsewhere (as ros2 param set does): Foxglove hears of it
        setp = h.node.create_client(SetParameters, '/irst/pitch_controller/set_parameters')
        value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=4.5)
        assert h.call(setp, SetParameters.Request(
            parameters=[Parameter(name='kd', value=value)])).results[0].successful
        c.until(lambda r: any(a.get('id') is None and a['parameters'] == [
            {'name': kd, 'type': 'float64', 'value': 4.5}] for a in r.parameters), 10,
            'the update of a change made by ROS')
        second = start_irst('view', '--domain-id', str(domain), '--port', str(port))
        said = second.communicate(timeout=60)[0]
        assert second.returncode == 2, said
        assert f'cannot serve Foxglove on 127.0.0.1:{port}' in said and '--port' in said, said
        assert 'Traceback' not in said
    finally:
        h.close()
        said = {}
        for p in (view, proc):
            p.send_signal(2)
            try:
                said[p] = p.communicate(timeout=60)[0]
            except subprocess.TimeoutExpired:
                p.kill()
                said[p] = p.communicate()[0]
    assert view.returncode == 0 and 'Traceback' not in said[view], said[view]


# -- bag playback -------------------------------------------------------------------------
def test_a_bag_plays_in_foxglove_with_pause_seek_and_rate(viewed):
    bag = viewed['out'] / 'bag'
    recorded = sorted(bag_messages(bag, '/irst/joint_states'))
    port = free_port()
    proc = start_irst('view', '--bag', str(bag), '--port', str(port))
    try:
        c = FoxgloveClient(f'ws://127.0.0.1:{port}', timeout=60)
        c.until(lambda r: r.server_info is not None and any(
            ch['topic'] == '/irst/joint_states' for ch in r.channels.values()), 20)
        server = c.received.server_info
        assert 'playbackControl' in server['capabilities']
        start = server['dataStartTime']['sec'] * 10**9 + server['dataStartTime']['nsec']
        end = server['dataEndTime']['sec'] * 10**9 + server['dataEndTime']['nsec']
        assert start <= recorded[0] and end >= recorded[-1]
        c.subscribe('/irst/joint_states')
        c.subscribe('/tf')
        c.pump(0.5)
        assert c.messages('/irst/joint_states') == []          # paused at the start
        c.playback(play=True, speed=0.5, request_id='play')
        c.pump(1.0)
        played = [t for t, _ in c.messages('/irst/joint_states')]
        assert played and played == sorted(played)
        # half speed: about 0.5 s of the bag in 1 s (generous bounds: a shared machine)
        assert 0.2e9 < played[-1] - start < 0.8e9, (played[-1] - start) * 1e-9
        state = c.received.playback[-1]
        assert state[0] == 0 and state[2] == 0.5 and state[4] == 'play'   # Playing
        middle = recorded[len(recorded) // 2]
        c.playback(play=True, speed=1.0, seek_ns=middle, request_id='seek')
        c.until(lambda r: r.playback[-1][4] == 'seek', 5)
        assert c.received.playback[-1][3] is True and c.received.playback[-1][1] == middle
        n = len(c.messages('/irst/joint_states'))
        c.pump(0.5)
        after = [t for t, _ in c.messages('/irst/joint_states')[n:]]
        assert after and min(after) >= middle
        c.playback(play=False, request_id='pause')
        c.until(lambda r: r.playback[-1][4] == 'pause', 5)
        assert c.received.playback[-1][0] == 1                     # Paused
        c.pump(0.2)
        n = len(c.messages('/irst/joint_states'))
        c.pump(0.5)
        assert len(c.messages('/irst/joint_states')) == n
        c.playback(play=True, speed=20.0, request_id='fast')
        c.until(lambda r: any(p[0] == 3 for p in r.playback), 20, 'the end')   # Ended
        # The state is sent as the last messages are handed to the server, which sends
        # each client's on their own queue: they may come just after it.
        c.until(lambda r: c.messages('/irst/joint_states')[-1][0] == recorded[-1], 5,
                'the last state')
        assert c.messages('/tf')
    finally:
        proc.send_signal(2)
        out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0 and 'Traceback' not in out, out


def _walk(node):
    if isinstance(node, dict):
        yield node
        for v in node.values():
            yield from _walk(v)
    elif isinstance(node, list):
        for v in node:
            yield from _walk(v)


def test_the_foxglove_layout_shows_what_the_viewer_serves(viewed):
    """docs/foxglove/irst.json and docs/lichtblick/irst.json are what
    tools/foxglove_layout.py writes, hold the panels the issue asks for, and every topic
    they read (panels and scripts) is served."""
    import re
    sys.path.insert(0, str(REPO / 'tools'))
    from foxglove_layout import files
    served = {c['topic'] for c in viewed['reader'].received.channels.values()}
    for name, expected in files().items():
        text = (REPO / name).read_text()
        assert text == expected, f'{name} is stale: run python tools/foxglove_layout.py'
        doc = json.loads(text)
        if 'content' in doc:       # Foxglove: a tree of panels
            panels = {n['panelType'] for n in _walk(doc['content']) if n.get('type') == 'panel'}
            scripts, configs = doc['userScripts'], doc['content']
            assert {'Plot', 'ThreeDee', 'Parameters', 'StateTransitions',
                    'DiagnosticsSummary'} <= panels, panels
        else:                      # Lichtblick: panels by id, a tree of their ids
            panels = {panel_id.split('!')[0] for panel_id in doc['configById']}
            scripts, configs = doc['userNodes'], doc['configById']
            assert {'Plot', '3D', 'Parameters', 'StateTransitions',
                    'DiagnosticSummary'} <= panels, panels
            leaves = set(_leaves(doc['layout']))
            assert leaves == set(doc['configById']), leaves ^ set(doc['configById'])
        paths = {v for n in _walk(configs) for k, v in n.items()
                 if k in ('value', 'topic') and isinstance(v, str) and v.startswith('/')}
        outputs = {s['sourceCode'].split('export const output = "')[1].split('"')[0]
                   for s in scripts.values()}
        read = {p.split('.')[0] for p in paths if p.split('.')[0] not in outputs}
        for script in scripts.values():
            read |= set(re.findall(r'"(/[^"]+)"', re.search(
                r'export const inputs = \[([^\]]*)\]', script['sourceCode']).group(1)))
            # What the app's compiler refused, seen in Lichtblick 1.24.3: a message cast
            # to a type of the script's own (TS2352: a float64[] is a Float64Array there)
            # and an import of "./types.ts" (TS5097). Either leaves the script not running.
            assert ' as {' not in script['sourceCode'], script['name']
            assert '"./types.ts"' not in script['sourceCode'], script['name']
        assert read and read <= served, (name, read - served)
        # What each script's output is read at is a field the script returns.
        for output in outputs:
            fields = {p.split('.')[1].split('[')[0] for p in paths if p.startswith(output + '.')}
            source = next(s['sourceCode'] for s in scripts.values()
                          if f'export const output = "{output}"' in s['sourceCode'])
            returned = set(re.findall(r'(\w+)(?=:)', source.split('type Output = ')[1]
                                      .split('};')[0]))
            assert fields and fields <= returned, (name, output, fields - returned)


def _leaves(node):
    """The panel ids of a Lichtblick layout tree."""
    if isinstance(node, str):
        yield node
    else:
        yield from _leaves(node['first'])
        yield from _leaves(node['second'])
