"""One run of a sweep or a comparison, in whatever process runs it.

A :class:`Task` names the run (scenario, mode, the values it sets) and the base
configuration it sets them on, by digest: the base itself (config/*.yaml, parameter
files and fixed overrides, merged) reaches each worker once, from the parent
(:func:`install_base`: a pool's initializer, a Dask worker's scattered copy), so every
machine runs the very parameters the parent loaded and no run rereads the YAML.
:func:`execute` builds the run's configuration (checked as every configuration is),
runs :func:`abgs_ros.cli.run_one` (simulation, metrics, and a run directory when the
task has one) and returns its metrics, or its error as one line: a failed run never
raises, so it never stops the others.  The numba kernels are compiled (or loaded from
the cache) once per process, by the first run.
"""

from __future__ import annotations

import os
import socket
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..cliargs import DEFAULT_LAYOUT
from ..errors import AbgsError, RunFailed, io_error
from ..exit_status import FAILED
from .spec import digest

#: the metrics that measure the machine, not the run: kept out of the results table
#: (which is then the same bit for bit however the runs were spread), in timings.parquet
TIMING_KEYS = ("wall_time_s", "real_time_factor")


@dataclass(frozen=True)
class Task:
    index: int  # position in the caller's list
    key: str  # the run's key (spec.run_key), or any label
    scenario: str
    mode: str
    overrides: tuple[tuple[str, Any], ...]
    base: str  # digest of the base configuration (install_base)
    out: str | None = None  # a run directory for metrics.json and the series, or none
    engine: str = "inprocess"
    layout: str = DEFAULT_LAYOUT


_BASES: dict[str, dict] = {}  # the base configurations this process has, by digest


def install_base(base: dict) -> str:
    """Keep ``base`` (a flat configuration) for the tasks that name its digest."""
    name = digest(base)
    _BASES[name] = dict(base)
    return name


def init_pool_worker(base: dict) -> None:
    """A pool worker's initializer: the shutdown rules of every abgs pool, and the base."""
    from .. import shutdown

    shutdown.worker_init()
    install_base(base)


def execute(task: Task, base: dict | None = None) -> dict:
    """Run ``task``; ``base``: its base configuration when this process may not have it
    yet (Dask).  Returns {index, key, metrics or None, error, exit_status, run_time_s,
    worker}."""
    start = time.perf_counter()
    if base is not None and task.base not in _BASES:
        install_base(base)
    metrics, error, status, io = None, None, 0, False
    try:
        metrics = _run(task)
    except AbgsError as exc:
        error, status = _one_line(exc), exc.exit_status
        io = isinstance(exc, RunFailed) and isinstance(exc.__context__, OSError)
    except OSError as exc:  # a read or write no caller named: its path and cause
        error, status, io = _one_line(io_error(exc)), FAILED, True
    except Exception as exc:  # noqa: BLE001 - any failure of one run is that run's row
        error, status = f"{type(exc).__name__}: {_one_line(exc)}", FAILED
    return {
        "index": task.index,
        "key": task.key,
        "metrics": metrics,
        "error": error,
        "exit_status": status,
        "io_error": io,
        "run_time_s": time.perf_counter() - start,
        "worker": f"{socket.gethostname()}:{os.getpid()}",
    }


def _run(task: Task) -> dict:
    from ..cli import run_one
    from ..model.params import load_config, with_overrides

    if task.base not in _BASES:
        raise AbgsError("this worker was given no base configuration (install_base)")
    config = load_config(flat=with_overrides(_BASES[task.base], task.overrides))
    out = Path(task.out) if task.out is not None else None
    return run_one(
        config,
        task.scenario,
        task.mode,
        task.engine,
        out,
        write_series=task.engine == "inprocess",
        layout=task.layout,
    )


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def failed_result(task: Task, error: str) -> dict:
    """The result of a task whose worker could not return one (it died)."""
    return {
        "index": task.index,
        "key": task.key,
        "metrics": None,
        "error": error,
        "exit_status": FAILED,
        "io_error": False,
        "run_time_s": None,
        "worker": None,
    }


def scalars(metrics: dict, prefix: str = "") -> dict[str, Any]:
    """Every scalar of a metrics dict under one flat name: nested dicts as ``a.b``,
    per-wheel lists as ``name_fl`` ... ``name_rr``, other lists by index; lists of
    mappings (fallbacks) by their count."""
    out: dict[str, Any] = {}
    for name, value in metrics.items():
        key = f"{prefix}{name}"
        if isinstance(value, dict):
            out.update(scalars(value, key + "."))
        elif isinstance(value, list) and any(isinstance(v, dict) for v in value):
            out[f"{key}_count"] = len(value)
        elif isinstance(value, list):
            names = ("fl", "fr", "rl", "rr") if len(value) == 4 else range(len(value))
            out.update({f"{key}_{w}": v for w, v in zip(names, value, strict=True)})
        else:
            out[key] = value
    return out
