"""PNG figures of one or more runs: the paper's Fig. 8-13 and the controller's inner signals.

Every figure function takes a list of :class:`RunData` (overlaid, one colour per run)
or a single run, and returns a :class:`matplotlib.figure.Figure` built without
pyplot (no global state, no display: the Agg canvas only), so a caller can add
reference lines to ``fig.axes`` before :func:`save`.

Figures (file names used by ``abgs report`` and ``abgs_ros.reproduce``):

=====================  ===============================================================
``fig08_motion``       distance travelled, speed and acceleration against time (Fig. 8)
``fig09_braking``      speed, deceleration and braking force against time (Fig. 9/10)
``fig11_sprung``       sprung-mass heave velocity and displacement (Fig. 11)
``fig12_unsprung``     unsprung-mass velocity and displacement, both axles (Fig. 12)
``fig13_steering``     steering correction, road-wheel and steering-wheel angle (Fig. 13)
``slip``               per-wheel slip against the controller's target
``brake_torque``       per-wheel driver request, commanded and applied brake torque
``path``               X-Y path with the driver's intended path, and the deviation
=====================  ===============================================================
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..model.params import Config, Scenario

WHEELS = ("fl", "fr", "rl", "rr")
WHEEL_NAMES = ("front left", "front right", "rear left", "rear right")
MODE_COLOURS = {"none": "#7f7f7f", "abs": "#1f77b4", "steer": "#ff7f0e", "integrated": "#2ca02c"}
RUN_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b")
DPI = 110
STYLE = {"font.size": 10, "axes.titlesize": 11, "axes.labelsize": 10, "legend.fontsize": 9,
         "axes.grid": True, "grid.alpha": 0.35}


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


def _plot(ax, x, y, *args, **kwargs):
    """``ax.plot(x, y, ...)`` of a line that may be thinned (see :func:`thin`)."""
    return ax.plot(*thin(x, y), *args, **kwargs)


def colour_of(run: RunData, i: int) -> str:
    if run.colour:
        return run.colour
    return RUN_COLOURS[i % len(RUN_COLOURS)]


def new_figure(width: float = 10.0, height: float = 8.0) -> Figure:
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


def _rc():
    import matplotlib

    return matplotlib.rc_context(STYLE)


def _onset_line(ax, run: RunData, colour: str = "k", label: bool = True) -> None:
    if run.brakes:
        ax.axvline(run.onset_s, color=colour, ls=":", lw=1.0, label="brake onset" if label else None)


def _label_time_panels(ax, runs: Sequence[RunData], panels: Sequence[tuple[str, str]]) -> None:
    """Stacked panels against time: the brake onset of ``runs[0]`` on each (labelled on the
    first; none without runs), each panel's (y label, title), the time axis on the last."""
    if runs:
        for a_ in ax:
            _onset_line(a_, runs[0], label=a_ is ax[0])
    for a_, (ylabel, panel_title) in zip(ax, panels):
        a_.set_ylabel(ylabel)
        a_.set_title(panel_title)
    ax[-1].set_xlabel("time [s]")


def _note(ax, text: str) -> None:
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", fontsize=10,
            color="0.3", wrap=True, bbox=dict(boxstyle="round", fc="white", ec="0.7", alpha=0.9))


# ------------------------------------------------------------------ Fig. 8
def fig_motion(runs: Sequence[RunData], title: str | None = None) -> Figure:
    """Fig. 8: (a) distance travelled, (b) speed, (c) longitudinal acceleration against time."""
    with _rc():
        fig = new_figure(10, 9)
        ax = fig.subplots(3, 1, sharex=True)
        for i, run in enumerate(runs):
            c = colour_of(run, i)
            m = run.metrics
            stop = ""
            if m.get("stopping_distance_m") is not None:
                stop = f" (stop {m['stopping_distance_m']:.1f} m, {m['stopping_time_s']:.2f} s after onset)"
            _plot(ax[0], run.t, run.distance(), color=c, lw=1.6, label=run.label + stop)
            _plot(ax[1], run.t, run.speed, color=c, lw=1.6, label=run.label)
            _plot(ax[2], run.t, run.a["ax_mps2"], color=c, lw=1.2, label=run.label)
            if m.get("mean_decel_mps2") is not None:
                ax[2].axhline(-m["mean_decel_mps2"], color=c, ls="--", lw=1.0,
                              label=f"mean over the stop: {-m['mean_decel_mps2']:.2f} m/s²")
        _label_time_panels(ax, runs, [("distance travelled [m]", "(a) position against time"),
                                      ("speed [m/s]", "(b) speed against time"),
                                      ("acceleration $a_x$ [m/s²]", "(c) longitudinal acceleration against time")])
        for a_ in ax:
            a_.legend(loc="best")
        fig.suptitle(title or "Vehicle motion (paper Fig. 8)", fontsize=13)
    return fig


