"""The GIL-free process deadline (irst_ros.ros.deadline), in child processes."""

import subprocess
import sys
import time

import pytest

from irst_ros.ros import deadline

pytestmark = pytest.mark.skipif(not deadline.available(), reason='needs glibc POSIX timers')

HOLD_THE_GIL = """
import ctypes, sys
from irst_ros.ros.deadline import ExitDeadline
seconds, status, sleep_s = float(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
with ExitDeadline(seconds=seconds, status=status):
    ctypes.PyDLL(None).sleep(sleep_s)  # a C call that keeps the GIL
ctypes.PyDLL(None).sleep(2 * sleep_s)  # past the deadline, once cancelled
print('cancelled in time')
"""


def child(seconds: float, status: int, sleep_s: int) -> tuple[subprocess.CompletedProcess, float]:
    start = time.monotonic()
    out = subprocess.run([sys.executable, '-c', HOLD_THE_GIL, str(seconds), str(status),
                          str(sleep_s)], capture_output=True, text=True, timeout=60)
    return out, time.monotonic() - start


@pytest.mark.parametrize('status', [0, 7])
def test_the_deadline_ends_a_process_whose_main_thread_keeps_the_gil(status):
    out, took = child(0.5, status, 30)
    assert out.returncode == status, out
    assert 'cancelled' not in out.stdout
    assert took < 20, took


def test_a_cancelled_deadline_never_fires():
    out, _ = child(1.5, 7, 1)
    assert out.returncode == 0 and 'cancelled in time' in out.stdout, out


@pytest.mark.parametrize('seconds', [0.0, -1.0, float('nan'), float('inf')])
def test_a_deadline_that_is_not_a_positive_time_is_refused(seconds):
    with pytest.raises(ValueError, match='positive'):
        deadline.ExitDeadline(seconds=seconds, status=0)
