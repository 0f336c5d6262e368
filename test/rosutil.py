"""Helpers for tests that run nodes as real processes over real DDS."""

from __future__ import annotations

import itertools
import os
import time
from pathlib import Path
from typing import Any, Callable

import rclpy
from rclpy.context import Context
from rclpy.node import Node
from std_msgs.msg import Float64

from irst_ros.procs import NodeProcess, node_command, ros_env, start_node
from irst_ros.ros import qos
from irst_ros.ros.executor import LoopExecutor, make_all_hot

_domains = itertools.count()
REPO = Path(__file__).resolve().parent.parent


def executables() -> list[str]:
    """The console scripts setup.py installs: every executable of
    :data:`irst_ros.entry.MODULES`, plus ``irst``."""
    from irst_ros.entry import MODULES
    return sorted([*MODULES, 'irst'])


DOMAIN_BLOCK = 20
"""Domains a test may start from in one worker of the suite. A run of several stacks
(``irst paper``, a scenario's runs) goes on from there by ``nth_domain_id``, up to 29
domains further on, so each pytest-xdist worker keeps within a block of 50 of its own."""


def fresh_domain_id() -> int:
    """A domain id for one test: distinct within this session, spread across sessions,
    and never one another xdist worker of this suite can reach (worker k: 50 k + 1 on)."""
    worker = os.environ.get('PYTEST_XDIST_WORKER', 'gw0')
    block = int(worker.removeprefix('gw')) % 2 if worker.startswith('gw') else 0
    return 1 + 50 * block + (os.getpid() * 7 + next(_domains)) % DOMAIN_BLOCK


