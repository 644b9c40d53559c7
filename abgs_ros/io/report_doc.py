"""The document ``abgs report`` writes: the figures of one run and ``report.md``.

``report.md`` has, in order: for a damaged bag the incomplete-bag warning and every
problem; the title, where the series came from and how to regenerate it; notes (what a
figure cannot show for this run); the figures (:data:`FIGURES`); a summary table
(:data:`SUMMARY`, :func:`fixed` decimals); and every metric, exactly (:func:`exact`).
:func:`write_report` writes the figures one at a time, then report.md last.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

# (file stem, figure title in report.md, what it shows)
FIGURES = (
    (
        "fig08_motion",
        "Fig. 8: position, speed and acceleration",
        "distance travelled, speed and longitudinal acceleration against time",
    ),
    (
        "fig09_braking",
        "Fig. 9/10: braking performance",
        "speed, deceleration and braking force (tyre force m·(−a_x) and Σ brake torque / r_w)",
    ),
    (
        "fig11_sprung",
        "Fig. 11: sprung mass response",
        "body heave velocity and displacement, 2 % settling time and overshoot marked",
    ),
    (
        "fig12_unsprung",
        "Fig. 12: unsprung mass response",
        "front and rear unsprung velocity and displacement, "
        "2 % settling time and overshoot marked (front)",
    ),
    (
        "fig13_steering",
        "Fig. 13: steering during braking",
        "steering correction, road-wheel angle and steering-wheel angle "
        "(road-wheel angle × steering ratio)",
    ),
    ("slip", "Wheel slip", "per-wheel slip (true and estimated) against the controller's target"),
    (
        "brake_torque",
        "Brake torque",
        "per-wheel driver request, commanded and applied brake torque",
    ),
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
        elif isinstance(value, list) and value and all(_is_number(v) for v in value):
            out.extend((f"{name}[{i}]", v) for i, v in enumerate(value))
        else:
            out.append((name, value))
    return out


def _is_number(value: Any) -> bool:
    return value is None or isinstance(value, (int, float))


# ------------------------------------------------------------------ figures
def figure_builders(run) -> dict:
    """The figures of one run, by file stem, as functions that draw them: drawn and
    saved one at a time, a long run never holds eight figures' copies of its lines."""
    from . import figures as F

    name = run.label
    return {
        "fig08_motion": lambda: F.fig_motion([run], f"Vehicle motion: {name} (cf. paper Fig. 8)"),
        "fig09_braking": lambda: F.fig_braking([run], f"Braking: {name} (cf. paper Fig. 9/10)"),
        "fig11_sprung": lambda: F.fig_suspension(
            run, "sprung", f"Sprung mass: {name} (cf. paper Fig. 11)"
        ),
        "fig12_unsprung": lambda: F.fig_suspension(
            run, "unsprung", f"Unsprung masses: {name} (cf. paper Fig. 12)"
        ),
        "fig13_steering": lambda: F.fig_steering([run], f"Steering: {name} (cf. paper Fig. 13)"),
        "slip": lambda: F.fig_slip(run),
        "brake_torque": lambda: F.fig_torque(run),
        "path": lambda: F.fig_path([run], f"Path: {run.label}"),
    }


def run_figures(run) -> dict:
    """The figures of one run, by file stem (all at once; see :func:`figure_builders`)."""
    return {stem: build() for stem, build in figure_builders(run).items()}


# ------------------------------------------------------------------ report.md
def _notes(run) -> list[str]:
    """What the figures cannot show for this run, or why they may mislead."""
    notes = []
    m = run.metrics
    if not run.has_suspension_states:
        notes.append(
            "Fig. 11/12: this scenario uses the quasi-static suspension, so the heave "
            "states are zero; the suspension figures are only meaningful for the "
            "`bump` scenario (half-car)."
        )
    elif m.get("suspension") is None:
        notes.append(
            "Fig. 11/12: no road step in this scenario, so no settling time or overshoot is marked."
        )
    if not run.brakes:
        notes.append(
            "No braking in this scenario: the braking, slip, torque and path figures show "
            "a free-rolling car."
        )
    if not any(run.a["steer_correction_rad"]):
        notes.append(
            f"Fig. 13: no steering correction in this run (mode `{m.get('mode')}`: "
            "the steering controller is off or found nothing to correct); the "
            "road-wheel angle is the driver's."
        )
    sha = m.get("parameters_sha256")
    if sha and sha != run.config.sha256():
        notes.append(
            "The configuration used for the figures (steering ratio, masses, scenario "
            "definition) is not the run's: its parameters_sha256 differs. Pass the run's "
            "`--set` / `--params-file` to `abgs report` to match it."
        )
    return notes


