"""``abgs bench --sweep``: the sweep's throughput on this machine.

Runs the first ``runs`` samples of a SPEC (default config/sweeps/monte_carlo_abs.yaml,
the 10^4-run Monte Carlo of straight ABS stops) with ``jobs`` local workers into a
temporary directory and reports runs per second, the time the whole SPEC would take
at that rate, and the share of a run's time spent outside the stepping loop
(configuration, plant and controller set-up, driver, metrics, oracle): from the
sweep's own timings.parquet.
"""

from __future__ import annotations

import contextlib
import io
import os
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from ..model.params import default_config_dir

DEFAULT_SPEC = "sweeps/monte_carlo_abs.yaml"


def default_spec() -> Path:
    return default_config_dir() / DEFAULT_SPEC


def measure_sweep(spec_path: Path | None = None, runs: int = 200, jobs: int | None = None) -> dict:
    """Sweep the first ``runs`` samples of the SPEC; returns the figures."""
    import numpy as np
    import pyarrow.parquet as pq

    from .command import sweep
    from .spec import load_spec
    from .spec import runs as planned_runs

    spec = load_spec(spec_path or default_spec())
    full = planned_runs(spec)
    spec = replace(spec, samples=min(spec.samples, runs)) if spec.random else spec
    planned = planned_runs(spec)[:runs]
    jobs = jobs or os.cpu_count() or 1
    with tempfile.TemporaryDirectory(prefix="abgs-bench-sweep-") as tmp:
        start = time.perf_counter()
        with contextlib.redirect_stdout(io.StringIO()):
            sweep(spec, planned, Path(tmp), jobs, None)
        elapsed = time.perf_counter() - start
        timings = pq.read_table(Path(tmp) / "timings.parquet").to_pydict()
    stepping = np.array(timings["wall_time_s"], dtype=float)
    total = np.array(timings["run_time_s"], dtype=float)
    rate = len(planned) / elapsed
    return {
        "spec": str(spec.path),
        "runs": len(planned),
        "jobs": jobs,
        "elapsed_s": elapsed,
        "runs_per_s": rate,
        "full_spec_runs": len(full),
        "full_spec_estimate_s": len(full) / rate,
        "outside_stepping_share": float(1.0 - np.nansum(stepping) / np.nansum(total)),
        "mean_run_s": float(np.nanmean(total)),
    }


def report(figures: dict) -> str:
    return "\n".join(
        [
            f"sweep: {figures['runs']} runs of {figures['spec']} on {figures['jobs']} job(s) "
            f"in {figures['elapsed_s']:.1f} s",
            f"  runs per second                  {figures['runs_per_s']:9.2f}",
            f"  mean run (worker)                {figures['mean_run_s']:9.3f} s",
            f"  outside the stepping loop        {100 * figures['outside_stepping_share']:9.1f} %",
            f"  the whole SPEC ({figures['full_spec_runs']} runs) at this rate "
            f"{figures['full_spec_estimate_s'] / 60:6.1f} min",
        ]
    )
