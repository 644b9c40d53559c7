"""``abgs report RUN_DIR [--out DIR]``: PNG figures and a markdown report of one run.

A run directory holds ``metrics.json`` and either ``timeseries.csv`` (in-process
engine) or a rosbag2 directory's ``metadata.yaml`` / ``*.mcap`` (graph engine, read
by :func:`abgs_ros.io.bag_series.series_from_bag` with the report's configuration).  The report goes to ``--out``
(default ``RUN_DIR/report``): ``report.md`` and the figures of
:mod:`abgs_ros.io.figures`.

The metrics table of ``report.md`` prints every value of metrics.json exactly
(:func:`exact`, Python's shortest round-trip ``repr`` for floats), so it can be
checked against the file; a short summary table above it uses :func:`fixed`.

:func:`compare_charts` draws the bar charts of ``abgs compare`` (stopping distance with the
oracle and ideal limits, braking efficiency, path deviation, heading change).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Sequence

from ..exit_status import BAD_INPUT, FAILED
from ..model.params import ConfigError, load_config, parse_override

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


class ReportError(Exception):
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


def load_series(run_dir: Path, config=None):
    """The run's TimeSeries, from timeseries.csv or from the bag; (series, source)."""
    from ..sim.timeseries import TimeSeries

    csv_path = run_dir / "timeseries.csv"
    if csv_path.is_file():
        try:
            return TimeSeries.read_csv(csv_path), "timeseries.csv"
        except (ValueError, StopIteration) as exc:
            raise ReportError(f"{csv_path}: not a readable abgs time series ({exc or 'empty file'})") from None
    if _is_bag(run_dir):
        try:
            from .bag_series import series_from_bag
        except ImportError as exc:
            raise RuntimeError(f"{run_dir} holds a bag, but reading bags needs abgs_ros.io.bag_series, "
                               f"which is not available ({exc})") from None
        try:
            return series_from_bag(run_dir, config if config is not None else load_config()), "bag"
        except Exception as exc:  # noqa: BLE001 - a damaged or foreign bag is bad input, one line
            raise ReportError(f"{run_dir}: cannot read the bag ({type(exc).__name__}: {exc})") from None
    raise ReportError(f"{run_dir}: no timeseries.csv and no bag (metadata.yaml / *.mcap)")


def load_run(run_dir: Path, config=None, label: str | None = None):
    """(RunData, source) of a run directory; raises ReportError on bad input."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ReportError(f"{run_dir}: no such run directory")
    mpath = run_dir / "metrics.json"
    if not mpath.is_file():
        raise ReportError(f"{run_dir}: no metrics.json (not a run directory)")
    try:
        metrics = json.loads(mpath.read_text())
    except (OSError, ValueError) as exc:
        raise ReportError(f"{mpath}: not valid JSON ({exc})") from None
    if not isinstance(metrics, dict) or "scenario" not in metrics:
        raise ReportError(f"{mpath}: not an abgs metrics file (no 'scenario')")
    series, source = load_series(run_dir, config)
    if len(series) < 2:
        raise ReportError(f"{run_dir}: the time series has {len(series)} rows; nothing to plot")
    return run_from_series(series, metrics, config, label), source


def run_from_series(series, metrics: dict, config=None, label: str | None = None):
    from .figures import RunData

    config = config if config is not None else load_config()
    scenario = config.scenarios.get(metrics.get("scenario"))
    label = label or f"{metrics.get('scenario')} / {metrics.get('mode')}"
    return RunData(label, series.arrays(), metrics, config, scenario)


# ------------------------------------------------------------------ figures
def run_figures(run) -> dict:
    """The figures of one run, by file stem."""
    from . import figures as F

    return {
        "fig08_motion": F.fig_motion([run], f"Vehicle motion: {run.label} (cf. paper Fig. 8)"),
        "fig09_braking": F.fig_braking([run], f"Braking: {run.label} (cf. paper Fig. 9/10)"),
        "fig11_sprung": F.fig_suspension(run, "sprung", f"Sprung mass: {run.label} (cf. paper Fig. 11)"),
        "fig12_unsprung": F.fig_suspension(run, "unsprung", f"Unsprung masses: {run.label} (cf. paper Fig. 12)"),
        "fig13_steering": F.fig_steering([run], f"Steering: {run.label} (cf. paper Fig. 13)"),
        "slip": F.fig_slip(run),
        "brake_torque": F.fig_torque(run),
        "path": F.fig_path([run], f"Path: {run.label}"),
    }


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


def write_report(run, source: str, run_dir: Path, out: Path, say=print) -> list[Path]:
    """Write the figures and report.md of ``run`` into ``out``; returns the paths written."""
    from .figures import save

    out.mkdir(parents=True, exist_ok=True)
    written = []
    for stem, fig in run_figures(run).items():
        path = save(fig, out / f"{stem}.png")
        written.append(path)
        say(f"  wrote {path}")
    m = run.metrics
    lines = [f"# abgs report: {m.get('scenario')} / {m.get('mode')} ({m.get('engine', '?')} engine)", "",
             f"Run directory: `{run_dir}` (time series from {source}, {len(run.t)} steps). "
             f"Regenerate with `abgs report {run_dir} --out {out}`.", ""]
    if run.scenario is not None:
        lines += [f"Scenario: {run.scenario.description}.", ""]
    lines += [f"Configuration for the figures (steering ratio, masses, scenario): "
              f"{run.config_source}.", ""]
    notes = _notes(run)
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
    lines += ["", "## All metrics (exact values of metrics.json)", "",
              "Lists are per wheel in the order FL, FR, RL, RR.", "",
              "| key | value |", "|---|---:|"]
    for key, value in flatten_metrics(m):
        lines.append(f"| `{key}` | {exact(value)} |")
    report = out / "report.md"
    report.write_text("\n".join(lines) + "\n")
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
    p = _Parser(prog="abgs report", description="Figures (PNG) and report.md of a run directory or bag.")
    p.add_argument("run_dir", metavar="RUN_DIR", help="directory with metrics.json and timeseries.csv or a bag")
    p.add_argument("--out", help="output directory (default RUN_DIR/report)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="the run's parameter overrides (for the steering ratio, masses and scenario)")
    p.add_argument("--params-file", action="append", metavar="FILE", help="the run's parameter files")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(list(argv) if argv is not None else None)
        run_dir = Path(args.run_dir)
        out = Path(args.out) if args.out else run_dir / "report"
        overrides = dict(parse_override(s) for s in (args.set or []))
        files = [Path(f) for f in args.params_file] if args.params_file else None
        config, config_source = run_config(run_dir, files, overrides)
        run, source = load_run(run_dir, config)
        run.config_source = config_source
        print(f"abgs report: {run.label} from {run_dir} ({source}, {len(run.t)} steps)")
        written = write_report(run, source, run_dir, out)
        print(f"wrote {out}/report.md and {len(written) - 1} figures")
        return 0
    except (ReportError, ConfigError) as exc:
        print(f"abgs: error: {exc}", file=sys.stderr)
        return BAD_INPUT
    except RuntimeError as exc:
        print(f"abgs: error: {exc}", file=sys.stderr)
        return FAILED


if __name__ == "__main__":
    sys.exit(main())
