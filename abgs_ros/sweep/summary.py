"""summary.md and its figures, from a sweep's results table.

Per scenario and mode: the 5th, 50th and 95th percentiles of braking efficiency,
stopping distance, path deviation and heading change at the stop (over the runs that
stopped), and how many runs failed, did not stop or spun (a heading error of
:data:`SPUN_DEG` or more on the way); the sensitivity of each of those metrics to each
varied parameter, ranked by Spearman's rank correlation; figures of the efficiency
against each varied parameter (every run a dot, the binned median a line) and of its
distribution per mode.  summary.md is written last: its presence says the summary is
whole.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..outputs import write_text_atomic

METRICS = (
    ("braking efficiency", "braking_efficiency", 3),
    ("stopping distance m", "stopping_distance_m", 2),
    ("path deviation m", "path_deviation_m", 3),
    ("heading change deg", "heading_change_deg", 2),
)
PERCENTILES = (5, 50, 95)
#: a run whose heading strayed this far from the intended one on the way has spun
SPUN_DEG = 90.0
FIGURES = "figures"
SUMMARY = "summary.md"
#: the figures write_summary makes, under FIGURES
FIGURE_NAMES = ("efficiency_vs_parameters.png", "efficiency_histogram.png")
BINS = 12


def _floats(values) -> np.ndarray:
    return np.array([np.nan if v is None else float(v) for v in values], dtype=float)


def _groups(columns: dict) -> list[tuple[str, np.ndarray]]:
    """(label, row mask) per scenario and mode, in the order they first appear."""
    pairs = list(zip(columns["scenario"], columns["mode"], strict=True))
    out = []
    for scenario, mode in dict.fromkeys(pairs):
        mask = np.array([p == (scenario, mode) for p in pairs])
        out.append((f"{scenario} / {mode}", mask))
    return out


def _numeric(columns: dict, params: list[str]) -> list[str]:
    """The varied parameters with numeric values (the others have no rank correlation)."""
    out = []
    for name in params:
        values = [v for v in columns.get(name, []) if v is not None]
        if values and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            out.append(name)
    return out


def _fmt(value: float, digits: int) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"


def _counts(columns: dict, mask: np.ndarray) -> dict[str, int]:
    status = np.array(columns["status"], dtype=object)[mask]
    stopped = np.array([v is not False for v in columns.get("stopped", [None] * len(mask))])
    heading = _floats(columns.get("max_heading_error_deg", [None] * len(mask)))
    failed_to_run = np.array([m is None for m in columns.get("steps", [None] * len(mask))])
    return {
        "runs": int(mask.sum()),
        "failed": int((status != "ok").sum()),
        "errors": int((failed_to_run & mask).sum()),
        "not stopped": int((~stopped & ~failed_to_run & mask).sum()),
        "spun": int(((heading >= SPUN_DEG) & mask).sum()),
    }


def counts_table(columns: dict) -> str:
    lines = [
        "| scenario / mode | runs | failed | errors | not stopped | spun |",
        "|---|" + "---:|" * 5,
    ]
    for label, mask in _groups(columns):
        counts = _counts(columns, mask)
        lines.append(f"| {label} | " + " | ".join(str(v) for v in counts.values()) + " |")
    return "\n".join(lines)


def percentile_table(columns: dict) -> str:
    head = ["scenario / mode", "metric", *(f"p{p}" for p in PERCENTILES), "runs"]
    lines = ["| " + " | ".join(head) + " |", "|---|---|" + "---:|" * (len(head) - 2)]
    for label, mask in _groups(columns):
        for name, key, digits in METRICS:
            values = _floats(columns.get(key, [None] * len(mask)))[mask]
            values = values[np.isfinite(values)]
            found = np.percentile(values, PERCENTILES) if values.size else [math.nan] * 3
            cells = [label, name, *(_fmt(float(v), digits) for v in found), str(values.size)]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman's rank correlation over the rows where both are finite (nan if fewer
    than three or either is constant)."""
    from scipy.stats import spearmanr

    keep = np.isfinite(x) & np.isfinite(y)
    if keep.sum() < 3 or np.ptp(x[keep]) == 0 or np.ptp(y[keep]) == 0:
        return math.nan
    return float(spearmanr(x[keep], y[keep]).statistic)


