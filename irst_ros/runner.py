"""The stack runner behind ``irst up``: the plan's processes, one run directory.

The runner gives the run its own ROS domain (localhost discovery), starts the
processes of the scenario's plan (one per node, or several nodes per process in the
composed layout), lets the plant hold state 0 until every reader of ``joint_states``
matched, follows progress, and stops every process by its PID when the plant
finishes, when a process dies, or on Ctrl-C. It records what it observes (states,
torques, the monitor's eigenvalues and status) to the run directory, from which the
report is made.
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
from irst_ros.core.plant_status import PLANT_STATUS_TOPIC, PlantStatus
from irst_ros.names import MONITOR, NAMESPACE, PLANT, RECORDER, STATE_TOPIC, fqn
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
    plant: PlantStatus = field(default_factory=PlantStatus)
    """The plant's last ``plant/status``: its counts and, in realtime, answer latency."""
    bag: Path | None = None
    loop: dict[str, Any] = field(default_factory=dict)
    """The steady loop (from the first state to the last report): ``steps_per_s`` and
    ``cpu`` = {process: share of one core}; see :class:`LoopMeter`."""
    diagnostics: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Every node's last diagnostics, for people."""

    @property
    def real_time_factor(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else float('nan')


def run_scenario(scenario: Scenario, directory: Path, *, domain_id: int,
                 mode: str = 'lockstep', leave_out: tuple[str, ...] = (),
                 overrides: dict[str, dict[str, Any]] | None = None,
                 run: dict[str, Any] | None = None, progress: Callable[[str], None] = print,
                 timeout_s: float = 3600.0, layout: str = 'composed',
                 view_port: int | None = None, namespace: str = NAMESPACE) -> RunResult:
    """Run one scenario run to completion; return what it left.

    In four parts: the plan (:func:`irst_ros.scenario.plan`), the :class:`Supervisor` of
    the processes, the :class:`Follower` that reads the run, and :func:`finalise`,
    which writes what was seen, also after a failure or Ctrl-C.

    Raises
    ------
    NodeDied
        Naming the node and its exit status; every other process is stopped first.
    """
    # This runner reads the states too: state 0 waits for it as for the stack's readers.
    # Planned first: a plan refused (a node left out that is not there) leaves no directory.
    stack = plan(scenario, mode=mode, leave_out=leave_out, overrides=overrides, run=run,
                 bag=directory / 'bag', observers=1, layout=layout, view_port=view_port,
                 namespace=namespace)
    directory.mkdir(parents=True, exist_ok=True)
    follower = Follower(stack.namespace, domain_id)
    supervisor = Supervisor(stack, directory, ros_env(domain_id))
    start = time.monotonic()
    meter = LoopMeter()
    settled = False
    try:
        supervisor.start()
        follow(supervisor, follower, meter, stack.duration, progress, timeout_s)
        settle(supervisor, follower, directory / 'bag', stack)
        settled = True
    finally:
        bag = directory / 'bag'

        def drain() -> None:
            """Interrupted: the states the runner saw are made; let the recorder, which
            may still have some queued in DDS, write them before it is stopped (its
            metadata, rewritten at every flush, says how many it holds)."""
            if settled or not follower.states:
                return
            end = time.monotonic() + RECORDER_DRAIN_S
            try:
                while time.monotonic() < end and _recorded(bag, stack) < len(follower.states):
                    time.sleep(0.05)
            except KeyboardInterrupt:   # a second Ctrl-C: stop at once
                pass
        supervisor.stop(before_recorder=drain)
        # After a failure or Ctrl-C, take what arrived while the nodes were stopping.
        follower.close(linger_s=0.0 if settled else 0.2)
        finalise(directory, follower)
    wall = time.monotonic() - start
    bag = directory / 'bag'
    # The window needs two samples a second apart: a run shorter than that has none.
    loop = {**meter.result(), 'layout': layout,
            'processes': {**supervisor.holds, 'runner': ['irst_runner']}}
    (directory / 'loop.json').write_text(json.dumps(loop, indent=1))
    return RunResult(scenario.name, dict(run or {}), directory, len(follower.states), wall,
                     follower.sim_s(), directory / 'run.npz', follower.status,
                     follower.plant, bag if bag.is_dir() else None, loop, dict(follower.health))


class Follower:
    """The runner's own node in its own rclpy context: it keeps every state (as CDR,
    decoded at the end: the loop waits for no reader), the eigenvalues with the index
    of the state they came after, the monitor's newest ``stability/status``, the plant's
    newest ``plant/status`` and, for people, every node's newest diagnostics."""

    def __init__(self, namespace: str, domain_id: int) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.node import Node
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        from irst_ros.ros import qos
        from irst_ros.ros.executor import LoopExecutor, make_hot, set_batch_period

        self.states: list[bytes] = []
        self.eigen: list[tuple[int, list[float]]] = []
        self.status = MonitorStatus()
        self.plant = PlantStatus()
        self.health: dict[str, dict[str, Any]] = {}
        self.ignored: list[str] = []   # statuses that did not fit, for the run's log
        self._context = Context()
        rclpy.init(context=self._context, domain_id=domain_id)
        self._node = node = Node('irst_runner', namespace=namespace, context=self._context)
        make_hot(node, node.create_subscription(JointState, STATE_TOPIC, self._on_state,
                                                qos.STATE_RECORDING, raw=True),
                 node.create_subscription(Float64MultiArray, EIGENVALUES_TOPIC,
                                          self._on_eigenvalues, qos.ANALYSIS_RECORDING))
        node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 50)
        node.create_subscription(Float64MultiArray, STATUS_TOPIC, self._on_status,
                                 qos.STATUS)
        node.create_subscription(Float64MultiArray, PLANT_STATUS_TOPIC,
                                 self._on_plant_status, qos.STATUS)
        set_batch_period(node, 0.02)  # a follower: take states many at a time
        self._executor = LoopExecutor(context=self._context)
        self._executor.add_node(node)

    def _on_state(self, cdr: bytes) -> None:
        if not self.states or cdr_stamp_ns(cdr) != cdr_stamp_ns(self.states[-1]):
            self.states.append(cdr)  # a state the plant sent again is kept once

    def _on_eigenvalues(self, msg: Any) -> None:
        self.eigen.append((len(self.states), list(msg.data)))

    def _on_status(self, msg: Any) -> None:
        try:
            self.status = MonitorStatus.from_values(msg.data)
        except ValueError as exc:
            self.ignored.append(str(exc))

    def _on_plant_status(self, msg: Any) -> None:
        try:
            self.plant = PlantStatus.from_values(msg.data)
        except ValueError as exc:
            self.ignored.append(f'plant/status: {exc}')

    def _on_diagnostics(self, msg: Any) -> None:
        for s in msg.status:
            self.health[s.name] = {'level': ord(s.level), 'message': s.message,
                                   **{kv.key: kv.value for kv in s.values}}

    def spin_for(self, seconds: float) -> None:
        self._executor.spin_for(seconds)

    def spin_until(self, done: Callable[[], bool], timeout_s: float) -> bool:
        """Spin until ``done()`` or ``timeout_s`` of wall time; return ``done()``."""
        end = time.monotonic() + timeout_s
        while not done() and time.monotonic() < end:
            self._executor.spin_for(0.05)
        return done()

    def last_stamp_ns(self) -> int | None:
        return cdr_stamp_ns(self.states[-1]) if self.states else None

    def sim_s(self) -> float:
        """Simulated seconds from the first state seen to the last."""
        if not self.states:
            return 0.0
        return _sim_time(self.states[-1]) - _sim_time(self.states[0])

    def close(self, linger_s: float = 0.2) -> None:
        """Take what arrives for ``linger_s`` more (a follower takes in batches), then end
        the context."""
        import rclpy
        try:
            if linger_s > 0.0:
                self._executor.spin_for(linger_s)
        except Exception:  # noqa: BLE001 - Ctrl-C may have shut the context down
            pass
        self._executor.shutdown()
        self._node.destroy_node()
        rclpy.try_shutdown(context=self._context)


