"""Bags: the recorder against a bare raw subscription in the same run, and reading
``joint_states`` into NumPy arrays against the ``rosbags`` library on the same bag."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from common import ROOT, Row

NAME = 'bags'

COUNTER = r"""
import json, sys, time
import rclpy
from rclpy.node import Node
from sensor_msgs.msg import JointState
from irst_ros.ros import qos
from irst_ros.ros.executor import LoopExecutor, make_hot
rclpy.init()
node = Node('raw_counter', namespace='/irst')
seen = {'n': 0, 'first': 0.0, 'last': 0.0}
def on(data):
    now = time.monotonic()
    if not seen['n']:
        seen['first'] = now
    seen['n'] += 1
    seen['last'] = now
make_hot(node, node.create_subscription(JointState, 'joint_states', on,
                                        qos.STATE_RECORDING, raw=True))
executor = LoopExecutor()
executor.add_node(node)
deadline = time.monotonic() + float(sys.argv[1])
while time.monotonic() < deadline:
    executor.spin_for(0.1)
print(json.dumps(seen), flush=True)
"""


def _states(n: int, start_ns: int = 0) -> list[bytes]:
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from irst_ros.ros.types import stamp
    rng = np.random.default_rng(0)
    x = rng.normal(size=(n, 9))
    out = []
    for k in range(n):
        msg = JointState(name=['azimuth', 'pitch', 'roll'], position=x[k, :3].tolist(),
                         velocity=x[k, 3:6].tolist(), effort=x[k, 6:].tolist())
        msg.header.stamp = stamp(start_ns + k * 1_000_000)
        out.append(serialize_message(msg))
    return out


def _flood(seconds: float, rate_hz: float | None) -> dict:
    """Publish joint_states for ``seconds`` (as fast as possible, or at ``rate_hz``) to a
    recorder and a raw counter, each its own process; return what each received."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    from irst_ros.bag.reader import info
    from irst_ros.procs import node_command, pick_domain_id, ros_env, start_node
    from irst_ros.ros import qos

    domain = pick_domain_id()
    env = ros_env(domain)
    work = Path(tempfile.mkdtemp(prefix='irst-bench-'))
    bag = work / 'bag'
    recorder = start_node('recorder', node_command(
        'recorder', work_dir=work, overrides={
            'output': str(bag), 'topics': ['joint_states'],
            'expected_topics': ['joint_states=sensor_msgs/msg/JointState']}),
        env, work / 'recorder.log')
    counter = subprocess.Popen([sys.executable, '-c', COUNTER, str(seconds + 12.0)], env=env,
                               stdout=subprocess.PIPE, text=True, cwd=ROOT)
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    node = Node('bench_publisher', namespace='/irst', context=context)
    pub = node.create_publisher(JointState, 'joint_states', qos.STATE)
    try:
        deadline = time.monotonic() + 30.0
        while pub.get_subscription_count() < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(1.0)  # let both readers match the publisher back
        template = _states(1)[0]
        msg = deserialize_message(template, JointState)
        sent = 0
        start = time.monotonic()
        period = 1.0 / rate_hz if rate_hz else 0.0
        while (now := time.monotonic()) - start < seconds:
            if period and now < start + sent * period:
                time.sleep(max(0.0, start + sent * period - now))
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(sent * 1_000_000, 10**9)
            pub.publish(msg)
            sent += 1
        publish_s = time.monotonic() - start
        counted = json.loads(counter.communicate(timeout=seconds + 30.0)[0])
        time.sleep(1.5)  # the recorder's last flush
    finally:
        recorder.stop()
        if counter.poll() is None:
            counter.kill()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    recorded = {name: n for name, _, n in info(bag).topics}.get('/irst/joint_states', 0)
    return {'sent': sent, 'publish_s': publish_s, 'raw': counted['n'], 'recorded': recorded,
            'bag': bag}


def _read_ours(bag: Path) -> dict:
    from irst_ros.bag.reader import read_joint_states
    return read_joint_states(bag)


def _read_rosbags(bag: Path) -> dict:
    from rosbags.highlevel import AnyReader
    t, x, effort = [], [], []
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == '/irst/joint_states']
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            # Seconds as irst_ros forms them, from the integer nanoseconds.
            t.append((msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec) * 1e-9)
            x.append([*msg.position, *msg.velocity])
            effort.append(list(msg.effort))
    return {'t': np.array(t), 'x': np.array(x), 'effort': np.array(effort)}


