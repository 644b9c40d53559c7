"""The SPEC of a sweep: what to run, validated before any run starts.

A SPEC is a YAML mapping (config/sweeps/monte_carlo_abs.yaml is an example)::

    scenarios: [straight_dry]        # base scenario(s); each is crossed with the rest
    modes: [abs]                     # controller mode(s)
    seed: 1                          # the random samples' seed
    samples: 10000                   # how many random samples (with random:)
    set: {KEY: VALUE}                # fixed overrides, as abgs run --set KEY=VALUE
    params_files: [FILE]             # parameter files laid over config/ (relative to SPEC)
    grid: {KEY: [V1, V2]}            # lists, crossed with each other and with the samples
    random:                          # one value per sample, from one seed
      KEY: {uniform: [LOW, HIGH]}        # also log_uniform: [LOW, HIGH] (LOW > 0),
      KEY: {normal: [MEAN, STD]}         # integers: [LOW, HIGH] (both included),
      KEY: {choice: [V1, V2]}            # choice: any list of values
    keep_series: false               # also keep each run's time series (DIR/series/)

The keys are the configuration's dotted keys (``abgs run --set``).  Every value a run
would get is checked against its key's spec here: an unknown key, a bad range or a
value out of the key's range is one line naming it (exit 2).  Each parameter draws
from its own stream (the seed and the key), so sample i keeps its values when
``samples`` grows: a sweep extended in the same DIR runs only the new samples.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import BadInput
from ..model.params import (
    MODES,
    ConfigError,
    load_config,
    load_flat,
    read_parameter_file,
    spec_for,
)

FIELDS = (
    "scenarios",
    "modes",
    "seed",
    "samples",
    "set",
    "params_files",
    "grid",
    "random",
    "keep_series",
)
DISTRIBUTIONS = ("uniform", "log_uniform", "normal", "integers", "choice")
#: a sweep larger than this is a typo (and its run list would not fit in memory)
MAX_RUNS = 10_000_000
MAX_SPEC_BYTES = 1 << 20
#: the keys a SPEC may not vary: they name the run, not its parameters
RUN_KEYS = ("run.scenario", "run.mode", "run.surface_known", "use_sim_time")


@dataclass(frozen=True)
class Run:
    """One run of a sweep: its scenario, mode and parameters (the varied ones)."""

    key: str  # hash of the full parameter set and its sample (the resume key)
    scenario: str
    mode: str
    sample: int  # index of its random sample; -1 when the SPEC draws none
    params: tuple[tuple[str, Any], ...]  # (key, value) of each varied parameter


@dataclass
class SweepSpec:
    path: Path
    scenarios: list[str]
    modes: list[str]
    seed: int
    samples: int
    fixed: dict[str, Any]
    params_files: list[Path]
    grid: dict[str, list]
    random: dict[str, tuple[str, list]]
    keep_series: bool
    base: dict[str, Any] = field(default_factory=dict)  # config/ + files + fixed: every run's

    @property
    def varied(self) -> list[str]:
        """The varied keys, in the table's column order: grid, then random."""
        return list(self.grid) + [k for k in self.random if k not in self.grid]

    @property
    def base_digest(self) -> str:
        return digest(self.base)


