"""The compiled kernels are the Python source they are compiled from (abgs_ros/jit.py):
the same run interpreted (ABGS_NO_JIT=1, numba not imported) gives the same numbers."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from abgs_ros import jit
from abgs_ros.model.params import load_config
from abgs_ros.sim.engine import run_inprocess

CASES = [
    ("straight_dry", "abs", {}),
    # in a turn, with noisy sensors and the estimator: lateral slips and velocities are
    # not 0, so the kernels' hypot must be the C library's interpreted too (jit.hypot)
    (
        "brake_in_turn_dry",
        "integrated",
        {"sensing.model": "realistic", "scenarios.brake_in_turn_dry.duration_s": 1.5},
    ),
]


@pytest.mark.parametrize("scenario, mode, overrides", CASES, ids=[c[0] for c in CASES])
def test_interpreted_run_equals_the_compiled_one(tmp_path, scenario, mode, overrides):
    assert jit.JIT, (
        "numba is a requirement (requirements.txt); without it the engine is ~15x slower"
    )
    env = dict(os.environ, ABGS_NO_JIT="1")
    script = (
        "import json, sys; from abgs_ros import jit; "
        "from abgs_ros.model.params import load_config; "
        "from abgs_ros.sim.engine import run_inprocess; assert not jit.JIT; "
        "c = load_config(overrides=json.loads(sys.argv[2])); "
        "r = run_inprocess(c, sys.argv[3], sys.argv[4]); "
        "json.dump(r.series.rows, open(sys.argv[1], 'w'))"
    )
    out = tmp_path / "rows.json"
    subprocess.run(
        [sys.executable, "-c", script, str(out), json.dumps(overrides), scenario, mode],
        env=env,
        check=True,
        timeout=300,
    )
    interpreted = np.array(json.loads(out.read_text()))
    config = load_config(overrides=overrides)
    compiled = np.array(run_inprocess(config, scenario, mode).series.rows)
    assert interpreted.shape == compiled.shape
    np.testing.assert_array_equal(interpreted, compiled)


def test_every_compiled_module_keys_the_cache():
    """A module with compiled functions outside jit.KERNEL_SOURCES would not invalidate
    the cache of the kernels that call it (numba keys a cache entry on its own file)."""
    from pathlib import Path

    root = Path(jit.__file__).parent
    compiled = {str(p.relative_to(root)) for p in root.rglob("*.py") if "@njit" in p.read_text()}
    assert compiled <= set(jit.KERNEL_SOURCES), compiled - set(jit.KERNEL_SOURCES)
    assert os.environ.get("NUMBA_CACHE_DIR"), "jit.py names the cache directory"
