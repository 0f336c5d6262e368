"""The loop over a real network: plant and controller in two network namespaces
joined by a veth pair (needs root and iproute2, as CI has)."""

from __future__ import annotations

import os
import shutil
import subprocess
import uuid

import pytest

from irst_ros.procs import node_command, ros_env
from rosutil import fresh_domain_id

needs_root = pytest.mark.skipif(os.geteuid() != 0 or shutil.which('ip') is None,
                                reason='network namespaces need root and iproute2')


def _ip(*args: str) -> None:
    subprocess.run(['ip', *args], check=True, capture_output=True, timeout=10)


@pytest.fixture
def two_hosts():
    """Two network namespaces, 10.213.<n>.1 and .2 on a veth pair, multicast on."""
    tag = uuid.uuid4().hex[:6]
    names = (f'irst_a_{tag}', f'irst_b_{tag}')
    links = (f'va{tag}', f'vb{tag}')
    subnet = 10 + int(tag, 16) % 200
    _ip('netns', 'add', names[0])
    try:
        _ip('netns', 'add', names[1])
        _ip('link', 'add', links[0], 'type', 'veth', 'peer', 'name', links[1])
        for i, (ns, link) in enumerate(zip(names, links)):
            _ip('link', 'set', link, 'netns', ns)
            _ip('-n', ns, 'addr', 'add', f'10.213.{subnet}.{i + 1}/24', 'dev', link)
            _ip('-n', ns, 'link', 'set', link, 'up', 'multicast', 'on')
            _ip('-n', ns, 'link', 'set', 'lo', 'up')
            _ip('-n', ns, 'route', 'add', '224.0.0.0/4', 'dev', link)
        yield names
    finally:
        for ns in names:
            subprocess.run(['ip', 'netns', 'del', ns], capture_output=True, timeout=10)


@needs_root
@pytest.mark.ros
def test_plant_and_controller_in_two_network_namespaces_close_the_loop(two_hosts, tmp_path):
    # Over UDP on the veth only: discovery beyond localhost, no shared memory.
    env = {**ros_env(fresh_domain_id()), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET',
           'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'}
    plant_argv = node_command('plant', work_dir=tmp_path, name='plant', overrides={
        'lockstep.wait_for': ['pitch/torque_cmd'], 'lockstep.min_subscribers': 1,
        'stop_after': 1.0, 'initial_velocity': [0.0, 1.0, 0.0]})
    controller_argv = node_command('controller', work_dir=tmp_path, name='pitch_controller',
                                   overrides={'axis': 'pitch', 'k_v': 0.2})
    logs = {label: open(tmp_path / f'{label}.log', 'w') for label in ('plant', 'controller')}
    controller = subprocess.Popen(['ip', 'netns', 'exec', two_hosts[1], *controller_argv],
                                  env=env, stdout=logs['controller'], stderr=subprocess.STDOUT)
    try:
        plant = subprocess.run(['ip', 'netns', 'exec', two_hosts[0], *plant_argv], env=env,
                               stdout=logs['plant'], stderr=subprocess.STDOUT, timeout=120)
    finally:
        controller.kill()  # `ip netns exec` execs the node: this PID is the node's
        controller.wait(timeout=10)
        for f in logs.values():
            f.close()
    plant_log = (tmp_path / 'plant.log').read_text()
    # In lockstep the plant steps only on the controller's answers: 1000 steps means
    # 1000 round trips between the namespaces.
    assert plant.returncode == 0, plant_log
    assert 'stop_after reached: 1000 steps' in plant_log
