"""Where numba keeps the compiled kernels, and whether it holds all of them.

Plain ``os`` and ``hashlib``, no numba: a process that only starts the graph's nodes
(``abgs run --engine graph``) can look without importing it (half a second).
Importing this module chooses the cache directory, ``NUMBA_CACHE_DIR``, unless it is
set: numba reads it when it is first imported.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

#: the modules whose functions are compiled (and may call each other), and model/layout.py,
#: which generates the index constants that numba freezes into them
KERNEL_SOURCES = (
    "jit.py",
    "model/layout.py",
    "model/tyre.py",
    "model/kernel.py",
    "model/actuator.py",
    "control/pid.py",
    "control/estimator.py",
    "control/tuning.py",
    "control/wheel_speed_filter.py",
    "control/slip_kernel.py",
    "model/sensors.py",
    "control/speed_estimator.py",
    "sim/oracle.py",
    "sim/metrics.py",
)


def _sources_digest() -> str:
    """A hash of every kernel source: numba keys a cached function on its own file
    only, so a kernel that calls into another module would otherwise keep running the
    callee's old code after an edit."""
    root = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for name in KERNEL_SOURCES:
        digest.update(name.encode() + b"\0" + (root / name).read_bytes())
    return digest.hexdigest()[:16]


def _cache_dir() -> Path:
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "abgs_ros" / f"numba-{_sources_digest()}"


def _marker() -> Path | None:
    """The file :func:`mark_complete` leaves in the cache: named after the sources, so
    that it says nothing of a directory the user named (``NUMBA_CACHE_DIR``) once a
    kernel source has changed."""
    directory = os.environ.get("NUMBA_CACHE_DIR")
    return Path(directory) / f"abgs-all-kernels-{_sources_digest()}" if directory else None


def cache_complete() -> bool:
    """Every kernel of these sources is in the cache (compile_all ran to its end)."""
    marker = _marker()
    return marker is not None and marker.is_file()


def mark_complete() -> None:
    marker = _marker()
    if marker is not None:
        try:
            marker.touch()
        except OSError:  # a read-only cache: the next run compiles (or loads) again
            pass


if "NUMBA_CACHE_DIR" not in os.environ:  # read by numba when it is first imported
    try:
        _dir = _cache_dir()
        _dir.mkdir(parents=True, exist_ok=True)
        os.environ["NUMBA_CACHE_DIR"] = str(_dir)
    except OSError:  # no writable cache home: numba's own default (next to the sources)
        pass
