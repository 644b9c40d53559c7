"""``abgs report RUN_DIR|FILE.mcap [--out DIR]``: PNG figures and a markdown report of one run.

A run directory holds ``metrics.json`` and either ``timeseries.csv`` (in-process
engine) or a rosbag2 directory's ``metadata.yaml`` / ``*.mcap`` (graph engine, read
by :func:`abgs_ros.io.bag_series.read_bag` with the report's configuration).  A path
to the ``.mcap`` file itself reports that file; its directory is the run directory
(``metrics.json`` and ``parameters.yaml`` beside it are used when present, else the
bag's own ``custom_data`` names the scenario and mode).  The report goes to ``--out``
(default ``RUN_DIR/report``): ``report.md`` and the figures of :mod:`abgs_ros.io.figures`.

The metrics table of ``report.md`` prints every value of metrics.json exactly
(:func:`exact`, Python's shortest round-trip ``repr`` for floats), so it can be
checked against the file; a short summary table above it uses :func:`fixed`.

A damaged bag (decided for issue 9): a truncated file, a chunk that fails its CRC or
does not decompress, a missing summary section, per-step topics with unequal counts
(other than a controller the plant's fallback replaced, which its fallback event
says), a message whose stamp is not its step's, and counts in the file's summary,
``metadata.yaml`` or ``metrics.json`` that disagree with what could be read.  Then:

* only what is readable is read, and only that is reported: figures and metrics come
  from the N steps every plant topic has whole; the metrics are computed from them
  (metrics.json's numbers, which describe the whole run, are not shown: no message
  count, stop or distance the bag does not hold), ``messages`` is what was read;
* ``report.md`` starts with ``**Incomplete bag**: read N of M steps; <problem>`` and
  lists every problem;
* one line ``abgs: warning: ...`` goes to stderr and the exit status is 1, so that
  scripts notice; the partial report is still written, marked as above;
* with fewer than two readable steps nothing is written: ``abgs: error: ...``, status 1.

Outputs are never partial files that look whole: each figure is written under a
temporary name and renamed, a previous ``report.md`` is removed before the figures
are drawn, and the new ``report.md`` is written (the same way) last.

Exit status: 0 a report of a whole run; 1 a damaged bag (report marked incomplete)
or an I/O failure; 2 bad input (no such path, no metrics.json, a foreign file).

:func:`compare_charts` draws the bar charts of ``abgs compare`` (stopping distance with the
oracle and ideal limits, braking efficiency, path deviation, heading change).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any, Sequence

from ..errors import AbgsError, BadInput, RunFailed, io_error
from ..exit_status import FAILED
from ..model.params import load_config, parse_override

# (file stem, figure title in report.md, what it shows)
FIGURES = (
    ("fig08_motion", "Fig. 8: position, speed and acceleration",
     "distance travelled, speed and longitudinal acceleration against time"),
    ("fig09_braking", "Fig. 9/10: braking performance",
     "speed, deceleration and braking force (tyre force m·(−a_x) and Σ brake torque / r_w)"),
    ("fig11_sprung", "Fig. 11: sprung mass response",
     "body heave velocity and displacement, 2 % settling time and overshoot marked"),
    ("fig12_unsprung", "Fig. 12: unsprung mass response",
     "front and rear unsprung velocity and displacement, 2 % settling time and overshoot marked (front)"),
    ("fig13_steering", "Fig. 13: steering during braking",
     "steering correction, road-wheel angle and steering-wheel angle (road-wheel angle × steering ratio)"),
    ("slip", "Wheel slip", "per-wheel slip (true and estimated) against the controller's target"),
    ("brake_torque", "Brake torque", "per-wheel driver request, commanded and applied brake torque"),
    ("path", "Path", "X-Y path with the driver's intended path, and the deviation from it"),
)

# summary rows: (label, metrics key, decimals, unit)
SUMMARY = (
    ("stopping distance", "stopping_distance_m", 3, "m"),
    ("stopping time", "stopping_time_s", 3, "s"),
    ("mean deceleration", "mean_decel_mps2", 3, "m/s²"),
    ("ideal stopping distance", "ideal_stopping_distance_m", 3, "m"),
    ("oracle stopping distance", "oracle_stopping_distance_m", 3, "m"),
    ("braking efficiency", "braking_efficiency", 4, "-"),
    ("path deviation", "path_deviation_m", 4, "m"),
    ("lane deviation", "lane_deviation_m", 4, "m"),
    ("heading change at the stop", "heading_change_deg", 3, "deg"),
    ("max yaw-rate error", "max_yaw_rate_error_dps", 3, "deg/s"),
    ("max sideslip", "max_sideslip_deg", 3, "deg"),
    ("steps", "steps", 0, "-"),
    ("simulated time", "sim_time_s", 3, "s"),
    ("real-time factor", "real_time_factor", 2, "-"),
)


class ReportError(BadInput):
    """Bad input (exit status 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, no usage dump
        raise ReportError(message)


# --------------------------------------------------------------- formatting
def exact(value: Any) -> str:
    """A metrics.json value as text that reads back to the same value."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return value.replace("|", "\\|")
    return json.dumps(value).replace("|", "\\|")


def fixed(value: Any, digits: int) -> str:
    """A number with a fixed number of decimals (``-`` for a missing value)."""
    if value is None:
        return "-"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return str(value)
    return f"{value:.{digits}f}"


def flatten_metrics(metrics: dict, prefix: str = "") -> list[tuple[str, Any]]:
    """Leaves of metrics.json: nested dicts as ``a.b``, lists of numbers as ``key[i]``."""
    out: list[tuple[str, Any]] = []
    for key, value in metrics.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and value:
            out.extend(flatten_metrics(value, name + "."))
        elif isinstance(value, list) and value and all(v is None or isinstance(v, (int, float)) for v in value):
            out.extend((f"{name}[{i}]", v) for i, v in enumerate(value))
        else:
            out.append((name, value))
    return out


# ------------------------------------------------------------------ loading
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
            raise ReportError(f"{csv_path}: not a readable abgs time series ({exc or 'empty file'})") from None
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

    fallbacks = {str(f.get("controller")) for f in (metrics or {}).get("fallbacks") or []
                 if isinstance(f, dict)}
    try:
        read = read_bag(bag, config, fallbacks)
    except BagError as exc:  # not a bag, or a bag of something else: bad input, one line
        raise ReportError(f"{bag}: cannot read the bag ({exc})") from None
    except OSError as exc:
        raise io_error(exc, "read") from None
    if metrics is None:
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
        raise ReportError(f"{run_dir}: no metrics.json, and neither the bag nor parameters.yaml "
                          f"names the run's scenario")
    return str(scenario), str(mode or "?")


def computed_metrics(config, scenario: str, mode: str, series, counts: dict[str, int]) -> dict:
    """Metrics of the steps that were read (no wall time: the bag does not hold it)."""
    from ..sim.metrics import compute_metrics

    try:
        metrics = compute_metrics(config, scenario, mode, "graph", series, 0.0)
    except Exception as exc:  # noqa: BLE001 - e.g. a cut before the brake onset
        t = series.arrays()["time_s"]
        metrics = {"scenario": scenario, "mode": mode, "engine": "graph", "steps": len(t),
                   "sim_time_s": float(t[-1]) if len(t) else 0.0,
                   "metrics_error": f"not computable from the steps read "
                                    f"({type(exc).__name__}: {exc})"}
    metrics.update(wall_time_s=None, real_time_factor=None, messages=dict(counts))
    return metrics


def load(target: Path, config, label: str | None = None):
    """(RunData, source, BagSeries or None) of a run directory or .mcap file."""
    run_dir, bag = locate(target)
    if bag is None:
        metrics = read_metrics(run_dir)
        series, source = load_series(run_dir, config)
        if len(series) < 2:
            raise ReportError(f"{run_dir}: the time series has {len(series)} rows; nothing to plot")
        return run_from_series(series, metrics, config, label), source, None
    metrics = read_metrics(run_dir, required=False)  # a killed recorder leaves none
    read = read_run_bag(bag, config, metrics)
    if read.damaged and read.steps < 2:
        raise RunFailed(f"{target}: damaged bag, {read.steps_read()}: {_first_problem(read)}; "
                        f"nothing to report")
    if len(read.series) < 2:
        raise ReportError(f"{target}: the time series has {len(read.series)} rows; nothing to plot")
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
    from .figures import RunData

    config = config if config is not None else load_config()
    scenario = config.scenarios.get(metrics.get("scenario"))
    label = label or f"{metrics.get('scenario')} / {metrics.get('mode')}"
    return RunData(label, series.arrays(), metrics, config, scenario)


# ------------------------------------------------------------------ figures
def figure_builders(run) -> dict:
    """The figures of one run, by file stem, as functions that draw them: drawn and
    saved one at a time, a long run never holds eight figures' copies of its lines."""
    from . import figures as F

    name = run.label
    return {
        "fig08_motion": lambda: F.fig_motion([run], f"Vehicle motion: {name} (cf. paper Fig. 8)"),
        "fig09_braking": lambda: F.fig_braking([run], f"Braking: {name} (cf. paper Fig. 9/10)"),
        "fig11_sprung": lambda: F.fig_suspension(run, "sprung",
                                                 f"Sprung mass: {name} (cf. paper Fig. 11)"),
        "fig12_unsprung": lambda: F.fig_suspension(run, "unsprung",
                                                   f"Unsprung masses: {name} (cf. paper Fig. 12)"),
        "fig13_steering": lambda: F.fig_steering([run], f"Steering: {name} (cf. paper Fig. 13)"),
        "slip": lambda: F.fig_slip(run),
        "brake_torque": lambda: F.fig_torque(run),
        "path": lambda: F.fig_path([run], f"Path: {run.label}"),
    }


def run_figures(run) -> dict:
    """The figures of one run, by file stem (all at once; see :func:`figure_builders`)."""
    return {stem: build() for stem, build in figure_builders(run).items()}


def _notes(run) -> list[str]:
    notes = []
    m = run.metrics
    if not run.has_suspension_states:
        notes.append("Fig. 11/12: this scenario uses the quasi-static suspension, so the heave "
                     "states are zero; the suspension figures are only meaningful for the "
                     "`bump` scenario (half-car).")
    elif m.get("suspension") is None:
        notes.append("Fig. 11/12: no road step in this scenario, so no settling time or overshoot is marked.")
    if not run.brakes:
        notes.append("No braking in this scenario: the braking, slip, torque and path figures show "
                     "a free-rolling car.")
    if not any(run.a["steer_correction_rad"]):
        notes.append(f"Fig. 13: no steering correction in this run (mode `{m.get('mode')}`: the steering "
                     "controller is off or found nothing to correct); the road-wheel angle is the driver's.")
    sha = m.get("parameters_sha256")
    if sha and sha != run.config.sha256():
        notes.append("The configuration used for the figures (steering ratio, masses, scenario "
                     "definition) is not the run's: its parameters_sha256 differs. Pass the run's "
                     "`--set` / `--params-file` to `abgs report` to match it.")
    return notes


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _damage_lines(run, damage) -> list[str]:
    """The top of report.md for a damaged bag: what was read, and every problem."""
    sim = float(run.t[-1]) if len(run.t) else 0.0
    first = damage.problems[0] if damage.problems else "the bag is damaged"
    lines = [f"**Incomplete bag**: {damage.steps_read()}; {first}.", "",
             f"Everything below comes from the {damage.steps} steps that could be read "
             f"({sim:.3f} s simulated): the figures, and metrics computed from them. "
             f"metrics.json's numbers describe the whole run and are not shown. "
             f"What is wrong with the bag:", ""]
    lines += [f"- {problem}" for problem in damage.problems]
    return lines + [""]


def write_report(run, source: str, run_dir: Path, out: Path, say=print, damage=None) -> list[Path]:
    """Write the figures and report.md of ``run`` into ``out``; returns the paths written.

    ``damage``: the :class:`~abgs_ros.io.bag_series.BagSeries` the run was read from;
    when it is damaged, report.md starts with the incomplete-bag warning."""
    from .figures import save

    out.mkdir(parents=True, exist_ok=True)
    report = out / "report.md"
    report.unlink(missing_ok=True)  # until the new one is complete, no report.md at all
    written = []
    for stem, build in figure_builders(run).items():
        fig = build()
        path = save(fig, out / f"{stem}.png")
        fig.clear()  # drop this figure's copies of the lines before the next is drawn
        del fig
        written.append(path)
        say(f"  wrote {path}")
    m = run.metrics
    damaged = damage is not None and damage.damaged
    lines = _damage_lines(run, damage) if damaged else []
    title = f"{m.get('scenario')} / {m.get('mode')} ({m.get('engine', '?')} engine)"
    lines += [f"# abgs report: {title}", "",
              f"Run directory: `{run_dir}` (time series from {source}, {len(run.t)} steps). "
              f"Regenerate with `abgs report {run_dir} --out {out}`.", ""]
    if run.scenario is not None:
        lines += [f"Scenario: {run.scenario.description}.", ""]
    lines += [f"Configuration for the figures (steering ratio, masses, scenario): "
              f"{run.config_source}.", ""]
    notes = _notes(run) + (list(damage.notes) if damage is not None else [])
    if notes:
        lines += ["Notes:", ""] + [f"- {n}" for n in notes] + [""]
    lines += ["## Figures", ""]
    for stem, title, what in FIGURES:
        lines += [f"### {title}", "", f"{what[0].upper()}{what[1:]}.", "", f"![{title}]({stem}.png)", ""]
    lines += ["## Summary", "", "| quantity | value | unit |", "|---|---:|---|"]
    for label, key, digits, unit in SUMMARY:
        if key in m:
            lines.append(f"| {label} | {fixed(m[key], digits)} | {unit} |")
    susp = m.get("suspension") or {}
    for part in ("sprung_displacement", "sprung_velocity", "unsprung_front_displacement", "unsprung_front_velocity"):
        if part in susp:
            lines.append(f"| {part.replace('_', ' ')}: 2 % settling time | "
                         f"{fixed(susp[part].get('settling_time_s'), 4)} | s |")
            if "overshoot" in susp[part]:
                lines.append(f"| {part.replace('_', ' ')}: overshoot | {fixed(susp[part]['overshoot'], 4)} | - |")
    if run.metrics_source != "metrics.json":
        heading = [f"## All metrics (computed from the {len(run.t)} steps read; "
                   f"not metrics.json)", ""]
    else:
        heading = ["## All metrics (exact values of metrics.json)", ""]
    lines += ["", *heading, "Lists are per wheel in the order FL, FR, RL, RR.", "",
              "| key | value |", "|---|---:|"]
    for key, value in flatten_metrics(m):
        lines.append(f"| `{key}` | {exact(value)} |")
    _atomic_write(report, "\n".join(lines) + "\n")  # last: its presence means the rest is there
    written.append(report)
    return written


# ------------------------------------------------------------ compare charts
def compare_charts(rows: list[dict], out: Path) -> list[Path]:
    """Bar charts of stopping distance (oracle and ideal marked), braking efficiency, path
    deviation and heading change per scenario and mode, from the metrics dicts of
    ``abgs compare``; one PNG each in ``out`` (rows without braking are left out).
    Returns the paths written."""
    from .figures import compare_figures, save

    out = Path(out)
    return [save(fig, out / f"{name}.png") for name, fig in compare_figures(rows).items()]


# ------------------------------------------------------------ configuration
def run_config(run_dir: Path, files: list[Path] | None, overrides: dict):
    """The configuration for the figures: the run's own ``parameters.yaml`` (a graph run
    writes it) when present and nothing is given, else config/*.yaml + files + overrides.
    Returns (config, where it came from)."""
    saved = Path(run_dir) / "parameters.yaml"
    if saved.is_file() and not files and not overrides:
        from ..model.params import load_flat, read_parameter_file, spec_for

        flat = load_flat()
        flat.update({k: v for k, v in read_parameter_file(saved).items() if spec_for(k) is not None})
        return load_config(flat=flat), f"the run's {saved.name}"
    given = " with --params-file/--set" if files or overrides else ""
    return load_config(files, overrides), f"config/*.yaml{given}"


# ----------------------------------------------------------------------- main
def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="abgs report",
                description="Figures (PNG) and report.md of a run directory or bag. Exit status 1 "
                            "for a damaged bag: the report of what was readable, marked incomplete.")
    p.add_argument("run_dir", metavar="RUN_DIR",
                   help="directory with metrics.json and timeseries.csv or a bag; or a bag's .mcap")
    p.add_argument("--out", help="output directory (default RUN_DIR/report; for FILE.mcap, report/ "
                                 "beside it)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="the run's parameter overrides (for the steering ratio, masses and scenario)")
    p.add_argument("--params-file", action="append", metavar="FILE", help="the run's parameter files")
    return p


def _first_problem(damage) -> str:
    """The first problem, and how many more there are (one line for stderr)."""
    more = len(damage.problems) - 1
    extra = f" (and {more} more problem{'s' if more > 1 else ''})" if more > 0 else ""
    return (damage.problems[0] if damage.problems else "damaged") + extra


def _warning(target: Path, damage, out: Path) -> str:
    return (f"abgs: warning: {target}: incomplete bag, {damage.steps_read()}: "
            f"{_first_problem(damage)}; the partial report in {out / 'report.md'} is marked "
            f"incomplete")


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(list(argv) if argv is not None else None)
        target = Path(args.run_dir)
        run_dir, _ = locate(target)
        out = Path(args.out) if args.out else run_dir / "report"
        overrides = dict(parse_override(s) for s in (args.set or []))
        files = [Path(f) for f in args.params_file] if args.params_file else None
        config, config_source = run_config(run_dir, files, overrides)
        run, source, damage = load(target, config)
        run.config_source = config_source
        print(f"abgs report: {run.label} from {target} ({source}, {len(run.t)} steps)")
        written = write_report(run, source, target, out, damage=damage)
        print(f"wrote {out}/report.md and {len(written) - 1} figures")
        if damage is not None and damage.damaged:
            sys.stdout.flush()
            print(_warning(target, damage, out), file=sys.stderr)
            return FAILED
        return 0
    except AbgsError as exc:  # ReportError, ConfigError: bad input (2); RunFailed (1)
        print(f"abgs: error: {exc}", file=sys.stderr)
        return exc.exit_status
    except OSError as exc:
        print(f"abgs: error: {io_error(exc, 'write the report')}", file=sys.stderr)
        return FAILED
    except RuntimeError as exc:
        print(f"abgs: error: {exc}", file=sys.stderr)
        return FAILED


if __name__ == "__main__":
    sys.exit(main())