class Supervisor:
    """The stack's processes: started in the plan's order, watched, stopped by PID."""

    def __init__(self, stack: StackPlan, directory: Path, env: dict[str, str]) -> None:
        self.stack = stack
        self.directory = directory
        self.env = env
        self.holds = {label: [n.label for n in nodes] for label, nodes in stack.processes()}
        """process label -> the node labels it holds"""
        self.procs: list[NodeProcess] = []

    def start(self) -> None:
        for label, argv in commands(self.stack, self.directory):
            self.procs.append(start_node(label, argv, self.env,
                                         self.directory / f'{label}.log'))
        # node -> pid (nodes of one process share its pid)
        (self.directory / 'processes.json').write_text(json.dumps(
            {node: p.pid for p in self.procs for node in self.holds[p.label]}, indent=1))

    def runs(self, node: str) -> bool:
        """Whether a process of the stack holds ``node`` (a label)."""
        return any(node in self.holds[p.label] for p in self.procs)

    def finished(self) -> bool:
        """True once the plant has ended by itself (exit 0).

        Raises
        ------
        NodeDied
            When any process has exited otherwise, naming it and its last words.
        """
        plant = self.procs[0]
        for proc in self.procs:
            code = proc.poll()
            if code is not None and (proc is not plant or code != 0):
                tail = proc.output().strip().splitlines()[-3:]
                held = self.holds[proc.label]
                what = (f'node {proc.label}' if held == [proc.label] else
                        f'process {proc.label} ({", ".join(held)})')
                raise NodeDied(f'{what} (pid {proc.pid}) exited with status {code} before '
                               f'the run was complete; its last words: ' + ' | '.join(tail))
        return plant.poll() == 0

    def stop(self, before_recorder: Callable[[], None] | None = None) -> None:
        """The plant first (nothing new is made), the recorder last (it keeps it all);
        ``before_recorder`` runs just before the recorder's process is stopped."""
        order = sorted(self.procs, key=lambda p: 0 if PLANT in self.holds[p.label] else
                       2 if RECORDER in self.holds[p.label] else 1)
        for proc in order:
            if before_recorder is not None and RECORDER in self.holds[proc.label]:
                before_recorder()
                before_recorder = None
            proc.stop()