# --------------------------------------------------------------- Fig. 9/10
def fig_braking(runs: Sequence[RunData], title: str | None = None) -> Figure:
    """Fig. 9/10: speed, deceleration and braking force against time.

    Braking force two ways: the tyre force that decelerates the car, m (-a_x), and the
    brake torques over the wheel radius, sum_i T_applied,i / r_w (larger while the
    wheels themselves decelerate)."""
    with _rc():
        fig = new_figure(10, 9)
        ax = fig.subplots(3, 1, sharex=True)
        for i, run in enumerate(runs):
            c = colour_of(run, i)
            m = run.metrics
            mass = run.config.vehicle.mass_kg
            r_w = run.config.vehicle.wheel_radius_m
            _plot(ax[0], run.t, run.speed, color=c, lw=1.6, label=run.label)
            if m.get("stopping_time_s") is not None:
                t_stop = run.onset_s + m["stopping_time_s"]
                ax[0].plot([t_stop], [0.0], "o", color=c, ms=6,
                           label=f"stop at {t_stop:.2f} s ({m['stopping_time_s']:.2f} s after onset)")
            _plot(ax[1], run.t, -run.a["ax_mps2"], color=c, lw=1.2, label=run.label)
            if m.get("mean_decel_mps2") is not None:
                ax[1].axhline(m["mean_decel_mps2"], color=c, ls="--", lw=1.0,
                              label=f"mean {m['mean_decel_mps2']:.2f} m/s²")
            _plot(ax[2], run.t, -mass * run.a["ax_mps2"], color=c, lw=1.4,
                       label=f"{run.label}: tyre force m·(−$a_x$)")
            _plot(ax[2], run.t, run.wheels("torque_applied_nm").sum(axis=1) / r_w, color=c, lw=0.9,
                       ls="--", alpha=0.8, label=f"{run.label}: Σ brake torque / $r_w$")
        _label_time_panels(ax, runs, [("speed [m/s]", "speed"), ("deceleration −$a_x$ [m/s²]", "deceleration"),
                                      ("braking force [N]", "braking force (all four wheels)")])
        for a_ in ax:
            a_.legend(loc="best")
        fig.suptitle(title or "Braking performance (paper Fig. 9/10)", fontsize=13)
    return fig


# ---------------------------------------------------------------- Fig. 11/12
def _step_marks(ax, t, sig, hit, final, band, settle, overshoot_text, colour, scale):
    """Shade the 2 % band, mark the settling instant and the peak."""
    ax.axhspan((final - band) * scale, (final + band) * scale, color=colour, alpha=0.12,
               label="±2 % band")
    if settle is not None:
        ts = hit + settle
        ax.axvline(ts, color=colour, ls="--", lw=1.0, label=f"settled (2 %): {settle:.3f} s after the bump")
    after = t >= hit
    if after.any():
        k = int(np.argmax(np.abs(sig[after])))
        tp, vp = t[after][k], sig[after][k]
        ax.plot([tp], [vp * scale], "v", color=colour, ms=7, label=overshoot_text)


