"""The cost of one message on the loop's path: rclpy's message objects against CDR bytes.

One process, a reliable publisher and its readers (Fast DDS, intra-process), the
stack's JointState and Float64: publishing a message object against its bytes, taking
it as an object against as bytes, and decoding those bytes by hand
(irst_ros.bag.cdr). The figures behind the nodes' byte path (issue 14).
"""

from __future__ import annotations

import time

from common import Row

NAME = 'messages'


def _per_call(fn, n: int) -> float:  # type: ignore[no-untyped-def]
    start = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - start) / n * 1e6


def _gil_row(publisher, data: bytes, seconds: float) -> Row:  # type: ignore[no-untyped-def]
    """Whether rclpy's publish lets another Python thread run: a counting thread's speed
    while this one publishes flat out, against its speed alone and beside Python work."""
    import threading

    def counted(main_work) -> float:  # type: ignore[no-untyped-def]
        counts, stop = [], threading.Event()

        def count() -> None:
            n = 0
            while not stop.is_set():
                n += 1
            counts.append(n)
        thread = threading.Thread(target=count)
        thread.start()
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            main_work()
        stop.set()
        thread.join()
        return counts[0] / seconds

    def python() -> None:
        total = 0
        for i in range(200):
            total += i
    alone = counted(lambda: time.sleep(0.01))
    beside_python = counted(python)
    beside_publish = counted(lambda: publisher.publish(data))
    return Row(NAME, "a Python thread's speed while another publishes Float64 bytes flat out",
               beside_publish / alone, 'of its speed alone', 'beside a thread running Python',
               beside_python / alone,
               note='near 1 if publish released the GIL, near the reference if it holds it')


REMOTE_READER = """
import sys, time, rclpy
from rclpy.context import Context
from rclpy.node import Node
from std_msgs.msg import Float64
from irst_ros.ros import qos
context = Context()
rclpy.init(context=context, domain_id=int(sys.argv[1]))
node = Node('bench_messages_remote', context=context)
sub = node.create_subscription(Float64, sys.argv[2], lambda m: None, qos.STATE_RECORDING,
                               raw=True)
print('ready', flush=True)
while sys.stdin.readline():   # a line: take what came; end of input: leave
    while sub.handle.take_message(Float64, True) is not None:
        pass
    print('taken', flush=True)
"""


