"""abgs report on damaged bags: it says what is damaged, reports only what it read, exits 1.

The bags are a graph run's layout (abgs_ros.io.runbag) written from an in-process run,
then damaged the ways a disk, a copy or a killed recorder damages them.  How many
steps are readable is found independently of abgs's reader, with mcap's own
StreamReader.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader

from abgs_ros.cli import main as abgs
from abgs_ros.io.bag import BagError, BagReader, BagWriter
from abgs_ros.io.bag_series import series_from_bag
from abgs_ros.io.runbag import STATUS_TOPICS, STEP_TOPICS, encode_string, write_run_bag
from abgs_ros.model.params import load_config
from abgs_ros.sim.engine import run_inprocess
from abgs_ros.sim.metrics import compute_metrics

ROOT = Path(__file__).resolve().parents[1]
PER_STEP = [topic for topic, _ in STEP_TOPICS]


def _make_bag(directory: Path, compression: str) -> Path:
    config = load_config()
    result = run_inprocess(config, "straight_dry", "integrated")
    metrics = compute_metrics(
        config, "straight_dry", "integrated", "graph", result.series, result.wall_time_s
    )
    # 256 kB chunks: a dozen of them, so that damage in one leaves some read and some not
    return write_run_bag(
        result.series,
        directory,
        config.sim.control_period_s,
        "straight_dry",
        "integrated",
        chunk_size=256 * 1024,
        compression=compression,
        metrics=metrics,
    )


@pytest.fixture(scope="module")
def whole(tmp_path_factory):
    """(bag directory, its .mcap, steps) of a whole bag, zstd chunks."""
    mcap = _make_bag(tmp_path_factory.mktemp("damage") / "whole", "zstd")
    steps = json.loads((mcap.parent / "metrics.json").read_text())["steps"]
    return mcap.parent, mcap, steps


@pytest.fixture(scope="module")
def whole_uncompressed(tmp_path_factory):
    mcap = _make_bag(tmp_path_factory.mktemp("damage") / "plain", "none")
    return mcap.parent, mcap


def _copy(directory: Path, tmp_path: Path, name: str) -> tuple[Path, Path]:
    out = tmp_path / name
    shutil.copytree(directory, out)
    return out, next(out.glob("*.mcap"))


def readable_steps(mcap: Path) -> int:
    """Steps every per-step topic has, as mcap's own reader reads the file up to its damage."""
    counts = dict.fromkeys(PER_STEP, 0)
    channels = {}
    with open(mcap, "rb") as f:
        try:
            for record in StreamReader(f, validate_crcs=True).records:
                if isinstance(record, Channel):
                    channels[record.id] = record.topic
                elif isinstance(record, Message) and channels.get(record.channel_id) in counts:
                    counts[channels[record.channel_id]] += 1
        except Exception:  # the damage: mcap stops there too
            pass
    return min(counts.values())