def fig_suspension(run: RunData, which: str = "sprung", title: str | None = None) -> Figure:
    """Fig. 11 (``which='sprung'``) or Fig. 12 (``'unsprung'``): velocity and displacement
    after the road step, with the 2 % settling time and the overshoot of metrics.json."""
    a, t = run.a, run.t
    susp = run.metrics.get("suspension") or {}
    hit = susp.get("bump_time_s")
    step = run.scenario.bump_height_m if run.scenario is not None else 0.0
    with _rc():
        fig = new_figure(10, 7.5)
        ax = fig.subplots(2, 1, sharex=True)
        if which == "sprung":
            series = [("sprung mass (body heave)", "susp_zd_mps", "susp_z_m", "sprung_velocity",
                       "sprung_displacement", "#1f77b4")]
        else:
            series = [("front unsprung mass", "susp_zufd_mps", "susp_zuf_m", "unsprung_front_velocity",
                       "unsprung_front_displacement", "#d62728"),
                      ("rear unsprung mass", "susp_zurd_mps", "susp_zur_m", None, None, "#9467bd")]
        for label, vcol, zcol, vkey, zkey, c in series:
            _plot(ax[0], t, a[vcol], color=c, lw=1.4, label=label)
            _plot(ax[1], t, a[zcol] * 1000.0, color=c, lw=1.4, label=label)
            if hit is not None and vkey in susp:
                vm = susp[vkey]
                peak = vm.get("peak_mps", 0.0)
                _step_marks(ax[0], t, a[vcol], hit, 0.0, 0.02 * peak, vm.get("settling_time_s"),
                            f"peak |velocity| {peak:.3f} m/s", c, 1.0)
            if hit is not None and zkey in susp:
                zm = susp[zkey]
                _step_marks(ax[1], t, a[zcol], hit, step, 0.02 * abs(step), zm.get("settling_time_s"),
                            f"overshoot {zm.get('overshoot', float('nan')):.3f} "
                            f"(peak {zm.get('peak_m', float('nan')) * 1000:.1f} mm)", c, 1000.0)
        if hit is not None:
            for a_ in ax:
                a_.axvline(hit, color="k", ls=":", lw=1.0, label="front wheel reaches the step")
        if step:
            ax[1].axhline(step * 1000.0, color="0.3", ls="-.", lw=1.0, label=f"road step {step * 1000:.0f} mm")
        if not run.has_suspension_states:
            for a_ in ax:
                _note(a_, "this scenario runs the quasi-static suspension (no heave states): "
                          "nothing to show.\nRun the 'bump' scenario (half-car) for Fig. 11/12.")
        name = "Sprung" if which == "sprung" else "Unsprung"
        _label_time_panels(ax, [], [("vertical velocity [m/s]", f"{name} mass: velocity response"),
                                    ("vertical displacement [mm]", f"{name} mass: displacement response")])
        for a_ in ax:
            a_.legend(loc="best")
        fig.suptitle(title or f"{name} mass response to the road step (paper Fig. {11 if which == 'sprung' else 12})",
                     fontsize=13)
    return fig


# -------------------------------------------------------------------- Fig. 13
def steering_peak(run: RunData) -> tuple[float, float]:
    """(correction with the largest magnitude in rad, its time in s)."""
    c = run.a["steer_correction_rad"]
    k = int(np.argmax(np.abs(c)))
    return float(c[k]), float(run.t[k])


def fig_steering(runs: Sequence[RunData], title: str | None = None) -> Figure:
    """Fig. 13: the controller's steering correction, the road-wheel angle
    delta = delta_driver + delta_correction, and the steering-wheel angle i_s delta."""
    with _rc():
        fig = new_figure(10, 9)
        ax = fig.subplots(3, 1, sharex=True)
        ratio = None
        for i, run in enumerate(runs):
            c = colour_of(run, i)
            ratio = run.config.vehicle.steering_ratio
            corr = run.a["steer_correction_rad"]
            driver = run.a["steer_driver_rad"]
            road = driver + corr
            peak, tp = steering_peak(run)
            _plot(ax[0], run.t, corr, color=c, lw=1.5, label=run.label)
            if peak != 0.0:
                ax[0].plot([tp], [peak], "o", color=c, ms=6, label=f"peak {peak:.3f} rad at {tp:.2f} s")
            _plot(ax[1], run.t, road, color=c, lw=1.5, label=f"{run.label}: road-wheel angle")
            _plot(ax[1], run.t, driver, color=c, lw=1.0, ls="--",
                  label=f"{run.label}: driver's angle")
            _plot(ax[2], run.t, road * ratio, color=c, lw=1.5,
                  label=f"{run.label} (i_s = {ratio:g})")
            if peak != 0.0:
                k = int(np.argmax(np.abs(corr)))
                ax[2].plot([tp], [road[k] * ratio], "o", color=c, ms=6,
                           label=f"{road[k] * ratio:.2f} rad at {tp:.2f} s")
        _label_time_panels(ax, runs, [
            ("correction δ_c [rad]", "steering correction (road wheel)"),
            ("road-wheel angle δ [rad]", "front road-wheel angle δ = δ_driver + δ_c"),
            ("steering-wheel angle [rad]",
             f"steering-wheel angle = δ × steering ratio ({ratio:g})" if ratio else "steering-wheel angle")])
        if runs and all(not np.any(r.a["steer_correction_rad"]) for r in runs):
            _note(ax[0], "no steering correction in this run (mode without the steering controller, "
                         "or nothing to correct)")
        for a_ in ax:
            a_.legend(loc="best", ncols=2 if len(runs) > 1 else 1, fontsize=8)
            deg = a_.secondary_yaxis("right", functions=(np.degrees, np.radians))
            deg.set_ylabel("[deg]")
        fig.suptitle(title or "Steering during braking (paper Fig. 13)", fontsize=13)
    return fig


