"""What ``abgs report`` reads: a run directory or .mcap file made into a RunData.

:func:`locate` finds the run directory and its bag (or ``timeseries.csv``),
:func:`read_metrics` its metrics.json, :func:`read_run_bag` the bag (checked against
metrics.json), :func:`run_config` the configuration the figures are drawn with, and
:func:`load` puts them together.  Bad input raises :class:`ReportError` (exit status 2),
a damaged bag with nothing to report :class:`~abgs_ros.errors.RunFailed` (1); the
rules for a damaged bag are in :mod:`.report`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from ..errors import BadInput, RunFailed, io_error
from ..model.params import load_config


class ReportError(BadInput):
    """Bad input (exit status 2)."""


def _is_bag(directory: Path) -> bool:
    return (directory / "metadata.yaml").is_file() or any(directory.glob("*.mcap"))


def locate(target: Path) -> tuple[Path, Path | None]:
    """(run directory, the bag: directory or .mcap file, or None for timeseries.csv)."""
    target = Path(target)
    if target.is_file():
        if target.suffix != ".mcap":
            raise ReportError(f"{target}: not a run directory or an .mcap file")
        return target.parent, target
    if not target.is_dir():
        raise ReportError(f"{target}: no such run directory or .mcap file")
    if (target / "timeseries.csv").is_file():
        return target, None
    return target, target if _is_bag(target) else None


def read_metrics(run_dir: Path, required: bool = True) -> dict | None:
    """The run's metrics.json; None if there is none and it is not ``required``."""
    mpath = run_dir / "metrics.json"
    if not mpath.is_file():
        if required:
            raise ReportError(f"{run_dir}: no metrics.json (not a run directory)")
        return None
    try:
        metrics = json.loads(mpath.read_text())
    except (OSError, ValueError) as exc:
        raise ReportError(f"{mpath}: not valid JSON ({exc})") from None
    if not isinstance(metrics, dict) or "scenario" not in metrics:
        raise ReportError(f"{mpath}: not an abgs metrics file (no 'scenario')")
    return metrics


def load_series(run_dir: Path, config=None):
    """The run's TimeSeries, from timeseries.csv or from the bag; (series, source)."""
    from ..sim.timeseries import TimeSeries

    csv_path = run_dir / "timeseries.csv"
    if csv_path.is_file():
        try:
            return TimeSeries.read_csv(csv_path), "timeseries.csv"
        except (ValueError, StopIteration) as exc:
            raise ReportError(
                f"{csv_path}: not a readable abgs time series ({exc or 'empty file'})"
            ) from None
        except OSError as exc:
            raise io_error(exc, "read") from None
    if _is_bag(run_dir):
        return read_run_bag(run_dir, config if config is not None else load_config()).series, "bag"
    raise ReportError(f"{run_dir}: no timeseries.csv and no bag (metadata.yaml / *.mcap)")


def read_run_bag(bag: Path, config, metrics: dict | None = None):
    """:func:`~abgs_ros.io.bag_series.read_bag` of ``bag``, with what metrics.json (when
    given) says about the run checked against what was read."""
    from .bag import BagError
    from .bag_series import read_bag

    fallbacks = {
        str(f.get("controller"))
        for f in (metrics or {}).get("fallbacks") or []
        if isinstance(f, dict)
    }
    try:
        read = read_bag(bag, config, fallbacks)
    except BagError as exc:  # not a bag, or a bag of something else: bad input, one line
        raise ReportError(f"{bag}: cannot read the bag ({exc})") from None
    except OSError as exc:
        raise io_error(exc, "read") from None
    if metrics is None:
        return read
    ran, recorded = metrics.get("run_id"), read.custom_data.get("abgs_run_id")
    if ran and recorded and ran != recorded:
        # two runs' files in one directory: nothing of metrics.json describes this bag
        read.problems.append(f"metrics.json is of run {ran}, the bag of run {recorded}")
        return read
    steps = metrics.get("steps")
    if isinstance(steps, int) and not isinstance(steps, bool) and steps != read.steps:
        read.problems.append(f"metrics.json counts {steps} steps, {read.steps} were readable")
        read.expected_steps = max(read.expected_steps or 0, steps)
    messages = metrics.get("messages")
    if isinstance(messages, dict) and messages:
        from .bag_series import count_mismatch

        listed = {str(k): v for k, v in messages.items() if isinstance(v, int)}
        read_counts = {t: read.counts.get(t, 0) for t in set(listed) | set(read.counts)}
        problem = count_mismatch("metrics.json message", listed, read_counts)
        if problem:
            read.problems.append(problem)
    return read


