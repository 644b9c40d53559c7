"""Digests of every scenario x mode run of the in-process engine, for the regression test.

test/test_regression.py checks that, with ideal sensing, load sensitivity, relaxation
and compliance switched off (config/regression.yaml), every scenario still gives the
numbers of the commit named in test/data/ideal_baseline.json, bit for bit.  The file is
a pin of that commit's behaviour, not an expectation of physics: regenerate it only
from the commit it names, e.g.

    git worktree add /tmp/base <commit> && cd /tmp/base && \
        python scripts/ideal_baseline.py --out test/data/ideal_baseline.json

``--code DIR`` runs the package found in DIR (a checkout of that commit) instead of
this tree's, with DIR's config/; ``--out -`` prints the document.  The digests are
exact only on the machine that made them: the last bit of libm's and numpy's
elementary functions depends on the CPU (numpy's AVX-512 exp, glibc's FMA variants),
and the ABS limit cycle carries such a bit into every column.  test/test_regression.py
therefore runs the pinned commit's code this way on the machine under test.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def column_digests(config, scenario: str, mode: str) -> dict[str, str]:
    """sha256 of every column's float64 bytes, by column name."""
    from abgs_ros.sim.engine import run_inprocess

    arrays = run_inprocess(config, scenario, mode).series.arrays()
    return {
        name: hashlib.sha256(values.astype("<f8").tobytes()).hexdigest()[:16]
        for name, values in arrays.items()
    }


def digests(extra_files: list[Path]) -> dict[str, dict[str, str]]:
    from abgs_ros.model.params import default_config_files, load_config
    from abgs_ros.model.schema import MODES

    config = load_config(default_config_files() + extra_files, {})
    return {
        f"{scenario}/{mode}": column_digests(config, scenario, mode)
        for scenario in sorted(config.scenarios)
        for mode in MODES
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="the JSON file to write, - for stdout")
    parser.add_argument("--config", type=Path, action="append", default=[])
    parser.add_argument("--code", type=Path, help="run the package in this directory")
    args = parser.parse_args()
    code = (args.code or ROOT).resolve()
    sys.path.insert(0, str(code))
    commit = subprocess.run(
        ["git", "rev-parse", "HEAD"], cwd=code, capture_output=True, text=True
    ).stdout.strip()
    document = {"commit": commit or None, "runs": digests(args.config)}
    text = json.dumps(document, indent=1, sort_keys=True) + "\n"
    if args.out == "-":
        sys.stdout.write(text)
    else:
        Path(args.out).write_text(text)


if __name__ == "__main__":
    main()
