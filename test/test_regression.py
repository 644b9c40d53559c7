"""With ideal sensing and the later physics switched off (config/regression.yaml),
every scenario in every mode gives the numbers of the commit that
test/data/ideal_baseline.json names, bit for bit.

The reference is that commit's own code, run on this machine from git
(scripts/ideal_baseline.py --code): the last bit of libm's and numpy's elementary
functions can depend on the CPU (numpy's AVX-512 exp; glibc's FMA variants, which
change libm's exp here when switched off), and the ABS limit cycle carries such a bit
into every column.  An AMD EPYC without AVX-512 gave other digests than the machine
that made the file for 4 of the 37 runs, with the commit's own code as with today's.
The stored digests are what that commit gave on the machine that pinned it, used
only where git does not have the commit (a shallow clone, an sdist).  This is a
pin of behaviour, not an expectation of physics: the physics is tested against
closed forms and independent references elsewhere.  Columns added since (the
sensors' readings, the estimate) are not in the pin.
"""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import tarfile
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))

import ideal_baseline  # noqa: E402

from abgs_ros.model.params import default_config_files, load_config  # noqa: E402

BASELINE = json.loads((ROOT / "test" / "data" / "ideal_baseline.json").read_text())
RUNS = sorted(BASELINE["runs"])


def start_commit_digests(commit: str, tmp: Path) -> subprocess.Popen | None:
    """A process printing the digests of ``commit``'s own code run here (it runs on the
    other core while this one computes today's), or None when git cannot give it."""
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", "--format=tar", commit], capture_output=True
    )
    if archive.returncode != 0:
        return None
    with tarfile.open(fileobj=io.BytesIO(archive.stdout)) as tar:
        tar.extractall(tmp, filter="data")
    env = {k: v for k, v in os.environ.items() if k != "ABGS_CONFIG_DIR"}
    return subprocess.Popen(
        [sys.executable, str(ROOT / "scripts" / "ideal_baseline.py")]
        + ["--code", str(tmp), "--out", "-"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=tmp,
    )


@pytest.fixture(scope="module")
def digests(tmp_path_factory, config) -> tuple[dict, dict]:
    """(today's digests, the pinned commit's), every pinned run."""
    made = start_commit_digests(BASELINE["commit"], tmp_path_factory.mktemp("pinned_commit"))
    try:
        today = {run: ideal_baseline.column_digests(config, *run.split("/")) for run in RUNS}
        if made is None:
            warnings.warn(
                f"git has no commit {BASELINE['commit'][:7]}: comparing with the digests "
                "it gave on the machine that pinned it (exact only on a CPU like that one)",
                stacklevel=1,
            )
            return today, BASELINE["runs"]
        out, err = made.communicate(timeout=900)
    finally:
        if made is not None and made.poll() is None:
            made.kill()
            made.wait()
    assert made.returncode == 0, err[-3000:]
    return today, json.loads(out)["runs"]


@pytest.fixture(scope="module")
def config():
    return load_config(default_config_files() + [ROOT / "config" / "regression.yaml"], {})


def test_the_pin_covers_every_scenario_and_mode(config):
    from abgs_ros.model.schema import MODES

    pinned = {run.split("/")[0] for run in RUNS}
    assert pinned <= set(config.scenarios), "a pinned scenario is gone from config/"
    assert sorted(f"{s}/{m}" for s in pinned for m in MODES) == RUNS
    assert len(pinned) >= 8


@pytest.mark.parametrize("run", RUNS)
def test_today_numbers_bit_for_bit(digests, run):
    today, pinned = digests
    got = today[run]
    want = {name: pinned[run][name] for name in BASELINE["runs"][run]}
    differ = sorted(name for name in want if got.get(name) != want[name])
    assert not differ, f"{run}: columns differ from {BASELINE['commit'][:7]}: {differ}"
