"""Digests of every scenario x mode run of the in-process engine, for the regression test.

test/test_regression.py checks that, with ideal sensing, load sensitivity, relaxation
and compliance switched off (config/regression.yaml), every scenario still gives the
numbers of the commit named in test/data/ideal_baseline.json, bit for bit.  The file is
a pin of that commit's behaviour, not an expectation of physics: regenerate it only
from the commit it names, e.g.

    git worktree add /tmp/base <commit> && cd /tmp/base && \
        python scripts/ideal_baseline.py --out test/data/ideal_baseline.json

(a run of the current tree with --check compares instead of writing).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from abgs_ros.model.params import default_config_files, load_config  # noqa: E402
from abgs_ros.model.schema import MODES  # noqa: E402
from abgs_ros.sim.engine import run_inprocess  # noqa: E402


def column_digests(config, scenario: str, mode: str) -> dict[str, str]:
    """sha256 of every column's float64 bytes, by column name."""
    arrays = run_inprocess(config, scenario, mode).series.arrays()
    return {
        name: hashlib.sha256(values.astype("<f8").tobytes()).hexdigest()[:16]
        for name, values in arrays.items()
    }


def digests(extra_files: list[Path]) -> dict[str, dict[str, str]]:
    config = load_config(default_config_files() + extra_files, {})
    return {
        f"{scenario}/{mode}": column_digests(config, scenario, mode)
        for scenario in sorted(config.scenarios)
        for mode in MODES
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--config", type=Path, action="append", default=[])
    args = parser.parse_args()
    commit = subprocess.run(
        ["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.strip()
    document = {"commit": commit, "runs": digests(args.config)}
    args.out.write_text(json.dumps(document, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    main()
