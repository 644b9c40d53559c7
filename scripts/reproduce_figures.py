"""The figures of docs/paper-reproduction.md, one function each, in the document's order.

Each draws from the runs of a :class:`~reproduce_runs.Context`, marks the paper's values
in red, saves the PNG with :meth:`~reproduce_runs.Context.put` and returns the runs that
the tables quote.
"""

from __future__ import annotations

from reproduce_runs import PAPER, PAPER_TEXT, RUNS, Context, locked_stop

from abgs_ros.io import figures as F
from abgs_ros.io.report import compare_charts
from abgs_ros.model.params import MODES


def fig08_no_controller(ctx: Context):
    """Paper Fig. 8: braking with no controller, with the locked-wheel limit."""
    config = ctx.config
    v0 = config.scenario("straight_dry").initial_speed_mps
    # the same limit Numbers quotes; computed here too so that this figure stands alone
    lock_d, _ = locked_stop(ctx.surface("asphalt_dry"), v0, config.vehicle.gravity_mps2)
    none = ctx.run(
        "straight_dry", "none", "no controller (mode none), Table 1 dry curve", "#7f7f7f"
    )
    x_onset = float(none.distance()[none.onset_index])
    fig = F.fig_motion([none], "Braking without a controller: straight_dry / none (paper Fig. 8)")
    ax = fig.axes
    ax[0].axhline(
        PAPER["fig8_distance_m"],
        color="#d62728",
        ls="--",
        lw=1.0,
        label=f"paper: {PAPER_TEXT['fig8_distance_m']} m",
    )
    ax[0].axhline(
        x_onset + lock_d,
        color="k",
        ls="-.",
        lw=1.0,
        label=f"locked wheels from onset: {lock_d:.1f} m after onset",
    )
    ax[0].axvline(
        PAPER["fig8_time_s"],
        color="#d62728",
        ls=":",
        lw=1.0,
        label=f"paper: about {PAPER_TEXT['fig8_time_s']} s",
    )
    ax[2].axhline(
        PAPER["fig8_accel_mps2"],
        color="#d62728",
        ls="--",
        lw=1.0,
        label=f"paper: {PAPER_TEXT['fig8_accel_mps2']} m/s²",
    )
    for a in (ax[0], ax[2]):
        a.legend(loc="best")
    ctx.put(
        fig,
        "fig08_no_controller",
        "Paper Fig. 8: position, speed and acceleration with no "
        "controller (straight_dry, mode none); the paper's values and the locked-wheel "
        "limit are marked.",
    )
    return none


def _braking_fig(ctx: Context, pairs, name, key, title, caption) -> list:
    """Fig. 9 and 10: ABS runs with the paper's stop time, deceleration and force."""
    runs = [ctx.run(sc, mode, label, colour) for sc, mode, label, colour in pairs]
    fig = F.fig_braking(runs, title)
    ax = fig.axes
    onset = runs[0].onset_s
    ax[0].axvline(
        onset + PAPER[f"{key}_time_s"],
        color="#d62728",
        ls=":",
        lw=1.2,
        label=f"paper: stop {PAPER_TEXT[f'{key}_time_s']} s after onset",
    )
    ax[1].axhline(
        PAPER[f"{key}_decel_mps2"],
        color="#d62728",
        ls=":",
        lw=1.2,
        label=f"paper: {PAPER_TEXT[f'{key}_decel_mps2']} m/s²",
    )
    ax[2].axhline(
        PAPER[f"{key}_force_n"],
        color="#d62728",
        ls=":",
        lw=1.2,
        label=f"paper: {PAPER_TEXT[f'{key}_force_n']} N",
    )
    for a in ax:
        a.legend(loc="best", fontsize=8)
    ctx.put(fig, name, caption)
    return runs


def fig09_dry_abs(ctx: Context) -> list:
    """Paper Fig. 9: ABS on the Table 1 dry curve and on Table 4's mu = 0.8."""
    mu = PAPER_TEXT["table4_mu_dry"]
    return _braking_fig(
        ctx,
        [
            ("straight_dry", "abs", "Table 1 dry curve", "#1f77b4"),
            ("straight_dry_mu08", "abs", f"dry curve scaled to peak μ = {mu} (Table 4)", "#2ca02c"),
        ],
        "fig09_dry_abs",
        "fig9",
        "ABS (slip PID) on a dry road (paper Fig. 9)",
        "Paper Fig. 9: ABS braking on a dry road, on the Table 1 curve and on the Table 4 "
        "constant-μ reading; the paper's values are marked in red.",
    )


def fig10_wet_abs(ctx: Context) -> list:
    """Paper Fig. 10: ABS on the Table 1 wet curve and on Table 4's mu = 0.4."""
    mu = PAPER_TEXT["table4_mu_wet"]
    return _braking_fig(
        ctx,
        [
            ("straight_wet", "abs", "Table 1 wet curve", "#1f77b4"),
            ("straight_wet_mu04", "abs", f"wet curve scaled to peak μ = {mu} (Table 4)", "#2ca02c"),
        ],
        "fig10_wet_abs",
        "fig10",
        "ABS (slip PID) on a wet road (paper Fig. 10)",
        "Paper Fig. 10: ABS braking on a wet road, Table 1 curve and Table 4 constant-μ reading.",
    )


