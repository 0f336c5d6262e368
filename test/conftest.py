"""Shared fixtures: the default gimbal from config/gimbal.yaml (the one source of truth),
and recorded runs of ``irst up`` that several tests read."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from irst_ros.config import defaults_file, parameters_for, use_dds_defaults
from irst_ros.core.params import GimbalParams

# The test process takes part in the stacks it starts (Harness nodes): the stack's
# Fast DDS defaults, as every stack process has them.
use_dds_defaults()


def default_values(fqn: str = '/irst/plant') -> dict:
    return parameters_for([defaults_file()], fqn)


def default_gimbal() -> GimbalParams:
    values = default_values()
    return GimbalParams.from_mapping({k: v for k, v in values.items() if k.startswith('gimbal.')})


@pytest.fixture
def gimbal() -> GimbalParams:
    return default_gimbal()


@pytest.fixture
def harness(tmp_path):
    from rosutil import Harness
    h = Harness(tmp_path)
    try:
        yield h
    finally:
        h.close()


@pytest.fixture(scope='session')
def recorded_run(tmp_path_factory):
    """``recorded_run(scenario, duration, namespace)``: the directory of ``irst up
    SCENARIO --duration S --namespace NS --no-report`` (bag, run.npz, monitor.json,
    diagnostics.json), run once per session for every test that reads the same run."""
    from irst_ros.procs import ros_env
    from rosutil import fresh_domain_id
    runs: dict[tuple[str, float], Path] = {}

    def get(scenario: str, duration: float, namespace: str = '/irst') -> Path:
        key = (scenario, float(duration), namespace)
        if key not in runs:
            out = tmp_path_factory.mktemp(f'{scenario}-{duration:g}s') / 'run'
            done = subprocess.run(
                [sys.executable, '-m', 'irst_ros.cli', 'up', scenario, '--duration',
                 str(duration), '--no-report', '--output', str(out), '--namespace', namespace],
                cwd=Path(__file__).resolve().parent.parent, capture_output=True, text=True,
                timeout=600, env=ros_env(fresh_domain_id()), stdin=subprocess.DEVNULL)
            assert done.returncode == 0, done.stdout + done.stderr
            runs[key] = out
        return runs[key]
    return get


PROCESS_FIXTURES = {'harness', 'recorded_run'}
"""Fixtures that start node processes over real DDS: a test that uses one is of the
stack tier (ros, slow) whatever its module says."""


SHARED_RUNS = 'recorded_run'
"""The xdist group of every test that reads a :func:`recorded_run`: one worker runs them
all, so each run is made once in the suite, not once per worker."""


def pytest_collection_modifyitems(config, items):
    for item in items:
        fixtures = set(getattr(item, 'fixturenames', ()))
        if PROCESS_FIXTURES & fixtures:
            item.add_marker(pytest.mark.ros)
            item.add_marker(pytest.mark.slow)
        # Under --dist loadgroup (setup.cfg): a module's tests on one worker, as loadfile
        # would (its module-scoped fixtures are made once), except the shared runs'.
        if not item.get_closest_marker('xdist_group'):
            group = SHARED_RUNS if 'recorded_run' in fixtures else item.module.__name__
            item.add_marker(pytest.mark.xdist_group(group))
