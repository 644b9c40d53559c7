"""A process's last word: once its work is done, its DDS teardown may not keep it alive.

Destroying an rclpy node destroys its DDS participant, and Fast DDS (3.2, Kilted's)
can deadlock there: ``rmw_destroy_node`` spins in ``DomainParticipant::set_listener``
while a discovery thread, told that another participant just left (the graph's other
nodes end at the same moment), waits in that listener for a mutex the spinning
thread holds.  Seen here: a plant that had finished its run spun at 100 % of a core
for ten minutes, holding Python's interpreter lock, so no Python thread or signal
handler could end it, and ignoring SIGTERM (its shutdown was under way).

:func:`exit_deadline` arms a timer below Python: if the block has not finished within
its time, every thread's stack goes to stderr (the node's log says where it hung) and,
half a second later, a thread of the C library's own ends the process with the status
the block was given (``_exit``: the run's outputs were complete before the teardown
began).  Leaving the block in time disarms both.  Linux only; elsewhere it only dumps.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import faulthandler
import sys

#: wall time a process's teardown may take once its work is done [s]
TEARDOWN_TIMEOUT_S = 10.0
_CLOCK_MONOTONIC = 1
_SIGEV_THREAD = 2


class _Sigevent(ctypes.Structure):
    """glibc's struct sigevent (64 bytes) with SIGEV_THREAD's function and attributes."""

    _fields_ = [
        ("sigev_value", ctypes.c_void_p),  # handed to the function: the exit status
        ("sigev_signo", ctypes.c_int),
        ("sigev_notify", ctypes.c_int),
        ("sigev_notify_function", ctypes.c_void_p),
        ("sigev_notify_attributes", ctypes.c_void_p),
        ("_pad", ctypes.c_byte * 32),
    ]


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


class _Itimerspec(ctypes.Structure):
    _fields_ = [("it_interval", _Timespec), ("it_value", _Timespec)]


def _arm_exit(seconds: float, status: int):
    """A POSIX timer whose expiry calls ``_exit(status)`` on a C library thread; its
    handle (for timer_delete), or None where that cannot be made."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        event = _Sigevent()
        # SIGEV_THREAD calls function(union sigval): the union arrives as _exit's int
        event.sigev_value = ctypes.c_void_p(status & 0xFF)
        event.sigev_notify = _SIGEV_THREAD
        event.sigev_notify_function = ctypes.cast(libc._exit, ctypes.c_void_p).value
        timer = ctypes.c_void_p()
        if libc.timer_create(_CLOCK_MONOTONIC, ctypes.byref(event), ctypes.byref(timer)):
            return None
        whole = int(seconds)
        due = _Itimerspec(_Timespec(0, 0), _Timespec(whole, int((seconds - whole) * 1e9)))
        if libc.timer_settime(timer, 0, ctypes.byref(due), None):
            libc.timer_delete(timer)
            return None
        return libc, timer
    except (OSError, AttributeError):
        return None


@contextlib.contextmanager
def exit_deadline(status: int, seconds: float | None = None):
    """Within ``seconds`` (default :data:`TEARDOWN_TIMEOUT_S`) the block ends, or the
    process does, with ``status``."""
    if seconds is None:
        seconds = TEARDOWN_TIMEOUT_S
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()  # _exit writes no Python buffer out
    dumping = False
    with contextlib.suppress(ValueError, OSError, RuntimeError):  # no usable stderr
        faulthandler.dump_traceback_later(seconds, exit=False)
        dumping = True
    armed = _arm_exit(seconds + 0.5, status)
    try:
        yield
    finally:
        if armed is not None:
            libc, timer = armed
            libc.timer_delete(timer)
        if dumping:
            faulthandler.cancel_dump_traceback_later()