def run(quick: bool = False) -> list[Row]:
    from irst_ros.bag.writer import BagWriter

    rows = []
    flood = _flood(2.0 if quick else 5.0, None)
    rows.append(Row(NAME, 'recorder, publisher flat out: joint_states written',
                    flood['recorded'] / flood['publish_s'], 'msg/s',
                    'bare raw subscription, same run', flood['raw'] / flood['publish_s'],
                    'ratio >= 0.9', flood['recorded'] >= 0.9 * flood['raw'],
                    note=f'{flood["sent"]} published; raw got {flood["raw"]}, recorder '
                         f'{flood["recorded"]}'))
    paced = _flood(3.0 if quick else 10.0, 1000.0)
    rows.append(Row(NAME, 'recorder at the 1 kHz state rate: messages lost',
                    paced['sent'] - paced['recorded'], 'messages',
                    'bare raw subscription: lost', paced['sent'] - paced['raw'], 'zero',
                    paced['recorded'] == paced['sent'],
                    note=f'{paced["sent"]} published'))

    n = 20000 if quick else 100000
    work = Path(tempfile.mkdtemp(prefix='irst-bench-read-'))
    bag = work / 'bag'
    writer = BagWriter(str(bag), compression='zstd')
    writer.add_topic('/irst/joint_states', 'sensor_msgs/msg/JointState')
    for k, data in enumerate(_states(n)):
        writer.write('/irst/joint_states', data, k * 1_000_000)
    writer.close()
    timings = {}
    for label, fn in (('ours', _read_ours), ('rosbags', _read_rosbags)):
        best = float('inf')
        for _ in range(1 if quick else 3):
            start = time.perf_counter()
            got = fn(bag)
            best = min(best, time.perf_counter() - start)
        timings[label] = (best, got)
    ours, theirs = timings['ours'][1], timings['rosbags'][1]
    same = (np.array_equal(ours['t'], theirs['t']) and np.array_equal(ours['x'], theirs['x'])
            and np.array_equal(ours['effort'], theirs['effort']))
    rate_ours = n / timings['ours'][0]
    rate_theirs = n / timings['rosbags'][0]
    rows.append(Row(NAME, f'read joint_states into arrays ({n} messages, zstd MCAP)',
                    rate_ours, 'msg/s', 'rosbags AnyReader + deserialize, same bag',
                    rate_theirs, '>= 2x rosbags', rate_ours >= 2 * rate_theirs,
                    note='identical arrays' if same else 'ARRAYS DIFFER'))
    rows.append(_ordered_row(work / 'mixed', n, quick))
    os.environ.get('IRST_KEEP_BENCH') or _cleanup(work, flood['bag'].parent,
                                                  paced['bag'].parent)
    return rows


def _ordered_row(bag: Path, n: int, quick: bool) -> Row:
    """Every message of a bag of states and torques, in log-time order: iter_raw (chunk by
    chunk, irst_ros.bag.fastread.log_ordered) against the mcap library's merge."""
    from mcap.reader import make_reader

    from irst_ros.bag.cdr import float64_cdr
    from irst_ros.bag.reader import info, iter_raw
    from irst_ros.bag.writer import BagWriter
    torques = [f'/irst/{axis}/torque_cmd' for axis in ('azimuth', 'pitch', 'roll')]
    writer = BagWriter(str(bag), compression='zstd')
    writer.add_topic('/irst/joint_states', 'sensor_msgs/msg/JointState')
    for topic in torques:
        writer.add_topic(topic, 'std_msgs/msg/Float64')
    for k, data in enumerate(_states(n)):
        writer.write('/irst/joint_states', data, k * 1_000_000)
        for i, topic in enumerate(torques):   # the answers, as a stack logs them
            writer.write(topic, float64_cdr(0.1 * i), k * 1_000_000 + 1 + i)
    writer.close()

    def library() -> list:
        out = []
        for name in info(bag).files:
            with open(bag / name, 'rb') as stream:
                out += [(c.topic, s.name if s else '', m.data, m.log_time) for s, c, m in
                        make_reader(stream).iter_messages(log_time_order=True)]
        return out
    timings = {}
    for label, fn in (('ours', lambda: list(iter_raw(bag))), ('library', library)):
        best = float('inf')
        for _ in range(1 if quick else 3):
            start = time.perf_counter()
            got = fn()
            best = min(best, time.perf_counter() - start)
        timings[label] = (best, got)
    count = len(timings['ours'][1])
    return Row(NAME, f'every message in log-time order ({count}: states and three torques, '
               'zstd MCAP)', count / timings['ours'][0], 'msg/s',
               'mcap iter_messages(log_time_order=True), same bag',
               count / timings['library'][0],
               note='the same messages in the same order'
               if timings['ours'][1] == timings['library'][1] else 'ORDER DIFFERS')


def _cleanup(*dirs: Path) -> None:
    import shutil
    for d in dirs:
        shutil.rmtree(d, ignore_errors=True)
