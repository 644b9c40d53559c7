"""The compiled kernels are the Python source they are compiled from (abgs_ros/jit.py):
the same run interpreted (ABGS_NO_JIT=1, numba not imported) gives the same numbers."""

import json
import os
import subprocess
import sys

import numpy as np

from abgs_ros import jit
from abgs_ros.model.params import load_config
from abgs_ros.sim.engine import run_inprocess


def test_interpreted_run_equals_the_compiled_one(tmp_path):
    assert jit.JIT, (
        "numba is a requirement (requirements.txt); without it the engine is ~15x slower"
    )
    env = dict(os.environ, ABGS_NO_JIT="1")
    script = (
        "import json, sys; from abgs_ros import jit; "
        "from abgs_ros.model.params import load_config; "
        "from abgs_ros.sim.engine import run_inprocess; assert not jit.JIT; "
        "r = run_inprocess(load_config(), 'straight_dry', 'abs'); "
        "json.dump(r.series.rows, open(sys.argv[1], 'w'))"
    )
    out = tmp_path / "rows.json"
    subprocess.run([sys.executable, "-c", script, str(out)], env=env, check=True, timeout=300)
    interpreted = np.array(json.loads(out.read_text()))
    compiled = np.array(run_inprocess(load_config(), "straight_dry", "abs").series.rows)
    assert interpreted.shape == compiled.shape
    # straight ahead every transcendental the two share gives the same double; in a turn
    # CPython's own math.hypot and the C library's (numba) may differ in the last bit
    np.testing.assert_array_equal(interpreted, compiled)


def test_every_compiled_module_keys_the_cache():
    """A module with compiled functions outside jit.KERNEL_SOURCES would not invalidate
    the cache of the kernels that call it (numba keys a cache entry on its own file)."""
    from pathlib import Path

    root = Path(jit.__file__).parent
    compiled = {str(p.relative_to(root)) for p in root.rglob("*.py") if "@njit" in p.read_text()}
    assert compiled <= set(jit.KERNEL_SOURCES), compiled - set(jit.KERNEL_SOURCES)
    assert os.environ.get("NUMBA_CACHE_DIR"), "jit.py names the cache directory"
