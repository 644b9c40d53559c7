"""Bounded memory: reading a long run's bag and computing its metrics (what the recorder
does after a run) grows with the time series, not with the bag's messages.

A 10 s and a 60 s run (no braking, so the car rolls to the time limit) are written as
graph bags; a fresh process per bag measures its peak RSS (ru_maxrss) before and after
series_from_bag + compute_metrics.  The time series is 52 float64 columns at 1000 steps
per simulated second, 416 kB/s; the growth of the increment between the two bags per
simulated second must stay within a small multiple of that.  Decoding every message
into objects first (what the reader did before) grew about 10 MB/s.  The peak is the
process's VmHWM (ru_maxrss where there is no /proc): on Linux ru_maxrss survives
execve, and a child of the pytest process would inherit its peak.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from abgs_ros.io.runbag import write_run_bag
from abgs_ros.model.params import load_config
from abgs_ros.sim.engine import run_inprocess
from abgs_ros.sim.timeseries import COLUMNS

ROOT = Path(__file__).resolve().parents[1]
SERIES_BYTES_PER_S = len(COLUMNS) * 8 * 1000  # 416 kB per simulated second
#: a short and a long run [s]: the growth between them is per simulated second
DURATIONS_S = (10.0, 60.0)
FACTOR = 4  # the reader's per-topic arrays, the series, the metrics' temporaries

_MEASURE = textwrap.dedent("""
    import json, resource, sys, time
    from pathlib import Path
    from abgs_ros.io.bag_series import series_from_bag
    from abgs_ros.model.params import load_config
    from abgs_ros.sim.metrics import compute_metrics

    def peak_kb():
        # VmHWM: the peak RSS of this program only; Linux carries ru_maxrss over execve, so
        # a child forked from a big pytest process would start with the parent's peak
        try:
            with open("/proc/self/status") as status:
                return next(int(l.split()[1]) for l in status if l.startswith("VmHWM:"))
        except (OSError, StopIteration):
            return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss

    bag, duration = Path(sys.argv[1]), sys.argv[2]
    config = load_config(overrides={"scenarios.straight_dry.duration_s": float(duration),
                                    "scenarios.straight_dry.brake_request_nm": 0.0})
    before = peak_kb()
    start = time.perf_counter()
    series = series_from_bag(bag, config)
    metrics = compute_metrics(config, "straight_dry", "integrated", "graph", series, 1.0)
    after = peak_kb()
    print(json.dumps({"steps": len(series), "metrics_steps": metrics["steps"],
                      "increment_kb": after - before, "seconds": time.perf_counter() - start}))
""")


def _config(duration: float):
    return load_config(
        overrides={
            "scenarios.straight_dry.duration_s": duration,
            "scenarios.straight_dry.brake_request_nm": 0.0,
        }
    )


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    out = {}
    for duration in DURATIONS_S:
        config = _config(duration)
        result = run_inprocess(config, "straight_dry", "integrated")
        directory = tmp_path_factory.mktemp("memory") / f"run{duration:.0f}"
        write_run_bag(
            result.series, directory, config.sim.control_period_s, "straight_dry", "integrated"
        )
        out[duration] = (directory, len(result.series))
    return out


def _measure(bag: Path, duration: float) -> dict:
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])
    )
    proc = subprocess.run(
        [sys.executable, "-c", _MEASURE, str(bag), str(duration)],
        env=env,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_reading_a_long_bag_grows_with_the_series_not_the_messages(bags):
    short, long_ = (_measure(bags[d][0], d) for d in DURATIONS_S)
    for got, duration in zip((short, long_), DURATIONS_S):
        assert got["steps"] == got["metrics_steps"] == bags[duration][1]
        assert got["steps"] == round(duration * 1000) + 1  # the whole bag was read
    span_s = DURATIONS_S[1] - DURATIONS_S[0]
    per_second = (long_["increment_kb"] - short["increment_kb"]) * 1024 / span_s
    bound = FACTOR * SERIES_BYTES_PER_S
    assert per_second < bound, (
        f"{per_second / 1e6:.2f} MB per simulated second (bound "
        f"{bound / 1e6:.2f}): {short}, {long_}"
    )
    # and absolutely: a long run's metrics phase stays far below the 2 GB a 200 s run took
    assert long_["increment_kb"] * 1024 < DURATIONS_S[1] * FACTOR * SERIES_BYTES_PER_S
