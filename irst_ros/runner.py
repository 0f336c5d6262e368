"""The stack runner behind ``irst up``: every node its own process, one run directory.

The runner gives the run its own ROS domain (localhost discovery), starts the
scenario's nodes, waits until the graph is connected (the plant holds state 0 until
every reader of ``joint_states`` matched), follows progress, and stops every process
by its PID when the plant finishes, when a node dies, or on Ctrl-C. It records what
it observes (states, torques, monitor eigenvalues) to ``run.npz`` in the run
directory, from which the report is made.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from irst_ros.errors import IrstError
from irst_ros.procs import NodeProcess, node_command, ros_env, start_node
from irst_ros.scenario import NodeLaunch, Scenario, plan


class NodeDied(IrstError):
    """A node of the stack exited before the run was complete."""


@dataclass
class RunResult:
    """What one run of a scenario left behind."""

    scenario: str
    run: dict[str, Any]
    directory: Path
    steps: int
    wall_s: float
    sim_s: float
    record: Path
    monitor: dict[str, str] = field(default_factory=dict)
    bag: Path | None = None

    @property
    def real_time_factor(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else float('nan')


def run_scenario(scenario: Scenario, directory: Path, *, domain_id: int,
                 mode: str = 'lockstep', leave_out: tuple[str, ...] = (),
                 overrides: dict[str, dict[str, Any]] | None = None,
                 run: dict[str, Any] | None = None, progress: Callable[[str], None] = print,
                 timeout_s: float = 3600.0) -> RunResult:
    """Run one scenario run to completion; return what it left.

    Raises
    ------
    NodeDied
        Naming the node and its exit status; every other process is stopped first.
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from irst_ros.ros import qos

    directory.mkdir(parents=True, exist_ok=True)
    launches: list[NodeLaunch] = plan(scenario, mode=mode, leave_out=leave_out,
                                      overrides=overrides, run=run)
    readers = sum(1 for launch in launches if launch.label != 'plant')
    duration = scenario.duration
    for launch in launches:
        if launch.label == 'recorder':
            launch.overrides['output'] = str(directory / 'bag')
        if launch.label == 'plant':
            duration = float(launch.overrides['stop_after'])
            if mode == 'lockstep':
                launch.overrides['lockstep.min_subscribers'] = readers + 1  # + this runner
    env = ros_env(domain_id)
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = Node('irst_runner', namespace='/irst', context=context)
    states: list[JointState] = []
    eigen: list[tuple[int, list[float]]] = []
    monitor: dict[str, str] = {}

    def on_diag(msg: DiagnosticArray) -> None:
        for s in msg.status:
            if s.name.endswith('/stability_monitor') and s.values:
                monitor.clear()
                monitor.update({kv.key: kv.value for kv in s.values})
                monitor['message'] = s.message
    node.create_subscription(JointState, 'joint_states', states.append, qos.STATE_RECORDING)
    node.create_subscription(Float64MultiArray, 'stability/eigenvalues',
                             lambda m: eigen.append((len(states), list(m.data))),
                             qos.STATE_RECORDING)
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 50)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    procs: list[NodeProcess] = []
    start = time.monotonic()
    try:
        for launch in launches:
            argv = node_command(launch.exe, work_dir=directory, params_files=[scenario.path],
                                overrides=launch.overrides, name=launch.label)
            procs.append(start_node(launch.label, argv, env, directory / f'{launch.label}.log'))
        (directory / 'processes.json').write_text(json.dumps(
            {p.label: p.pid for p in procs}, indent=1))
        plant = procs[0]
        next_report = time.monotonic() + 1.0
        while True:
            executor.spin_once(timeout_sec=0.05)
            for proc in procs:
                code = proc.poll()
                if code is not None and (proc is not plant or code != 0):
                    tail = proc.output().strip().splitlines()[-3:]
                    raise NodeDied(f'node {proc.label} (pid {proc.pid}) exited with status '
                                   f'{code} before the run was complete; its last words: '
                                   + ' | '.join(tail))
            if plant.poll() == 0:
                break
            now = time.monotonic()
            if now >= next_report:
                next_report = now + 1.0
                sim = _sim_time(states[-1]) if states else 0.0
                verdict = monitor.get('message', '')
                progress(f'  t = {sim:7.2f} / {duration:g} s   real-time factor '
                         f'{sim / (now - start):5.2f}   {verdict}')
            if now - start > timeout_s:
                raise IrstError(f'run did not finish within {timeout_s:g} s of wall time')
        # The monitor may still be reading the last states (it follows asynchronously).
        settle = time.monotonic() + 5.0
        while time.monotonic() < settle and monitor.get('answered') != str(len(states)):
            executor.spin_once(timeout_sec=0.05)
        settle = time.monotonic() + 1.2
        while time.monotonic() < settle:
            executor.spin_once(timeout_sec=0.05)
        # The recorder too may be behind; its metadata (rewritten at every flush, once a
        # second) says how many states it has written.
        if any(p.label == 'recorder' for p in procs):
            settle = time.monotonic() + 10.0
            while time.monotonic() < settle and _recorded(directory / 'bag') < len(states):
                executor.spin_once(timeout_sec=0.1)
    finally:
        # The plant first (nothing new is made), the recorder last (it keeps it all).
        order = sorted(procs, key=lambda p: {'plant': 0, 'recorder': 2}.get(p.label, 1))
        for proc in order:
            proc.stop()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        # Also after a failure or Ctrl-C: what was seen up to then stays readable.
        record = directory / 'run.npz'
        _save(record, states, eigen)
        (directory / 'monitor.json').write_text(json.dumps(monitor, indent=1))
    wall = time.monotonic() - start
    bag = directory / 'bag'
    return RunResult(scenario.name, dict(run or {}), directory, len(states), wall,
                     _sim_time(states[-1]) if states else 0.0, record, dict(monitor),
                     bag if bag.is_dir() else None)


def _recorded(bag: Path) -> int:
    from irst_ros.bag.errors import BagError
    from irst_ros.bag.reader import info
    try:
        return {name: n for name, _, n in info(bag).topics}.get('/irst/joint_states', 0)
    except BagError:
        return 0


def _sim_time(msg: Any) -> float:
    # As the bag reader does: whole nanoseconds, then seconds (so both agree exactly).
    return (msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec) * 1e-9


def _save(path: Path, states: list, eigen: list[tuple[int, list[float]]]) -> None:
    t = np.array([_sim_time(m) for m in states])
    x = np.array([[*m.position, *m.velocity] for m in states]).reshape(-1, 6)
    effort = np.array([list(m.effort) for m in states]).reshape(-1, 3)
    n = max((len(d) for _, d in eigen), default=0)
    eig = np.full((len(eigen), n), np.nan)
    for i, (_, d) in enumerate(eigen):
        eig[i, :len(d)] = d
    eig_index = np.array([k for k, _ in eigen], dtype=int)
    np.savez_compressed(path, t=t, x=x, effort=effort, eigenvalues=eig,
                        eigenvalues_state_index=eig_index)
