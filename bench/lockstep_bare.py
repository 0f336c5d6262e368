"""Bare rclpy lockstep baseline: one publisher and three echoing subscribers.

Four processes, no physics: the driver publishes step k, each echo process answers
it, and the driver publishes k+1 once all three answered. This is the floor that the
full stack's lockstep rate is compared with (``bench/lockstep.py``).

    python bench/lockstep_bare.py --steps 3000 [--executor default|loop]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

ECHOES = 3


def _qos():  # type: ignore[no-untyped-def]
    from irst_ros.ros import qos
    return qos.STATE


def _executor(kind: str, context):  # type: ignore[no-untyped-def]
    from rclpy.executors import SingleThreadedExecutor

    from irst_ros.ros.executor import LoopExecutor
    return LoopExecutor(context=context) if kind == 'loop' else \
        SingleThreadedExecutor(context=context)


def echo(index: int, kind: str) -> None:
    import rclpy
    from rclpy.node import Node
    from std_msgs.msg import Float64

    rclpy.init()
    node = Node(f'echo{index}')
    pub = node.create_publisher(Float64, f'pong{index}', _qos())
    out = Float64()

    def answer(msg: Float64) -> None:
        out.data = msg.data
        pub.publish(out)
    node.hot_entities = [node.create_subscription(Float64, 'ping', answer, _qos())]
    executor = _executor(kind, node.context)
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, Exception):  # noqa: BLE001 - ends with the driver
        pass


def drive(steps: int, kind: str, domain_id: int) -> float:
    """Run ``steps`` lockstep steps; return steps per second of wall time."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from std_msgs.msg import Float64

    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    procs = [subprocess.Popen([sys.executable, __file__, '--echo', str(i), '--executor', kind],
                              env=env) for i in range(ECHOES)]
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = Node('driver', context=context)
    pub = node.create_publisher(Float64, 'ping', _qos())
    state = {'k': 0, 'got': set(), 't0': 0.0, 't1': 0.0}
    msg = Float64()

    class Done(Exception):
        pass

    def on_pong(i: int):  # type: ignore[no-untyped-def]
        def callback(m: Float64) -> None:
            if int(m.data) != state['k']:
                return
            state['got'].add(i)
            if len(state['got']) == ECHOES:
                state['got'] = set()
                state['k'] += 1
                if state['k'] == steps:
                    state['t1'] = time.perf_counter()
                    raise Done
                msg.data = float(state['k'])
                pub.publish(msg)
        return callback
    node.hot_entities = [node.create_subscription(Float64, f'pong{i}', on_pong(i), _qos())
                         for i in range(ECHOES)]

    def start() -> None:
        if pub.get_subscription_count() < ECHOES or any(
                s.get_publisher_count() < 1 for s in node.hot_entities):
            return
        timer.cancel()
        time.sleep(0.5)  # let every echo match the driver back
        state['t0'] = time.perf_counter()
        msg.data = 0.0
        pub.publish(msg)
    timer = node.create_timer(0.05, start)
    executor = _executor(kind, context)
    executor.add_node(node)
    try:
        executor.spin()
    except Done:
        pass
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            p.wait(timeout=10)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    return steps / (state['t1'] - state['t0'])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--steps', type=int, default=3000)
    parser.add_argument('--executor', choices=('default', 'loop'), default='default')
    parser.add_argument('--echo', type=int, default=None, help=argparse.SUPPRESS)
    parser.add_argument('--domain-id', type=int, default=None)
    args = parser.parse_args()
    if args.echo is not None:
        echo(args.echo, args.executor)
        return
    domain = args.domain_id if args.domain_id is not None else 100 + os.getpid() % 100
    print(f'{drive(args.steps, args.executor, domain):.0f} steps/s')


if __name__ == '__main__':
    main()
