"""What the fault tests share: fixture files, tripwires, the one-line-error check."""

from __future__ import annotations

from pathlib import Path

import pytest

from abgs_ros import cli
from abgs_ros.model.params import MAX_PARAMETER_FILE_BYTES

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
    # PyYAML keeps the last of two values silently
    "duplicate.yaml": (
        PARAMS + "    vehicle:\n      mass_kg: 1500.0\n      mass_kg: 1800.0\n"
    ).encode(),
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


class WorkStarted(AssertionError):
    """A case got past validation into real work."""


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
