"""A process deadline that holds while another thread keeps the GIL.

A Python watchdog (a thread, a signal handler) runs only when the interpreter lets it,
and a thread stuck inside a C call that keeps the GIL (as rclpy's calls into rcl do)
never lets it. :class:`ExitDeadline` arms a POSIX timer whose expiry glibc hands to a
thread of its own (``SIGEV_THREAD``) that calls ``_exit(status)`` directly: no Python,
no GIL, no signal handler. Linux with glibc only; :func:`available` says whether this
process has it.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import math
import sys

_CLOCK_MONOTONIC = 1
_SIGEV_THREAD = 2


class _SigevThread(ctypes.Structure):
    _fields_ = [('function', ctypes.c_void_p), ('attribute', ctypes.c_void_p)]


class _SigevUnion(ctypes.Union):
    _fields_ = [('pad', ctypes.c_int * 12), ('thread', _SigevThread)]


class _Sigevent(ctypes.Structure):
    """Linux's ``struct sigevent`` (64 bytes)."""
    _fields_ = [('value', ctypes.c_void_p), ('signo', ctypes.c_int),
                ('notify', ctypes.c_int), ('un', _SigevUnion)]


class _Timespec(ctypes.Structure):
    _fields_ = [('tv_sec', ctypes.c_long), ('tv_nsec', ctypes.c_long)]


class _Itimerspec(ctypes.Structure):
    _fields_ = [('interval', _Timespec), ('value', _Timespec)]


def _libc() -> ctypes.CDLL | None:
    try:
        libc = ctypes.CDLL(ctypes.util.find_library('c') or 'libc.so.6', use_errno=True)
        if not hasattr(libc, 'timer_create'):  # glibc before 2.34 keeps it in librt
            libc = ctypes.CDLL(ctypes.util.find_library('rt') or 'librt.so.1',
                               use_errno=True)
        for name in ('timer_create', 'timer_settime', 'timer_delete', '_exit'):
            getattr(libc, name)
        return libc
    except (OSError, AttributeError):
        return None


_LIBC = _libc() if sys.platform.startswith('linux') else None  # the layouts above are Linux's


def available() -> bool:
    """Whether :class:`ExitDeadline` can arm a timer in this process."""
    return _LIBC is not None


class ExitDeadline:
    """End the process with ``status`` once ``seconds`` have passed, unless cancelled.

    ``with ExitDeadline(seconds=3.0, status=0): ...`` arms it for the block. Raises
    OSError if the timer cannot be armed (check :func:`available` first).
    """

    def __init__(self, *, seconds: float, status: int) -> None:
        if _LIBC is None:
            raise OSError('no POSIX timers with SIGEV_THREAD here (Linux with glibc only)')
        if not (math.isfinite(seconds) and seconds > 0.0):
            raise ValueError(f'seconds must be a positive number, got {seconds!r}')
        event = _Sigevent()
        # _exit's one int argument arrives as the timer's sigval (a union of int and
        # pointer, passed in the first argument register): the exit status.
        event.value = status
        event.notify = _SIGEV_THREAD
        event.un.thread.function = ctypes.cast(_LIBC._exit, ctypes.c_void_p).value
        self._timer = ctypes.c_void_p()
        if _LIBC.timer_create(_CLOCK_MONOTONIC, ctypes.byref(event),
                              ctypes.byref(self._timer)) != 0:
            raise OSError(ctypes.get_errno(), 'timer_create failed')
        whole = math.floor(seconds)
        spec = _Itimerspec(value=_Timespec(whole, int((seconds - whole) * 1e9)))
        if _LIBC.timer_settime(self._timer, 0, ctypes.byref(spec), None) != 0:
            self.cancel()
            raise OSError(ctypes.get_errno(), 'timer_settime failed')

    def cancel(self) -> None:
        """Disarm the deadline (deleting the timer); safe to call again."""
        if self._timer is not None and _LIBC is not None:
            _LIBC.timer_delete(self._timer)
            self._timer = None

    def __enter__(self) -> ExitDeadline:
        return self

    def __exit__(self, *exc: object) -> None:
        self.cancel()