def follow(supervisor: Supervisor, follower: Follower, meter: LoopMeter, duration: float,
           progress: Callable[[str], None], timeout_s: float) -> None:
    """Follow the run until the plant ends, with a progress line a second; raises
    NodeDied (a process died) or IrstError (``timeout_s`` of wall time passed)."""
    start = time.monotonic()
    next_report = start + 1.0
    while True:
        follower.spin_for(0.05)
        if supervisor.finished():
            return
        now = time.monotonic()
        if now >= next_report:
            next_report = now + 1.0
            meter.sample(len(follower.states), supervisor.procs)
            sim = follower.sim_s()
            status = follower.status
            verdict = status.summary() if status.stamp_ns >= 0 else ''
            progress(f'  t = {sim:7.2f} / {duration:g} s   real-time factor '
                     f'{sim / (now - start):5.2f}   {verdict}')
        if now - start > timeout_s:
            raise IrstError(f'run did not finish within {timeout_s:g} s of wall time')


PLANT_SETTLE_S = 2.0
"""Longest wait, after the plant ends, for its last ``plant/status`` (sent as it finishes
and delivered before it exits: at most a follower's batch period)."""
MONITOR_SETTLE_S = 5.0
"""Longest wait, after the plant ends, for the monitor to say it answered the last state."""
RECORDER_DRAIN_S = 2.0
"""Longest wait, after an interruption has stopped the loop, for the recorder's bag to
hold the states the runner saw."""
RECORDER_SETTLE_S = 10.0
"""Longest wait, after the plant ends, for the recorder's bag to hold the last state."""


def settle(supervisor: Supervisor, follower: Follower, bag: Path, stack: StackPlan) -> None:
    """After the plant has ended: wait until the followers have caught up, each told by
    what it says itself. The monitor follows asynchronously; its status says which
    state it answered last and how many eigenvalue messages it has published; the
    eigenvalues' reader (keep all, transient-local) has them all once it counted as
    many. The recorder's metadata (rewritten at every flush) says how many states its
    bag holds. The plant's status says it finished (it sends one as it does)."""
    if supervisor.runs(PLANT):
        follower.spin_until(lambda: follower.plant.finished, PLANT_SETTLE_S)
    last = follower.last_stamp_ns()
    if last is not None and supervisor.runs(MONITOR):
        follower.spin_until(lambda: follower.status.stamp_ns >= last
                            and len(follower.eigen) >= follower.status.published,
                            MONITOR_SETTLE_S)
    if supervisor.runs(RECORDER):
        follower.spin_until(lambda: _recorded(bag, stack) >= len(follower.states),
                            RECORDER_SETTLE_S)


def finalise(directory: Path, follower: Follower) -> None:
    """Write what the follower saw: ``run.npz``, ``monitor.json`` and ``plant.json``
    (the monitor's and the plant's last status, as numbers) and ``diagnostics.json``
    (every node's last words, for people)."""
    _save(directory / 'run.npz', follower.states, follower.eigen)
    (directory / 'monitor.json').write_text(json.dumps(follower.status.to_json(), indent=1))
    (directory / 'plant.json').write_text(json.dumps(follower.plant.to_json(), indent=1))
    (directory / 'diagnostics.json').write_text(json.dumps(follower.health, indent=1))
    if follower.ignored:
        (directory / 'runner.log').write_text(
            ''.join(f'ignored a status that does not fit: {why}\n'
                    for why in follower.ignored))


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
