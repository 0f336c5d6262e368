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
        reader, writer = JointStateReader(), JointStateWriter(('azimuth', 'pitch', 'roll'))
        data, float_data = serialize_message(state), serialize_message(torque)
        rows += [
            Row(NAME, 'decode a JointState (JointStateReader, layout kept)',
                _per_call(lambda: reader.read(data), 10 * n), 'us',
                note='the bytes a raw take gives'),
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
