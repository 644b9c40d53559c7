"""The bar charts of ``abgs compare``: one bar per scenario and mode, for four metrics.

Stopping distance (with the oracle and ideal limits marked), braking efficiency, path
deviation and heading change at the stop, from the metrics dicts of the runs compared.
"""

from __future__ import annotations

from collections.abc import Sequence

from matplotlib.figure import Figure

from .figures_common import MODE_COLOURS, new_figure, rc_style


def _grouped_bars(ax, scenarios, modes, value, colours=MODE_COLOURS, digits=2):
    """One group of bars per scenario, one bar per mode, each labelled with its value; a
    run that has the metric as None (it did not stop) is marked "did not stop"."""
    width = 0.8 / max(len(modes), 1)
    for j, mode in enumerate(modes):
        xs, hs, missing = [], [], []
        for i, sc in enumerate(scenarios):
            v = value(sc, mode)
            x = i - 0.4 + width * (j + 0.5)
            if v is None:
                if v is None and value(sc, mode, present=True):
                    missing.append(x)
                continue
            xs.append(x)
            hs.append(v)
        bars = ax.bar(xs, hs, width * 0.92, color=colours.get(mode, "0.5"), label=mode)
        for b, h in zip(bars, hs, strict=False):
            ax.annotate(
                f"{h:.{digits}f}",
                (b.get_x() + b.get_width() / 2, h),
                xytext=(0, 2),
                textcoords="offset points",
                ha="center",
                va="bottom",
                fontsize=7,
                rotation=90,
            )
        for x in missing:
            ax.annotate(
                "did not\nstop",
                (x, 0),
                xytext=(0, 3),
                textcoords="offset points",
                ha="center",
                va="bottom",
                fontsize=7,
                color="0.3",
                rotation=90,
            )
    ax.set_xticks(range(len(scenarios)))
    ax.set_xticklabels(scenarios, rotation=20, ha="right")
    ax.margins(y=0.18)


class _Runs:
    """The rows that brake, by (scenario, mode), with the scenarios and the modes in chart
    order (the modes of MODE_COLOURS first, in its order, then others as they come)."""

    def __init__(self, rows: Sequence[dict]) -> None:
        braking = [
            r
            for r in rows
            if r.get("ideal_stopping_distance_m") is not None
            or r.get("oracle_stopping_distance_m") is not None
        ]
        self.braking = braking
        self.scenarios = list(dict.fromkeys(r["scenario"] for r in braking))
        known = [m for m in MODE_COLOURS if any(r["mode"] == m for r in braking)]
        self.modes = known + [
            m for m in dict.fromkeys(r["mode"] for r in braking) if m not in known
        ]
        self.table = {(r["scenario"], r["mode"]): r for r in braking}
        self.width = max(8.0, 1.6 + 1.1 * len(self.scenarios) * max(1, len(self.modes)) * 0.45)

    def getter(self, key: str):
        """``value(scenario, mode)``: the metric ``key`` of that run (None if there is no
        such run); with ``present=True``, whether there is one."""

        def value(sc, mode, present=False):
            row = self.table.get((sc, mode))
            if present:
                return row is not None
            return None if row is None else row.get(key)

        return value

    def bars(self, key: str, digits: int):
        """A new figure with the grouped bars of metric ``key``: (figure, its axes)."""
        fig = new_figure(self.width, 6)
        ax = fig.subplots()
        _grouped_bars(ax, self.scenarios, self.modes, self.getter(key), digits=digits)
        return fig, ax


#: the limits marked on each scenario's stopping distances: (metric, line style, label)
_LIMITS = (
    ("oracle_stopping_distance_m", dict(color="k", lw=2.0), "oracle (best this car can do)"),
    (
        "ideal_stopping_distance_m",
        dict(color="k", lw=1.0, ls=":"),
        "ideal (peak friction from onset)",
    ),
)


def _stopping_distance(runs: _Runs) -> Figure:
    fig, ax = runs.bars("stopping_distance_m", 1)
    for i, sc in enumerate(runs.scenarios):
        any_row = next(r for (s, _), r in runs.table.items() if s == sc)
        for key, style, label in _LIMITS:
            v = any_row.get(key)
            if v is not None:
                ax.hlines(v, i - 0.45, i + 0.45, label=label if i == 0 else None, **style)
    ax.set_ylabel("stopping distance from brake onset [m]")
    ax.set_title("Stopping distance per scenario and mode (oracle and ideal limits marked)")
    ax.legend(loc="upper left", ncols=2)
    return fig


def _braking_efficiency(runs: _Runs) -> Figure:
    fig, ax = runs.bars("braking_efficiency", 3)
    ax.axhline(1.0, color="k", lw=1.0, ls="--", label="oracle = 1")
    ax.set_ylabel("braking efficiency = oracle distance / actual distance [-]")
    ax.set_title("Braking efficiency per scenario and mode")
    ax.set_ylim(0, 1.25)
    ax.legend(loc="upper left", ncols=3)
    return fig


def _path_deviation(runs: _Runs) -> Figure:
    fig, ax = runs.bars("path_deviation_m", 2)
    ax.set_ylabel("largest distance from the intended path [m]")
    ax.set_title("Path deviation per scenario and mode (log scale; 0 = on the intended path)")
    vals = [r.get("path_deviation_m") for r in runs.braking if r.get("path_deviation_m")]
    if vals and max(vals) / max(min(vals), 1e-9) > 50:  # a spread bars cannot show linearly
        ax.set_yscale("symlog", linthresh=0.01)
    else:
        ax.set_title("Path deviation per scenario and mode (0 = on the intended path)")
    ax.legend(loc="upper left", ncols=4)
    return fig


def _heading_change(runs: _Runs) -> Figure:
    fig, ax = runs.bars("heading_change_deg", 1)
    ax.set_ylabel("heading error at the stop [deg]")
    ax.set_title(
        "Heading change per scenario and mode (a spun car shows here, not in the path deviation)"
    )
    ax.legend(loc="upper left", ncols=4)
    return fig


_CHARTS = {
    "compare_stopping_distance": _stopping_distance,
    "compare_braking_efficiency": _braking_efficiency,
    "compare_path_deviation": _path_deviation,
    "compare_heading_change": _heading_change,
}


def compare_figures(rows: Sequence[dict]) -> dict[str, Figure]:
    """Bar charts per scenario and mode: stopping distance (ideal and oracle marked),
    braking efficiency, path deviation and heading change.  Rows without braking are left
    out."""
    runs = _Runs(rows)
    with rc_style():
        return {name: chart(runs) for name, chart in _CHARTS.items()}
