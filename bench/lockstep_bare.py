"""Bare rclpy lockstep baselines: the stack's messages without its physics or logic.

``--topology bare``: one driver and three echo processes. The driver publishes step k
(std_msgs/Float64); each echo answers it; the driver publishes k+1 once all three
answered.

``--topology stack``: the full stack's message pattern. The driver publishes a
sensor_msgs/JointState per step, as the plant does, to four echo processes (three
controllers and the disturbance node) that answer with a Float64 each, and to three
followers that take every state in batches (the monitor and the runner) and, for
one of them, every answer too (the recorder). Eight processes, like the stack.

``--topology composed``: the same messages in the composed layout's processes: the
driver and the four echoes in one process (one executor), the recorder and monitor
followers in another, the runner's in a third.

All are floors that the full stack's lockstep rate is compared with
(``bench/lockstep.py``). Two options add, one at a time, what the stack sends beyond
them, so each can be priced in the same run:

- ``--clock``: the driver also publishes ``/clock`` (rosgraph_msgs/Clock) with every
  state, as the lockstep plant does;
- ``--stamped``: the last echo answers with a sensor_msgs/JointState (one effort per
  axis, stamped), as the disturbance node does, not a Float64.

``--raw``: every message is written and read as CDR bytes (irst_ros.bag.cdr), as the
stack's nodes do on the loop's path, not as rclpy message objects: the floor of that
design.

    python bench/lockstep_bare.py --steps 3000 [--executor default|loop] [--topology stack]
        [--clock] [--stamped]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

TOPOLOGIES = {'bare': (3, ()), 'stack': (4, ('recorder', 'monitor', 'runner')),
              'composed': (4, ('recorder', 'monitor', 'runner'))}
"""Echoes and followers of each topology."""

FOLLOWER_PROCESSES = {'composed': (('recorder', 'monitor'), ('runner',))}
"""Followers that share a process; elsewhere each follower is a process of its own."""

FOLLOWER_BATCH_S = 0.005


def _qos():  # type: ignore[no-untyped-def]
    from irst_ros.ros import qos
    return qos


def _executor(kind: str, context):  # type: ignore[no-untyped-def]
    from rclpy.executors import SingleThreadedExecutor

    from irst_ros.ros.executor import LoopExecutor
    return LoopExecutor(context=context) if kind == 'loop' else \
        SingleThreadedExecutor(context=context)


def _spin_until_stopped(nodes, kind: str) -> None:  # type: ignore[no-untyped-def]
    """Spin a helper process's nodes until the driver terminates it."""
    executor = _executor(kind, nodes[0].context)
    for node in nodes:
        executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, Exception):  # noqa: BLE001 - ends with the driver
        pass


def _state_type(topology: str):  # type: ignore[no-untyped-def]
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64
    return Float64 if topology == 'bare' else JointState


def _step_of(msg) -> int:  # type: ignore[no-untyped-def]
    return msg.header.stamp.nanosec if hasattr(msg, 'header') else int(msg.data)


def echo(index: int, kind: str, topology: str, stamped: bool = False,
         raw: bool = False) -> None:
    import rclpy
    rclpy.init()
    _spin_until_stopped([echo_node(index, topology, stamped=stamped, raw=raw)], kind)


def _raw_step_of(data: bytes) -> int:
    """The step a message's CDR bytes carry: a Float64's value, or a JointState's stamp
    (never 12 bytes long)."""
    from irst_ros.bag.cdr import cdr_stamp_ns, read_float64
    return int(read_float64(data)) if len(data) == 12 else cdr_stamp_ns(data)


_AXES = ('azimuth', 'pitch', 'roll')


def _answer_type(stamped: bool):  # type: ignore[no-untyped-def]
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64
    return JointState if stamped else Float64


