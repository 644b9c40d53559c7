"""abgs sweep and abgs compare under faults: repeated values, a killed pool worker, a
full disk, a SPEC that now keeps series, a stop half-way through an extended sweep, a
stop signal while compacting, a stopped comparison over an earlier one; bad
--scheduler and --out.  Each test fails on the code before its fix.

The runs are short (4 m/s, the brakes on at 0.05 s): a few hundred steps each.
"""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")

from abgs_ros.cli import main
from abgs_ros.errors import Interrupted
from abgs_ros.sweep import spec as sweep_spec
from abgs_ros.sweep import worker as sweep_worker

HEAD = """\
scenarios: [straight_dry]
modes: [abs]
seed: 7
set:
  scenarios.straight_dry.duration_s: 10.0
  scenarios.straight_dry.brake_onset_s: 0.05
  scenarios.straight_dry.initial_speed_mps: 4.0
"""


def write_spec(tmp_path: Path, text: str, name: str = "spec.yaml") -> Path:
    path = tmp_path / name
    path.write_text(HEAD + text)
    return path


def sampled(samples: int, extra: str = "") -> str:
    return f"samples: {samples}\nrandom:\n  vehicle.mass_kg: {{uniform: [1200.0, 2200.0]}}\n{extra}"


def rows(out: Path) -> list[dict]:
    return pq.read_table(out / "results.parquet").to_pylist()


