"""Helpers for tests that run nodes as real processes over real DDS."""

from __future__ import annotations

import itertools
import os
import time
from pathlib import Path
from typing import Any, Callable

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from irst_ros.procs import NodeProcess, node_command, ros_env, start_node

_domains = itertools.count()


def fresh_domain_id() -> int:
    """A domain id for one test: distinct within this session, spread across sessions."""
    return 1 + (os.getpid() * 7 + next(_domains)) % 100


class Harness:
    """A private rclpy context and node on one domain, plus the node processes it starts."""

    def __init__(self, tmp_path: Path, domain_id: int | None = None) -> None:
        self.domain_id = fresh_domain_id() if domain_id is None else domain_id
        self.tmp_path = tmp_path
        self.env = ros_env(self.domain_id)
        self.context = Context()
        rclpy.init(context=self.context, domain_id=self.domain_id)
        self.node = Node('test_harness', namespace='/irst', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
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
            self.executor.spin_once(timeout_sec=0.02)

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)

    def call(self, client: Any, request: Any, timeout: float = 10.0) -> Any:
        self.spin_until(lambda: client.service_is_ready(), timeout, f'{client.srv_name}')
        future = client.call_async(request)
        self.spin_until(future.done, timeout, f'reply of {client.srv_name}')
        return future.result()

    def close(self) -> None:
        for p in self.procs:
            p.stop()
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