# ------------------------------------------------------------- per-wheel slip
def fig_slip(run: RunData, title: str | None = None) -> Figure:
    """Per-wheel slip (true and the controller's estimate) against the slip target."""
    slip_true, slip_est, target = run.wheels("slip_true"), run.wheels("slip"), run.wheels("slip_target")
    rms = run.metrics.get("slip_rms_error") or [None] * 4
    with _rc():
        fig = new_figure(11, 7.5)
        axes = fig.subplots(2, 2, sharex=True, sharey=True).ravel()
        for i, ax in enumerate(axes):
            _plot(ax, run.t, slip_true[:, i], color="#1f77b4", lw=1.3, label="slip (true)")
            _plot(ax, run.t, slip_est[:, i], color="#ff7f0e", lw=0.9, alpha=0.8,
                  label="slip (controller's estimate)")
            _plot(ax, run.t, target[:, i], color="k", lw=1.1, ls="--", label="target")
            _onset_line(ax, run, colour="0.5", label=False)
            extra = f", RMS error {rms[i]:.4f}" if rms[i] is not None else ""
            ax.set_title(f"{WHEEL_NAMES[i]}{extra}")
            ax.set_ylim(-0.03, 1.05)
            if i % 2 == 0:
                ax.set_ylabel("longitudinal slip λ [-]")
            if i >= 2:
                ax.set_xlabel("time [s]")
        axes[0].legend(loc="upper right")
        fig.suptitle(title or f"Wheel slip against its target: {run.label}", fontsize=13)
    return fig


def fig_torque(run: RunData, title: str | None = None) -> Figure:
    """Per-wheel brake torque: the driver's request, the controller's command, the actuator's output."""
    req, cmd, app = run.wheels("request_nm"), run.wheels("torque_cmd_nm"), run.wheels("torque_applied_nm")
    with _rc():
        fig = new_figure(11, 7.5)
        axes = fig.subplots(2, 2, sharex=True, sharey=True).ravel()
        for i, ax in enumerate(axes):
            _plot(ax, run.t, req[:, i], color="0.5", lw=1.2, ls="--", label="driver's request")
            _plot(ax, run.t, cmd[:, i], color="#ff7f0e", lw=0.9, alpha=0.85, label="commanded")
            _plot(ax, run.t, app[:, i], color="#1f77b4", lw=1.3, label="applied (actuator)")
            ax.set_title(WHEEL_NAMES[i])
            if i % 2 == 0:
                ax.set_ylabel("brake torque [N m]")
            if i >= 2:
                ax.set_xlabel("time [s]")
        axes[0].legend(loc="best")
        fig.suptitle(title or f"Brake torque per wheel: {run.label}", fontsize=13)
    return fig


# ----------------------------------------------------------------------- path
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
        a, b = path[lo:hi], path[lo + 1:hi + 1]
        if len(a) == 0:
            out[i] = 0.0
            continue
        ab = b - a
        u = np.clip(((p - a) * ab).sum(axis=1) / np.maximum((ab * ab).sum(axis=1), 1e-300), 0.0, 1.0)
        near = a + ab * u[:, None]
        d = np.hypot(*(p - near).T)
        k = int(np.argmin(d))
        cross = ab[k, 0] * (p[1] - a[k, 1]) - ab[k, 1] * (p[0] - a[k, 0])
        out[i] = math.copysign(d[k], cross) if d[k] > 0 else 0.0
    return out


def fig_path(runs: Sequence[RunData], title: str | None = None) -> Figure:
    """X-Y path with the driver's intended path, and the distance from it along the stop."""
    with _rc():
        fig = new_figure(10, 8.5)
        ax = fig.subplots(2, 1, height_ratios=[3, 2])
        drawn_intended = False
        for i, run in enumerate(runs):
            c = colour_of(run, i)
            x, y = run.a["x_m"], run.a["y_m"]
            dev = run.metrics.get("path_deviation_m")
            extra = f" (path deviation {dev:.2f} m)" if dev is not None else ""
            _plot(ax[0], x, y, color=c, lw=1.6, label=run.label + extra)
            ax[0].plot([x[-1]], [y[-1]], "s", color=c, ms=6)
            path = intended_path(run)
            if path is not None:
                i0 = run.onset_index
                ax[0].plot([x[i0]], [y[i0]], "o", color=c, ms=5)
                if not drawn_intended:
                    _plot(ax[0], path[:, 0], path[:, 1], color="k", lw=1.1, ls="--",
                               label="driver's intended path (from brake onset)")
                    drawn_intended = True
                travelled = run.distance()[i0:] - run.distance()[i0]
                xy = np.stack([x, y], axis=1)[i0:]
                _plot(ax[1], travelled, _deviation(xy, path), color=c, lw=1.4, label=run.label)
        if not drawn_intended:
            _note(ax[1], "no braking in this run: no intended path to compare against")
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