def digest(flat: Mapping[str, Any]) -> str:
    text = json.dumps(dict(sorted(flat.items())), sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()


def run_key(
    base_digest: str, scenario: str, mode: str, params, seed: int = 0, sample: int = -1
) -> str:
    """The hash of a run's full parameter set: the base configuration (by digest), its
    scenario and mode, and its own values; and, when the SPEC samples, its seed and
    sample index (two samples that drew the same values, as ``integers:`` and
    ``choice:`` do, are two runs, two rows)."""
    head: list = [base_digest, scenario, mode, sorted(params)]
    if sample >= 0:
        head += [seed, sample]
    text = json.dumps(head, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


# ------------------------------------------------------------------ reading
def _fail(spec_path: Path, where: str, message: str) -> BadInput:
    return BadInput(f"{spec_path}: {where}: {message}")


def load_spec(path: Path) -> SweepSpec:
    """Read and check a SPEC (BadInput naming the field or key on any problem)."""
    path = Path(path)
    data = _read(path)
    unknown = [k for k in data if k not in FIELDS]
    if unknown:
        raise _fail(path, str(unknown[0]), f"unknown field; allowed: {', '.join(FIELDS)}")
    spec = SweepSpec(
        path=path,
        scenarios=_names(path, data, "scenarios", None),
        modes=_names(path, data, "modes", list(MODES)),
        seed=_whole(path, data, "seed", 0, 0),
        samples=_whole(path, data, "samples", 0, 0),
        fixed=_mapping(path, data, "set"),
        params_files=[path.parent / str(f) for f in _list(path, data, "params_files")],
        grid={k: _grid_values(path, k, v) for k, v in _mapping(path, data, "grid").items()},
        random={k: _distribution(path, k, v) for k, v in _mapping(path, data, "random").items()},
        keep_series=_flag(path, data, "keep_series"),
    )
    if spec.random and spec.samples < 1:
        raise _fail(path, "samples", "random: needs samples: N (a whole number >= 1)")
    if spec.samples and not spec.random:
        raise _fail(path, "samples", "given without random: (nothing to sample)")
    _check_keys(spec)
    return spec


def _read(path: Path) -> dict:
    """The SPEC's mapping; a missing, huge, non-UTF-8 or malformed file is BadInput."""
    import yaml

    from ..model.params import _yaml_load  # YAML 1.2 floats (1e3), as the parameter files

    try:
        if path.stat().st_size > MAX_SPEC_BYTES:
            raise BadInput(f"{path}: a SPEC may have at most {MAX_SPEC_BYTES} bytes")
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise BadInput(f"{path}: cannot read the SPEC ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise BadInput(f"{path}: not UTF-8 text") from None
    try:
        data = _yaml_load(text)
    except (yaml.YAMLError, RecursionError) as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise BadInput(f"{path}: malformed YAML{where}") from None
    if not isinstance(data, dict):
        raise BadInput(f"{path}: a SPEC is a mapping of {', '.join(FIELDS)}")
    return data


def _names(path, data, name, default) -> list[str]:
    value = data.get(name, default)
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        raise _fail(path, name, "a name or a non-empty list of names")
    return list(dict.fromkeys(value))


def _whole(path, data, name, default, minimum) -> int:
    value = data.get(name, default)
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise _fail(path, name, f"got {value!r}; allowed: a whole number >= {minimum}")
    return value


def _flag(path, data, name) -> bool:
    value = data.get(name, False)
    if not isinstance(value, bool):
        raise _fail(path, name, f"got {value!r}; allowed: true or false")
    return value


def _mapping(path, data, name) -> dict:
    value = data.get(name) or {}
    if not isinstance(value, dict):
        raise _fail(path, name, "a mapping of configuration keys")
    return {str(k): v for k, v in value.items()}


def _list(path, data, name) -> list:
    value = data.get(name) or []
    if not isinstance(value, list):
        raise _fail(path, name, "a list")
    return value


def _grid_values(path, key, value) -> list:
    if not isinstance(value, list) or not value:
        raise _fail(path, f"grid.{key}", "a non-empty list of values")
    return list(value)


def _distribution(path, key, value) -> tuple[str, list]:
    where = f"random.{key}"
    if not isinstance(value, dict) or len(value) != 1:
        raise _fail(path, where, f"one of {', '.join(DISTRIBUTIONS)}: {{uniform: [LOW, HIGH]}}")
    ((kind, args),) = value.items()
    if kind not in DISTRIBUTIONS:
        raise _fail(
            path, where, f"unknown distribution {kind!r}; allowed: {', '.join(DISTRIBUTIONS)}"
        )
    if kind == "choice":
        if not isinstance(args, list) or not args:
            raise _fail(path, where, "choice: a non-empty list of values")
        return kind, list(args)
    numbers = isinstance(args, list) and len(args) == 2
    if not numbers or not all(_is_number(a) and math.isfinite(a) for a in args):
        raise _fail(path, where, f"{kind}: two finite numbers, e.g. [1.0, 2.0]")
    lo, hi = (float(a) for a in args)
    if kind == "normal" and not hi > 0.0:
        raise _fail(path, where, f"normal: [MEAN, STD] with STD > 0; got STD {hi:g}")
    if kind != "normal" and not lo < hi:
        raise _fail(path, where, f"{kind}: [LOW, HIGH] with LOW < HIGH; got [{lo:g}, {hi:g}]")
    if kind == "log_uniform" and not lo > 0.0:
        raise _fail(path, where, f"log_uniform: LOW must be > 0; got {lo:g}")
    if kind == "integers" and not all(float(a).is_integer() for a in args):
        raise _fail(path, where, "integers: [LOW, HIGH], whole numbers")
    return kind, [lo, hi]


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


# --------------------------------------------------------------- the checks
def _check_keys(spec: SweepSpec) -> None:
    """The base configuration loads; every varied key exists and every value a run would
    get is within its key's range; the scenarios exist."""
    try:
        for f in spec.params_files:
            read_parameter_file(f)  # its own errors name the file
        spec.base = load_flat(spec.params_files, spec.fixed)
        config = load_config(flat=spec.base)
    except ConfigError as exc:
        raise BadInput(f"{spec.path}: {exc}") from None
    for name in spec.scenarios:
        if name not in config.scenarios:
            allowed = ", ".join(sorted(config.scenarios))
            raise _fail(spec.path, "scenarios", f"unknown scenario {name!r}; allowed: {allowed}")
    for mode in spec.modes:
        if mode not in MODES:
            raise _fail(spec.path, "modes", f"unknown mode {mode!r}; allowed: {', '.join(MODES)}")
    for key in spec.varied:
        if key in RUN_KEYS or (key not in spec.base and spec_for(key) is None):
            raise _fail(spec.path, key, "unknown parameter; see config/*.yaml for the keys")
        if key in spec.grid and key in spec.random:
            raise _fail(spec.path, key, "both in grid: and in random:; vary it in one")
        if key in spec.fixed:  # the varied value won, silently
            raise _fail(spec.path, key, "both in set: and varied; set it or vary it")


def _checked(spec: SweepSpec, key: str, value: Any) -> Any:
    """``value`` as the configuration will hold it, or BadInput naming key and value."""
    param = spec_for(key)
    if param is None:  # a key only the files know (none today): as given
        return value
    try:
        return param.check(value)
    except ConfigError as exc:
        raise BadInput(f"{spec.path}: {exc}") from None


# ------------------------------------------------------------------ the runs
def draws(spec: SweepSpec) -> dict[str, list]:
    """Each random key's ``samples`` values, checked: its own stream from (seed, key)."""
    out = {}
    for key, (kind, args) in spec.random.items():
        entropy = [spec.seed, int.from_bytes(hashlib.sha256(key.encode()).digest()[:8], "big")]
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(entropy)))
        n = spec.samples
        if kind == "uniform":
            values = rng.uniform(args[0], args[1], n).tolist()
        elif kind == "log_uniform":
            values = np.exp(rng.uniform(math.log(args[0]), math.log(args[1]), n)).tolist()
        elif kind == "normal":
            values = rng.normal(args[0], args[1], n).tolist()
        elif kind == "integers":
            values = rng.integers(int(args[0]), int(args[1]), n, endpoint=True).tolist()
        else:
            values = [args[i] for i in rng.integers(0, len(args), n).tolist()]
        out[key] = [_checked(spec, key, v) for v in values]
    return out


def runs(spec: SweepSpec) -> list[Run]:
    """Every run of the sweep, in a fixed order: scenario, mode, grid point, sample."""
    grid = {k: [_checked(spec, k, v) for v in values] for k, values in spec.grid.items()}
    for key, values in grid.items():  # a repeated value: two runs of one key, one row
        seen = [json.dumps(float(v) if _is_number(v) else v, default=repr) for v in values]
        if len(set(seen)) != len(seen):
            twice = next(v for v, s in zip(values, seen, strict=True) if seen.count(s) > 1)
            raise _fail(spec.path, f"grid.{key}", f"the value {twice!r} is listed twice")
    count = len(spec.scenarios) * len(spec.modes) * max(spec.samples, 1)
    for values in grid.values():
        count *= len(values)
    if count > MAX_RUNS:
        raise _fail(spec.path, "samples", f"{count} runs; at most {MAX_RUNS} per sweep")
    sampled = draws(spec)
    samples = range(spec.samples) if spec.random else [-1]
    points = list(itertools.product(*grid.values()))
    base = spec.base_digest
    out = []
    for scenario, mode, point, i in itertools.product(spec.scenarios, spec.modes, points, samples):
        params = list(zip(grid, point, strict=True))
        params += [(k, sampled[k][i]) for k in spec.random]
        key = run_key(base, scenario, mode, params, spec.seed, i)
        out.append(Run(key, scenario, mode, i, tuple(params)))
    return out


def describe(run: Run) -> str:
    """One line: scenario/mode, sample, the run's values."""
    values = " ".join(f"{k}={_short(v)}" for k, v in run.params)
    sample = f" sample {run.sample}" if run.sample >= 0 else ""
    return f"{run.scenario}/{run.mode}{sample}: {values or '(base parameters)'}"


def _short(value: Any) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)
