"""abgs report and the compare charts: valid, readable PNGs; report.md numbers are
metrics.json's."""

import json
import signal
import struct
import subprocess
import sys
import time

import pytest

from abgs_ros.cli import main as abgs
from abgs_ros.io import report

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
EXPECTED = [stem for stem, _, _ in report.FIGURES]


def png_size(path):
    """(width, height) from the IHDR chunk; fails on anything that is not a PNG."""
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE, f"{path.name}: not a PNG"
    length, kind = struct.unpack(">I4s", data[8:16])
    assert kind == b"IHDR" and length == 13, f"{path.name}: no IHDR chunk first"
    width, height = struct.unpack(">II", data[16:24])
    assert data[-12:] == b"\x00\x00\x00\x00IEND\xaeB`\x82", f"{path.name}: truncated (no IEND)"
    return width, height


def check_png(path):
    assert path.is_file(), f"{path.name} missing"
    width, height = png_size(path)
    assert width >= 400 and height >= 300, f"{path.name}: {width}x{height}"
    assert path.stat().st_size > 10_000, f"{path.name}: only {path.stat().st_size} bytes"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("run") / "straight_dry-integrated"
    assert abgs(["run", "--scenario", "straight_dry", "--mode", "integrated", "--out", str(d)]) == 0
    return d


@pytest.fixture(scope="module")
def reported(run_dir):
    # through the abgs command, which forwards to report.main
    out = run_dir.parent / "report out"
    assert abgs(["report", str(run_dir), "--out", str(out)]) == 0
    return out


def test_every_figure_is_a_readable_png(reported):
    for stem in EXPECTED:
        check_png(reported / f"{stem}.png")


def _leaves(value, prefix=""):
    """metrics.json leaves, named as report.md names them (independent of report.py)."""
    if isinstance(value, dict) and value:
        for k, v in value.items():
            yield from _leaves(v, f"{prefix}.{k}" if prefix else k)
    elif (
        isinstance(value, list)
        and value
        and all(v is None or isinstance(v, (int, float)) for v in value)
    ):
        for i, v in enumerate(value):
            yield f"{prefix}[{i}]", v
    else:
        yield prefix, value


def test_report_numbers_are_the_metrics(run_dir, reported):
    metrics = json.loads((run_dir / "metrics.json").read_text())
    text = (reported / "report.md").read_text()
    table = {}
    for line in text.splitlines():
        if line.startswith("| `"):
            key, value = line.split("|")[1:3]
            table[key.strip().strip("`")] = value.strip()
    leaves = dict(_leaves(metrics))
    assert set(leaves) == set(table), set(leaves) ^ set(table)
    for key, value in leaves.items():
        shown = table[key]
        if isinstance(value, bool):
            assert shown == ("true" if value else "false"), key
        elif isinstance(value, float):
            assert float(shown) == value, f"{key}: {shown} != {value!r}"
        elif isinstance(value, int):
            assert int(shown) == value, key
        elif value is None:
            assert shown == "null", key
        elif isinstance(value, str):
            assert shown == value, key
        else:
            assert json.loads(shown) == value, key
    # the fixed-format summary shows the same values, rounded the documented way
    for label, key, digits, unit in report.SUMMARY:
        if key in metrics:
            assert f"| {label} | {report.fixed(metrics[key], digits)} | {unit} |" in text, key
    assert f"| stopping distance | {metrics['stopping_distance_m']:.3f} | m |" in text
    # every figure is linked
    for stem in EXPECTED:
        assert f"({stem}.png)" in text


def test_compare_charts(run_dir, tmp_path):
    m = json.loads((run_dir / "metrics.json").read_text())
    slower = dict(
        m,
        mode="abs",
        stopping_distance_m=m["stopping_distance_m"] * 1.1,
        braking_efficiency=m["braking_efficiency"] / 1.1,
        path_deviation_m=0.3,
    )
    stuck = dict(m, mode="none", stopping_distance_m=None, braking_efficiency=None)
    other = dict(m, scenario="straight_wet", path_deviation_m=0.01)
    bump = {"scenario": "bump", "mode": "integrated", "stopping_distance_m": None}
    paths = report.compare_charts([m, slower, stuck, other, bump], tmp_path)
    assert len(paths) >= 3
    names = {p.name for p in paths}
    assert {
        "compare_stopping_distance.png",
        "compare_braking_efficiency.png",
        "compare_path_deviation.png",
    } <= names
    for p in paths:
        check_png(p)


def _one_line_error(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("abgs: error: "), err
    return err[0]


def test_bad_input_exits_2(tmp_path, capsys, run_dir):
    assert report.main([str(tmp_path / "nope")]) == 2
    assert "no such run directory" in _one_line_error(capsys)

    empty = tmp_path / "empty"
    empty.mkdir()
    assert report.main([str(empty)]) == 2
    assert "metrics.json" in _one_line_error(capsys)

    no_series = tmp_path / "no_series"
    no_series.mkdir()
    (no_series / "metrics.json").write_text((run_dir / "metrics.json").read_text())
    assert report.main([str(no_series)]) == 2
    assert "timeseries.csv" in _one_line_error(capsys)

    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "metrics.json").write_text("{not json")
    assert report.main([str(broken)]) == 2
    _one_line_error(capsys)

    wrong_csv = tmp_path / "wrong_csv"
    wrong_csv.mkdir()
    (wrong_csv / "metrics.json").write_text((run_dir / "metrics.json").read_text())
    (wrong_csv / "timeseries.csv").write_text("a,b\n1,2\n")
    assert report.main([str(wrong_csv)]) == 2
    _one_line_error(capsys)

    assert report.main([]) == 2  # no RUN_DIR
    _one_line_error(capsys)
    assert report.main([str(run_dir), "--set", "vehicle.mass_kg=-1"]) == 2
    assert "vehicle.mass_kg" in _one_line_error(capsys)