def _remote_row(node, way, data: bytes, rounds: int, batch: int) -> Row:  # type: ignore[no-untyped-def]
    """Publishing Float64 bytes (``way``'s type) to a reader in this process and one in
    another (the recorder's place in the composed layout), against a reader in this
    process alone; each on a fresh topic."""
    import subprocess
    import sys

    from irst_ros.ros import qos
    topic, msg_type = 'Float64_remote', way[0].msg_type
    pub, local_pub = (node.create_publisher(msg_type, t, qos.STATE)
                      for t in (topic, 'Float64_local'))
    sub, local_sub = (node.create_subscription(msg_type, t, lambda m: None, qos.STATE, raw=True)
                      for t in (topic, 'Float64_local'))
    helper = subprocess.Popen([sys.executable, '-c', REMOTE_READER,
                               str(node.context.get_domain_id()), topic],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert helper.stdin is not None and helper.stdout is not None
        helper.stdout.readline()
        deadline = time.monotonic() + 20
        while pub.get_subscription_count() < 2:
            if time.monotonic() > deadline:
                raise RuntimeError("the other process's reader never matched")
            time.sleep(0.01)
        time.sleep(0.5)
        spent = {'remote': 0.0, 'local': 0.0}
        for _ in range(rounds):   # the two in turn
            for kind, (p, s) in (('remote', (pub, sub)), ('local', (local_pub, local_sub))):
                start = time.perf_counter()
                for _ in range(batch):
                    p.publish(data)
                    s.handle.take_message(msg_type, True)
                spent[kind] += time.perf_counter() - start
            helper.stdin.write('\n')
            helper.stdin.flush()
            helper.stdout.readline()
        us = {k: v / (rounds * batch) * 1e6 for k, v in spent.items()}
        return Row(NAME, 'publish and take Float64 bytes with a reader in another process too',
                   us['remote'], 'us', 'with the in-process reader alone, same run',
                   us['local'], note='the price of each message a composed loop sends out '
                   '(to the followers and the runner)')
    finally:
        if helper.stdin is not None:
            helper.stdin.close()
        try:
            helper.wait(timeout=10)
        except subprocess.TimeoutExpired:
            helper.kill()
            helper.wait()
        for each in (pub, local_pub):
            node.destroy_publisher(each)
        for each in (sub, local_sub):
            node.destroy_subscription(each)


def run(quick: bool = False) -> list[Row]:
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from irst_ros.bag.cdr import JointStateReader, JointStateWriter, read_float64
    from irst_ros.procs import pick_domain_id
    from irst_ros.ros import qos

    n = 1000 if quick else 5000   # calls per decode figure, times ten
    context = Context()
    rclpy.init(context=context, domain_id=pick_domain_id())
    node = Node('bench_messages', context=context)
    try:
        state = JointState(name=['azimuth', 'pitch', 'roll'], position=[0.1, 0.2, 0.3],
                           velocity=[1.0, 2.0, 3.0], effort=[4.0, 5.0, 6.0])
        torque = Float64(data=1.5)
        # Each way on a topic of its own, one publisher and one reader (a depth the rounds
        # never fill), so neither pays for the other's reader.
        ways = {(t, raw): (node.create_publisher(t, f'{t.__name__}_{raw}', qos.STATE),
                           node.create_subscription(t, f'{t.__name__}_{raw}', lambda m: None,
                                                    qos.STATE, raw=raw))
                for t in (JointState, Float64) for raw in (False, True)}
        deadline = time.monotonic() + 10
        while any(pub.get_subscription_count() < 1 for pub, _ in ways.values()):
            if time.monotonic() > deadline:
                raise RuntimeError('the readers never matched')
            time.sleep(0.01)
        rounds, batch = (5, 200) if quick else (20, 250)
        rows = []
        for t, msg in ((JointState, state), (Float64, torque)):
            label, data = t.__name__, serialize_message(msg)
            spent = {False: [0.0, 0.0], True: [0.0, 0.0]}   # publish, take (s)
            taken = {False: 0, True: 0}
            for _ in range(rounds):   # the two ways in turn
                for raw in (False, True):
                    pub, sub = ways[(t, raw)]
                    sample = data if raw else msg
                    start = time.perf_counter()
                    for _ in range(batch):
                        pub.publish(sample)
                    spent[raw][0] += time.perf_counter() - start
                    time.sleep(0.01)
                    start = time.perf_counter()
                    while sub.handle.take_message(t, raw) is not None:
                        taken[raw] += 1
                    spent[raw][1] += time.perf_counter() - start
            sent = rounds * batch

            def us(raw: bool, what: int) -> float:
                return spent[raw][what] / (sent if what == 0 else max(taken[raw], 1)) * 1e6
            rows += [
                Row(NAME, f'publish a {label} as bytes', us(True, 0), 'us',
                    'as an rclpy message object, same run', us(False, 0),
                    note='one publisher and one reader in the process (intra-process)'),
                Row(NAME, f'take a {label} as bytes', us(True, 1), 'us',
                    'as an rclpy message object, same run', us(False, 1),
                    note=f'{taken[True]} and {taken[False]} of {sent} taken'),
            ]
        rows.append(_gil_row(ways[(Float64, True)][0], serialize_message(torque),
                             0.5 if quick else 2.0))
        rows.append(_remote_row(node, ways[(Float64, True)], serialize_message(torque),
                                rounds, batch))
        reader, writer = JointStateReader(), JointStateWriter(('azimuth', 'pitch', 'roll'))
        data, float_data = serialize_message(state), serialize_message(torque)
        # Two states in turn: each read decodes (the process's last message is kept).
        state.header.stamp.sec = 1
        later = serialize_message(state)
        states = [data, later] * (5 * n)
        readers = [JointStateReader() for _ in range(4)]
        copies = [bytes(bytearray(data)) for _ in readers]   # four takes' bytes objects
        rows += [
            Row(NAME, 'decode a JointState (JointStateReader, layout kept)',
                _per_call(lambda: reader.read(states.pop()), 10 * n), 'us',
                note='the bytes a raw take gives'),
            Row(NAME, 'four readers of one state in one process (a composed loop: the '
                'controllers and the disturbance node)',
                _per_call(lambda: [r.read(c) for r, c in zip(readers, copies)], 10 * n), 'us',
                note='decoded once, the others find the last message kept'),
            Row(NAME, 'encode a JointState (JointStateWriter)',
                _per_call(lambda: writer.encode(12_000_000_345, (0.1, 0.2, 0.3),
                                                (1.0, 2.0, 3.0), (4.0, 5.0, 6.0)), 10 * n),
                'us'),
            Row(NAME, 'decode a Float64 (read_float64)',
                _per_call(lambda: read_float64(float_data), 10 * n), 'us'),
        ]
        return rows
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
