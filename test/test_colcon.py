"""``colcon build`` leaves the layout ``ros2 run irst_ros <exe>`` and ``ros2 launch`` use."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from irst_ros.procs import ros_env

from rosutil import executables

REPO = Path(__file__).resolve().parent.parent
EXECUTABLES = executables()


def _tracked_files() -> list[str]:
    out = subprocess.run(['git', 'ls-files', '-co', '--exclude-standard'], cwd=REPO,
                         capture_output=True, text=True, check=True).stdout.split()
    return [f for f in out if (REPO / f).is_file()]


@pytest.fixture(scope='module')
def install(tmp_path_factory) -> Path:
    ws = tmp_path_factory.mktemp('colcon_ws')
    pkg = ws / 'src' / 'irst_ros'
    for rel in _tracked_files():
        (pkg / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / rel, pkg / rel)
    colcon = Path(sys.executable).with_name('colcon')
    done = subprocess.run([str(colcon), 'build', '--base-paths', 'src'], cwd=ws,
                          env={**os.environ, 'AMENT_PREFIX_PATH': sys.prefix},
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    return ws / 'install' / 'irst_ros'


@pytest.mark.slow
def test_layout(install):
    for exe in EXECUTABLES:
        path = install / 'lib' / 'irst_ros' / exe
        assert path.is_file() and os.access(path, os.X_OK), path
    assert (install / 'share/ament_index/resource_index/packages/irst_ros').is_file()
    assert (install / 'share/irst_ros/package.xml').is_file()
    assert (install / 'share/irst_ros/config/gimbal.yaml').is_file()


def test_installed_plant_runs_from_the_install_alone(install, tmp_path):
    """Run the installed executable as ``ros2 run`` would, away from the checkout."""
    site = next(install.glob('lib/python3*/site-packages'))
    env = ros_env(98)
    env['AMENT_PREFIX_PATH'] = f'{install}:{sys.prefix}'
    env['PYTHONPATH'] = str(site)
    probe = subprocess.run(
        [sys.executable, '-c', 'import irst_ros.config as c; print(c.config_dir())'],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
    assert probe.stdout.strip() == str(install / 'share/irst_ros/config'), probe.stderr
    # A bad value proves the executable starts, reads its installed defaults, and
    # refuses cleanly; no need to leave a node running.
    done = subprocess.run([str(install / 'lib/irst_ros/plant'), '--ros-args', '-p',
                           'substeps:=0'], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 2 and 'substeps' in done.stderr, done.stdout + done.stderr
    # A whole number for a double (as ROS reads -p rate_hz:=250): the line says the fix.
    done = subprocess.run([str(install / 'lib/irst_ros/plant'), '--ros-args', '-p',
                           'rate_hz:=250'], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 2 and 'write it with a decimal point (250.0)' in done.stderr \
        and len(done.stderr.strip().splitlines()) == 1, done.stdout + done.stderr