def test_fake_bag_fails_in_one_line(tmp_path, run_dir, capsys):
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "metrics.json").write_text((run_dir / "metrics.json").read_text())
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    assert report.main([str(bag)]) in (1, 2)  # 1 while abgs_ros.io.bag_series is missing
    _one_line_error(capsys)


def test_cli_report_bad_dir_subprocess(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "abgs_ros.cli", "report", str(tmp_path / "missing")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert (
        len(lines) == 1 and lines[0].startswith("abgs: error:") and "Traceback" not in proc.stderr
    )


def _copy_run(src, dst):
    dst.mkdir()
    for name in ("metrics.json", "timeseries.csv", "parameters.yaml"):
        (dst / name).write_bytes((src / name).read_bytes())
    return dst


def test_metrics_of_another_run_or_edited_are_refused(tmp_path, run_dir, capsys):
    """metrics.json must describe the series beside it: another run's file (two runs'
    files in one directory) or a hand-edited number is exit 1 naming the key, and no
    report, instead of a report of one run's numbers over another's figures."""
    other = tmp_path / "other"
    assert abgs(["run", "--scenario", "split_mu", "--mode", "abs", "--out", str(other)]) == 0
    capsys.readouterr()
    mixed = _copy_run(run_dir, tmp_path / "mixed")
    (mixed / "metrics.json").write_bytes((other / "metrics.json").read_bytes())
    assert report.main([str(mixed)]) == 1
    assert "metrics.json is not of this run" in _one_line_error(capsys)
    assert not (mixed / "report" / "report.md").exists()

    edited = _copy_run(run_dir, tmp_path / "edited")
    metrics = json.loads((edited / "metrics.json").read_text())
    metrics["braking_efficiency"] = 1.5
    (edited / "metrics.json").write_text(json.dumps(metrics))
    assert report.main([str(edited)]) == 1
    assert "braking_efficiency = 1.5" in _one_line_error(capsys)

    # the untouched copy reports, exit 0: the check recomputes, it does not guess
    assert report.main([str(_copy_run(run_dir, tmp_path / "same"))]) == 0


def test_a_report_given_another_configuration_still_checks_metrics_json(tmp_path, run_dir, capsys):
    """--set on the report changes the figures' configuration, not what metrics.json is
    checked with: the run's parameters.yaml has the run's digest."""
    edited = _copy_run(run_dir, tmp_path / "edited")
    metrics = json.loads((edited / "metrics.json").read_text())
    metrics["stopping_distance_m"] += 0.01
    (edited / "metrics.json").write_text(json.dumps(metrics))
    assert report.main([str(edited), "--set", "slip.target_slip=0.12"]) == 1
    assert "stopping_distance_m" in _one_line_error(capsys)


def test_the_mode_of_metrics_json_is_the_runs(tmp_path, run_dir, capsys):
    """straight_dry gives the same series in abs and integrated (nothing to steer): only
    parameters.yaml tells another run's metrics.json apart."""
    other = tmp_path / "abs"
    assert abgs(["run", "--scenario", "straight_dry", "--mode", "abs", "--out", str(other)]) == 0
    capsys.readouterr()
    mixed = _copy_run(run_dir, tmp_path / "mixed")  # integrated
    (mixed / "metrics.json").write_bytes((other / "metrics.json").read_bytes())
    assert report.main([str(mixed)]) == 1
    assert "mode 'abs'" in _one_line_error(capsys)


def test_a_new_run_removes_the_report_of_the_last(tmp_path, capsys):
    out = tmp_path / "run"
    assert abgs(["run", "--scenario", "straight_dry", "--mode", "none", "--out", str(out)]) == 0
    assert abgs(["report", str(out)]) == 0
    assert (out / "report" / "report.md").is_file()
    assert abgs(["run", "--scenario", "straight_dry", "--mode", "abs", "--out", str(out)]) == 0
    assert not (out / "report" / "report.md").exists()


@pytest.mark.parametrize("after_s", [1.0, 2.0, 3.5])
def test_a_stop_signal_during_a_report_is_exit_130_and_no_report(tmp_path, run_dir, after_s):
    """Wherever SIGINT lands (reading, checking, drawing), exit 130 in one line and no
    report.md; it was exit 1 blaming metrics.json, or exit 0 with the report whole."""
    out = tmp_path / "report"
    out.mkdir()
    (out / "report.md").write_text("an earlier report\n")
    proc = subprocess.Popen(
        [sys.executable, "-m", "abgs_ros.cli", "report", str(run_dir), "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(after_s)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    if proc.returncode == 0:  # the report was done before the signal came
        assert (out / "report.md").read_text() != "an earlier report\n"
        return
    assert proc.returncode == 130, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "interrupted" in lines[0], err
    assert not (out / "report.md").exists()