def last_error(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert err, "no error line"
    return err[-1]


# ----------------------------------------------------------------- D1: repeats
@pytest.mark.parametrize(
    "distribution",
    ["{integers: [1500, 1501]}", "{choice: [1500.0, 1500.0, 1600.0]}"],
    ids=["integers", "choice"],
)
def test_samples_that_draw_the_same_values_are_each_a_row(tmp_path, capsys, distribution):
    spec = write_spec(tmp_path, f"samples: 6\nrandom:\n  vehicle.mass_kg: {distribution}\n")
    planned = sweep_spec.runs(sweep_spec.load_spec(spec))
    assert len({r.key for r in planned}) == len(planned) == 6  # one key per sample
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--jobs", "1"]) == 0
    table = rows(out)
    assert sorted(r["sample"] for r in table) == list(range(6))
    assert len({r["vehicle.mass_kg"] for r in table}) < 6  # values did repeat
    capsys.readouterr()
    assert main(["sweep", str(spec), "--out", str(out), "--dry-run"]) == 0
    assert "6 already in" in capsys.readouterr().out  # --dry-run agrees: nothing left to run
    assert main(["sweep", str(spec), "--out", str(out), "--jobs", "1"]) == 0  # and a rerun


@pytest.mark.parametrize("dry_run", [False, True], ids=["sweep", "dry-run"])
def test_a_grid_value_listed_twice_is_refused_before_any_run(tmp_path, capsys, dry_run):
    spec = write_spec(tmp_path, "grid: {vehicle.mass_kg: [1500.0, 1600.0, 1500]}\n")
    out = tmp_path / "out"
    command = ["sweep", str(spec), "--out", str(out)] + (["--dry-run"] if dry_run else [])
    assert main(command) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "grid.vehicle.mass_kg" in err[0] and "twice" in err[0], err
    assert not out.exists()


# ------------------------------------------------------- D4: a worker killed
def _children(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(p) for p in path.read_text().split()] if path.exists() else []


def test_a_killed_pool_worker_makes_its_run_a_failed_row_and_the_sweep_ends(tmp_path):
    """kill -9 of one of --jobs 2's workers mid-sweep: its run is a failed row naming
    the death, the others run (a fresh worker takes its place), exit 1; no hang."""
    spec = write_spec(tmp_path, sampled(120))
    out = tmp_path / "out"
    command = [sys.executable, "-m", "abgs_ros.cli", "sweep", str(spec), "--out", str(out)]
    env = {**os.environ, "CI": "true"}
    proc = subprocess.Popen([*command, "--jobs", "2"], env=env, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not list((out / "parts").glob("part-*.parquet")) and time.monotonic() < deadline:
            assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
            time.sleep(0.02)
        workers = _children(proc.pid)
        assert len(workers) == 2, workers
        os.kill(workers[0], signal.SIGKILL)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 1, err
    assert "1 of 120 runs failed" in err.strip().splitlines()[-1], err
    table = rows(out)
    assert len(table) == 120
    failed = [r for r in table if r["status"] != "ok"]
    assert len(failed) == 1
    assert f"pid {workers[0]}" in failed[0]["error"] and "SIGKILL" in failed[0]["error"]


# ------------------------------------------------------------ D5: a full disk
def _disk_full(self, path):
    from abgs_ros.outputs import write_atomic

    def write(temp):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(temp))

    write_atomic(Path(path), write)


def test_a_full_disk_while_a_run_writes_is_the_sweeps_failure_and_a_resume_reruns(
    tmp_path, capsys, monkeypatch
):
    from abgs_ros.sim.timeseries import TimeSeries

    spec = write_spec(tmp_path, sampled(3, "keep_series: true\n"))
    out = tmp_path / "out"
    monkeypatch.setattr(TimeSeries, "write_csv", _disk_full)
    assert main(["sweep", str(spec), "--out", str(out), "--jobs", "1"]) == 1
    line = last_error(capsys)
    assert "No space left on device" in line and "timeseries.csv" in line, line
    assert not (out / "results.parquet").exists()
    assert not list((out / "parts").glob("part-*.parquet"))  # the run is not stored as done
    monkeypatch.undo()
    assert main(["sweep", str(spec), "--out", str(out), "--jobs", "1"]) == 0
    assert "3 run now, 0 before" in capsys.readouterr().out
    for row in rows(out):
        assert row["status"] == "ok"
        assert (out / "series" / row["key"] / "timeseries.csv").is_file()


# ------------------------------------------------- D6: keep_series added later
def test_a_resume_that_now_keeps_series_writes_them(tmp_path, capsys):
    out = tmp_path / "out"
    plain = write_spec(tmp_path, sampled(3), "plain.yaml")
    assert main(["sweep", str(plain), "--out", str(out), "--jobs", "1"]) == 0
    assert not (out / "series").exists()
    kept = write_spec(tmp_path, sampled(3, "keep_series: true\n"), "kept.yaml")
    capsys.readouterr()
    assert main(["sweep", str(kept), "--out", str(out), "--dry-run"]) == 0
    assert "already in" not in capsys.readouterr().out  # the three are to run again
    assert main(["sweep", str(kept), "--out", str(out), "--jobs", "1"]) == 0
    assert "3 run now, 0 before" in capsys.readouterr().out
    table = rows(out)
    assert len(table) == 3
    for row in table:
        assert (out / "series" / row["key"] / "metrics.json").is_file()
        assert (out / "series" / row["key"] / "timeseries.csv").is_file()


# ------------------------------------------------- D7: stopped while extending
def test_an_extended_sweep_stopped_half_way_leaves_no_stale_table(tmp_path, capsys, monkeypatch):
    out = tmp_path / "out"
    small = write_spec(tmp_path, sampled(3), "small.yaml")
    assert main(["sweep", str(small), "--out", str(out), "--jobs", "1"]) == 0
    assert (out / "summary.md").exists() and (out / "results.parquet").exists()
    large = write_spec(tmp_path, sampled(6), "large.yaml")
    planned = sweep_spec.runs(sweep_spec.load_spec(large))
    real_run = sweep_worker._run

    def stop_at_sample_4(task):
        if task.key == planned[4].key:
            raise Interrupted(signal.SIGTERM)
        return real_run(task)

    monkeypatch.setattr(sweep_worker, "_run", stop_at_sample_4)
    assert main(["sweep", str(large), "--out", str(out), "--jobs", "1"]) == 143
    for name in ("results.parquet", "summary.md", "figures/efficiency_histogram.png"):
        assert not (out / name).exists(), name  # nothing that looks whole and says 3 runs
    kept = sum(pq.read_table(p).num_rows for p in (out / "parts").glob("part-*.parquet"))
    assert kept == 4  # the 3 of before (the record) and sample 3
    monkeypatch.undo()
    capsys.readouterr()
    assert main(["sweep", str(large), "--out", str(out), "--jobs", "1"]) == 0
    assert "2 run now, 4 before" in capsys.readouterr().out
    assert sorted(r["key"] for r in rows(out)) == sorted(r.key for r in planned)
    assert "6 runs" in (out / "summary.md").read_text()


# ------------------------------------------------ D8: a stop while compacting
def test_a_stop_signal_while_compacting_exits_130(tmp_path, capsys, monkeypatch):
    spec = write_spec(tmp_path, sampled(2))
    out = tmp_path / "out"

    def interrupted(*args, **kwargs):
        raise Interrupted(signal.SIGINT)

    monkeypatch.setattr(pq, "read_table", interrupted)  # the first read is compact's
    assert main(["sweep", str(spec), "--out", str(out), "--jobs", "1"]) == 130
    assert "interrupted by SIGINT" in last_error(capsys)


# ------------------------------------------- D9: a stopped comparison over one
def test_a_stopped_compare_removes_the_earlier_comparison(tmp_path, capsys, monkeypatch):
    import abgs_ros.cli as cli

    for name in ("compare.md", "compare.json"):
        (tmp_path / name).write_text("an earlier, complete comparison\n")

    def interrupted(*args, **kwargs):
        raise Interrupted(signal.SIGINT)

    monkeypatch.setattr(cli, "run_one", interrupted)
    command = ["compare", "--scenarios", "straight_dry", "--modes", "abs", "--sensing", "ideal"]
    command += ["--set", "vehicle.mass_kg=2500", "--out", str(tmp_path), "--jobs", "1"]
    assert main(command) == 130
    assert not (tmp_path / "compare.md").exists()
    assert not (tmp_path / "compare.json").exists()


# ------------------------------------------------------- bad --scheduler, --out
def test_a_scheduler_port_out_of_range_exits_2_at_once(tmp_path, capsys):
    spec = write_spec(tmp_path, sampled(2))
    start = time.monotonic()
    command = ["sweep", str(spec), "--out", str(tmp_path / "o"), "--scheduler"]
    assert main([*command, "tcp://127.0.0.1:99999"]) == 2
    assert time.monotonic() - start < 5.0
    assert "99999" in last_error(capsys)
    assert not (tmp_path / "o").exists()


def test_out_that_is_a_file_says_it_is_not_a_directory(tmp_path, capsys):
    spec = write_spec(tmp_path, sampled(2))
    afile = tmp_path / "afile"
    afile.write_text("mine\n")
    assert main(["sweep", str(spec), "--out", str(afile)]) == 1
    assert "not a directory" in last_error(capsys)
    assert afile.read_text() == "mine\n"