class Harness:
    """A private rclpy context and node on one domain, plus the node processes it starts."""

    def __init__(self, tmp_path: Path, domain_id: int | None = None) -> None:
        self.domain_id = fresh_domain_id() if domain_id is None else domain_id
        self.tmp_path = tmp_path
        self.env = ros_env(self.domain_id)
        self.context = Context()
        rclpy.init(context=self.context, domain_id=self.domain_id)
        self.node = Node('test_harness', namespace='/irst', context=self.context)
        # Every subscription drained at each wake-up: a reader that falls behind a KEEP_ALL
        # queue's resource limits loses messages its KEEP_LAST writer no longer has.
        make_all_hot(self.node)
        self.executor = LoopExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.procs: list[NodeProcess] = []

    def start(self, exe: str, overrides: dict[str, Any] | None = None, *,
              label: str | None = None, **kwargs: Any) -> NodeProcess:
        label = label or exe
        argv = node_command(exe, work_dir=self.tmp_path, overrides=overrides, **kwargs)
        proc = start_node(label, argv, self.env, self.tmp_path / f'{label}.log')
        self.procs.append(proc)
        return proc

    def spin_until(self, done: Callable[[], bool], timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not done():
            if time.monotonic() > deadline:
                logs = '\n'.join(f'--- {p.label} (rc={p.poll()}):\n{p.output()[-3000:]}'
                                 for p in self.procs)
                raise AssertionError(f'timed out after {timeout} s waiting for {what}\n{logs}')
            for p in self.procs:
                if p.poll() not in (None, 0):
                    raise AssertionError(f'{p.label} exited with {p.poll()}:\n{p.output()}')
            self.executor.spin_for(0.02)

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_for(0.02)

    def call(self, client: Any, request: Any, timeout: float = 30.0) -> Any:
        """Call a service; resend if the reply is lost.

        A server may see the client's request reader before its reply reader is matched
        (DDS discovery is asymmetric) and then drop the reply; a resend after a few
        seconds gets through. The services called here are idempotent.
        """
        self.spin_until(lambda: client.service_is_ready(), timeout, f'{client.srv_name}')
        for _ in range(3):
            future = client.call_async(request)
            deadline = time.monotonic() + timeout / 3
            while not future.done() and time.monotonic() < deadline:
                self.executor.spin_for(0.02)
            if future.done():
                return future.result()
            client.remove_pending_request(future)
        raise AssertionError(f'no reply from {client.srv_name} after 3 tries')

    def close(self) -> None:
        for p in self.procs:
            p.stop()
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def record_states(h: Harness) -> list:
    """Subscribe to joint_states now (before anything runs) and return the growing list."""
    from sensor_msgs.msg import JointState
    states: list = []

    def on_state(m: JointState) -> None:
        # The plant sends a state again when its answers are overdue: keep it once.
        if not states or m.header.stamp != states[-1].header.stamp:
            states.append(m)
    h.node.create_subscription(JointState, 'joint_states', on_state, qos.STATE_RECORDING)
    return states


def plant_statuses(h: Harness) -> list:
    """Subscribe to the plant's ``plant/status`` and return the growing list of
    :class:`~irst_ros.core.plant_status.PlantStatus` (its counts, as numbers)."""
    from std_msgs.msg import Float64MultiArray
    from irst_ros.core.plant_status import PLANT_STATUS_TOPIC, PlantStatus
    statuses: list = []
    h.node.create_subscription(Float64MultiArray, PLANT_STATUS_TOPIC,
                               lambda m: statuses.append(PlantStatus.from_values(m.data)),
                               qos.STATUS)
    return statuses


def last_refusal(diags: list, node: str = '/irst/pitch_controller') -> str:
    """The newest tuning refusal ``node``'s diagnostics tell people of ('' before any):
    a tuning topic has no reply, so that is where its refusal's reason is told."""
    for s in reversed(diags):
        if s.name == node:
            return {k.key: k.value for k in s.values}.get('last_refusal', '')
    return ''


STEADY_COMMAND_TIMEOUT = {'safety.command_timeout': 1.0}
"""A realtime plant's parameter for tests that command it from the harness: a stall of
the harness under the suite's load shorter than this is not a lost controller."""


def steady_command(h: Harness, topic: str, value: float) -> Float64:
    """Command ``topic`` as a live controller does, every 10 ms while ``h`` spins (one
    message alone is a controller lost after ``safety.command_timeout``, and braked);
    set the returned message's ``data`` to change the command."""
    msg = Float64(data=value)
    pub = h.node.create_publisher(Float64, topic, qos.COMMAND)
    h.node.create_timer(0.01, lambda: pub.publish(msg))
    return msg


def start_stack(h: Harness, scenario_name: str, **plan_kwargs: Any):
    """Start every node of a scenario's plan in ``h``; return (scenario, plant process)."""
    from irst_ros.scenario import Scenario, plan
    scenario = Scenario.load(scenario_name)
    plant = None
    plan_kwargs.setdefault('bag', h.tmp_path / 'bag')
    plan_kwargs.setdefault('observers', 1)  # this harness reads the states too
    for launch in plan(scenario, **plan_kwargs).nodes:
        proc = h.start(launch.exe, launch.overrides, label=launch.label, name=launch.label,
                       params_files=[scenario.path])
        if launch.label == 'plant':
            plant = proc
    return scenario, plant


def start_layout(h: Harness, scenario_name: str, layout: str,
                 argv_of: Callable[[str, list[str]], list[str]] | None = None,
                 **plan_kwargs: Any) -> dict[str, NodeProcess]:
    """Start a scenario's plan in ``layout`` as ``irst up`` does (the runner's own
    commands: a container per process of several nodes); return {process label: process}.
    ``argv_of(label, argv)``: the command a process is started with instead of ``argv``.
    """
    from irst_ros.runner import commands
    from irst_ros.scenario import Scenario, plan
    plan_kwargs.setdefault('bag', h.tmp_path / 'bag')
    plan_kwargs.setdefault('observers', 1)
    stack = plan(Scenario.load(scenario_name), layout=layout, **plan_kwargs)
    out = {}
    for label, argv in commands(stack, h.tmp_path):
        argv = argv_of(label, argv) if argv_of else argv
        out[label] = start_node(label, argv, h.env, h.tmp_path / f'{label}.log')
        h.procs.append(out[label])
    return out


def run_stack(h: Harness, scenario_name: str, timeout: float = 240.0, **plan_kwargs: Any):
    """Run a scenario to its end (the plant exits); return (t, x, effort) arrays.

    The plant holds state 0 until every node and this harness read joint_states,
    so the harness sees every step.
    """
    states = record_states(h)
    statuses = plant_statuses(h)
    scenario, plant = start_stack(h, scenario_name, **plan_kwargs)
    wait_for_the_end(h, plant, states, statuses, timeout, f'{scenario_name} to finish')
    return as_arrays(states)


def wait_for_the_end(h: Harness, plant: NodeProcess, states: list, statuses: list,
                     timeout: float, what: str) -> None:
    """Wait until the process holding the plant has exited 0 and ``states``
    (:func:`record_states`) hold every state the plant made: its last ``plant/status``
    (``statuses``, :func:`plant_statuses`), sent as it finished, says how many."""
    h.spin_until(lambda: plant.poll() == 0, timeout, what)
    h.spin_until(lambda: bool(statuses) and statuses[-1].finished
                 and len(states) >= statuses[-1].states, 10,
                 "the plant's last status and every state it made")


def as_arrays(states: list):
    import numpy as np
    t = np.array([(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec) * 1e-9
                  for m in states])
    x = np.array([[*m.position, *m.velocity] for m in states])
    effort = np.array([list(m.effort) for m in states])
    return t, x, effort