# ------------------------------------------------------------ compare charts
def _grouped_bars(ax, scenarios, modes, value, colours=MODE_COLOURS, digits=2):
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
        for b, h in zip(bars, hs):
            ax.annotate(f"{h:.{digits}f}", (b.get_x() + b.get_width() / 2, h), xytext=(0, 2),
                        textcoords="offset points", ha="center", va="bottom", fontsize=7, rotation=90)
        for x in missing:
            ax.annotate("did not\nstop", (x, 0), xytext=(0, 3), textcoords="offset points",
                        ha="center", va="bottom", fontsize=7, color="0.3", rotation=90)
    ax.set_xticks(range(len(scenarios)))
    ax.set_xticklabels(scenarios, rotation=20, ha="right")
    ax.margins(y=0.18)


def compare_figures(rows: Sequence[dict]) -> dict[str, Figure]:
    """Bar charts per scenario and mode: stopping distance (ideal and oracle marked),
    braking efficiency and path deviation.  Rows without braking are left out."""
    braking = [r for r in rows if r.get("ideal_stopping_distance_m") is not None
               or r.get("oracle_stopping_distance_m") is not None]
    scenarios = list(dict.fromkeys(r["scenario"] for r in braking))
    known = [m for m in MODE_COLOURS if any(r["mode"] == m for r in braking)]
    modes = known + [m for m in dict.fromkeys(r["mode"] for r in braking) if m not in known]
    table = {(r["scenario"], r["mode"]): r for r in braking}

    def getter(key):
        def value(sc, mode, present=False):
            row = table.get((sc, mode))
            if present:
                return row is not None
            return None if row is None else row.get(key)
        return value

    figs: dict[str, Figure] = {}
    width = max(8.0, 1.6 + 1.1 * len(scenarios) * max(1, len(modes)) * 0.45)
    with _rc():
        fig = new_figure(width, 6)
        ax = fig.subplots()
        _grouped_bars(ax, scenarios, modes, getter("stopping_distance_m"), digits=1)
        for i, sc in enumerate(scenarios):
            any_row = next(r for (s, _), r in table.items() if s == sc)
            for key, style, label in (("oracle_stopping_distance_m", dict(color="k", lw=2.0), "oracle (best this car can do)"),
                                      ("ideal_stopping_distance_m", dict(color="k", lw=1.0, ls=":"), "ideal (peak friction from onset)")):
                v = any_row.get(key)
                if v is not None:
                    ax.hlines(v, i - 0.45, i + 0.45, label=label if i == 0 else None, **style)
        ax.set_ylabel("stopping distance from brake onset [m]")
        ax.set_title("Stopping distance per scenario and mode (oracle and ideal limits marked)")
        ax.legend(loc="upper left", ncols=2)
        figs["compare_stopping_distance"] = fig

        fig = new_figure(width, 6)
        ax = fig.subplots()
        _grouped_bars(ax, scenarios, modes, getter("braking_efficiency"), digits=3)
        ax.axhline(1.0, color="k", lw=1.0, ls="--", label="oracle = 1")
        ax.set_ylabel("braking efficiency = oracle distance / actual distance [-]")
        ax.set_title("Braking efficiency per scenario and mode")
        ax.set_ylim(0, 1.25)
        ax.legend(loc="upper left", ncols=3)
        figs["compare_braking_efficiency"] = fig

        fig = new_figure(width, 6)
        ax = fig.subplots()
        _grouped_bars(ax, scenarios, modes, getter("path_deviation_m"), digits=2)
        ax.set_ylabel("largest distance from the intended path [m]")
        ax.set_title("Path deviation per scenario and mode (log scale; 0 = on the intended path)")
        vals = [r.get("path_deviation_m") for r in braking if r.get("path_deviation_m")]
        if vals and max(vals) / max(min(vals), 1e-9) > 50:
            ax.set_yscale("symlog", linthresh=0.01)
        else:
            ax.set_title("Path deviation per scenario and mode (0 = on the intended path)")
        ax.legend(loc="upper left", ncols=4)
        figs["compare_path_deviation"] = fig

        fig = new_figure(width, 6)
        ax = fig.subplots()
        _grouped_bars(ax, scenarios, modes, getter("heading_change_deg"), digits=1)
        ax.set_ylabel("heading error at the stop [deg]")
        ax.set_title("Heading change per scenario and mode (a spun car shows here, not in the path deviation)")
        ax.legend(loc="upper left", ncols=4)
        figs["compare_heading_change"] = fig
    return figs