def fig11_sprung(ctx: Context):
    """Paper Fig. 11: the body over the road step."""
    bump = ctx.run("bump", "integrated", "bump (no braking, half-car)")
    step_mm = f"{bump.scenario.bump_height_m * 1000:g}"
    ctx.put(
        F.fig_suspension(
            bump, "sprung", f"Sprung mass over a {step_mm} mm road step (paper Fig. 11)"
        ),
        "fig11_sprung",
        "Paper Fig. 11: body (sprung mass) heave velocity and displacement after the road "
        "step, 2 % settling time and overshoot marked.",
    )
    return bump


def fig12_unsprung(ctx: Context, bump) -> None:
    """Paper Fig. 12: the wheels over the road step (the run of Fig. 11)."""
    step_mm = f"{bump.scenario.bump_height_m * 1000:g}"
    ctx.put(
        F.fig_suspension(
            bump, "unsprung", f"Unsprung masses over a {step_mm} mm road step (paper Fig. 12)"
        ),
        "fig12_unsprung",
        "Paper Fig. 12: front and rear unsprung-mass velocity and displacement, settling "
        "time and overshoot marked for the front axle.",
    )


def fig13_steering(ctx: Context):
    """Paper Fig. 13: the integrated controller's steering on split-mu and in a turn."""
    ratio = ctx.config.vehicle.steering_ratio
    steer_split = ctx.run("split_mu", "integrated", "split_mu / integrated", "#2ca02c")
    steer_turn = ctx.run(
        "brake_in_turn_dry", "integrated", "brake_in_turn_dry / integrated", "#1f77b4"
    )
    fig = F.fig_steering(
        [steer_split, steer_turn], "Steering during braking, integrated mode (paper Fig. 13)"
    )
    fig.axes[2].plot(
        [PAPER["fig13_time_s"]],
        [PAPER["fig13_angle_rad"]],
        "*",
        color="#d62728",
        ms=12,
        label=f"paper: {PAPER_TEXT['fig13_angle_rad']} rad at {PAPER_TEXT['fig13_time_s']} s",
    )
    fig.axes[2].legend(loc="best", fontsize=8)
    ctx.put(
        fig,
        "fig13_steering",
        "Paper Fig. 13: the integrated controller's steering "
        "correction, the road-wheel angle and the steering-wheel angle "
        f"(× i_s = {ratio:g}) on split-μ and in a braked turn; the paper's "
        f"{PAPER_TEXT['fig13_angle_rad']} rad is marked as a steering-wheel angle.",
    )
    return steer_split, steer_turn


def slip_straight_dry_abs(ctx: Context) -> None:
    ctx.put(
        F.fig_slip(ctx.run("straight_dry", "abs")),
        "slip_straight_dry_abs",
        "Wheel slip against the target, straight_dry / abs: the four wheels hold the fixed "
        "target while the car is above the activation speed.",
        "Wheel slip, straight_dry / abs",
    )


def slip_split_mu_integrated(ctx: Context) -> None:
    ctx.put(
        F.fig_slip(ctx.run("split_mu", "integrated")),
        "slip_split_mu_integrated",
        "Wheel slip against the target, split_mu / integrated (left wheels dry, right "
        "wheels on ice): the integrated controller holds the dry side's torque back so "
        "that the steering can keep up.",
        "Wheel slip, split_mu / integrated",
    )


def brake_torque_split_mu_integrated(ctx: Context) -> None:
    ctx.put(
        F.fig_torque(ctx.run("split_mu", "integrated")),
        "brake_torque_split_mu_integrated",
        "Brake torque per wheel (request, command, actuator output), split_mu / integrated.",
        "Brake torque, split_mu / integrated",
    )


def path(ctx: Context, sc: str) -> None:
    """The X-Y path of every mode in one scenario."""
    runs = [ctx.run(sc, m, m, F.MODE_COLOURS[m]) for m in MODES]
    ctx.put(
        F.fig_path(runs, f"Path while braking: {sc}, all modes"),
        f"path_{sc}",
        f"X-Y path and deviation from the driver's intended path, {sc}, every mode.",
        f"Path, {sc}",
    )


def comparisons(ctx: Context) -> None:
    """The ``abgs compare`` charts over every braking run."""
    braking_rows = [
        ctx.results[k][0]
        for k in RUNS
        if ctx.results[k][0].get("ideal_stopping_distance_m") is not None
    ]
    for p in compare_charts(braking_rows, ctx.figdir):
        what = p.stem.replace("compare_", "").replace("_", " ")
        ctx.figures.append(
            (
                f"figures/{p.name}",
                f"Comparison: {what}",
                f"{what.capitalize()} per scenario and mode (the `abgs compare` "
                "chart) over the braking runs above.",
            )
        )
        ctx.say(f"  wrote {p}")
