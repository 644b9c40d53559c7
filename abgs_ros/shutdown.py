"""Signals: stop once, cleanly, whatever arrives and however often.

:func:`install` turns the first SIGINT, SIGTERM or SIGHUP into
:class:`~abgs_ros.errors.Interrupted` raised in the main thread; every later one is
noted and otherwise ignored, so a second Ctrl-C cannot cut the clean-up short (the
clean-up itself is bounded in time).  :func:`die_with_parent` is a ``preexec_fn``
that makes a child process receive SIGTERM when its parent dies, even by SIGKILL,
so no node outlives the command that started it.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import sys

from .errors import Interrupted

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
_PR_SET_PDEATHSIG = 1

_state = {"first": None, "label": ""}


def _handler(signum, _frame):
    if _state["first"] is None:
        _state["first"] = signum
        raise Interrupted(signum)
    # already stopping: the clean-up under way is bounded, let it finish quietly


def install(label: str = "abgs") -> None:
    """Raise Interrupted on the first stop signal, ignore the rest (main thread only)."""
    _state["first"] = None
    _state["label"] = label
    for sig in STOP_SIGNALS:
        signal.signal(sig, _handler)


def ignore_further() -> None:
    """From now on every stop signal is ignored (the shutdown is under way)."""
    if _state["first"] is None:
        _state["first"] = signal.SIGINT
    for sig in STOP_SIGNALS:
        signal.signal(sig, _handler)


def received() -> int | None:
    """The first stop signal received since :func:`install`, or None."""
    return _state["first"]


def restore() -> None:
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_DFL)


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
