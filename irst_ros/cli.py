"""The ``irst`` command: run the stack, inspect and analyse its output.

Errors a user can make (a bad path, a bad parameter) print one line and exit
non-zero; tracebacks are for bugs.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Sequence

from irst_ros.errors import IrstError
from irst_ros.procs import node_command, pick_domain_id, ros_env, start_node


def _parse_set(items: Sequence[str]) -> dict[str, Any]:
    import yaml
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition(':=')
        if not sep:
            key, sep, value = item.partition('=')
        if not sep or not key:
            raise IrstError(f'--set expects NAME=VALUE (e.g. gimbal.k2=6.0), got {item!r}')
        out[key] = yaml.safe_load(value)
    return out


def cmd_up(args: argparse.Namespace) -> int:
    """Run the plant on the default parameters in real time and report what it does."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from irst_ros.core.dynamics import total_energy
    from irst_ros.core.params import GimbalParams
    from irst_ros.config import defaults_file, parameters_for

    overrides = {'mode': 'realtime', 'stop_after': args.duration,
                 'initial_position': [0.0, 0.1, 0.05],
                 'initial_velocity': [2.0 * math.pi, 0.0, 0.0], **_parse_set(args.set)}
    domain = args.domain_id if args.domain_id is not None else pick_domain_id()
    env = ros_env(domain)
    log_dir = Path(tempfile.mkdtemp(prefix='irst-up-'))
    plant = start_node('plant', node_command('plant', work_dir=log_dir, overrides=overrides), env,
                       log_dir / 'plant.log')
    print(f'irst up: plant (pid {plant.pid}) on ROS_DOMAIN_ID={domain}, realtime, '
          f'{args.duration:g} s; logs in {log_dir}')
    values = parameters_for([defaults_file()], '/irst/plant')
    values.update({k: v for k, v in overrides.items() if k.startswith('gimbal.')})
    gimbal = GimbalParams.from_mapping({k: v for k, v in values.items()
                                        if k.startswith('gimbal.')})
    model = overrides.get('model', values['model'])

    import os
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    rclpy.init()
    node = Node('irst_up', namespace='/irst')
    latest: list[JointState] = []
    count = [0]

    def on_state(msg: JointState) -> None:
        count[0] += 1
        latest[:] = [msg]

    from irst_ros.ros import qos
    node.create_subscription(JointState, 'joint_states', on_state, qos.STATE_SUBSCRIPTION)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    print(f'{"t (s)":>7} {"q1 (rad)":>10} {"q2 (rad)":>10} {"q3 (rad)":>10} '
          f"{'q1` (rad/s)':>11} {'q2`':>8} {'q3`':>8} {'E (J)':>8}")
    next_print = time.monotonic()
    code = 0
    try:
        while plant.poll() is None:
            executor.spin_once(timeout_sec=0.05)
            if latest and time.monotonic() >= next_print:
                m = latest[0]
                t = m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
                x = [*m.position, *m.velocity]
                print(f'{t % 1e4:7.2f} {x[0]:10.4f} {x[1]:10.4f} {x[2]:10.4f} {x[3]:11.4f} '
                      f'{x[4]:8.4f} {x[5]:8.4f} {float(total_energy(x, gimbal, model)):8.4f}')
                next_print += 1.0
        code = plant.poll() or 0
    except KeyboardInterrupt:
        print('irst up: interrupted')
    finally:
        code = plant.stop() if plant.poll() is None else code
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    print(f'irst up: plant exited with status {code} after {count[0]} joint_states messages '
          f'(damping c1 = {gimbal.c1} N*m*s/rad spins the turret down; no controllers yet)')
    if code != 0:
        print(plant.output()[-2000:], file=sys.stderr)
    return 0 if code == 0 else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='irst', description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest='command', required=True)
    up = sub.add_parser('up', help='run the main job')
    up.add_argument('--duration', type=float, default=5.0, help='seconds to run (default 5)')
    up.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                    help='override a plant parameter, e.g. --set gimbal.k2=6.0')
    up.add_argument('--domain-id', type=int, default=None, help='ROS_DOMAIN_ID (default: random)')
    up.set_defaults(func=cmd_up)
    return parser


def main(argv: Sequence[str] | None = None) -> None:
    """Entry point of the ``irst`` command."""
    args = build_parser().parse_args(argv)
    try:
        sys.exit(args.func(args))
    except IrstError as exc:
        print(f'irst: {exc}', file=sys.stderr)
        sys.exit(2)


if __name__ == '__main__':
    main()