def _atomic_write(path: Path, text: str) -> None:
    """Write under a temporary name, then rename: never a half-written report.md."""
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
    lines = [
        f"**Incomplete bag**: {damage.steps_read()}; {first}.",
        "",
        f"Everything below comes from the {damage.steps} steps that could be read "
        f"({sim:.3f} s simulated): the figures, and metrics computed from them. "
        f"metrics.json's numbers describe the whole run and are not shown. "
        f"What is wrong with the bag:",
        "",
    ]
    lines += [f"- {problem}" for problem in damage.problems]
    return lines + [""]


def write_report(
    run, source: str, run_dir: Path, out: Path, say=print, damage=None, check=None
) -> list[Path]:
    """Write the figures and report.md of ``run`` into ``out``; returns the paths written.

    ``damage``: the :class:`~abgs_ros.io.bag_series.BagSeries` the run was read from;
    when it is damaged, report.md starts with the incomplete-bag warning."""
    out.mkdir(parents=True, exist_ok=True)
    report = out / "report.md"
    report.unlink(missing_ok=True)  # until the new one is complete, no report.md at all
    written = _write_figures(run, out, say)
    lines = (
        _head_lines(run, source, run_dir, out, damage)
        + _figure_lines()
        + _summary_lines(run.metrics)
        + _metrics_lines(run)
    )
    if check is not None:  # a stop signal during the figures: no report.md
        check()
    _atomic_write(report, "\n".join(lines) + "\n")  # last: its presence means the rest is there
    written.append(report)
    return written


def _write_figures(run, out: Path, say) -> list[Path]:
    """Draw and save the figures one by one (see :func:`figure_builders`)."""
    from .figures import save

    written = []
    for stem, build in figure_builders(run).items():
        fig = build()
        path = save(fig, out / f"{stem}.png")
        fig.clear()  # drop this figure's copies of the lines before the next is drawn
        del fig
        written.append(path)
        say(f"  wrote {path}")
    return written


def _head_lines(run, source: str, run_dir: Path, out: Path, damage) -> list[str]:
    """report.md up to its figures: damage, title, where from, configuration, notes."""
    m = run.metrics
    damaged = damage is not None and damage.damaged
    lines = _damage_lines(run, damage) if damaged else []
    title = f"{m.get('scenario')} / {m.get('mode')} ({m.get('engine', '?')} engine)"
    lines += [
        f"# abgs report: {title}",
        "",
        f"Run directory: `{run_dir}` (time series from {source}, {len(run.t)} steps). "
        f"Regenerate with `abgs report {run_dir} --out {out}`.",
        "",
    ]
    if run.scenario is not None:
        lines += [f"Scenario: {run.scenario.description}.", ""]
    lines += [
        f"Configuration for the figures (steering ratio, masses, scenario): {run.config_source}.",
        "",
    ]
    notes = _notes(run) + (list(damage.notes) if damage is not None else [])
    if notes:
        lines += ["Notes:", ""] + [f"- {n}" for n in notes] + [""]
    return lines


def _figure_lines() -> list[str]:
    """The figures section: each figure's title, what it shows, the image."""
    lines = ["## Figures", ""]
    for stem, title, what in FIGURES:
        lines += [
            f"### {title}",
            "",
            f"{what[0].upper()}{what[1:]}.",
            "",
            f"![{title}]({stem}.png)",
            "",
        ]
    return lines


_SETTLING = (
    "sprung_displacement",
    "sprung_velocity",
    "unsprung_front_displacement",
    "unsprung_front_velocity",
)


def _summary_lines(m: dict) -> list[str]:
    """The summary table: :data:`SUMMARY`, then the suspension's settling and overshoot."""
    lines = ["## Summary", "", "| quantity | value | unit |", "|---|---:|---|"]
    for label, key, digits, unit in SUMMARY:
        if key in m:
            lines.append(f"| {label} | {fixed(m[key], digits)} | {unit} |")
    susp = m.get("suspension") or {}
    for part in _SETTLING:
        if part in susp:
            name = part.replace("_", " ")
            lines.append(
                f"| {name}: 2 % settling time | {fixed(susp[part].get('settling_time_s'), 4)} | s |"
            )
            if "overshoot" in susp[part]:
                lines.append(f"| {name}: overshoot | {fixed(susp[part]['overshoot'], 4)} | - |")
    return lines


def _metrics_lines(run) -> list[str]:
    """Every metric, exactly, under a heading that says where the numbers come from."""
    if run.metrics_source != "metrics.json":
        heading = [
            f"## All metrics (computed from the {len(run.t)} steps read; not metrics.json)",
            "",
        ]
    else:
        heading = ["## All metrics (exact values of metrics.json)", ""]
    lines = [
        "",
        *heading,
        "Lists are per wheel in the order FL, FR, RL, RR.",
        "",
        "| key | value |",
        "|---|---:|",
    ]
    for key, value in flatten_metrics(run.metrics):
        lines.append(f"| `{key}` | {exact(value)} |")
    return lines
