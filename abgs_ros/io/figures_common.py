"""What every figure of :mod:`.figures` is drawn with: :class:`RunData` and the drawing helpers.

:class:`RunData` is one run as the figures need it (its time-series columns, metrics and
configuration).  The helpers make a figure without pyplot (:func:`new_figure`: the Agg
canvas only, no global state), draw a line thinned to what a figure can show
(:func:`plot_thin`), apply the house style (:func:`rc_style`), label stacked panels
against time, and write a PNG under a temporary name (:func:`save`).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..model.params import Config, Scenario

WHEELS = ("fl", "fr", "rl", "rr")
WHEEL_NAMES = ("front left", "front right", "rear left", "rear right")
MODE_COLOURS = {"none": "#7f7f7f", "abs": "#1f77b4", "steer": "#ff7f0e", "integrated": "#2ca02c"}
RUN_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b")
DPI = 110
STYLE = {
    "font.size": 10,
    "axes.titlesize": 11,
    "axes.labelsize": 10,
    "legend.fontsize": 9,
    "axes.grid": True,
    "grid.alpha": 0.35,
}


@dataclass
class RunData:
    """One run as the figures need it: its time-series columns, metrics and configuration."""

    label: str
    a: dict[str, np.ndarray]
    metrics: dict
    config: Config
    scenario: Scenario | None = None
    colour: str | None = None
    config_source: str = "config/*.yaml"  # where ``config`` came from, for the report
    metrics_source: str = "metrics.json"  # or "bag": computed from the steps read

    @property
    def t(self) -> np.ndarray:
        return self.a["time_s"]

    @property
    def speed(self) -> np.ndarray:
        return np.hypot(self.a["vx_mps"], self.a["vy_mps"])

    def wheels(self, prefix: str) -> np.ndarray:
        return np.stack([self.a[f"{prefix}_{w}"] for w in WHEELS], axis=1)

    @property
    def brakes(self) -> bool:
        if self.scenario is not None:
            return self.scenario.brakes
        return bool(np.any(self.wheels("request_nm") > 0))

    @property
    def onset_s(self) -> float:
        """Brake onset: the scenario's, else the first instant with a request."""
        if self.scenario is not None:
            return self.scenario.brake_onset_s
        req = self.a["request_nm_fl"]
        hits = np.nonzero(req > 0)[0]
        return float(self.t[hits[0]]) if len(hits) else float(self.t[0])

    @property
    def onset_index(self) -> int:
        return int(min(np.searchsorted(self.t, self.onset_s - 1e-12), len(self.t) - 1))

    @property
    def has_suspension_states(self) -> bool:
        cols = ("susp_z_m", "susp_zd_mps", "susp_zuf_m", "susp_zur_m")
        return any(np.any(self.a[c] != 0.0) for c in cols)

    def distance(self) -> np.ndarray:
        """Distance travelled along the path from t = 0 (m)."""
        seg = np.hypot(np.diff(self.a["x_m"]), np.diff(self.a["y_m"]))
        return np.concatenate([[0.0], np.cumsum(seg)])


#: samples per line drawn as they are; above it (a run longer than every standard
#: scenario's 20 s at 1 kHz) a line is drawn from the smallest and the largest sample of
#: each of _MAX_POINTS / 2 buckets: at a figure's 1100 pixels the same picture, peaks
#: included, without matplotlib's several copies of 200 000-point lines per figure
_MAX_POINTS = 50_000


def thin(x: np.ndarray, y: np.ndarray, limit: int = _MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) unchanged up to ``limit`` samples, else the min and max sample (in order)
    of each of ``limit / 2`` equal buckets, plus the first and the last sample."""
    x, y = np.asarray(x), np.asarray(y)
    n = len(y)
    if n <= limit or x.shape != y.shape or y.ndim != 1:
        return x, y
    k = -(-n // (limit // 2))  # samples per bucket
    buckets = -(-n // k)
    padded = np.full(buckets * k, np.nan)
    padded[:n] = y
    padded = padded.reshape(buckets, k)
    nan = np.isnan(padded)
    base = np.arange(buckets) * k
    low = base + np.argmin(np.where(nan, np.inf, padded), axis=1)
    high = base + np.argmax(np.where(nan, -np.inf, padded), axis=1)
    keep = np.unique(np.concatenate([[0, n - 1], np.minimum(low, n - 1), np.minimum(high, n - 1)]))
    return x[keep], y[keep]


def plot_thin(ax, x, y, *args, **kwargs):
    """``ax.plot(x, y, ...)`` of a line that may be thinned (see :func:`thin`)."""
    return ax.plot(*thin(x, y), *args, **kwargs)


def colour_of(run: RunData, i: int) -> str:
    """The run's own colour, else the ``i``-th of :data:`RUN_COLOURS` (cycling)."""
    if run.colour:
        return run.colour
    return RUN_COLOURS[i % len(RUN_COLOURS)]


def new_figure(width: float = 10.0, height: float = 8.0) -> Figure:
    """A figure on an Agg canvas of its own: no pyplot, so no global state and no display."""
    fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save(fig: Figure, path: Path) -> Path:
    """Write ``fig`` as PNG: under a temporary name, then renamed, so a figure that
    failed half-way (disk full, interrupted) never sits there under its real name."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        fig.savefig(tmp, dpi=DPI, format="png")
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def rc_style():
    """The house style (:data:`STYLE`) for the figures drawn inside this context."""
    import matplotlib

    return matplotlib.rc_context(STYLE)


def onset_line(ax, run: RunData, colour: str = "k", label: bool = True) -> None:
    """A dotted vertical line at the run's brake onset (none for a run without braking)."""
    if run.brakes:
        ax.axvline(
            run.onset_s, color=colour, ls=":", lw=1.0, label="brake onset" if label else None
        )


def label_time_panels(ax, runs: Sequence[RunData], panels: Sequence[tuple[str, str]]) -> None:
    """Stacked panels against time: the brake onset of ``runs[0]`` on each (labelled on the
    first; none without runs), each panel's (y label, title), the time axis on the last."""
    if runs:
        for a_ in ax:
            onset_line(a_, runs[0], label=a_ is ax[0])
    for a_, (ylabel, panel_title) in zip(ax, panels, strict=False):
        a_.set_ylabel(ylabel)
        a_.set_title(panel_title)
    ax[-1].set_xlabel("time [s]")


def note(ax, text: str) -> None:
    """``text`` in a box in the middle of ``ax``: why a panel shows nothing to see."""
    ax.text(
        0.5,
        0.5,
        text,
        transform=ax.transAxes,
        ha="center",
        va="center",
        fontsize=10,
        color="0.3",
        wrap=True,
        bbox=dict(boxstyle="round", fc="white", ec="0.7", alpha=0.9),
    )