def sensitivity_table(columns: dict, params: list[str]) -> str:
    """Per scenario / mode and metric: the varied parameters by |rho|, largest first."""
    numeric = _numeric(columns, params)
    if not numeric:
        return "No numeric parameter was varied: no rank correlation to show."
    lines = [
        "| scenario / mode | metric | "
        + " | ".join(f"rank {i + 1}" for i in range(len(numeric)))
        + " |",
        "|---|---|" + "---|" * len(numeric),
    ]
    for label, mask in _groups(columns):
        for name, key, _ in METRICS:
            y = _floats(columns.get(key, [None] * len(mask)))[mask]
            rho = {p: spearman(_floats(columns[p])[mask], y) for p in numeric}
            ranked = sorted(rho, key=lambda p: -abs(rho[p]) if math.isfinite(rho[p]) else 1.0)
            cells = [f"`{p}` {_fmt(rho[p], 2)}" for p in ranked]
            lines.append(f"| {label} | {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def efficiency_figure(columns: dict, params: list[str], path: Path) -> Path | None:
    """The efficiency of every run against each numeric varied parameter, one panel each,
    a colour per scenario / mode, with the median of BINS equal-width bins."""
    from ..io.figures_common import RUN_COLOURS, new_figure, rc_style, save

    numeric = _numeric(columns, params)
    efficiency = _floats(columns.get("braking_efficiency", []))
    if not numeric or not np.isfinite(efficiency).any():
        return None
    with rc_style():
        fig = new_figure(4.2 * len(numeric), 3.8)
        axes = fig.subplots(1, len(numeric), squeeze=False)[0]
        for ax, name in zip(axes, numeric, strict=True):
            x = _floats(columns[name])
            for i, (label, mask) in enumerate(_groups(columns)):
                colour = RUN_COLOURS[i % len(RUN_COLOURS)]
                ax.scatter(x[mask], efficiency[mask], s=3, alpha=0.25, color=colour, lw=0)
                centres, medians = _binned_median(x[mask], efficiency[mask])
                ax.plot(centres, medians, color=colour, lw=2, label=f"{label} (median)")
            ax.set_xlabel(name)
            ax.set_ylabel("braking efficiency")
        axes[0].legend(loc="lower right")
        return save(fig, path)


def _binned_median(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    if x.size == 0 or np.ptp(x) == 0:
        return np.array([]), np.array([])
    edges = np.linspace(x.min(), x.max(), BINS + 1)
    index = np.clip(np.digitize(x, edges) - 1, 0, BINS - 1)
    centres, medians = [], []
    for b in range(BINS):
        if (index == b).any():
            centres.append(0.5 * (edges[b] + edges[b + 1]))
            medians.append(float(np.median(y[index == b])))
    return np.array(centres), np.array(medians)


def histogram_figure(columns: dict, path: Path) -> Path | None:
    """The distribution of the braking efficiency per scenario / mode."""
    from ..io.figures_common import RUN_COLOURS, new_figure, rc_style, save

    efficiency = _floats(columns.get("braking_efficiency", []))
    if not np.isfinite(efficiency).any():
        return None
    with rc_style():
        fig = new_figure(6.0, 3.8)
        ax = fig.subplots()
        for i, (label, mask) in enumerate(_groups(columns)):
            values = efficiency[mask]
            values = values[np.isfinite(values)]
            ax.hist(
                values, bins=40, alpha=0.6, color=RUN_COLOURS[i % len(RUN_COLOURS)], label=label
            )
        ax.set_xlabel("braking efficiency (oracle distance / distance)")
        ax.set_ylabel("runs")
        ax.legend()
        return save(fig, path)


def _describe_varied(spec) -> list[str]:
    lines = []
    for key, values in spec.grid.items():
        lines.append(f"- `{key}`: grid {', '.join(str(v) for v in values)}")
    for key, (kind, args) in spec.random.items():
        shown = ", ".join(f"{a:g}" if isinstance(a, float) else str(a) for a in args)
        lines.append(f"- `{key}`: {kind} [{shown}]")
    return lines or ["- nothing (the base parameters only)"]


def _errors(columns: dict, limit: int = 5) -> list[str]:
    shown: dict[str, int] = {}
    for error in columns.get("error", []):
        if error is not None:
            shown[error] = shown.get(error, 0) + 1
    lines = [f"- {count} x {text}" for text, count in list(shown.items())[:limit]]
    return ["", "Failures (first kinds):", "", *lines] if lines else []


def write_summary(out: Path, table, spec) -> Path:
    """summary.md and figures/*.png for ``table`` (the sweep's results)."""
    out = Path(out)
    columns = table.to_pydict()
    params = spec.varied
    figures = [
        efficiency_figure(columns, params, out / FIGURES / FIGURE_NAMES[0]),
        histogram_figure(columns, out / FIGURES / FIGURE_NAMES[1]),
    ]
    text = [
        f"# abgs sweep: {spec.path.name}",
        "",
        f"{table.num_rows} runs: scenarios {', '.join(spec.scenarios)}; modes "
        f"{', '.join(spec.modes)}; seed {spec.seed}; {spec.samples or 'no'} random samples.",
        "Varied:",
        "",
        *_describe_varied(spec),
        *_errors(columns),
        "",
        "## Runs",
        "",
        "Failed: any run that did not succeed (errors: no result at all; not stopped: "
        "within the scenario's duration); spun: its heading strayed "
        f"{SPUN_DEG:g} deg or more from the intended one on the way.",
        "",
        counts_table(columns),
        "",
        "## Percentiles",
        "",
        "Over the runs that stopped.",
        "",
        percentile_table(columns),
        "",
        "## Sensitivity (Spearman rank correlation)",
        "",
        sensitivity_table(columns, params),
        "",
        "## Figures",
        "",
    ]
    text += [f"![{f.stem}]({FIGURES}/{f.name})" for f in figures if f is not None]
    path = out / SUMMARY
    write_text_atomic(path, "\n".join(text) + "\n")
    return path
