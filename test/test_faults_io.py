"""Failing I/O (read-only and full file systems), the atomic writer, and numbers as users
write them."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest
from faults_support import ABGS, PARAMS, assert_one_error, run_main

from abgs_ros.errors import RunFailed
from abgs_ros.model.params import load_config, parse_override
from abgs_ros.outputs import write_text_atomic


# ------------------------------------------------------------ mounts: read-only, full
def _can_mount(tmp: Path) -> bool:
    probe = tmp / "probe"
    probe.mkdir()
    try:
        proc = subprocess.run(
            [
                "unshare",
                "--mount",
                "sh",
                "-c",
                'mount -t tmpfs -o size=64k tmpfs "$1"',
                "sh",
                str(probe),
            ],
            capture_output=True,
            timeout=30,
        )
    except (OSError, subprocess.TimeoutExpired):
        return False
    return proc.returncode == 0


@pytest.fixture(scope="module")
def mountable(tmp_path_factory) -> None:
    if not _can_mount(tmp_path_factory.mktemp("mount")):
        pytest.skip("no private mount namespace here (unshare --mount, mount -t tmpfs)")


MARK = "@@@ listing"


def in_tmpfs(mount_point: Path, options: str, *abgs_args: str):
    """Run abgs with ``mount_point`` a fresh tmpfs (``options``) in a private mount
    namespace; returns (status, stdout, stderr, names left in mount_point/r)."""
    mount_point.mkdir(exist_ok=True)
    script = (
        'mount -t tmpfs -o "$1" tmpfs "$2" || exit 99; shift 2; "$@"; status=$?; '
        f'echo "{MARK}"; ls -A "$MP/r" 2>/dev/null; exit $status'
    )
    env = dict(os.environ, MP=str(mount_point))
    proc = subprocess.run(
        [
            "unshare",
            "--mount",
            "sh",
            "-c",
            script,
            "sh",
            options,
            str(mount_point),
            str(ABGS),
            *abgs_args,
        ],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert proc.returncode != 99, proc.stderr
    out, _, listing = proc.stdout.partition(MARK)
    return proc.returncode, out, proc.stderr, listing.split()


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["run", "--scenario", "straight_dry", "--mode", "abs", "--out", "{mp}/r"], "{mp}/r"),
        (["compare", "--scenarios", "split_mu", "--modes", "abs", "--out", "{mp}/r"], "{mp}/r"),
        (["tune", "--out", "{mp}/gains.yaml"], "{mp}"),
    ],
    ids=["run", "compare", "tune"],
)
def test_read_only_file_system(mountable, tmp_path, argv, needle):
    mp = tmp_path / "ro"
    status, out, err, _ = in_tmpfs(mp, "ro,size=64k", *[a.replace("{mp}", str(mp)) for a in argv])
    line = assert_one_error(status, out, err, 1, needle.replace("{mp}", str(mp)))
    assert "Read-only file system" in line


def test_full_disk_leaves_no_complete_looking_output(mountable, tmp_path):
    mp = tmp_path / "full"
    status, out, err, left = in_tmpfs(
        mp, "size=64k", "run", "--scenario", "straight_dry", "--mode", "abs", "--out", str(mp / "r")
    )
    line = assert_one_error(status, out, err, 1, str(mp / "r"))
    assert "No space left" in line
    assert "metrics.json" not in left and "timeseries.csv" not in left, left
    assert not [name for name in left if ".tmp" in name], left


# ------------------------------------------------------------ the atomic writer
def test_atomic_write_replaces_whole_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "metrics.json"
    target.write_text("old")
    write_text_atomic(target, '{"new": true}\n')
    assert json.loads(target.read_text()) == {"new": True}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["metrics.json"]


def test_atomic_write_failure_names_the_target(tmp_path):
    (tmp_path / "here").mkdir()
    with pytest.raises(RunFailed) as info:
        write_text_atomic(tmp_path / "here", "text")  # a directory is in the way
    assert str(tmp_path / "here") in str(info.value) and ".tmp-" not in str(info.value)
    assert info.value.exit_status == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["here"]
    with pytest.raises(RunFailed, match="No such file or directory"):
        write_text_atomic(tmp_path / "missing" / "x.json", "text")


def test_atomic_write_long_name_fits(tmp_path):
    target = tmp_path / ("b" * 250)  # its temporary name must not exceed NAME_MAX
    write_text_atomic(target, "ok")
    assert target.read_text() == "ok"


# ------------------------------------------------------------ numbers that are numbers
@pytest.mark.parametrize(
    "assignment, read, expected",
    [
        ("vehicle.mass_kg=1e3", lambda c: c.vehicle.mass_kg, 1000.0),
        ("vehicle.mass_kg=1E3", lambda c: c.vehicle.mass_kg, 1000.0),
        ("vehicle.mass_kg=1.6e3", lambda c: c.vehicle.mass_kg, 1600.0),
        ("vehicle.mass_kg=1_500", lambda c: c.vehicle.mass_kg, 1500.0),
        ("vehicle.mass_kg=+1600", lambda c: c.vehicle.mass_kg, 1600.0),
        ("slip.target_slip=.15", lambda c: c.slip.target_slip, 0.15),
        ("slip.estimator_grid_points=1e2", lambda c: c.slip.estimator_grid_points, 100),
        ("slip.estimator_grid_points=40.0", lambda c: c.slip.estimator_grid_points, 40),
    ],
    ids=["1e3", "1E3", "1.6e3", "1_500", "+1600", ".15", "int-1e2", "int-40.0"],
)
def test_numbers_are_numbers(assignment, read, expected):
    key, value = parse_override(assignment)
    value = read(load_config(overrides={key: value}))
    assert value == expected and type(value) is type(expected)


def test_params_file_numbers(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text(PARAMS + "    vehicle: {mass_kg: 1e3}\n    slip: {kp_nm: 1_500}\n")
    config = load_config([path])
    assert config.vehicle.mass_kg == 1000.0 and config.slip.kp_nm == 1500.0


def test_cli_accepts_1e3(capsys):
    assert run_main(["scenarios", "--set", "vehicle.mass_kg=1e3"]) == 0
    assert "straight_dry" in capsys.readouterr().out


def test_series_ending_before_brake_onset_gives_metrics(tmp_path, capsys):
    """sim.max_duration_s below the onset: no braking to measure, but no IndexError."""
    out = tmp_path / "r"
    assert (
        run_main(
            [
                "run",
                "--scenario",
                "straight_dry",
                "--mode",
                "abs",
                "--out",
                str(out),
                "--set",
                "sim.max_duration_s=0.2",
            ]
        )
        == 0
    )
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["stopped"] is False and metrics["stopping_distance_m"] is None
    assert metrics["sim_time_s"] == pytest.approx(0.2)
    assert "Traceback" not in capsys.readouterr().err


@pytest.fixture(scope="module")
def graph_bag_kib(tmp_path_factory) -> int:
    """The size of a whole straight_dry / abs graph run's directory (KiB); every layout
    writes the same bag, so one run serves both."""
    out = tmp_path_factory.mktemp("whole") / "run"
    proc = subprocess.run(
        [str(ABGS), "run", "--scenario", "straight_dry", "--mode", "abs", "--engine", "graph"]
        + ["--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    return sum(f.stat().st_size for f in out.iterdir()) // 1024


@pytest.mark.parametrize("layout", ["composed", "split"])
def test_full_disk_during_a_graph_run(mountable, ros_domain, tmp_path, layout, graph_bag_kib):
    """The bag's file system fills up early in the run, or just before its end (the
    last chunk, the summary, metadata.yaml): exit 1, one line naming the file and the
    cause, no metrics.json, no temporary file.  Composed, the bag is written by a helper
    process beside the plant; split, by the recorder's own process."""
    whole_kib = graph_bag_kib
    for size_kib in (256, (whole_kib - 24) // 4 * 4):
        mp = tmp_path / f"full{size_kib}"
        status, out, err, left = in_tmpfs(
            mp,
            f"size={size_kib}k",
            "run",
            "--scenario",
            "straight_dry",
            "--mode",
            "abs",
            "--engine",
            "graph",
            "--layout",
            layout,
            "--out",
            str(mp / "r"),
        )
        line = assert_one_error(status, out, err, 1, str(mp / "r"))
        assert "No space left" in line, (size_kib, line)
        assert "metrics.json" not in left, (size_kib, left)
        assert not [name for name in left if ".tmp" in name], (size_kib, left)
