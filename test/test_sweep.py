"""abgs sweep: the same table from 1 job, 2 jobs and a Dask cluster; a SIGINT and a
resume give the table of an uninterrupted sweep; bad SPECs exit 2 naming the key; a
failed run is a row with its error and a nonzero exit; rows agree with runs made
directly (run_inprocess + compute_metrics).

The runs are short (3-6 m/s, the brakes on at 0.05 s: a few hundred steps each) so
that 200 of them take seconds.
"""

from __future__ import annotations

import hashlib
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
from abgs_ros.sweep import spec as sweep_spec

REPO = Path(__file__).resolve().parents[1]

SHORT = """\
scenarios: [straight_dry]
modes: [abs, none]
seed: 7
samples: {samples}
set:
  scenarios.straight_dry.brake_onset_s: 0.05
random:
  surfaces.asphalt_dry.scale_to_peak: {{uniform: [0.3, 1.0]}}
  vehicle.mass_kg: {{uniform: [1200.0, 2200.0]}}
  scenarios.straight_dry.initial_speed_mps: {{uniform: [{low}, {high}]}}
"""


def write_spec(tmp_path: Path, text: str, name: str = "spec.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def short_spec(tmp_path_factory) -> Path:
    """200 runs: 2 modes x 100 samples."""
    return write_spec(tmp_path_factory.mktemp("spec"), SHORT.format(samples=100, low=3, high=6))


@pytest.fixture(scope="module")
def serial(short_spec, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("serial")
    assert main(["sweep", str(short_spec), "--out", str(out), "--jobs", "1"]) == 0
    return out / "results.parquet"


def test_one_job_names_every_run_once(serial, short_spec):
    table = pq.read_table(serial)
    planned = sweep_spec.runs(sweep_spec.load_spec(short_spec))
    assert table.num_rows == len(planned) == 200
    keys = table.column("key").to_pylist()
    assert keys == sorted(r.key for r in planned)  # one row per run, sorted by key
    assert set(table.column("status").to_pylist()) == {"ok"}
    for column in ("vehicle.mass_kg", "braking_efficiency", "stopping_distance_m", "seed"):
        assert column in table.column_names
    assert "wall_time_s" not in table.column_names  # the machine's, in timings.parquet


def test_two_jobs_give_the_same_table(serial, short_spec, tmp_path):
    assert main(["sweep", str(short_spec), "--out", str(tmp_path), "--jobs", "2"]) == 0
    assert pq.read_table(tmp_path / "results.parquet").equals(pq.read_table(serial))
    assert sha256(tmp_path / "results.parquet") == sha256(serial)


def test_dask_cluster_gives_the_same_table(serial, short_spec, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    ) as cluster:
        address = cluster.scheduler_address
        assert main(["sweep", str(short_spec), "--out", str(tmp_path), "--scheduler", address]) == 0
    assert pq.read_table(tmp_path / "results.parquet").equals(pq.read_table(serial))
    assert sha256(tmp_path / "results.parquet") == sha256(serial)


def test_rows_are_the_runs_made_directly(serial, short_spec):
    """Independent of the sweep's machinery: three rows recomputed by hand."""
    from abgs_ros.model.params import load_config
    from abgs_ros.sim.engine import run_inprocess
    from abgs_ros.sim.metrics import compute_metrics

    rows = {r["key"]: r for r in pq.read_table(serial).to_pylist()}
    spec = sweep_spec.load_spec(short_spec)
    for run in sweep_spec.runs(spec)[::97]:
        overrides = {"scenarios.straight_dry.brake_onset_s": 0.05, **dict(run.params)}
        config = load_config(None, overrides)
        result = run_inprocess(config, run.scenario, run.mode)
        metrics = compute_metrics(config, run.scenario, run.mode, "inprocess", result.series, 1.0)
        row = rows[run.key]
        assert row["mode"] == run.mode
        for name in ("braking_efficiency", "stopping_distance_m", "path_deviation_m", "steps"):
            assert row[name] == metrics[name], name
        assert row["parameters_sha256"] == config.sha256()


def test_resume_after_sigint_gives_the_uninterrupted_table(tmp_path):
    """A subprocess stopped by SIGINT once rows are on disk keeps them (exit 130, no
    results.parquet yet); the same command again finishes the rest."""
    spec = write_spec(tmp_path, SHORT.format(samples=25, low=8, high=12))  # 50 runs
    reference = tmp_path / "reference"
    assert main(["sweep", str(spec), "--out", str(reference), "--jobs", "2"]) == 0
    out = tmp_path / "interrupted"
    command = [sys.executable, "-m", "abgs_ros.cli", "sweep", str(spec), "--out", str(out)]
    env = {**os.environ, "CI": "true"}
    proc = subprocess.Popen([*command, "--jobs", "1"], env=env, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not list((out / "parts").glob("part-*.parquet")) and time.monotonic() < deadline:
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "run again to resume" in err
    assert not (out / "results.parquet").exists()
    kept = sum(pq.read_table(p).num_rows for p in (out / "parts").glob("part-*.parquet"))
    assert 0 < kept < 50
    again = subprocess.run([*command, "--jobs", "2"], env=env, capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    assert f"{50 - kept} run now, {kept} before" in again.stdout
    assert sha256(out / "results.parquet") == sha256(reference / "results.parquet")
    assert not (out / "parts").exists()


@pytest.mark.parametrize(
    "text, needle",
    [
        ("scenarios: [straight_dry]\ngrid: {vehicle.massx_kg: [1500]}\n", "vehicle.massx_kg"),
        ("scenarios: [straight_dry]\ngrid: {vehicle.mass_kg: [-5]}\n", "vehicle.mass_kg"),
        (
            "scenarios: [straight_dry]\nsamples: 3\nrandom: {vehicle.mass_kg: {uniform: [9, 2]}}\n",
            "random.vehicle.mass_kg",
        ),
        (
            "scenarios: [straight_dry]\nsamples: 3\n"
            "random: {surfaces.asphalt_dry.scale_to_peak: {uniform: [0.5, 9.0]}}\n",
            "surfaces.asphalt_dry.scale_to_peak",
        ),
        ("scenarios: [straight_dryy]\n", "straight_dryy"),
        ("scenarios: [straight_dry]\nsamplez: 3\n", "samplez"),
        (
            "scenarios: [straight_dry]\nset: {vehicle.mass_kg: 1600}\n"
            "grid: {vehicle.mass_kg: [1500]}\n",
            "vehicle.mass_kg: both in set: and varied",
        ),
    ],
    ids=[
        "unknown-key",
        "out-of-range",
        "empty-range",
        "draw-out-of-range",
        "scenario",
        "field",
        "set-and-varied",
    ],
)
def test_bad_spec_exits_2_with_one_line_naming_it(tmp_path, capsys, text, needle):
    spec = write_spec(tmp_path, text)
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0] and "Traceback" not in err[0], err
    assert not (tmp_path / "out").exists()  # refused before anything is written


def test_a_failed_run_is_a_row_and_the_exit_is_nonzero(tmp_path, capsys):
    """60 kg is within vehicle.mass_kg's range but below the two unsprung masses: that
    run's configuration fails; the others run."""
    spec = write_spec(
        tmp_path,
        "scenarios: [straight_dry]\nmodes: [abs]\n"
        "set: {scenarios.straight_dry.brake_onset_s: 0.05,\n"
        "      scenarios.straight_dry.initial_speed_mps: 4.0}\n"
        "grid: {vehicle.mass_kg: [1500.0, 60.0, 1800.0]}\n",
    )
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--jobs", "1"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert "1 of 3 runs failed" in err[-1]
    rows = {
        r["vehicle.mass_kg"]: r for r in pq.read_table(tmp_path / "out/results.parquet").to_pylist()
    }
    assert rows[60.0]["status"] == "failed" and "vehicle.mass_kg" in rows[60.0]["error"]
    assert rows[60.0]["braking_efficiency"] is None
    for mass in (1500.0, 1800.0):
        assert rows[mass]["status"] == "ok" and rows[mass]["error"] is None
        assert 0.5 < rows[mass]["braking_efficiency"] <= 1.0
    assert "| straight_dry / abs | 3 | 1 | 1 | 0 | 0 |" in (tmp_path / "out/summary.md").read_text()


def test_dry_run_prints_the_count_and_writes_nothing(tmp_path, capsys, short_spec):
    assert main(["sweep", str(short_spec), "--dry-run"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("200 runs")
    assert "vehicle.mass_kg=" in out[1] and out[-1] == "  ... and 195 more"


def test_samples_keep_their_values_when_the_sweep_grows(tmp_path):
    small = sweep_spec.runs(
        sweep_spec.load_spec(write_spec(tmp_path, SHORT.format(samples=5, low=3, high=6), "a.yaml"))
    )
    large = sweep_spec.runs(
        sweep_spec.load_spec(write_spec(tmp_path, SHORT.format(samples=9, low=3, high=6), "b.yaml"))
    )
    assert {r.key for r in small} <= {r.key for r in large}
