"""``njit``: numba's compiler for the per-step numerics, or plain Python without it.

The plant's equations (:mod:`abgs_ros.model.kernel`) and the slip controller's surface
fit (:mod:`abgs_ros.control.estimator`) run once or more per 1 ms control period; the
lockstep leaves them microseconds, which interpreted Python cannot give.  numba is a
performance dependency, not a correctness one: with ``ABGS_NO_JIT=1`` (or numba not
installed) the same functions run interpreted, much slower, with the same equations.
Compiled code is cached (numba's ``cache=True``) in a directory named after a hash of
every kernel source file, ``$XDG_CACHE_HOME/abgs_ros/numba-<hash>`` (``~/.cache`` by
default): numba keys a cached function on its own file only, so a kernel that calls
into another module would otherwise keep running the callee's old code after an edit.
Set ``NUMBA_CACHE_DIR`` to choose the directory yourself.
"""

from __future__ import annotations

import math
import os

# importing jit_cache chooses the cache directory (NUMBA_CACHE_DIR) before numba below;
# KERNEL_SOURCES is there too, and named here (jit.KERNEL_SOURCES) as before
from .jit_cache import KERNEL_SOURCES, cache_complete, mark_complete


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


def _c_hypot():
    """The C library's hypot, which numba's compiled ``math.hypot`` is: CPython's own
    ``math.hypot`` (3.10 on) rounds differently in about 0.5 % of cases, so kernels run
    interpreted would drift an ulp from compiled ones wherever a lateral slip or
    velocity is not 0.  CPython's when there is no C library to load."""
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("m")
    try:
        function = ctypes.CDLL(name).hypot if name else None
    except OSError:
        function = None
    if function is None:
        return math.hypot
    function.restype = ctypes.c_double
    function.argtypes = [ctypes.c_double, ctypes.c_double]
    return function


#: the kernels' hypot: ``math.hypot`` compiled, the same C function interpreted
hypot = math.hypot if JIT else _c_hypot()

__all__ = ["JIT", "KERNEL_SOURCES", "hypot", "njit"]


def ensure_compiled(report=None) -> None:
    """Compile (or load) every kernel up front; ``report(text)`` is told before a cold
    compile, which takes seconds (after an install or an edit of a kernel source)."""
    global _compiled
    if not JIT or _compiled:
        return
    if report is not None and not cache_complete():
        report("compiling the numba kernels (once after an install or an edit; some seconds) ...")
    compile_all()
    _compiled = True


_compiled = False  # ensure_compiled() has run in this process


def compile_all() -> float:
    """Compile every kernel into numba's cache now; returns the seconds it took."""
    import time
    from dataclasses import replace

    from .model.params import load_config
    from .model.sensors import SensorSuite
    from .model.vehicle import Road, VehicleModel
    from .sim.engine import make_controllers
    from .sim.oracle import oracle_stop

    start = time.perf_counter()
    config = load_config()
    scenario = config.scenario("straight_dry")
    VehicleModel(config, Road.for_scenario(config, scenario))
    # the sensors' step runs (and compiles) with realistic sensing only
    SensorSuite(replace(config, sensing=replace(config.sensing, model="realistic")))
    # both controllers, with the slip kernels
    make_controllers(config, "straight_dry", "integrated", 0.0)
    oracle_stop(config, scenario, time_step_s=0.1)
    mark_complete()
    return time.perf_counter() - start


if __name__ == "__main__":
    if not JIT:
        print(
            "abgs_ros.jit: numba not in use (ABGS_NO_JIT set or numba missing); nothing to compile"
        )
    else:
        print(f"abgs_ros.jit: kernels compiled and cached in {compile_all():.1f} s")
