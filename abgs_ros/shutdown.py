"""Signals: stop once, cleanly, whatever arrives and however often.

:func:`install` turns the first SIGINT, SIGTERM or SIGHUP into
:class:`~abgs_ros.errors.Interrupted` raised in the main thread; every later one is
noted and otherwise ignored, so a second Ctrl-C cannot cut the clean-up short (the
clean-up itself is bounded in time).  :func:`die_with_parent` is a ``preexec_fn``
that makes a child process receive SIGTERM when its parent dies, even by SIGKILL,
so no node outlives the command that started it.

A signal can land while Python runs a finaliser (``__del__``, a weakref callback,
which rclpy's handles have); the exception raised there is not propagated but
handed to ``sys.unraisablehook``.  :func:`install` hooks that: an Interrupted
swallowed so is kept (no traceback printed) and raised by the next :func:`check`,
which every stepping and waiting loop calls, so no stop signal is lost and a run
never steps on to its end (exit 0) after being told to stop.  It also arms
:data:`STACK_DUMP_SIGNAL`: ``kill -USR1 PID`` makes a process that hangs print every
thread's stack to its stderr (a node's log) and carry on.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import faulthandler
import os
import signal
import sys
from typing import Any

from .errors import Interrupted

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: every thread's stack to stderr, and carry on (the launcher sends it to the nodes
#: still running when a graph run misses its deadline)
STACK_DUMP_SIGNAL = signal.SIGUSR1
_PR_SET_PDEATHSIG = 1

_state: dict[str, Any] = {
    "first": None,
    "label": "",
    "defer": 0,
    "pending": False,
    "saved": None,
    "swallowed": False,
    "saved_hook": None,
}


def _unraisable(unraisable) -> None:
    if isinstance(unraisable.exc_value, Interrupted):
        _state["swallowed"] = True  # raised by the next check(); nothing to print
        return
    (_state["saved_hook"] or sys.__unraisablehook__)(unraisable)


def check() -> None:
    """Raise the Interrupted that a finaliser swallowed, if one did (cheap: a loop's
    every step calls it)."""
    if _state["swallowed"]:
        _state["swallowed"] = False
        if _state["defer"]:
            _state["pending"] = True  # in a critical section: raised when it ends
            return
        raise Interrupted(_state["first"])


def _handler(signum, _frame):
    if _state["first"] is not None:
        return  # already stopping: the clean-up under way is bounded, let it finish quietly
    _state["first"] = signum
    if _state["defer"]:
        _state["pending"] = True  # raised when the critical section ends
        return
    raise Interrupted(signum)


def install(label: str = "abgs", defer: bool = False) -> None:
    """Raise Interrupted on the first stop signal, ignore the rest (main thread only).

    With ``defer`` the first signal is only noted until a later ``install()`` (used
    while a program imports, where an exception would surface as a traceback); a
    signal noted then is raised by that ``install()``."""
    noted = _state["first"] if _state["defer"] and _state["pending"] else None
    _state.update(first=None, label=label, defer=1 if defer else 0, pending=False, swallowed=False)
    if _state["saved"] is None:  # what restore() puts back (pytest's own, for one)
        _state["saved"] = {sig: signal.getsignal(sig) for sig in STOP_SIGNALS}
        _state["saved_hook"] = sys.unraisablehook
    sys.unraisablehook = _unraisable
    for sig in STOP_SIGNALS:
        signal.signal(sig, _handler)
    with contextlib.suppress(ValueError, OSError):  # no usable stderr: no dumps
        faulthandler.register(STACK_DUMP_SIGNAL, all_threads=True)
    if noted is not None and not defer:
        _state["first"] = noted
        raise Interrupted(noted)


@contextlib.contextmanager
def deferred():
    """A critical section (a bag chunk being written): a stop signal that arrives
    inside it is raised when it ends, never in the middle."""
    _state["defer"] += 1
    try:
        yield
    finally:
        _state["defer"] -= 1
        if not _state["defer"] and _state["pending"]:
            _state["pending"] = False
            raise Interrupted(_state["first"])


def behind(exc: BaseException) -> BaseException:
    """``exc``, or the stop behind it: after a stop signal, any error is the Interrupted
    a library made its own (pybind11 reports one raised in a module's init, ``import
    rclpy`` say, as ImportError), and the command stops with the signal's status."""
    if _state["first"] is not None and isinstance(exc, Exception):
        return Interrupted(_state["first"])
    return exc


def ignore_further() -> None:
    """From now on every stop signal is ignored (the shutdown is under way).  Ignored
    by the kernel, not by a Python handler: Python puts its own handlers back to the
    default while the interpreter finalizes, and a second Ctrl-C arriving then would
    kill the exit (status -2 instead of 130)."""
    if _state["first"] is None:
        _state["first"] = int(signal.SIGINT)
    _state["swallowed"] = False  # the stop it would raise is the one under way
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)


def received() -> int | None:
    """The first stop signal received since :func:`install`, or None."""
    return _state["first"]


def restore() -> None:
    """Put back the handlers that were there before the first :func:`install`."""
    saved = _state["saved"] or {}
    for sig in STOP_SIGNALS:
        previous = saved.get(sig)
        signal.signal(sig, previous if previous is not None else signal.SIG_DFL)
    if _state["saved"] is not None:
        sys.unraisablehook = _state["saved_hook"] or sys.__unraisablehook__
    _state.update(saved=None, defer=0, pending=False, swallowed=False, saved_hook=None)


def die_with_parent(sig: int = signal.SIGTERM) -> None:
    """In a child (``preexec_fn``): receive ``sig`` when the parent thread dies (Linux)."""
    if not sys.platform.startswith("linux"):
        return
    libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    libc.prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0)
    # the parent may have died between fork and prctl: then we were re-parented already
    if os.getppid() == 1:
        os.kill(os.getpid(), sig)


def worker_init() -> None:
    """Initializer of pool workers: die with the parent; a terminal's Ctrl-C or hang-up
    reaches the whole process group, and is the parent's to handle; SIGTERM (what
    Pool.terminate sends) ends a worker at once."""
    die_with_parent(signal.SIGKILL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
