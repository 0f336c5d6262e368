"""The functional core imports without ROS: numpy and scipy only."""

from __future__ import annotations

import pkgutil
import subprocess
import sys

import irst_ros.core


def test_every_core_module_imports_with_rclpy_absent():
    modules = [f'irst_ros.core.{m.name}' for m in pkgutil.iter_modules(irst_ros.core.__path__)]
    assert len(modules) >= 10
    blocked = ['rclpy', 'std_msgs', 'sensor_msgs', 'rosgraph_msgs', 'diagnostic_msgs',
               'rcl_interfaces', 'builtin_interfaces', 'yaml']
    code = ('import sys\n' + ''.join(f'sys.modules[{b!r}] = None\n' for b in blocked)
            + ''.join(f'import {m}\n' for m in modules)
            + 'from irst_ros.core.stability import analyse\nprint("ok")\n')
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0 and done.stdout.strip() == 'ok', done.stderr