def echo_node(index: int, topology: str, context=None,  # type: ignore[no-untyped-def]
              stamped: bool = False, raw: bool = False):
    """A node that answers each state with a Float64 of its step (``stamped``: a
    JointState stamped with it, three efforts, as the disturbance node answers)."""
    from rclpy.node import Node

    from irst_ros.bag.cdr import JointStateReader, JointStateWriter, float64_cdr
    from irst_ros.ros.executor import make_hot

    node = Node(f'echo{index}', context=context)
    pub = node.create_publisher(_answer_type(stamped), f'pong{index}', _qos().COMMAND)
    out = _answer_type(stamped)()
    if stamped:
        out.name = list(_AXES)
    reader, writer = JointStateReader(), JointStateWriter(_AXES, counts=(0, 0, 3))

    def answer(msg) -> None:  # type: ignore[no-untyped-def]
        if stamped:
            out.header.stamp = msg.header.stamp
            out.effort = [0.1, 0.2, 0.3]
        else:
            out.data = float(_step_of(msg))
        pub.publish(out)

    def answer_raw(data: bytes) -> None:   # decoded in full, as a controller does
        if topology == 'bare':
            pub.publish(float64_cdr(float(_raw_step_of(data))))
            return
        step = reader.read(data).stamp_ns
        pub.publish(writer.encode(step, (), (), (0.1, 0.2, 0.3)) if stamped else
                    float64_cdr(float(step)))
    make_hot(node, node.create_subscription(_state_type(topology), 'ping',
                                            answer_raw if raw else answer,
                                            _qos().STATE_SUBSCRIPTION, raw=raw))
    return node


def follow(roles: str, kind: str, topology: str, stamped: bool = False) -> None:
    """Followers (``recorder,monitor``: several in this process) until terminated."""
    import rclpy
    rclpy.init()
    _spin_until_stopped([follower_node(role, topology, stamped)
                         for role in roles.split(',')], kind)


def follower_node(role: str, topology: str,  # type: ignore[no-untyped-def]
                  stamped: bool = False):
    from rclpy.node import Node

    from irst_ros.ros.executor import make_hot, set_batch_period

    node = Node(f'follower_{role}')
    echoes = TOPOLOGIES[topology][0]
    subs = [node.create_subscription(_state_type(topology), 'ping', lambda data: None,
                                     _qos().STATE_RECORDING, raw=True)]
    if role == 'recorder':
        subs += [node.create_subscription(
            _answer_type(stamped and i == echoes - 1), f'pong{i}', lambda data: None,
            _qos().STATE_RECORDING, raw=True) for i in range(echoes)]
    make_hot(node, *subs)
    set_batch_period(node, FOLLOWER_BATCH_S)
    return node