def _scenario_and_mode(run_dir: Path, metrics: dict | None, custom: dict) -> tuple[str, str]:
    if metrics is not None:
        return str(metrics["scenario"]), str(metrics.get("mode", "?"))
    scenario, mode = custom.get("abgs_scenario"), custom.get("abgs_mode")
    saved = run_dir / "parameters.yaml"
    if (not scenario or not mode) and saved.is_file():
        from ..model.params import read_parameter_file

        flat = read_parameter_file(saved)
        scenario, mode = scenario or flat.get("run.scenario"), mode or flat.get("run.mode")
    if not scenario:
        raise ReportError(
            f"{run_dir}: no metrics.json, and neither the bag nor parameters.yaml "
            f"names the run's scenario"
        )
    return str(scenario), str(mode or "?")


def computed_metrics(config, scenario: str, mode: str, series, counts: dict[str, int]) -> dict:
    """Metrics of the steps that were read (no wall time: the bag does not hold it)."""
    from ..sim.metrics import compute_metrics

    try:
        metrics = compute_metrics(config, scenario, mode, "graph", series, 0.0)
    except Exception as exc:  # noqa: BLE001 - e.g. a cut before the brake onset
        t = series.arrays()["time_s"]
        metrics = {
            "scenario": scenario,
            "mode": mode,
            "engine": "graph",
            "steps": len(t),
            "sim_time_s": float(t[-1]) if len(t) else 0.0,
            "metrics_error": f"not computable from the steps read ({type(exc).__name__}: {exc})",
        }
    metrics.update(wall_time_s=None, real_time_factor=None, messages=dict(counts))
    return metrics


#: metrics.json keys that measure the machine or the graph, not what the series shows
NOT_FROM_SERIES = ("wall_time_s", "real_time_factor")


def _same(stated, computed) -> bool:
    if isinstance(stated, list) and isinstance(computed, list):
        return len(stated) == len(computed) and all(map(_same, stated, computed))
    if isinstance(stated, bool) or isinstance(computed, bool) or stated is None:
        return stated == computed
    if isinstance(stated, int | float) and isinstance(computed, int | float):
        if math.isnan(stated) or math.isnan(computed):
            return math.isnan(stated) and math.isnan(computed)
        return math.isclose(stated, computed, rel_tol=1e-9, abs_tol=1e-12)
    return stated == computed


def _run_config(metrics: dict, config, saved: dict | None):
    """The configuration the run was made with: ``config`` when it is (its digest is
    metrics.json's), else that of the run's own parameters.yaml (``saved``, as read)
    when that one is; else None."""
    sha = metrics.get("parameters_sha256")
    if sha == config.sha256():
        return config
    if saved is not None:
        own = _saved_config(saved)
        if own.sha256() == sha:
            return own
    return None


def metrics_mismatch(run_dir: Path, metrics: dict, config, series, source: str) -> str | None:
    """Where metrics.json disagrees with the run it sits beside, or None: two runs' files
    in one directory, or a file edited by hand, must not be reported as one run.  The
    scenario and mode are checked against the run's parameters.yaml; the metrics are
    recomputed from the series with the run's configuration (the report's own, or the
    run's parameters.yaml when that one has metrics.json's digest: a report's --set
    does not switch the check off).  No configuration of that digest: not checked
    (the report says the configuration is not the run's)."""
    from ..model.params import read_parameter_file
    from ..sim.metrics import compute_metrics

    scenario, mode = str(metrics["scenario"]), str(metrics.get("mode", "?"))
    path = run_dir / "parameters.yaml"
    saved = read_parameter_file(path) if path.is_file() else None
    for key, stated in (("run.scenario", scenario), ("run.mode", mode)):
        if saved is not None and key in saved and str(saved[key]) != stated:
            return f"metrics.json names {key[4:]} {stated!r}, parameters.yaml {saved[key]!r}"
    own = _run_config(metrics, config, saved)
    if own is None:
        return None
    if scenario not in own.scenarios:
        return f"metrics.json names scenario {scenario!r}, which the configuration lacks"
    try:
        engine = str(metrics.get("engine", "?"))
        computed = compute_metrics(own, scenario, mode, engine, series, 0.0)
    except Exception as exc:  # noqa: BLE001 - a series of another scenario may not compute
        return f"metrics.json's {scenario} / {mode} cannot be computed from {source} ({exc})"
    for key, value in computed.items():
        if key in NOT_FROM_SERIES or key not in metrics:
            continue
        if not _same(metrics[key], value):
            return f"metrics.json says {key} = {metrics[key]!r}, {source} gives {value!r}"
    return None


