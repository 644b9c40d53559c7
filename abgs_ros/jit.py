"""``njit``: numba's compiler for the per-step numerics, or plain Python without it.

The plant's equations (:mod:`abgs_ros.model.kernel`) and the slip controller's surface
fit (:mod:`abgs_ros.control.estimator`) run once or more per 1 ms control period; the
lockstep leaves them microseconds, which interpreted Python cannot give.  numba is a
performance dependency, not a correctness one: with ``ABGS_NO_JIT=1`` (or numba not
installed) the same functions run interpreted, much slower, with the same equations.
Compiled code is cached next to the sources (numba's ``cache=True``; numba falls back
to a per-user cache where that is not writable).
"""
from __future__ import annotations

import os


def _interpreted(*args, **kwargs):
    if args and callable(args[0]):
        return args[0]
    return lambda function: function


try:
    if os.environ.get("ABGS_NO_JIT"):
        raise ImportError("ABGS_NO_JIT is set")
    from numba import njit
    JIT = True
except ImportError:  # pragma: no cover - exercised with ABGS_NO_JIT=1
    njit = _interpreted
    JIT = False

__all__ = ["JIT", "njit"]