def drive(steps: int, kind: str, domain_id: int, topology: str = 'bare', *,
          clock: bool = False, stamped: bool = False, raw: bool = False) -> float:
    """Run ``steps`` lockstep steps; return steps per second of wall time. ``clock``,
    ``stamped``, ``raw``: the module's options."""
    from irst_ros.bag.cdr import JointStateWriter, clock_cdr, float64_cdr
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    from irst_ros.ros.executor import make_hot

    echoes, followers = TOPOLOGIES[topology]
    stamped = stamped and topology != 'bare'
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    common = ['--executor', kind, '--topology', topology, *(['--stamped'] if stamped else []),
              *(['--raw'] if raw else [])]
    in_process = topology == 'composed'   # the echoes share the driver's process
    procs = [] if in_process else [
        subprocess.Popen([sys.executable, __file__, '--echo', str(i), *common], env=env)
        for i in range(echoes)]
    groups = FOLLOWER_PROCESSES.get(topology, tuple((role,) for role in followers))
    procs += [subprocess.Popen([sys.executable, __file__, '--follow', ','.join(group),
                                *common], env=env) for group in groups]
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = Node('driver', context=context)
    helpers = [echo_node(i, topology, context, stamped=stamped and i == echoes - 1, raw=raw)
               for i in range(echoes)] if in_process else []
    state_type = _state_type(topology)
    pub = node.create_publisher(state_type, 'ping', _qos().STATE)
    clock_pub = node.create_publisher(Clock, '/clock', _qos().CLOCK) if clock else None
    tick = Clock()
    state = {'k': 0, 'got': set(), 't0': 0.0, 't1': 0.0}
    msg = state_type()
    if topology != 'bare':
        msg.name = ['azimuth', 'pitch', 'roll']

    writer = JointStateWriter(_AXES)

    def send() -> None:
        if raw:
            if clock_pub is not None:
                clock_pub.publish(clock_cdr(state['k']))
            pub.publish(float64_cdr(float(state['k'])) if topology == 'bare' else
                        writer.encode(state['k'], (0.1, 0.2, 0.3), (0.1, 0.2, 0.3),
                                      (0.1, 0.2, 0.3)))
            return
        if topology != 'bare':
            msg.header.stamp.nanosec = state['k']
            msg.position = msg.velocity = msg.effort = [0.1, 0.2, 0.3]
        else:
            msg.data = float(state['k'])
        if clock_pub is not None:
            tick.clock.nanosec = state['k']
            clock_pub.publish(tick)
        pub.publish(msg)

    class Done(Exception):
        pass

    def on_pong(i: int):  # type: ignore[no-untyped-def]
        def callback(m) -> None:  # type: ignore[no-untyped-def]
            step = _raw_step_of(m) if raw else _step_of(m)
            if step != state['k']:
                return
            state['got'].add(i)
            if len(state['got']) == echoes:
                state['got'] = set()
                state['k'] += 1
                if state['k'] == steps:
                    state['t1'] = time.perf_counter()
                    raise Done
                send()
        return callback
    answer = [_answer_type(stamped and i == echoes - 1) for i in range(echoes)]
    pongs = [node.create_subscription(answer[i], f'pong{i}', on_pong(i),
                                      _qos().COMMAND_SUBSCRIPTION, raw=raw)
             for i in range(echoes)]
    make_hot(node, *pongs)

    def start() -> None:
        if pub.get_subscription_count() < echoes + len(followers) or any(
                s.get_publisher_count() < 1 for s in pongs):
            return
        timer.cancel()
        time.sleep(1.0)  # let every reader match the driver back
        state['t0'] = time.perf_counter()
        send()
    timer = node.create_timer(0.05, start)
    executor = _executor(kind, context)
    for each in (node, *helpers):
        executor.add_node(each)
    try:
        executor.spin()
    except Done:
        pass
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:   # stuck in Fast DDS's teardown (seen once)
                p.kill()
                p.wait()
        executor.shutdown()
        for each in (node, *helpers):
            each.destroy_node()
        rclpy.try_shutdown(context=context)
    return steps / (state['t1'] - state['t0'])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--steps', type=int, default=3000)
    parser.add_argument('--executor', choices=('default', 'loop'), default='default')
    parser.add_argument('--topology', choices=sorted(TOPOLOGIES), default='bare')
    parser.add_argument('--clock', action='store_true', help='publish /clock with each state')
    parser.add_argument('--stamped', action='store_true',
                        help='the last echo answers with a stamped JointState')
    parser.add_argument('--raw', action='store_true',
                        help='write and read every message as CDR bytes, as the stack does')
    parser.add_argument('--echo', type=int, default=None, help=argparse.SUPPRESS)
    parser.add_argument('--follow', default=None, help=argparse.SUPPRESS)  # roles, a,b
    parser.add_argument('--domain-id', type=int, default=None)
    args = parser.parse_args()
    if args.echo is not None:
        # Only the last echo answers stamped, as the disturbance node (and as the echoes
        # of the composed topology, in the driver's process, do).
        echoes = TOPOLOGIES[args.topology][0]
        echo(args.echo, args.executor, args.topology,
             args.stamped and args.echo == echoes - 1, args.raw)
        return
    if args.follow is not None:
        follow(args.follow, args.executor, args.topology, args.stamped)
        return
    domain = args.domain_id if args.domain_id is not None else 100 + os.getpid() % 100
    rate = drive(args.steps, args.executor, domain, args.topology, clock=args.clock,
                 stamped=args.stamped, raw=args.raw)
    print(f'{rate:.0f} steps/s')


if __name__ == '__main__':
    main()
