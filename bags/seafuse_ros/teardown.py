"""A deadline for the middleware teardown of a node process.

rclpy's `destroy_node` can hang inside rcl/Fast DDS (seen in CI: the main thread stuck in
`Node.destroy_when_not_in_use`, spin already finished, every output published). Such a hang holds
the GIL, so neither a Python thread nor a Python signal handler can end it. Both halves of the
deadline are therefore native:
- faulthandler's watchdog (a C thread) writes every thread's Python stack to stderr;
- a POSIX timer with SIGEV_THREAD calls libc `_exit(exit_code)` in a fresh native thread, so the
  process ends with the exit code of its run (the node's work was done before the teardown began)
  instead of faulthandler's fixed code 1.

Where the POSIX timer is not available the deadline falls back to faulthandler's own exit (code 1).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import faulthandler
import sys

_CLOCK_MONOTONIC = 1
_SIGEV_THREAD = 2
_EXIT_AFTER_DUMP_S = 0.2
"""Time the stack dump gets before the process exits, seconds."""


class _SigevThread(ctypes.Structure):
    _fields_ = [("function", ctypes.c_void_p), ("attribute", ctypes.c_void_p)]


class _SigevUnion(ctypes.Union):
    _fields_ = [("pad", ctypes.c_int * 12), ("thread", _SigevThread)]


class _SigEvent(ctypes.Structure):
    """Linux `struct sigevent` (64 bytes): sigval, signo, notify, then the notify union."""

    _fields_ = [
        ("value", ctypes.c_void_p),
        ("signo", ctypes.c_int),
        ("notify", ctypes.c_int),
        ("un", _SigevUnion),
    ]


class _Timespec(ctypes.Structure):
    _fields_ = [("sec", ctypes.c_long), ("nsec", ctypes.c_long)]


class _Itimerspec(ctypes.Structure):
    _fields_ = [("interval", _Timespec), ("value", _Timespec)]


def _libc_with_timers():
    """The C library that has timer_create (libc since glibc 2.34, librt before), or None."""
    names = [None, ctypes.util.find_library("rt")]
    for name in names:
        try:
            lib = ctypes.CDLL(name, use_errno=True)
        except OSError:
            continue
        if hasattr(lib, "timer_create") and hasattr(lib, "_exit"):
            return lib
    return None


class _NativeExitTimer:
    """A one-shot POSIX timer whose expiry calls `_exit(exit_code)` on a native thread."""

    def __init__(self, libc, delay_s: float, exit_code: int) -> None:
        self._libc = libc
        self._timer = ctypes.c_void_p()
        event = _SigEvent()
        event.notify = _SIGEV_THREAD
        event.value = exit_code  # union sigval: _exit reads it as its int argument
        event.un.thread.function = ctypes.cast(libc._exit, ctypes.c_void_p).value
        if libc.timer_create(_CLOCK_MONOTONIC, ctypes.byref(event), ctypes.byref(self._timer)):
            raise OSError(ctypes.get_errno(), "timer_create failed")
        spec = _Itimerspec()
        spec.value.sec = int(delay_s)
        spec.value.nsec = int((delay_s - int(delay_s)) * 1e9)
        if libc.timer_settime(self._timer, 0, ctypes.byref(spec), None):
            self.cancel()
            raise OSError(ctypes.get_errno(), "timer_settime failed")

    def cancel(self) -> None:
        if self._timer:
            self._libc.timer_delete(self._timer)
            self._timer = ctypes.c_void_p()


class TeardownDeadline:
    """Context manager: if the block runs longer than `timeout_s`, dump stacks and `_exit`.

    Args:
        timeout_s: longest the block may take, seconds.
        exit_code: the process exit code used when the deadline fires.
    """

    def __init__(self, *, timeout_s: float, exit_code: int) -> None:
        self.timeout_s = float(timeout_s)
        self.exit_code = int(exit_code)
        self._timer: _NativeExitTimer | None = None

    def __enter__(self) -> TeardownDeadline:
        # _exit skips Python's buffers: what the node printed must be out before the deadline.
        sys.stdout.flush()
        sys.stderr.flush()
        libc = _libc_with_timers()
        if libc is not None:
            try:
                self._timer = _NativeExitTimer(libc, self.timeout_s + _EXIT_AFTER_DUMP_S, self.exit_code)
            except OSError:
                self._timer = None
        faulthandler.dump_traceback_later(self.timeout_s, exit=self._timer is None)
        return self

    def __exit__(self, *_exc) -> None:
        faulthandler.cancel_dump_traceback_later()
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None
