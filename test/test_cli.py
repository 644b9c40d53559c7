"""The abgs command: contract fields, bad input with exit status 2 and one line."""

import json
import subprocess
import sys

import pytest

from abgs_ros.cli import main

CONTRACT = (
    "scenario",
    "mode",
    "engine",
    "stopping_distance_m",
    "stopping_time_s",
    "mean_decel_mps2",
    "ideal_stopping_distance_m",
    "oracle_stopping_distance_m",
    "braking_efficiency",
    "slip_rms_error",
    "max_slip",
    "path_deviation_m",
    "heading_change_deg",
    "max_yaw_rate_error_dps",
    "max_sideslip_deg",
    "steps",
    "sim_time_s",
    "wall_time_s",
    "real_time_factor",
    "messages",
    "fallbacks",
    "parameters_sha256",
)


def test_run_writes_contract_metrics(tmp_path, capsys):
    assert (
        main(["run", "--scenario", "straight_wet_mu04", "--mode", "abs", "--out", str(tmp_path)])
        == 0
    )
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert all(key in m for key in CONTRACT)
    assert (m["scenario"], m["mode"], m["engine"]) == ("straight_wet_mu04", "abs", "inprocess")
    assert len(m["slip_rms_error"]) == 4 and len(m["max_slip"]) == 4
    lines = (tmp_path / "timeseries.csv").read_text().splitlines()
    assert len(lines) == m["steps"] + 1
    assert "efficiency" in capsys.readouterr().out


def test_a_run_clears_an_earlier_runs_outputs(tmp_path):
    """A directory that held a graph run (a bag) and is given to an in-process run: the
    old bag goes, so that replay and report cannot take it for the new run's (they
    did: replay published the old mode's bag beside the new metrics.json)."""
    (tmp_path / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    (tmp_path / "old_0.mcap").write_bytes(b"\x89MCAP0\r\n")
    (tmp_path / "notes.txt").write_text("mine")
    args = ["run", "--scenario", "straight_dry", "--mode", "abs", "--out", str(tmp_path)]
    assert main(args) == 0
    left = sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith("."))
    assert left == ["metrics.json", "notes.txt", "parameters.yaml", "timeseries.csv"]


def test_set_changes_the_run_and_the_digest(tmp_path):
    main(["run", "--scenario", "straight_wet_mu04", "--mode", "abs", "--out", str(tmp_path / "a")])
    main(
        [
            "run",
            "--scenario",
            "straight_wet_mu04",
            "--mode",
            "abs",
            "--out",
            str(tmp_path / "b"),
            "--set",
            "vehicle.mass_kg=1600",
        ]
    )
    a = json.loads((tmp_path / "a" / "metrics.json").read_text())
    b = json.loads((tmp_path / "b" / "metrics.json").read_text())
    assert a["parameters_sha256"] != b["parameters_sha256"]
    assert a["stopping_distance_m"] != b["stopping_distance_m"]


BAD = [
    (["--scenario", "nope"], "scenario"),
    (
        ["--scenario", "straight_dry", "--set", "scenarios.straight_dry.surface_left=tarmac"],
        "surface_left",
    ),
    (["--scenario", "straight_dry", "--set", "vehicle.mass_kg=0"], "vehicle.mass_kg"),
    (["--scenario", "straight_dry", "--set", "vehicle.mass_kg=-5"], "vehicle.mass_kg"),
    (
        ["--scenario", "straight_dry", "--set", "vehicle.wheel_radius_m=big"],
        "vehicle.wheel_radius_m",
    ),
    (["--scenario", "straight_dry", "--set", "vehicle.no_such_key=1"], "vehicle.no_such_key"),
    (["--scenario", "straight_dry", "--set", "noequals"], "noequals"),
]


@pytest.mark.parametrize("args, key", BAD)
def test_bad_input_exits_2_with_one_line(tmp_path, args, key):
    proc = subprocess.run(
        [sys.executable, "-m", "abgs_ros.cli", "run", *args, "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and key in lines[0] and "Traceback" not in proc.stderr
    assert not (tmp_path / "metrics.json").exists()


def test_malformed_yaml_exits_2(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    vehicle: {mass_kg: [1500\n")
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "abgs_ros.cli",
            "run",
            "--scenario",
            "straight_dry",
            "--params-file",
            str(bad),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and "malformed YAML" in proc.stderr


def test_params_file_layers_over_defaults(tmp_path):
    extra = tmp_path / "mine.yaml"
    extra.write_text("/**:\n  ros__parameters:\n    slip:\n      target_slip: 0.12\n")
    assert (
        main(
            [
                "run",
                "--scenario",
                "straight_wet_mu04",
                "--mode",
                "abs",
                "--params-file",
                str(extra),
                "--out",
                str(tmp_path / "r"),
            ]
        )
        == 0
    )
    m = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert m["stopped"]


def test_compare_prints_markdown_table(tmp_path, capsys):
    assert (
        main(
            [
                "compare",
                "--scenarios",
                "split_mu",
                "--modes",
                "abs,integrated",
                "--out",
                str(tmp_path),
                "--jobs",
                "2",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    for mode in ("abs", "integrated"):
        for sensing in ("realistic", "ideal"):  # both sensing models, side by side
            assert f"| split_mu | {mode} | {sensing} |" in out
            assert (tmp_path / f"split_mu-{mode}-{sensing}" / "metrics.json").is_file()
    assert (tmp_path / "compare.md").read_text().count("| split_mu |") == 4


def test_scenarios_lists_every_scenario(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    for name in (
        "straight_dry",
        "straight_wet",
        "straight_dry_mu08",
        "straight_wet_mu04",
        "brake_in_turn_dry",
        "brake_in_turn_wet",
        "split_mu",
        "mu_jump",
        "bump",
    ):
        assert name in out


def test_the_cli_knows_the_modes_without_loading_the_model():
    """cli.py keeps its imports light (signal handlers first); its MODES must be the model's."""
    from abgs_ros import cli
    from abgs_ros.model.params import MODES

    assert cli.MODES == MODES


def test_the_namespace_limit_is_rcls():
    """The longest namespace --namespace takes is the longest rcl takes for every name a
    graph makes under it (rclpy's validator is the reference)."""
    from rclpy.exceptions import InvalidServiceNameException
    from rclpy.validate_full_topic_name import validate_full_topic_name

    from abgs_ros.ros.tools.launcher import LONGEST_NAME, MAX_NAMESPACE, check_namespace

    widest = "/" + "a" * (MAX_NAMESPACE - 1)
    assert check_namespace(widest) == widest
    assert validate_full_topic_name(widest + LONGEST_NAME, is_service=True)
    with pytest.raises(InvalidServiceNameException):
        validate_full_topic_name(widest + "a" + LONGEST_NAME, is_service=True)