def report(target: Path, out: Path, capsys) -> tuple[int, list[str], str]:
    """(exit status, stderr lines, report.md or "") of ``abgs report target --out out``."""
    code = abgs(["report", str(target), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    text = (out / "report.md").read_text() if (out / "report.md").exists() else ""
    return code, err, text


def metric_rows(text: str) -> dict[str, str]:
    rows = {}
    for line in text.splitlines():
        if line.startswith("| `"):
            key, value = line.split("|")[1:3]
            rows[key.strip().strip("`")] = value.strip()
    return rows


def assert_incomplete(code, err, text, read: int, total: int | None, out: Path):
    """Exit 1, one warning line, and report.md opening with how many steps were read."""
    said = (
        f"read {read} of {total} steps" if total else f"read {read} steps, of how many is not known"
    )
    assert code == 1
    assert len(err) == 1 and err[0].startswith("abgs: warning: "), err
    assert said in err[0]
    first = text.splitlines()[0]
    assert first.startswith(f"**Incomplete bag**: {said}; "), first
    rows = metric_rows(text)
    # the table is what was read, not metrics.json's whole run
    assert rows["steps"] == str(read)
    assert int(rows["messages./clock"]) >= read
    assert rows["wall_time_s"] == "null"
    assert "(computed from the" in text and "exact values of metrics.json" not in text
    assert not list(out.glob(".*.tmp*")), "temporary files left behind"


def test_whole_bag_reports_without_warning(whole, tmp_path, capsys):
    directory, mcap, steps = whole
    for target in (directory, mcap):  # the bag directory, and the .mcap file itself
        out = tmp_path / f"report-{target.name}"
        code, err, text = report(target, out, capsys)
        assert code == 0 and err == []
        assert "Incomplete" not in text and text.startswith("# abgs report: straight_dry")
        metrics = json.loads((directory / "metrics.json").read_text())
        rows = metric_rows(text)
        assert rows["steps"] == str(steps) == str(metrics["steps"])
        assert float(rows["stopping_distance_m"]) == metrics["stopping_distance_m"]
        assert len(list(out.glob("*.png"))) == 8 and not list(out.glob(".*.tmp*"))


def test_truncated_bag(whole, tmp_path, capsys):
    directory, _, steps = whole
    bag, mcap = _copy(directory, tmp_path, "truncated")
    data = mcap.read_bytes()
    mcap.write_bytes(data[: int(len(data) * 0.45)])  # as a full disk or an interrupted copy
    read = readable_steps(mcap)
    assert 0 < read < steps
    code, err, text = report(bag, tmp_path / "out", capsys)
    assert_incomplete(code, err, text, read, steps, tmp_path / "out")
    assert "file ends without a footer" in text
    rows = metric_rows(text)
    assert rows["stopped"] == "false" and rows["stopping_distance_m"] == "null"
    # the .mcap path itself, alone but for the run's parameters.yaml (a cut file lost the
    # custom data naming the scenario, and there is no metrics.json or metadata.yaml)
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copy(mcap, alone / mcap.name)
    (alone / "parameters.yaml").write_text(
        yaml.safe_dump(
            {
                "/**": {
                    "ros__parameters": {"run": {"scenario": "straight_dry", "mode": "integrated"}}
                }
            }
        )
    )
    code, err, text = report(alone / mcap.name, tmp_path / "out-alone", capsys)
    assert_incomplete(code, err, text, read, None, tmp_path / "out-alone")  # the total is lost


@pytest.mark.parametrize("compression", ["zstd", "none"])
def test_flipped_byte_inside_a_chunk(whole, whole_uncompressed, tmp_path, capsys, compression):
    directory, _, steps = whole
    if compression == "none":
        directory = whole_uncompressed[0]
    bag, mcap = _copy(directory, tmp_path, "flipped")
    with open(mcap, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    chunk = chunks[len(chunks) // 2]
    data = bytearray(mcap.read_bytes())
    data[chunk.chunk_start_offset + chunk.chunk_length // 2] ^= 0x10
    mcap.write_bytes(bytes(data))
    read = readable_steps(mcap)
    assert 0 < read < steps
    code, err, text = report(bag, tmp_path / "out", capsys)
    assert_incomplete(code, err, text, read, steps, tmp_path / "out")
    assert "unreadable chunk" in err[0]
    if compression == "none":
        assert "CRC mismatch" in err[0]


def _rewrite_without(
    directory: Path, out: Path, drops: dict[str, range], event: dict | None = None
) -> None:
    """A whole, well-formed bag (summary and metadata.yaml agree with it) in which each
    topic of ``drops`` lacks the messages numbered as given; ``event`` is added to
    /diagnostics/events (as the plant publishes a fallback)."""
    reader = BagReader(directory)
    with BagWriter(out, bag_name=directory.name) as writer:
        for name, type_name in STEP_TOPICS + STATUS_TOPICS:
            writer.add_topic(name, type_name, reader.topics()[name].offered_qos_profiles)
        index = dict.fromkeys(reader.topics(), 0)
        for m in reader.messages():
            n = index[m.topic]
            index[m.topic] += 1
            if n in drops.get(m.topic, ()):
                continue
            writer.write(m.topic, m.data, m.log_time_ns)
        if event is not None:
            writer.write("/diagnostics/events", encode_string(json.dumps(event)), 0)
        writer.close({"abgs_scenario": "straight_dry", "abgs_mode": "integrated"})
    shutil.copy(directory / "metrics.json", out / "metrics.json")


@pytest.mark.parametrize(
    "topic, drop, read",
    [
        ("/vehicle/pose", range(1000, 1100), 1000),  # stamped: reading that topic stops at the gap
        ("/wheel_speeds", range(1000, 1100), None),  # not stamped: only its count shows it
        ("/brake_torque", range(3000, 10**6), 3000),  # a controller topic short, no fallback event
    ],
)
def test_a_topic_missing_some_messages(whole, tmp_path, capsys, topic, drop, read):
    directory, _, steps = whole
    bag = tmp_path / "missing"
    _rewrite_without(directory, bag, {topic: drop})
    assert BagReader(bag).message_counts()[topic] == steps - len(
        range(steps)[drop.start : drop.stop]
    )
    assert BagReader(bag).problems == []  # well-formed: only the counts tell
    read = steps - len(drop) if read is None else read
    code, err, text = report(bag, tmp_path / "out", capsys)
    assert_incomplete(code, err, text, read, steps, tmp_path / "out")
    assert topic in text.split("# abgs report")[0]  # the warning names the topic


def test_a_controller_the_plant_replaced_is_not_damage(whole, tmp_path, capsys):
    """A killed slip controller: its topics end early, the plant's fallback event says so,
    and metrics.json (written by the recorder) counts what the bag holds: a whole run."""
    directory, _, steps = whole
    bag = tmp_path / "killed"
    gone = range(2000, 10**6)
    event = {
        "kind": "fallback",
        "controller": "slip_controller",
        "topic": "brake_torque",
        "fallback": "driver request",
        "time_s": 2.0,
    }
    _rewrite_without(
        directory,
        bag,
        {t: gone for t in ("/wheel_slip", "/brake_torque", "/diagnostics/slip_target")},
        event,
    )
    metrics = json.loads((bag / "metrics.json").read_text())
    # as the recorder writes it: the metrics of what the bag holds, and its counts
    config = load_config()
    held = compute_metrics(
        config, "straight_dry", "integrated", "graph", series_from_bag(bag, config), 1.0
    )
    metrics.update(held, messages=BagReader(bag).message_counts(), fallbacks=[event])
    (bag / "metrics.json").write_text(json.dumps(metrics))
    code, err, text = report(bag, tmp_path / "out", capsys)
    assert code == 0 and err == [] and "Incomplete" not in text, err
    assert metric_rows(text)["steps"] == str(steps)
    assert "slip_controller stopped answering" in text  # a note, not a warning
    # the same bag, but nothing says the controller was replaced: damage
    (bag / "metrics.json").write_text(json.dumps(dict(metrics, fallbacks=[])))
    _rewrite_without(bag, tmp_path / "unexplained", {"/diagnostics/events": range(10**6)})
    code, err, text = report(tmp_path / "unexplained", tmp_path / "out2", capsys)
    assert_incomplete(code, err, text, 2000, steps, tmp_path / "out2")
    assert "no fallback event names slip_controller" in text


def test_metadata_yaml_disagreeing_with_the_file(whole, tmp_path, capsys):
    directory, _, steps = whole
    bag, _ = _copy(directory, tmp_path, "metadata")
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    pose = next(
        t
        for t in info["topics_with_message_count"]
        if t["topic_metadata"]["name"] == "/vehicle/pose"
    )
    pose["message_count"] += 500
    (bag / "metadata.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))
    code, err, text = report(bag, tmp_path / "out", capsys)
    assert_incomplete(code, err, text, steps, steps + 500, tmp_path / "out")
    assert "metadata.yaml counts differ" in text
    assert f"/vehicle/pose: {steps + 500} listed, {steps} read" in text


@pytest.mark.parametrize("at_record", [1, 40])
def test_a_stop_signal_while_reading_is_no_damage(whole, monkeypatch, at_record):
    """A SIGTERM that lands while a bag is read (the recorder reading its bag back for
    metrics.json, abgs report, abgs replay) is the command's stop, not damage: the read
    took it for an unreadable record, and a recorder stopped there wrote metrics.json of
    the part read before it (0 steps, not stopped) and exited 0."""
    import itertools
    import signal

    from abgs_ros.errors import Interrupted
    from abgs_ros.io import mcap_records
    from abgs_ros.io.bag_series import read_bag

    directory, _, _ = whole
    real, calls = mcap_records._parse, itertools.count(1)

    def parse(*args):
        if next(calls) == at_record:
            raise Interrupted(signal.SIGTERM)
        return real(*args)

    monkeypatch.setattr(mcap_records, "_parse", parse)
    with pytest.raises(Interrupted):
        read_bag(directory, load_config())
    assert next(calls) > at_record  # the read went through the patched parser


def test_a_file_metadata_yaml_lists_must_be_there(whole, tmp_path, capsys):
    """A split bag with its second file gone was read as whole (exit 0), and a directory
    whose listed file was replaced by another run's was read as that run."""
    directory, _, steps = whole
    bag, mcap = _copy(directory, tmp_path, "split")
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    info["relative_file_paths"].append("whole_1.mcap")
    (bag / "metadata.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))
    assert BagReader(bag).problems == [f"metadata.yaml lists whole_1.mcap, which is not in {bag}"]
    code, err, text = report(bag, tmp_path / "out", capsys)
    assert code == 1 and "whole_1.mcap, which is not in" in text, err
    mcap.rename(bag / "other_0.mcap")  # the listed files gone, another one there
    with pytest.raises(BagError, match="metadata.yaml lists " + mcap.name):
        BagReader(bag)


def test_nothing_readable_writes_no_report(whole, tmp_path, capsys):
    directory, _, steps = whole
    bag, mcap = _copy(directory, tmp_path, "header-only")
    mcap.write_bytes(mcap.read_bytes()[:2000])  # not even one chunk
    out = tmp_path / "out"
    out.mkdir()
    (out / "report.md").write_text("# an old report of another run\n")
    code, err, text = report(bag, out, capsys)
    assert code == 1 and len(err) == 1 and err[0].startswith("abgs: error: ")
    # nothing new written, and the old report.md gone: it must not stand for this bag
    assert "read 0 of" in err[0] and text == "" and not (out / "report.md").exists()


def test_subprocess_one_line_no_traceback(whole, tmp_path):
    directory, _, steps = whole
    bag, mcap = _copy(directory, tmp_path, "cut")
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 3])
    read = readable_steps(mcap)
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])
    )
    proc = subprocess.run(
        [sys.executable, "-m", "abgs_ros.cli", "report", str(mcap), "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        cwd=ROOT,
    )
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("abgs: warning: ")
    assert "Traceback" not in proc.stderr
    assert (
        (tmp_path / "out" / "report.md")
        .read_text()
        .startswith(f"**Incomplete bag**: read {read} of {steps} steps")
    )


def test_a_bag_beside_an_edited_metrics_json_reports_the_bag(whole, tmp_path, capsys):
    """metrics.json edited by hand (or another run's of the same step count): the whole
    bag is reported from its own messages, the disagreement named, exit status 1."""
    directory, _, steps = whole
    out_dir, _ = _copy(directory, tmp_path, "edited")
    metrics = json.loads((out_dir / "metrics.json").read_text())
    metrics["stopping_distance_m"] = 12.0
    (out_dir / "metrics.json").write_text(json.dumps(metrics))
    code, err, text = report(out_dir, tmp_path / "report", capsys)
    assert code == 1 and len(err) == 1 and "stopping_distance_m = 12.0" in err[0], err
    assert float(metric_rows(text)["stopping_distance_m"]) != 12.0
    assert metric_rows(text)["steps"] == str(steps)