def load(target: Path, config, label: str | None = None):
    """(RunData, source, BagSeries or None) of a run directory or .mcap file."""
    run_dir, bag = locate(target)
    if bag is None:
        metrics = read_metrics(run_dir)
        series, source = load_series(run_dir, config)
        if len(series) < 2:
            raise ReportError(f"{run_dir}: the time series has {len(series)} rows; nothing to plot")
        problem = metrics_mismatch(run_dir, metrics, config, series, source)
        if problem:
            raise RunFailed(
                f"{run_dir}: {problem}: metrics.json is not of this run (two runs' files "
                f"in one directory, or an edited file); nothing reported"
            )
        return run_from_series(series, metrics, config, label), source, None
    metrics = read_metrics(run_dir, required=False)  # a killed recorder leaves none
    read = read_run_bag(bag, config, metrics)
    if read.damaged and read.steps < 2:
        raise RunFailed(
            f"{target}: damaged bag, {read.steps_read()}: {first_problem(read)}; nothing to report"
        )
    if len(read.series) < 2:
        raise ReportError(f"{target}: the time series has {len(read.series)} rows; nothing to plot")
    if metrics is not None and not read.damaged:
        problem = metrics_mismatch(run_dir, metrics, config, read.series, "the bag")
        if problem:  # reported like a damaged bag: the bag's own numbers, exit status 1
            read.problems.append(problem)
    if read.damaged or metrics is None:
        scenario, mode = _scenario_and_mode(run_dir, metrics, read.custom_data)
        if scenario not in config.scenarios:
            raise ReportError(f"{target}: scenario {scenario!r} is not in the configuration")
        shown = computed_metrics(config, scenario, mode, read.series, read.counts)
        shown_from = "bag"
    else:
        shown, shown_from = metrics, "metrics.json"
    source = "bag" if bag == run_dir else f"bag file {bag.name}"
    run = run_from_series(read.series, shown, config, label)
    run.metrics_source = shown_from
    return run, source, read


def load_run(run_dir: Path, config=None, label: str | None = None):
    """(RunData, source) of a run directory; raises ReportError on bad input."""
    config = config if config is not None else load_config()
    run, source, _ = load(Path(run_dir), config, label)
    return run, source


def run_from_series(series, metrics: dict, config=None, label: str | None = None):
    """The RunData of a series and its metrics (label "scenario / mode" unless given)."""
    from .figures import RunData

    config = config if config is not None else load_config()
    scenario = config.scenarios.get(metrics.get("scenario"))
    label = label or f"{metrics.get('scenario')} / {metrics.get('mode')}"
    return RunData(label, series.arrays(), metrics, config, scenario)


def _saved_config(saved: dict):
    """The configuration of a run's parameters.yaml (as read): its physics and
    controller keys over the package defaults (node-local keys are not configuration)."""
    from ..model.params import load_flat, spec_for

    flat = load_flat()
    flat.update({k: v for k, v in saved.items() if spec_for(k) is not None})
    return load_config(flat=flat)


def run_config(run_dir: Path, files: list[Path] | None, overrides: dict):
    """The configuration for the figures: the run's own ``parameters.yaml`` (a graph run
    writes it) when present and nothing is given, else config/*.yaml + files + overrides.
    Returns (config, where it came from)."""
    saved = Path(run_dir) / "parameters.yaml"
    if saved.is_file() and not files and not overrides:
        from ..model.params import read_parameter_file

        return _saved_config(read_parameter_file(saved)), f"the run's {saved.name}"
    given = " with --params-file/--set" if files or overrides else ""
    return load_config(files, overrides), f"config/*.yaml{given}"


def first_problem(damage) -> str:
    """The first problem, and how many more there are (one line for stderr)."""
    more = len(damage.problems) - 1
    extra = f" (and {more} more problem{'s' if more > 1 else ''})" if more > 0 else ""
    return (damage.problems[0] if damage.problems else "damaged") + extra
