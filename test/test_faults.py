"""Bad input and failing I/O: one line ``abgs: error: ...``, the right status, no traceback.

The battery calls ``abgs_ros.cli.main`` in this process (argparse's SystemExit taken as
the status) with everything that would start work (the engine, the compiler, the
bench, the tuning trials, a ROS session) replaced by a tripwire, so a refusal that
comes too late fails the case instead of running for minutes.  A few cases go
through the installed ``abgs`` executable; read-only and full file systems are
tmpfs mounts inside ``unshare --mount`` (the tests run as root: chmod stops nothing).
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
from faults_support import ABGS, LONG, P, assert_one_error, run_main

RUN = ("run", "--scenario", "straight_dry", "--mode", "abs", "--out", "{tmp}/r")
COMPARE = ("compare", "--scenarios", "straight_dry", "--modes", "abs", "--out", "{tmp}/r")
TUNE = ("tune", "--out", "{tmp}/t.yaml")

BATTERY = [
    # ------------------------------------------------------------ the abgs command
    P(needle="COMMAND", id="no-command"),
    P("nosuch", needle="nosuch", id="unknown-command"),
    P("--bogus", "scenarios", needle="--bogus", id="unknown-top-option"),
    P("run", needle="--scenario", id="run-no-scenario"),
    P(
        "run",
        "--scenario",
        "straight_dry",
        "--layout",
        "split",
        needle="--layout",
        id="run-layout-inprocess",
    ),
    P(
        "run",
        "--scenario",
        "straight_dry",
        "--engine",
        "graph",
        "--layout",
        "nope",
        needle="--layout",
        id="run-bad-layout",
    ),
    P("compare", "--layout", "processes", needle="--layout", id="compare-layout-inprocess"),
    P("run", "--scenario", "nope", "--out", "{tmp}/r", needle="nope", id="run-unknown-scenario"),
    P("run", "--scenario", "straight_dry", "--mode", "bogus", needle="--mode", id="run-bad-mode"),
    P(
        "run",
        "--scenario",
        "straight_dry",
        "--engine",
        "warp",
        needle="--engine",
        id="run-bad-engine",
    ),
    P(*RUN, "--bogus-flag", needle="--bogus-flag", id="run-unknown-option"),
    P(*RUN, "--set", "noequals", needle="noequals", id="set-no-equals"),
    P(*RUN, "--set", "=5", needle="=5", id="set-no-key"),
    P(*RUN, "--set", "vehicle.no_such_key=1", needle="vehicle.no_such_key", id="set-unknown-key"),
    P(*RUN, "--set", "vehicle.mass_kg=nan", needle="vehicle.mass_kg", id="set-nan"),
    P(*RUN, "--set", "vehicle.mass_kg=.nan", needle="finite", id="set-yaml-nan"),
    P(*RUN, "--set", "vehicle.mass_kg=inf", needle="finite", id="set-inf"),
    P(*RUN, "--set", "vehicle.mass_kg=-.inf", needle="finite", id="set-yaml-neg-inf"),
    P(*RUN, "--set", "vehicle.mass_kg=Infinity", needle="finite", id="set-infinity"),
    P(*RUN, "--set", "vehicle.mass_kg=1e400", needle="finite", id="set-overflow"),
    P(*RUN, "--set", "vehicle.mass_kg=0", needle="vehicle.mass_kg", id="set-zero-mass"),
    P(*RUN, "--set", "vehicle.mass_kg=-5", needle="(0, 50000]", id="set-negative"),
    P(*RUN, "--set", "vehicle.mass_kg=1e9", needle="vehicle.mass_kg", id="set-too-big"),
    P(
        *RUN,
        "--set",
        "vehicle.mass_kg=1" + "0" * 400,
        needle="vehicle.mass_kg",
        id="set-400-digits",
    ),
    P(*RUN, "--set", "vehicle.mass_kg=big", needle="'big'", id="set-not-a-number"),
    P(*RUN, "--set", "vehicle.mass_kg=true", needle="vehicle.mass_kg", id="set-bool-for-float"),
    P(*RUN, "--set", "vehicle.mass_kg=[1,2]", needle="vehicle.mass_kg", id="set-list"),
    P(*RUN, "--set", "vehicle.mass_kg=" + "9" * 5000 + "x", needle="...", id="set-huge-text"),
    P(
        *RUN,
        "--set",
        "slip.estimator_grid_points=2.5",
        needle="whole number",
        id="set-int-not-whole",
    ),
    P(*RUN, "--set", "slip.estimator_grid_points=1e400", needle="not a finite", id="set-int-inf"),
    P(*RUN, "--set", "slip.rate_limit_tracking=maybe", needle="true or false", id="set-bool-word"),
    P(*RUN, "--set", "tyre.lateral_model=quadratic", needle="'combined'", id="set-bad-choice"),
    P(
        *RUN,
        "--set",
        "scenarios.straight_dry.surface_left=tarmac",
        needle="surface_left",
        id="set-unknown-surface",
    ),
    P(
        *RUN,
        "--set",
        "scenarios.straight_dry.brake_onset_s=50",
        needle="scenarios.straight_dry.brake_onset_s",
        id="onset-after-duration",
    ),
    P(
        *RUN,
        "--set",
        "scenarios.straight_dry.brake_onset_s=20",
        needle="duration_s",
        id="onset-at-duration",
    ),
    P(
        *RUN,
        "--set",
        "scenarios.split_mu.brake_onset_s=4.5e1",
        needle="before the scenario's duration_s (30 s)",
        id="onset-other-scenario",
    ),
    P(*RUN, "--set", "sim.max_substep_s=0.05", needle="sim.max_substep_s", id="substep-period"),
    P(
        *RUN,
        "--set",
        "vehicle.unsprung_mass_front_kg=4000",
        needle="vehicle.mass_kg",
        id="sprung-mass",
    ),
    P(*RUN, "--engine", "graph", "--namespace", "bad name", needle="not a ROS namespace", id="ns"),
    # rcl refused it only once the nodes ran: exit 1 and a library's traceback in a log
    P(*RUN, "--engine", "graph", "--namespace", "/" + "a" * 230, needle="at most", id="ns-long"),
    # ------------------------------------------------------------ parameter files
    P(
        *RUN,
        "--params-file",
        "{fx}/malformed.yaml",
        needle="malformed YAML at line",
        id="file-malformed",
    ),
    P(*RUN, "--params-file", "{fx}/latin1.yaml", needle="not UTF-8", id="file-not-utf8"),
    P(*RUN, "--params-file", "{fx}/big.yaml", needle="1 MiB", id="file-too-big"),
    P(*RUN, "--params-file", "{fx}/dir", needle="{fx}/dir: is a directory", id="file-is-dir"),
    P(*RUN, "--params-file", "{fx}/nosuch.yaml", needle="{fx}/nosuch.yaml", id="file-missing"),
    P(*RUN, "--params-file", "{fx}/file/x.yaml", needle="Not a directory", id="file-under-file"),
    P(*RUN, "--params-file", "{fx}/" + LONG, needle="File name too long", id="file-long-name"),
    P(*RUN, "--params-file", "{fx}/list.yaml", needle="must map node names", id="file-list"),
    P(
        *RUN,
        "--params-file",
        "{fx}/noparams.yaml",
        needle="ros__parameters",
        id="file-no-ros-parameters",
    ),
    P(
        *RUN,
        "--params-file",
        "{fx}/paramslist.yaml",
        needle="expected a mapping",
        id="file-params-not-mapping",
    ),
    P(
        *RUN,
        "--params-file",
        "{fx}/unknown.yaml",
        needle="vehicle.wingspan_m",
        id="file-unknown-key",
    ),
    P(*RUN, "--params-file", "{fx}/wrongtype.yaml", needle="'heavy'", id="file-wrong-type"),
    P(*RUN, "--params-file", "{fx}/bool.yaml", needle="vehicle.mass_kg", id="file-bool"),
    P(*RUN, "--params-file", "{fx}/nan.yaml", needle="finite", id="file-nan"),
    P(*RUN, "--params-file", "{fx}/quotednan.yaml", needle="finite", id="file-quoted-nan"),
    P(*RUN, "--params-file", "{fx}/inf.yaml", needle="finite", id="file-inf"),
    P(
        *RUN,
        "--params-file",
        "{fx}/neginf.yaml",
        needle="slip.kp_nm: got -inf, not a finite",
        id="file-neg-inf",
    ),
    P(*RUN, "--params-file", "{fx}/neg.yaml", needle="vehicle.mass_kg", id="file-out-of-range"),
    P(*RUN, "--params-file", "{fx}/range.yaml", needle="slip.target_slip", id="file-slip-range"),
    P(
        *RUN,
        "--params-file",
        "{fx}/notwhole.yaml",
        needle="estimator_grid_points",
        id="file-int-not-whole",
    ),
    P(*RUN, "--params-file", "{fx}/onset.yaml", needle="brake_onset_s", id="file-onset"),
    P(*RUN, "--params-file", "{fx}/nul.yaml", needle="malformed YAML", id="file-nul-byte"),
    P(*RUN, "--params-file", "{fx}/deep.yaml", needle="nested too deeply", id="file-deep"),
    P(*RUN, "--params-file", "{fx}/unhashable.yaml", needle="unhashable", id="file-unhashable"),
    P(
        *RUN,
        "--params-file",
        "{fx}/duplicate.yaml",
        needle="at line 5: key 'mass_kg' given twice",
        id="file-duplicate-key",
    ),
    P(*RUN, "--params-file", "{fx}/selfref.yaml", needle="nested too deeply", id="file-self-ref"),
    P(*RUN, "--params-file", "{fx}/laughs.yaml", needle="more than", id="file-alias-bomb"),
    # ------------------------------------------------------------ scenarios
    P("scenarios", "--set", "vehicle.mass_kg=nan", needle="vehicle.mass_kg", id="scenarios-nan"),
    P("scenarios", "--params-file", "{fx}/dir", needle="directory", id="scenarios-dir-file"),
    P(
        "scenarios",
        "--params-file",
        "{fx}/big.yaml",
        needle="{fx}/big.yaml: 1153",
        id="scenarios-big-file",
    ),
    P("scenarios", "--bogus", needle="--bogus", id="scenarios-unknown-option"),
    # ------------------------------------------------------------ compare
    P(*COMPARE, "--jobs", "-3", needle="--jobs", id="compare-jobs-negative"),
    P(*COMPARE, "--jobs", "0", needle="--jobs", id="compare-jobs-zero"),
    P(*COMPARE, "--jobs", "1.5", needle="whole number", id="compare-jobs-fraction"),
    P(*COMPARE, "--jobs", "many", needle="--jobs", id="compare-jobs-word"),
    P(*COMPARE, "--jobs", "nan", needle="--jobs", id="compare-jobs-nan"),
    P(
        "compare",
        "--scenarios",
        "",
        "--out",
        "{tmp}/r",
        needle="--scenarios",
        id="compare-scenarios-empty",
    ),
    P("compare", "--modes", "", "--out", "{tmp}/r", needle="--modes", id="compare-modes-empty"),
    P(
        "compare",
        "--scenarios",
        "straight_dry,,split_mu",
        "--out",
        "{tmp}/r",
        needle="--scenarios",
        id="compare-scenarios-gap",
    ),
    P(
        "compare",
        "--scenarios",
        ",",
        "--out",
        "{tmp}/r",
        needle="--scenarios",
        id="compare-scenarios-comma",
    ),
    P(
        "compare",
        "--modes",
        "abs,nosuch",
        "--out",
        "{tmp}/r",
        needle="'nosuch'; allowed: none",
        id="compare-unknown-mode",
    ),
    P(
        "compare",
        "--scenarios",
        "nosuch",
        "--out",
        "{tmp}/r",
        needle="allowed: brake_in_turn_dry",
        id="compare-unknown-scenario",
    ),
    P(*COMPARE, "--engine", "warp", needle="--engine", id="compare-bad-engine"),
    P(
        *COMPARE,
        "--set",
        "slip.target_slip=inf",
        needle="slip.target_slip: got inf, not a finite",
        id="compare-set-inf",
    ),
    # ------------------------------------------------------------ output paths (I/O: 1)
    P(
        "run",
        "--scenario",
        "straight_dry",
        "--out",
        "{fx}/file",
        status=1,
        needle="{fx}/file: File exists",
        id="run-out-is-file",
    ),
    P(
        "run",
        "--scenario",
        "straight_dry",
        "--out",
        "{fx}/file/sub",
        status=1,
        needle="{fx}/file/sub: Not a directory",
        id="run-out-under-file",
    ),
    P(
        "run",
        "--scenario",
        "straight_dry",
        "--out",
        "{tmp}/" + LONG,
        status=1,
        needle="File name too long",
        id="run-out-long-name",
    ),
    P(
        "run",
        "--scenario",
        "straight_dry",
        "--out",
        "{tmp}/" + LONG + "/deeper",
        status=1,
        needle="File name too long",
        id="run-out-long-parent",
    ),
    P(
        "compare",
        "--scenarios",
        "split_mu",
        "--modes",
        "abs",
        "--out",
        "{fx}/file",
        status=1,
        needle="{fx}/file",
        id="compare-out-is-file",
    ),
    P(
        "compare",
        "--scenarios",
        "split_mu",
        "--modes",
        "abs",
        "--out",
        "{tmp}/" + LONG,
        status=1,
        needle="File name too long",
        id="compare-out-long-name",
    ),
    P("tune", "--out", "{fx}/file/x.yaml", status=1, needle="{fx}/file", id="tune-out-under-file"),
    P(
        "tune",
        "--out",
        "{fx}/dir",
        status=1,
        needle="{fx}/dir: Is a directory",
        id="tune-out-is-dir",
    ),
    P(
        "tune",
        "--out",
        "{tmp}/" + LONG + ".yaml",
        status=1,
        needle="File name too long",
        id="tune-out-long-name",
    ),
    P(
        "tune",
        "--out",
        "{tmp}/" + LONG + "/x.yaml",
        status=1,
        needle="File name too long",
        id="tune-out-long-parent",
    ),
    # ------------------------------------------------------------ tune
    P(*TUNE, "--speed", "nan", needle="--speed: must be a finite", id="tune-speed-nan"),
    P(*TUNE, "--speed", "inf", needle="--speed", id="tune-speed-inf"),
    P(*TUNE, "--speed", "-3", needle="--speed", id="tune-speed-negative"),
    P(*TUNE, "--speed", "0", needle="--speed", id="tune-speed-zero"),
    P(*TUNE, "--speed", "fast", needle="--speed", id="tune-speed-word"),
    P(*TUNE, "--wheel", "7", needle="--wheel", id="tune-wheel-7"),
    P(*TUNE, "--wheel", "1.5", needle="--wheel", id="tune-wheel-fraction"),
    P(*TUNE, "--wheel", "-1", needle="--wheel", id="tune-wheel-negative"),
    P(*TUNE, "--slip", "1.5", needle="--slip", id="tune-slip-range"),
    P(*TUNE, "--slip", "nan", needle="--slip: must be a finite", id="tune-slip-nan"),
    P(*TUNE, "--method", "bode", needle="--method", id="tune-bad-method"),
    P(*TUNE, "--rule", "nosuch", needle="--rule", id="tune-bad-rule"),
    P(*TUNE, "--surface", "tarmac", needle="tarmac", id="tune-unknown-surface"),
    P(*TUNE, "--set", "slip.tune_wheel=9", needle="slip.tune_wheel", id="tune-set-wheel"),
    P(*TUNE, "--params-file", "{fx}/latin1.yaml", needle="{fx}/latin1.yaml", id="tune-file"),
    # ------------------------------------------------------------ bench
    P("bench", "--samples", "0", needle="--samples", id="bench-samples-zero"),
    P("bench", "--samples", "-5", needle="--samples", id="bench-samples-negative"),
    P("bench", "--samples", "lots", needle="--samples", id="bench-samples-word"),
    P("bench", "--scenario", "nosuch", needle="nosuch", id="bench-unknown-scenario"),
    P("bench", "--mode", "nosuch", needle="--mode", id="bench-unknown-mode"),
    P("bench", "--set", "vehicle.mass_kg=nan", needle="vehicle.mass_kg", id="bench-set-nan"),
    P("bench", "--set", "noequals", needle="noequals", id="bench-set-no-equals"),
    # ------------------------------------------------------------ topic
    P("topic", needle="{list,echo}", id="topic-no-verb"),
    P("topic", "bogus", needle="bogus", id="topic-unknown-verb"),
    P("topic", "echo", needle="topic_name", id="topic-echo-no-topic"),
    P("topic", "echo", "/x", "--count", "0", needle="--count", id="topic-count-zero"),
    P("topic", "echo", "/x", "--timeout", "nan", needle="--timeout", id="topic-timeout-nan"),
    P("topic", "echo", "/x", "--timeout", "-1", needle="--timeout", id="topic-timeout-negative"),
    P("topic", "echo", "/x", "--qos-depth", "-1", needle="--qos-depth", id="topic-depth"),
    P(
        "topic",
        "echo",
        "/x",
        "--qos-reliability",
        "maybe",
        needle="--qos-reliability",
        id="topic-reliability",
    ),
    P("topic", "list", "--spin-time", "inf", needle="--spin-time", id="topic-spin-inf"),
    # ------------------------------------------------------------ report, replay
    P("report", needle="RUN_DIR", id="report-no-dir"),
    P("report", "{tmp}/nope", needle="{tmp}/nope", id="report-missing-dir"),
    P("replay", "{tmp}/nope", needle="{tmp}/nope", id="replay-missing-bag"),
    P("replay", needle="bag", id="replay-no-bag"),
    P("replay", "--rate", "x", "{tmp}/nope", needle="--rate", id="replay-rate-word"),
    P("replay", "--rate", "-1", "{tmp}/nope", needle="--rate", id="replay-rate-negative"),
    P("replay", "--rate", "nan", "{tmp}/nope", needle="--rate", id="replay-rate-nan"),
    P(
        "replay",
        "{tmp}/nope",
        "--wait-for-subscribers",
        "many",
        needle="--wait-for-subscribers",
        id="replay-wait-word",
    ),
]


def _expand(text: str, fx: Path, tmp: Path) -> str:
    return text.replace("{fx}", str(fx)).replace("{tmp}", str(tmp)).replace("{long}", LONG)


@pytest.mark.parametrize("argv, status, needle", BATTERY)
def test_bad_input(fx, tmp_path, capsys, tripwires, argv, status, needle):
    code = run_main([_expand(a, fx, tmp_path) for a in argv])
    out, err = capsys.readouterr()
    assert_one_error(code, out, err, status, _expand(needle, fx, tmp_path))
    # refused before any output was made
    assert not (tmp_path / "r").exists() and not (tmp_path / "t.yaml").exists()


def test_battery_is_big_enough():
    assert len(BATTERY) >= 60


# ------------------------------------------------------------ the real executable
SUBPROCESS = [
    P(needle="COMMAND", id="no-command"),
    P(
        "run",
        "--scenario",
        "straight_dry",
        "--set",
        "vehicle.mass_kg=nan",
        "--out",
        "{tmp}/r",
        needle="vehicle.mass_kg",
        id="run-nan",
    ),
    P("scenarios", "--params-file", "{fx}/latin1.yaml", needle="not UTF-8", id="not-utf8"),
    P("scenarios", "--params-file", "{fx}/big.yaml", needle="1 MiB", id="big-file"),
    P(
        "run",
        "--scenario",
        "straight_dry",
        "--out",
        "{fx}/file",
        status=1,
        needle="{fx}/file",
        id="out-is-file",
    ),
    P("tune", "--speed", "nan", needle="--speed", id="tune-nan"),
    P("bench", "--samples", "0", needle="--samples", id="bench-samples"),
    P("topic", "echo", "/x", "--count", "0", needle="--count", id="topic-count"),
    P("compare", "--jobs", "0", needle="--jobs", id="compare-jobs"),
]


@pytest.mark.parametrize("argv, status, needle", SUBPROCESS)
def test_bad_input_executable(fx, tmp_path, argv, status, needle):
    proc = subprocess.run(
        [str(ABGS), *[_expand(a, fx, tmp_path) for a in argv]],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=tmp_path,
    )
    assert_one_error(
        proc.returncode, proc.stdout, proc.stderr, status, _expand(needle, fx, tmp_path)
    )
    assert not (tmp_path / "r").exists() and not (tmp_path / "runs").exists()
