"""With ideal sensing and the later physics switched off (config/regression.yaml),
every scenario in every mode gives the numbers of the commit that
test/data/ideal_baseline.json names, bit for bit.

The digests are a pin of that commit's behaviour (scripts/ideal_baseline.py says how
they were made and how to remake them from that commit), not an expectation of
physics: the physics is tested against closed forms and independent references
elsewhere.  Columns added since (the sensors' readings, the estimate) are not in the
pin.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))

import ideal_baseline  # noqa: E402

from abgs_ros.model.params import default_config_files, load_config  # noqa: E402

BASELINE = json.loads((ROOT / "test" / "data" / "ideal_baseline.json").read_text())
RUNS = sorted(BASELINE["runs"])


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
def test_today_numbers_bit_for_bit(config, run):
    scenario, mode = run.split("/")
    got = ideal_baseline.column_digests(config, scenario, mode)
    want = BASELINE["runs"][run]
    differ = sorted(name for name in want if got.get(name) != want[name])
    assert not differ, f"{run}: columns differ from {BASELINE['commit'][:7]}: {differ}"
