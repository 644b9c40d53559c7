"""The figures against time: the paper's Fig. 8-13 and the per-wheel slip and brake torque.

Each function returns a :class:`matplotlib.figure.Figure` of stacked panels (or a 2 x 2
grid, one panel per wheel) with the brake onset marked; the file names that
``abgs report`` gives them are listed in :mod:`.figures`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from .figures_common import (
    WHEEL_NAMES,
    RunData,
    colour_of,
    label_time_panels,
    new_figure,
    note,
    onset_line,
    plot_thin,
    rc_style,
)


# ------------------------------------------------------------------ Fig. 8
def fig_motion(runs: Sequence[RunData], title: str | None = None) -> Figure:
    """Fig. 8: (a) distance travelled, (b) speed, (c) longitudinal acceleration against time."""
    with rc_style():
        fig = new_figure(10, 9)
        ax = fig.subplots(3, 1, sharex=True)
        for i, run in enumerate(runs):
            c = colour_of(run, i)
            m = run.metrics
            stop = ""
            if m.get("stopping_distance_m") is not None:
                stop = (
                    f" (stop {m['stopping_distance_m']:.1f} m, "
                    f"{m['stopping_time_s']:.2f} s after onset)"
                )
            plot_thin(ax[0], run.t, run.distance(), color=c, lw=1.6, label=run.label + stop)
            plot_thin(ax[1], run.t, run.speed, color=c, lw=1.6, label=run.label)
            plot_thin(ax[2], run.t, run.a["ax_mps2"], color=c, lw=1.2, label=run.label)
            if m.get("mean_decel_mps2") is not None:
                ax[2].axhline(
                    -m["mean_decel_mps2"],
                    color=c,
                    ls="--",
                    lw=1.0,
                    label=f"mean over the stop: {-m['mean_decel_mps2']:.2f} m/s²",
                )
        label_time_panels(
            ax,
            runs,
            [
                ("distance travelled [m]", "(a) position against time"),
                ("speed [m/s]", "(b) speed against time"),
                ("acceleration $a_x$ [m/s²]", "(c) longitudinal acceleration against time"),
            ],
        )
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
    with rc_style():
        fig = new_figure(10, 9)
        ax = fig.subplots(3, 1, sharex=True)
        for i, run in enumerate(runs):
            c = colour_of(run, i)
            m = run.metrics
            mass = run.config.vehicle.mass_kg
            r_w = run.config.vehicle.wheel_radius_m
            plot_thin(ax[0], run.t, run.speed, color=c, lw=1.6, label=run.label)
            if m.get("stopping_time_s") is not None:
                t_stop = run.onset_s + m["stopping_time_s"]
                ax[0].plot(
                    [t_stop],
                    [0.0],
                    "o",
                    color=c,
                    ms=6,
                    label=f"stop at {t_stop:.2f} s ({m['stopping_time_s']:.2f} s after onset)",
                )
            plot_thin(ax[1], run.t, -run.a["ax_mps2"], color=c, lw=1.2, label=run.label)
            if m.get("mean_decel_mps2") is not None:
                ax[1].axhline(
                    m["mean_decel_mps2"],
                    color=c,
                    ls="--",
                    lw=1.0,
                    label=f"mean {m['mean_decel_mps2']:.2f} m/s²",
                )
            plot_thin(
                ax[2],
                run.t,
                -mass * run.a["ax_mps2"],
                color=c,
                lw=1.4,
                label=f"{run.label}: tyre force m·(−$a_x$)",
            )
            plot_thin(
                ax[2],
                run.t,
                run.wheels("torque_applied_nm").sum(axis=1) / r_w,
                color=c,
                lw=0.9,
                ls="--",
                alpha=0.8,
                label=f"{run.label}: Σ brake torque / $r_w$",
            )
        label_time_panels(
            ax,
            runs,
            [
                ("speed [m/s]", "speed"),
                ("deceleration −$a_x$ [m/s²]", "deceleration"),
                ("braking force [N]", "braking force (all four wheels)"),
            ],
        )
        for a_ in ax:
            a_.legend(loc="best")
        fig.suptitle(title or "Braking performance (paper Fig. 9/10)", fontsize=13)
    return fig


# ---------------------------------------------------------------- Fig. 11/12
#: the masses of each figure: (label, velocity column, displacement column, their metrics
#: in metrics.json's "suspension" (None: not measured), colour)
_MASSES: dict[str, list[tuple]] = {
    "sprung": [
        (
            "sprung mass (body heave)",
            "susp_zd_mps",
            "susp_z_m",
            "sprung_velocity",
            "sprung_displacement",
            "#1f77b4",
        )
    ],
    "unsprung": [
        (
            "front unsprung mass",
            "susp_zufd_mps",
            "susp_zuf_m",
            "unsprung_front_velocity",
            "unsprung_front_displacement",
            "#d62728",
        ),
        ("rear unsprung mass", "susp_zurd_mps", "susp_zur_m", None, None, "#9467bd"),
    ],
}


def _step_marks(ax, t, sig, hit, final, band, settle, overshoot_text, colour, scale):
    """Shade the 2 % band, mark the settling instant and the peak."""
    ax.axhspan(
        (final - band) * scale, (final + band) * scale, color=colour, alpha=0.12, label="±2 % band"
    )
    if settle is not None:
        ts = hit + settle
        ax.axvline(
            ts, color=colour, ls="--", lw=1.0, label=f"settled (2 %): {settle:.3f} s after the bump"
        )
    after = t >= hit
    if after.any():
        k = int(np.argmax(np.abs(sig[after])))
        tp, vp = t[after][k], sig[after][k]
        ax.plot([tp], [vp * scale], "v", color=colour, ms=7, label=overshoot_text)


def _mass_lines(ax, run: RunData, masses: list, susp: dict, hit, step: float) -> None:
    """Each mass's velocity (``ax[0]``) and displacement (``ax[1]``), and after the road
    step the settling time and peak that metrics.json gives for them."""
    a, t = run.a, run.t
    for label, vcol, zcol, vkey, zkey, c in masses:
        plot_thin(ax[0], t, a[vcol], color=c, lw=1.4, label=label)
        plot_thin(ax[1], t, a[zcol] * 1000.0, color=c, lw=1.4, label=label)
        if hit is not None and vkey in susp:
            vm = susp[vkey]
            peak = vm.get("peak_mps", 0.0)
            _step_marks(
                ax[0],
                t,
                a[vcol],
                hit,
                0.0,
                0.02 * peak,
                vm.get("settling_time_s"),
                f"peak |velocity| {peak:.3f} m/s",
                c,
                1.0,
            )
        if hit is not None and zkey in susp:
            zm = susp[zkey]
            _step_marks(
                ax[1],
                t,
                a[zcol],
                hit,
                step,
                0.02 * abs(step),
                zm.get("settling_time_s"),
                f"overshoot {zm.get('overshoot', float('nan')):.3f} "
                f"(peak {zm.get('peak_m', float('nan')) * 1000:.1f} mm)",
                c,
                1000.0,
            )


def fig_suspension(run: RunData, which: str = "sprung", title: str | None = None) -> Figure:
    """Fig. 11 (``which='sprung'``) or Fig. 12 (``'unsprung'``): velocity and displacement
    after the road step, with the 2 % settling time and the overshoot of metrics.json."""
    susp = run.metrics.get("suspension") or {}
    hit = susp.get("bump_time_s")
    step = run.scenario.bump_height_m if run.scenario is not None else 0.0
    sprung = which == "sprung"
    with rc_style():
        fig = new_figure(10, 7.5)
        ax = fig.subplots(2, 1, sharex=True)
        _mass_lines(ax, run, _MASSES["sprung" if sprung else "unsprung"], susp, hit, step)
        if hit is not None:
            for a_ in ax:
                a_.axvline(hit, color="k", ls=":", lw=1.0, label="front wheel reaches the step")
        if step:
            ax[1].axhline(
                step * 1000.0, color="0.3", ls="-.", lw=1.0, label=f"road step {step * 1000:.0f} mm"
            )
        if not run.has_suspension_states:
            for a_ in ax:
                note(
                    a_,
                    "this scenario runs the quasi-static suspension (no heave states): "
                    "nothing to show.\nRun the 'bump' scenario (half-car) for Fig. 11/12.",
                )
        name = "Sprung" if sprung else "Unsprung"
        label_time_panels(
            ax,
            [],
            [
                ("vertical velocity [m/s]", f"{name} mass: velocity response"),
                ("vertical displacement [mm]", f"{name} mass: displacement response"),
            ],
        )
        for a_ in ax:
            a_.legend(loc="best")
        number = 11 if sprung else 12
        fig.suptitle(
            title or f"{name} mass response to the road step (paper Fig. {number})", fontsize=13
        )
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
    with rc_style():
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
            plot_thin(ax[0], run.t, corr, color=c, lw=1.5, label=run.label)
            if peak != 0.0:
                ax[0].plot(
                    [tp], [peak], "o", color=c, ms=6, label=f"peak {peak:.3f} rad at {tp:.2f} s"
                )
            plot_thin(ax[1], run.t, road, color=c, lw=1.5, label=f"{run.label}: road-wheel angle")
            plot_thin(
                ax[1], run.t, driver, color=c, lw=1.0, ls="--", label=f"{run.label}: driver's angle"
            )
            plot_thin(
                ax[2], run.t, road * ratio, color=c, lw=1.5, label=f"{run.label} (i_s = {ratio:g})"
            )
            if peak != 0.0:
                k = int(np.argmax(np.abs(corr)))
                ax[2].plot(
                    [tp],
                    [road[k] * ratio],
                    "o",
                    color=c,
                    ms=6,
                    label=f"{road[k] * ratio:.2f} rad at {tp:.2f} s",
                )
        wheel_title = "steering-wheel angle"
        if ratio:
            wheel_title = f"steering-wheel angle = δ × steering ratio ({ratio:g})"
        label_time_panels(
            ax,
            runs,
            [
                ("correction δ_c [rad]", "steering correction (road wheel)"),
                ("road-wheel angle δ [rad]", "front road-wheel angle δ = δ_driver + δ_c"),
                ("steering-wheel angle [rad]", wheel_title),
            ],
        )
        if runs and all(not np.any(r.a["steer_correction_rad"]) for r in runs):
            note(
                ax[0],
                "no steering correction in this run (mode without the steering "
                "controller, or nothing to correct)",
            )
        for a_ in ax:
            a_.legend(loc="best", ncols=2 if len(runs) > 1 else 1, fontsize=8)
            deg = a_.secondary_yaxis("right", functions=(np.degrees, np.radians))
            deg.set_ylabel("[deg]")
        fig.suptitle(title or "Steering during braking (paper Fig. 13)", fontsize=13)
    return fig


# ------------------------------------------------------------- per-wheel slip
def fig_slip(run: RunData, title: str | None = None) -> Figure:
    """Per-wheel slip (true and the controller's estimate) against the slip target."""
    slip_true, slip_est = run.wheels("slip_true"), run.wheels("slip")
    target = run.wheels("slip_target")
    rms = run.metrics.get("slip_rms_error") or [None] * 4
    with rc_style():
        fig = new_figure(11, 7.5)
        axes = fig.subplots(2, 2, sharex=True, sharey=True).ravel()
        for i, ax in enumerate(axes):
            plot_thin(ax, run.t, slip_true[:, i], color="#1f77b4", lw=1.3, label="slip (true)")
            plot_thin(
                ax,
                run.t,
                slip_est[:, i],
                color="#ff7f0e",
                lw=0.9,
                alpha=0.8,
                label="slip (controller's estimate)",
            )
            plot_thin(ax, run.t, target[:, i], color="k", lw=1.1, ls="--", label="target")
            onset_line(ax, run, colour="0.5", label=False)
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
    """Per-wheel brake torque: the driver's request, the controller's command, the
    actuator's output."""
    req, cmd = run.wheels("request_nm"), run.wheels("torque_cmd_nm")
    app = run.wheels("torque_applied_nm")
    with rc_style():
        fig = new_figure(11, 7.5)
        axes = fig.subplots(2, 2, sharex=True, sharey=True).ravel()
        for i, ax in enumerate(axes):
            plot_thin(ax, run.t, req[:, i], color="0.5", lw=1.2, ls="--", label="driver's request")
            plot_thin(ax, run.t, cmd[:, i], color="#ff7f0e", lw=0.9, alpha=0.85, label="commanded")
            plot_thin(ax, run.t, app[:, i], color="#1f77b4", lw=1.3, label="applied (actuator)")
            ax.set_title(WHEEL_NAMES[i])
            if i % 2 == 0:
                ax.set_ylabel("brake torque [N m]")
            if i >= 2:
                ax.set_xlabel("time [s]")
        axes[0].legend(loc="best")
        fig.suptitle(title or f"Brake torque per wheel: {run.label}", fontsize=13)
    return fig
