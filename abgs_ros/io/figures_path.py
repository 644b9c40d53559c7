"""The path figure: the X-Y path against the driver's intended path, and the deviation.

The intended path is the one :mod:`abgs_ros.sim.metrics` measures the path deviation
against (from the pose at brake onset, along the driver's curvature).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from .figures_common import RunData, colour_of, new_figure, note, plot_thin, rc_style


def intended_path(run: RunData) -> np.ndarray | None:
    """The driver's intended path from the pose at brake onset, as metrics.py builds it
    (curvature delta_driver / (L + K_us v^2) along the distance actually travelled)."""
    if not run.brakes:
        return None
    a = run.a
    i0 = run.onset_index
    k_us = run.metrics.get("understeer_gradient_s2pm")
    if k_us is None:
        k_us = 0.0
        if run.scenario is not None:
            from ..sim.scenario import Driver

            k_us = Driver.for_scenario(run.config, run.scenario).understeer_gradient
    from ..sim.metrics import intended_path as metrics_intended_path

    return metrics_intended_path(a, i0, run.config.vehicle.wheelbase_m, k_us)[0]


def _deviation(xy: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Signed distance (left positive) of each point from the path polyline near the same index."""
    out = np.empty(len(xy))
    n = len(path)
    for i, p in enumerate(xy):
        lo, hi = max(0, i - 200), min(n - 1, i + 200)
        a, b = path[lo:hi], path[lo + 1 : hi + 1]
        if len(a) == 0:
            out[i] = 0.0
            continue
        ab = b - a
        denom = np.maximum((ab * ab).sum(axis=1), 1e-300)
        u = np.clip(((p - a) * ab).sum(axis=1) / denom, 0.0, 1.0)
        near = a + ab * u[:, None]
        d = np.hypot(*(p - near).T)
        k = int(np.argmin(d))
        cross = ab[k, 0] * (p[1] - a[k, 1]) - ab[k, 1] * (p[0] - a[k, 0])
        out[i] = math.copysign(d[k], cross) if d[k] > 0 else 0.0
    return out


def fig_path(runs: Sequence[RunData], title: str | None = None) -> Figure:
    """X-Y path with the driver's intended path, and the distance from it along the stop."""
    with rc_style():
        fig = new_figure(10, 8.5)
        ax = fig.subplots(2, 1, height_ratios=[3, 2])
        drawn_intended = False
        for i, run in enumerate(runs):
            c = colour_of(run, i)
            x, y = run.a["x_m"], run.a["y_m"]
            dev = run.metrics.get("path_deviation_m")
            extra = f" (path deviation {dev:.2f} m)" if dev is not None else ""
            plot_thin(ax[0], x, y, color=c, lw=1.6, label=run.label + extra)
            ax[0].plot([x[-1]], [y[-1]], "s", color=c, ms=6)
            path = intended_path(run)
            if path is not None:
                i0 = run.onset_index
                ax[0].plot([x[i0]], [y[i0]], "o", color=c, ms=5)
                if not drawn_intended:
                    plot_thin(
                        ax[0],
                        path[:, 0],
                        path[:, 1],
                        color="k",
                        lw=1.1,
                        ls="--",
                        label="driver's intended path (from brake onset)",
                    )
                    drawn_intended = True
                travelled = run.distance()[i0:] - run.distance()[i0]
                xy = np.stack([x, y], axis=1)[i0:]
                plot_thin(ax[1], travelled, _deviation(xy, path), color=c, lw=1.4, label=run.label)
        if not drawn_intended:
            note(ax[1], "no braking in this run: no intended path to compare against")
        span_x = np.ptp(np.concatenate([r.a["x_m"] for r in runs])) if runs else 1.0
        span_y = np.ptp(np.concatenate([r.a["y_m"] for r in runs])) if runs else 1.0
        scale = " (axes not to the same scale)" if span_y < 0.3 * max(span_x, 1e-9) else ""
        if not scale:
            ax[0].set_aspect("equal", adjustable="datalim")
        ax[0].plot([], [], "ko", ms=5, label="brake onset")
        ax[0].plot([], [], "ks", ms=6, label="end of run (stop)")
        ax[0].set_xlabel("X [m]")
        ax[0].set_ylabel("Y [m] (left positive)")
        ax[0].set_title("path in the ground frame" + scale)
        ax[0].legend(loc="best")
        ax[1].axhline(0.0, color="k", lw=0.8, ls="--")
        ax[1].set_xlabel("distance travelled since brake onset [m]")
        ax[1].set_ylabel("distance from intended path [m]\n(left positive)")
        ax[1].set_title("deviation from the driver's intended path")
        if drawn_intended:
            ax[1].legend(loc="best")
        fig.suptitle(title or "Vehicle path", fontsize=13)
    return fig
