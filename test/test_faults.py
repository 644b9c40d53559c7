"""Bad input and failing I/O: one line ``abgs: error: ...``, the right status, no traceback.

The battery calls ``abgs_ros.cli.main`` in this process (argparse's SystemExit taken as
the status) with everything that would start work (the engine, the compiler, the
bench, the tuning trials, a ROS session) replaced by a tripwire, so a refusal that
comes too late fails the case instead of running for minutes.  A few cases go
through the installed ``abgs`` executable; read-only and full file systems are
tmpfs mounts inside ``unshare --mount`` (the tests run as root: chmod stops nothing).
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

from abgs_ros import cli
from abgs_ros.errors import RunFailed
from abgs_ros.model.params import MAX_PARAMETER_FILE_BYTES, load_config, parse_override
from abgs_ros.outputs import write_text_atomic

REPO = Path(__file__).resolve().parents[1]
ABGS = REPO / ".venv" / "bin" / "abgs"
LONG = "a" * 300  # one path component beyond NAME_MAX (255)

PARAMS = "/**:\n  ros__parameters:\n"

# name -> bytes of the fixture files the cases refer to as {fx}/NAME
FILES: dict[str, bytes] = {
    "file": b"not a directory\n",
    "malformed.yaml": (PARAMS + "    vehicle: {mass_kg: [1500\n").encode(),
    "latin1.yaml": (PARAMS + "    scenarios:\n      straight_dry:\n        description: ").encode()
    + b"caf\xe9 au lait\n",
    "list.yaml": b"- vehicle\n- mass_kg\n",
    "noparams.yaml": b"/**:\n  vehicle: {mass_kg: 1500.0}\n",
    "paramslist.yaml": b"/**:\n  ros__parameters: [1, 2]\n",
    "unknown.yaml": (PARAMS + "    vehicle: {wingspan_m: 3.0}\n").encode(),
    "wrongtype.yaml": (PARAMS + "    vehicle: {mass_kg: heavy}\n").encode(),
    "bool.yaml": (PARAMS + "    vehicle: {mass_kg: true}\n").encode(),
    "nan.yaml": (PARAMS + "    vehicle: {mass_kg: .nan}\n").encode(),
    "quotednan.yaml": (PARAMS + "    vehicle: {mass_kg: 'nan'}\n").encode(),
    "inf.yaml": (PARAMS + "    vehicle: {mass_kg: .inf}\n").encode(),
    "neginf.yaml": (PARAMS + "    slip: {kp_nm: -.inf}\n").encode(),
    "neg.yaml": (PARAMS + "    vehicle: {mass_kg: -5}\n").encode(),
    "range.yaml": (PARAMS + "    slip: {target_slip: 1.5}\n").encode(),
    "notwhole.yaml": (PARAMS + "    slip: {estimator_grid_points: 2.5}\n").encode(),
    "onset.yaml": (PARAMS + "    scenarios: {straight_dry: {brake_onset_s: 25.0}}\n").encode(),
    "nul.yaml": (PARAMS + "    vehicle: {mass_kg: 1\0}\n").encode(),
    "deep.yaml": (PARAMS + "    vehicle: " + "[" * 50000 + "\n").encode(),
    "unhashable.yaml": (PARAMS + "    ? [a, b]\n    : 1\n").encode(),
    "selfref.yaml": (PARAMS + "    a: &x {b: *x}\n").encode(),
    # 2^18 keys once the aliases are expanded (a few more would eat the memory of a
    # loader without the limit): refused, not expanded
    "laughs.yaml": (
        PARAMS
        + "    a0: &a0 {x: 1, y: 2}\n"
        + "".join(f"    a{i}: &a{i} {{p: *a{i - 1}, q: *a{i - 1}}}\n" for i in range(1, 18))
    ).encode(),
}
# valid YAML (comments) over the limit: only the size can refuse it
BIG_BYTES = MAX_PARAMETER_FILE_BYTES + MAX_PARAMETER_FILE_BYTES // 10


@pytest.fixture(scope="module")
def fx(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("faults")
    for name, data in FILES.items():
        (root / name).write_bytes(data)
    line = b"# " + b"x" * 1021 + b"\n"
    valid = (PARAMS + "    vehicle: {mass_kg: 1500.0}\n").encode()
    (root / "big.yaml").write_bytes(valid + line * (BIG_BYTES // len(line)))
    (root / "dir").mkdir()
    return root


class WorkStarted(AssertionError):
    """A case got past validation into real work."""


@pytest.fixture
def tripwires(monkeypatch):
    import abgs_ros.control.tuning as tuning
    import abgs_ros.ros.tools.bench as bench
    import abgs_ros.ros.tools.topic_tool as topic_tool
    import abgs_ros.sim.engine as engine

    def trip(*_args, **_kwargs):
        raise WorkStarted("the work started before the input was refused")

    monkeypatch.setattr(cli, "ensure_compiled", trip)
    monkeypatch.setattr(engine, "run_inprocess", trip)
    monkeypatch.setattr(bench, "measure", trip)
    monkeypatch.setattr(tuning, "analytic_ultimate", trip)
    monkeypatch.setattr(tuning, "ziegler_nichols", trip)
    monkeypatch.setattr(tuning, "relay", trip)
    monkeypatch.setattr(topic_tool, "_Session", trip)


def run_main(argv: list[str]) -> int:
    try:
        return cli.main(argv)
    except SystemExit as exc:  # argparse's exit, as the executable would see it
        return exc.code


def assert_one_error(
    status, out: str, err: str, expected: int, needle: str, prefixes=("abgs: error:",)
) -> str:
    assert "Traceback" not in out + err, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert status == expected, (status, err)
    assert len(lines) == 1, err
    assert lines[0].startswith(prefixes), lines[0]
    assert needle in lines[0], (needle, lines[0])
    return lines[0]


def P(*argv, status=2, needle, id):  # noqa: N802 - reads as a table row
    return pytest.param(list(argv), status, needle, id=id)


RUN = ("run", "--scenario", "straight_dry", "--mode", "abs", "--out", "{tmp}/r")
COMPARE = ("compare", "--scenarios", "straight_dry", "--modes", "abs", "--out", "{tmp}/r")
TUNE = ("tune", "--out", "{tmp}/t.yaml")

BATTERY = [
    # ------------------------------------------------------------ the abgs command
    P(needle="COMMAND", id="no-command"),
    P("nosuch", needle="nosuch", id="unknown-command"),
    P("--bogus", "scenarios", needle="--bogus", id="unknown-top-option"),
    P("run", needle="--scenario", id="run-no-scenario"),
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
