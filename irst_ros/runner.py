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
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from irst_ros.bag.cdr import cdr_stamp_ns, joint_state_row
from irst_ros.errors import IrstError
from irst_ros.core.inputs import EIGENVALUES_TOPIC, STATUS_TOPIC
from irst_ros.core.monitor_status import MonitorStatus
from irst_ros.names import STATE_TOPIC, fqn
from irst_ros.procs import NodeProcess, process_argv, ros_args, ros_env, start_node
from irst_ros.scenario import Scenario, StackPlan, plan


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
    monitor: MonitorStatus = field(default_factory=MonitorStatus)
    """The stability monitor's last ``stability/status`` (empty without a monitor)."""
    bag: Path | None = None
    loop: dict[str, Any] = field(default_factory=dict)
    diagnostics: dict[str, dict[str, Any]] = field(default_factory=dict)
    """The steady loop (from the first state to the last report): ``steps_per_s`` and
    ``cpu`` = {node: share of one core}; see :class:`LoopMeter`."""

    @property
    def real_time_factor(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else float('nan')


def run_scenario(scenario: Scenario, directory: Path, *, domain_id: int,
                 mode: str = 'lockstep', leave_out: tuple[str, ...] = (),
                 overrides: dict[str, dict[str, Any]] | None = None,
                 run: dict[str, Any] | None = None, progress: Callable[[str], None] = print,
                 timeout_s: float = 3600.0, layout: str = 'composed',
                 view_port: int | None = None) -> RunResult:
    """Run one scenario run to completion; return what it left.

    Raises
    ------
    NodeDied
        Naming the node and its exit status; every other process is stopped first.
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from irst_ros.ros import qos
    from irst_ros.ros.executor import LoopExecutor, make_hot, set_batch_period

    directory.mkdir(parents=True, exist_ok=True)
    # This runner reads the states too: state 0 waits for it as for the stack's readers.
    stack = plan(scenario, mode=mode, leave_out=leave_out, overrides=overrides, run=run,
                 bag=directory / 'bag', observers=1, layout=layout, view_port=view_port)
    holds = {label: [n.label for n in nodes] for label, nodes in stack.processes()}
    duration = stack.duration
    env = ros_env(domain_id)
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = Node('irst_runner', namespace=stack.namespace, context=context)
    states: list[bytes] = []  # CDR, decoded at the end: the loop waits for no reader
    eigen: list[tuple[int, list[float]]] = []
    monitor = [MonitorStatus()]  # the newest stability/status
    health: dict[str, dict[str, Any]] = {}  # the newest diagnostics of every node, for people

    def on_diag(msg: DiagnosticArray) -> None:
        for s in msg.status:
            health[s.name] = {'level': ord(s.level), 'message': s.message,
                              **{kv.key: kv.value for kv in s.values}}

    def on_status(msg: Float64MultiArray) -> None:
        try:
            monitor[0] = MonitorStatus.from_values(msg.data)
        except ValueError as exc:
            progress(f'  ignored a stability/status that does not fit: {exc}')
    def on_state(cdr: bytes) -> None:
        if not states or cdr_stamp_ns(cdr) != cdr_stamp_ns(states[-1]):
            states.append(cdr)  # a state the plant sent again is kept once
    make_hot(node, node.create_subscription(JointState, STATE_TOPIC, on_state,
                                            qos.STATE_RECORDING, raw=True),
             node.create_subscription(Float64MultiArray, EIGENVALUES_TOPIC,
                                      lambda m: eigen.append((len(states), list(m.data))),
                                      qos.ANSWER_RECORDING))
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 50)
    node.create_subscription(Float64MultiArray, STATUS_TOPIC, on_status, qos.STATUS)
    set_batch_period(node, 0.02)  # a follower: take states many at a time
    executor = LoopExecutor(context=context)
    executor.add_node(node)
    procs: list[NodeProcess] = []
    start = time.monotonic()
    try:
        for label, argv in commands(stack, directory):
            procs.append(start_node(label, argv, env, directory / f'{label}.log'))
        # node -> pid (nodes of one process share its pid)
        (directory / 'processes.json').write_text(json.dumps(
            {node: p.pid for p in procs for node in holds[p.label]}, indent=1))
        plant = procs[0]
        next_report = time.monotonic() + 1.0
        meter = LoopMeter()
        while True:
            executor.spin_for(0.05)
            for proc in procs:
                code = proc.poll()
                if code is not None and (proc is not plant or code != 0):
                    tail = proc.output().strip().splitlines()[-3:]
                    what = (f'node {proc.label}' if holds[proc.label] == [proc.label] else
                            f'process {proc.label} ({", ".join(holds[proc.label])})')
                    raise NodeDied(f'{what} (pid {proc.pid}) exited with status '
                                   f'{code} before the run was complete; its last words: '
                                   + ' | '.join(tail))
            if plant.poll() == 0:
                break
            now = time.monotonic()
            if now >= next_report:
                next_report = now + 1.0
                meter.sample(len(states), procs)
                sim = _sim_time(states[-1]) - _sim_time(states[0]) if states else 0.0
                verdict = monitor[0].summary() if monitor[0].stamp_ns >= 0 else ''
                progress(f'  t = {sim:7.2f} / {duration:g} s   real-time factor '
                         f'{sim / (now - start):5.2f}   {verdict}')
            if now - start > timeout_s:
                raise IrstError(f'run did not finish within {timeout_s:g} s of wall time')
        # The monitor may still be reading the last states (it follows asynchronously):
        # its status (a few times a second) says which state it has answered last, and
        # what it published before (the eigenvalues) is here a moment later.
        if states and any('stability_monitor' in holds[p.label] for p in procs):
            last = cdr_stamp_ns(states[-1])
            settle = time.monotonic() + 5.0
            while time.monotonic() < settle and monitor[0].stamp_ns < last:
                executor.spin_for(0.05)
            executor.spin_for(0.25)
        # The recorder too may be behind; its metadata (rewritten at every flush, once a
        # second) says how many states it has written.
        if any('recorder' in holds[p.label] for p in procs):
            settle = time.monotonic() + 10.0
            while time.monotonic() < settle and _recorded(directory / 'bag', stack) < len(states):
                executor.spin_for(0.1)
    finally:
        # The plant first (nothing new is made), the recorder last (it keeps it all).
        order = sorted(procs, key=lambda p: 0 if 'plant' in holds[p.label] else
                       2 if 'recorder' in holds[p.label] else 1)
        for proc in order:
            proc.stop()
        # Take what arrived while the nodes were stopping (a follower takes in batches).
        try:
            executor.spin_for(0.2)
        except Exception:  # noqa: BLE001 - Ctrl-C may have shut the context down
            pass
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        # Also after a failure or Ctrl-C: what was seen up to then stays readable.
        record = directory / 'run.npz'
        _save(record, states, eigen)
        (directory / 'monitor.json').write_text(json.dumps(monitor[0].to_json(), indent=1))
        (directory / 'diagnostics.json').write_text(json.dumps(health, indent=1))
    wall = time.monotonic() - start
    bag = directory / 'bag'
    # The window needs two samples a second apart: a run shorter than that has none.
    loop = {**meter.result(), 'layout': layout,
            'processes': {**holds, 'runner': ['irst_runner']}}
    (directory / 'loop.json').write_text(json.dumps(loop, indent=1))
    sim_s = _sim_time(states[-1]) - _sim_time(states[0]) if states else 0.0
    return RunResult(scenario.name, dict(run or {}), directory, len(states), wall, sim_s,
                     record, monitor[0],
                     bag if bag.is_dir() else None, loop, dict(health))


class LoopMeter:
    """Measures the loop between two instants while it runs: states per second of wall
    time and each process's CPU time (from /proc, Linux) as a share of one core."""

    def __init__(self) -> None:
        self._first: tuple[float, int, dict[str, float]] | None = None
        self._last: tuple[float, int, dict[str, float]] | None = None

    def sample(self, steps: int, procs: list[NodeProcess]) -> None:
        """Note the instant; only while states come (not during start-up or the end)."""
        latest = self._last or self._first
        if steps < 2 or (latest is not None and steps == latest[1]):
            return
        point = (time.monotonic(), steps, {p.label: _cpu_seconds(p.pid) for p in procs})
        point[2]['runner'] = time.process_time()
        if self._first is None:
            self._first = point
        else:
            self._last = point

    def result(self) -> dict[str, Any]:
        if self._first is None or self._last is None or self._last[1] <= self._first[1]:
            return {}
        (t0, n0, c0), (t1, n1, c1) = self._first, self._last
        return {'steps_per_s': (n1 - n0) / (t1 - t0), 'window_s': t1 - t0,
                'cpu': {k: (c1[k] - c0[k]) / (t1 - t0) for k in c0 if k in c1}}


def _cpu_seconds(pid: int) -> float:
    """User + system CPU seconds of a process, or NaN where /proc cannot say."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except (OSError, IndexError):
        return float('nan')
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def commands(stack: StackPlan, work_dir: Path) -> list[tuple[str, list[str]]]:
    """Return ``(process label, argv)`` of every process of ``stack`` in start order (the
    plant's first): a node's own executable, or a container of several; the overrides
    files go to ``work_dir``."""
    return [(label, process_argv([
        (n.exe, ros_args(name=n.label, namespace=stack.namespace,
                         params_files=stack.parameter_files(n, work_dir))) for n in nodes]))
        for label, nodes in stack.processes()]


def _recorded(bag: Path, stack: StackPlan) -> int:
    from irst_ros.bag.errors import BagError
    from irst_ros.bag.reader import info
    topic = fqn(STATE_TOPIC, stack.namespace)
    try:
        return {name: n for name, _, n in info(bag).topics}.get(topic, 0)
    except BagError:
        return 0


def _sim_time(cdr: bytes) -> float:
    # As the bag reader does: whole nanoseconds, then seconds (so both agree exactly).
    return cdr_stamp_ns(cdr) * 1e-9


def _save(path: Path, states: list[bytes], eigen: list[tuple[int, list[float]]]) -> None:
    rows = [joint_state_row(cdr) for cdr in states]
    t = np.array([t for t, _, _ in rows])
    x = np.array([x for _, x, _ in rows]).reshape(-1, 6)
    effort = np.array([e for _, _, e in rows]).reshape(-1, 3)
    n = max((len(d) for _, d in eigen), default=0)
    eig = np.full((len(eigen), n), np.nan)
    for i, (_, d) in enumerate(eigen):
        eig[i, :len(d)] = d
    eig_index = np.array([k for k, _ in eigen], dtype=int)
    np.savez_compressed(path, t=t, x=x, effort=effort, eigenvalues=eig,
                        eigenvalues_state_index=eig_index)
