"""Reproduce the paper's section 4 (Fig. 8-13) and its abstract's claim.

    python -m abgs_ros.reproduce --out docs

runs the needed scenarios in-process (default configuration), draws
``OUT/figures/*.png`` and writes ``OUT/paper-reproduction.md``: for every number the
paper states, the paper's value, ours, the physical limit where one exists and why
they differ (docs/model.md section 9).  Every number in the document is computed here
from the runs, the configuration or the paper's own values (``PAPER``); nothing is
typed in by hand.  Takes well under a minute on two cores.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Sequence

import numpy as np

from .exit_status import BAD_INPUT
from .model.params import MODES, Config, ConfigError, load_config
from .model.tyre import Surface

COMMAND = "python -m abgs_ros.reproduce --out docs"

# The paper's section 4 and abstract, value by value (what it states, nothing derived).
PAPER_TEXT = {
    "fig8_distance_m": "135", "fig8_time_s": "10", "fig8_accel_mps2": "-3.2",
    "fig9_time_s": "2.4", "fig9_force_n": "12000", "fig9_decel_mps2": "7.85",
    "fig10_time_s": "4.6", "fig10_force_n": "8000", "fig10_decel_mps2": "3.92",
    "fig11_vel_settle_s": "2.0", "fig11_vel_overshoot": "1.68",
    "fig11_disp_settle_s": "1.6", "fig11_disp_overshoot": "0.29",
    "fig12_vel_settle_s": "0.2", "fig12_vel_overshoot": "6.27",
    "fig12_disp_settle_s": "0.06", "fig12_disp_overshoot": "0.24",
    "fig13_angle_rad": "-3.2", "fig13_time_s": "1.57",
    "table4_mu_dry": "0.8", "table4_mu_wet": "0.4",
}
PAPER = {k: float(v) for k, v in PAPER_TEXT.items()}

RUNS: tuple[tuple[str, str], ...] = (
    ("straight_dry", "none"), ("straight_dry", "abs"), ("straight_dry", "integrated"),
    ("straight_wet", "abs"), ("straight_dry_mu08", "abs"), ("straight_wet_mu04", "abs"),
    ("bump", "integrated"),
    *(("brake_in_turn_dry", m) for m in MODES),
    *(("split_mu", m) for m in MODES),
)

# a stop counts as "under control" when the body never slid sideways more than this
CONTROL_SIDESLIP_DEG = 10.0


# ---------------------------------------------------------------------- runs
def _job(job):
    scenario, mode = job
    from .sim.engine import run_inprocess
    from .sim.metrics import compute_metrics

    config = load_config()
    result = run_inprocess(config, scenario, mode)
    metrics = compute_metrics(config, scenario, mode, "inprocess", result.series, result.wall_time_s)
    metrics["fallbacks"] = result.fallbacks
    metrics["messages"] = {}
    return scenario, mode, metrics, result.series.rows


def run_all(runs: Sequence[tuple[str, str]], jobs: int, keep: Path | None = None, say=print) -> dict:
    """{(scenario, mode): (metrics, TimeSeries)}; in ``jobs`` processes."""
    from .sim.timeseries import TimeSeries

    out = {}
    if jobs > 1:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            results = list(pool.map(_job, runs))
    else:
        results = [_job(r) for r in runs]
    for scenario, mode, metrics, rows in results:
        series = TimeSeries()
        series.rows = rows
        out[(scenario, mode)] = (metrics, series)
        if keep is not None:
            d = keep / f"{scenario}-{mode}"
            d.mkdir(parents=True, exist_ok=True)
            (d / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
            series.write_csv(d / "timeseries.csv")
    say(f"  {len(results)} runs done")
    return out


# -------------------------------------------------------------------- limits
def locked_stop(surface: Surface, v0: float, g: float) -> tuple[float, float]:
    """(distance, time) with all four wheels locked from the first instant: mu(1, v)."""
    v = np.linspace(0.0, v0, 20001)
    mu = np.array([surface.mu(1.0, float(x)) for x in v])
    decel = g * mu
    return float(np.trapezoid(v / decel, v)), float(np.trapezoid(1.0 / decel, v))


def _surface(config: Config, name: str) -> Surface:
    return Surface.from_params(config.surfaces[name])


# --------------------------------------------------------------- formatting
def f(v, d=2):
    return "-" if v is None else f"{v:.{d}f}"


def pct(a, b):
    return 100.0 * (a - b) / b


def near(ours, paper, tol=0.1):
    """'agrees' when within ``tol`` (relative) of the paper's value, else 'differs'."""
    return "agrees" if abs(ours - paper) <= tol * abs(paper) else "differs"


# ---------------------------------------------------------------------- main
def build(out: Path, jobs: int, keep: Path | None, say=print) -> Path:
    from .io import figures as F
    from .io.report import compare_charts, run_from_series

    t_start = time.perf_counter()
    config = load_config()
    g = config.vehicle.gravity_mps2
    mass = config.vehicle.mass_kg
    ratio = config.vehicle.steering_ratio
    figdir = out / "figures"
    figdir.mkdir(parents=True, exist_ok=True)

    say(f"reproduce: {len(RUNS)} in-process runs on {jobs} worker(s)")
    results = run_all(RUNS, jobs, keep, say)

    def M(sc, mode):
        return results[(sc, mode)][0]

    def R(sc, mode, label=None, colour=None):
        metrics, series = results[(sc, mode)]
        run = run_from_series(series, metrics, config, label or f"{sc} / {mode}")
        run.colour = colour
        return run

    figures: list[tuple[str, str, str]] = []  # (file, heading, caption)

    def put(fig, name, caption, heading=None):
        F.save(fig, figdir / f"{name}.png")
        figures.append((f"figures/{name}.png", heading or caption.split(":")[0], caption))
        say(f"  wrote {figdir / name}.png")

    # ---------------------------------------------------------- Fig. 8
    dry = _surface(config, "asphalt_dry")
    wet = _surface(config, "asphalt_wet")
    v0 = config.scenario("straight_dry").initial_speed_mps
    lock_d, lock_t = locked_stop(dry, v0, g)
    lock_wet_d, lock_wet_t = locked_stop(wet, v0, g)
    none = R("straight_dry", "none", "no controller (mode none), Table 1 dry curve", "#7f7f7f")
    m8 = none.metrics
    x_onset = float(none.distance()[none.onset_index])
    x_final = float(none.distance()[-1])
    fig = F.fig_motion([none], "Braking without a controller: straight_dry / none (paper Fig. 8)")
    ax = fig.axes
    ax[0].axhline(PAPER["fig8_distance_m"], color="#d62728", ls="--", lw=1.0,
                  label=f"paper: {PAPER_TEXT['fig8_distance_m']} m")
    ax[0].axhline(x_onset + lock_d, color="k", ls="-.", lw=1.0,
                  label=f"locked wheels from onset: {lock_d:.1f} m after onset")
    ax[0].axvline(PAPER["fig8_time_s"], color="#d62728", ls=":", lw=1.0,
                  label=f"paper: about {PAPER_TEXT['fig8_time_s']} s")
    ax[2].axhline(PAPER["fig8_accel_mps2"], color="#d62728", ls="--", lw=1.0,
                  label=f"paper: {PAPER_TEXT['fig8_accel_mps2']} m/s²")
    for a in (ax[0], ax[2]):
        a.legend(loc="best")
    put(fig, "fig08_no_controller", "Paper Fig. 8: position, speed and acceleration with no controller "
        "(straight_dry, mode none); the paper's values and the locked-wheel limit are marked.")

    # ------------------------------------------------------- Fig. 9, 10
    def braking_fig(pairs, name, key, title, caption):
        runs = [R(sc, mode, label, colour) for sc, mode, label, colour in pairs]
        fig = F.fig_braking(runs, title)
        ax = fig.axes
        onset = runs[0].onset_s
        ax[0].axvline(onset + PAPER[f"{key}_time_s"], color="#d62728", ls=":", lw=1.2,
                      label=f"paper: stop {PAPER_TEXT[f'{key}_time_s']} s after onset")
        ax[1].axhline(PAPER[f"{key}_decel_mps2"], color="#d62728", ls=":", lw=1.2,
                      label=f"paper: {PAPER_TEXT[f'{key}_decel_mps2']} m/s²")
        ax[2].axhline(PAPER[f"{key}_force_n"], color="#d62728", ls=":", lw=1.2,
                      label=f"paper: {PAPER_TEXT[f'{key}_force_n']} N")
        for a in ax:
            a.legend(loc="best", fontsize=8)
        put(fig, name, caption)
        return runs

    dry_runs = braking_fig(
        [("straight_dry", "abs", "Table 1 dry curve", "#1f77b4"),
         ("straight_dry_mu08", "abs", f"dry curve scaled to peak μ = {PAPER_TEXT['table4_mu_dry']} (Table 4)", "#2ca02c")],
        "fig09_dry_abs", "fig9", "ABS (slip PID) on a dry road (paper Fig. 9)",
        "Paper Fig. 9: ABS braking on a dry road, on the Table 1 curve and on the Table 4 "
        "constant-μ reading; the paper's values are marked in red.")
    wet_runs = braking_fig(
        [("straight_wet", "abs", "Table 1 wet curve", "#1f77b4"),
         ("straight_wet_mu04", "abs", f"wet curve scaled to peak μ = {PAPER_TEXT['table4_mu_wet']} (Table 4)", "#2ca02c")],
        "fig10_wet_abs", "fig10", "ABS (slip PID) on a wet road (paper Fig. 10)",
        "Paper Fig. 10: ABS braking on a wet road, Table 1 curve and Table 4 constant-μ reading.")

    # ------------------------------------------------------ Fig. 11, 12
    bump = R("bump", "integrated", "bump (no braking, half-car)")
    put(F.fig_suspension(bump, "sprung", f"Sprung mass over a {bump.scenario.bump_height_m * 1000:g} mm road step (paper Fig. 11)"), "fig11_sprung",
        "Paper Fig. 11: body (sprung mass) heave velocity and displacement after the road step, "
        "2 % settling time and overshoot marked.")
    put(F.fig_suspension(bump, "unsprung", f"Unsprung masses over a {bump.scenario.bump_height_m * 1000:g} mm road step (paper Fig. 12)"),
        "fig12_unsprung", "Paper Fig. 12: front and rear unsprung-mass velocity and displacement, "
        "settling time and overshoot marked for the front axle.")

    # ----------------------------------------------------------- Fig. 13
    steer_split = R("split_mu", "integrated", "split_mu / integrated", "#2ca02c")
    steer_turn = R("brake_in_turn_dry", "integrated", "brake_in_turn_dry / integrated", "#1f77b4")
    fig = F.fig_steering([steer_split, steer_turn], "Steering during braking, integrated mode (paper Fig. 13)")
    fig.axes[2].plot([PAPER["fig13_time_s"]], [PAPER["fig13_angle_rad"]], "*", color="#d62728", ms=12,
                     label=f"paper: {PAPER_TEXT['fig13_angle_rad']} rad at {PAPER_TEXT['fig13_time_s']} s")
    fig.axes[2].legend(loc="best", fontsize=8)
    put(fig, "fig13_steering", "Paper Fig. 13: the integrated controller's steering correction, the "
        f"road-wheel angle and the steering-wheel angle (× i_s = {ratio:g}) on split-μ and in a braked "
        f"turn; the paper's {PAPER_TEXT['fig13_angle_rad']} rad is marked as a steering-wheel angle.")

    # ------------------------------------------------- inner signals, paths
    put(F.fig_slip(R("straight_dry", "abs")), "slip_straight_dry_abs",
        "Wheel slip against the target, straight_dry / abs: the four wheels hold the fixed target "
        "while the car is above the activation speed.", "Wheel slip, straight_dry / abs")
    put(F.fig_slip(R("split_mu", "integrated")), "slip_split_mu_integrated",
        "Wheel slip against the target, split_mu / integrated (left wheels dry, right wheels on ice): the "
        "integrated controller holds the dry side's torque back so that the steering can keep up.",
        "Wheel slip, split_mu / integrated")
    put(F.fig_torque(R("split_mu", "integrated")), "brake_torque_split_mu_integrated",
        "Brake torque per wheel (request, command, actuator output), split_mu / integrated.",
        "Brake torque, split_mu / integrated")
    for sc in ("split_mu", "brake_in_turn_dry"):
        runs = [R(sc, m, m, F.MODE_COLOURS[m]) for m in MODES]
        put(F.fig_path(runs, f"Path while braking: {sc}, all modes"), f"path_{sc}",
            f"X-Y path and deviation from the driver's intended path, {sc}, every mode.", f"Path, {sc}")
    braking_rows = [results[k][0] for k in RUNS if results[k][0].get("ideal_stopping_distance_m") is not None]
    for p in compare_charts(braking_rows, figdir):
        what = p.stem.replace("compare_", "").replace("_", " ")
        figures.append((f"figures/{p.name}", f"Comparison: {what}",
                        f"{what.capitalize()} per scenario and mode (the `abgs compare` chart) over the braking runs above."))
        say(f"  wrote {p}")

    # ------------------------------------------------------------ numbers
    md = []
    w = md.append
    w("# Reproducing the paper's results (section 4 and the abstract)")
    w("")
    w("Generated by `" + COMMAND + "` from "
      f"{len(RUNS)} in-process runs with the default configuration (`config/*.yaml`, "
      f"parameters_sha256 `{M('straight_dry', 'abs')['parameters_sha256'][:16]}…`). Do not edit by hand: "
      "every number below comes from those runs, from the configuration or from the paper's text, "
      "and the command rewrites this file and `docs/figures/`.")
    w("")
    w("Paper: *An Antilock Braking-Guided Steering Mathematical Modelling with Integrated Automatic "
      "Control in Vehicles and Its Evaluation* (IJIE 17(5), 2025). Where our numbers differ, the "
      "model follows docs/model.md, which corrects the paper's equations (listed at the end).")
    w("")
    w("Brake onset is at t = "
      f"{config.scenario('straight_dry').brake_onset_s:g} s in every braking scenario (full request "
      f"{config.scenario('straight_dry').brake_request_nm:g} N m per wheel, ramped in "
      f"{config.scenario('straight_dry').brake_ramp_s:g} s); stopping distances and times are measured "
      "from brake onset. *Ideal*: every wheel at the friction peak from the first instant; *oracle*: the "
      "ideal limited also by the driver's request and the actuator's response to it, lag and rate limit "
      "(the denominator of braking efficiency); *locked*: four locked wheels sliding at μ(λ = 1, v) from the first instant.")
    w("")

    # Fig. 8 numbers
    ms8 = m8["max_slip"]
    acc8 = -m8["mean_decel_mps2"]
    t_implied = v0 / abs(PAPER["fig8_accel_mps2"])
    d_implied = v0 ** 2 / (2 * abs(PAPER["fig8_accel_mps2"]))
    # Fig. 9/10 numbers
    md9, md9b = dry_runs[0].metrics, dry_runs[1].metrics
    md10, md10b = wet_runs[0].metrics, wet_runs[1].metrics

    def force_stats(run):
        i0 = run.onset_index
        return mass * run.metrics["mean_decel_mps2"], float(np.max(-mass * run.a["ax_mps2"][i0:]))

    f9, f9pk = force_stats(dry_runs[0])
    f9b, _ = force_stats(dry_runs[1])
    f10, _ = force_stats(wet_runs[0])
    f10b, f10bpk = force_stats(wet_runs[1])
    dry08 = _surface(config, "asphalt_dry_mu08")
    wet04 = _surface(config, "asphalt_wet_mu04")
    t9_implied = v0 / PAPER["fig9_decel_mps2"]
    t10_implied = v0 / PAPER["fig10_decel_mps2"]
    a10_from_force = PAPER["fig10_force_n"] / mass
    a9_from_force = PAPER["fig9_force_n"] / mass
    wet_peak0 = wet.peak(0.0)[1]
    dry_peak0, dry_peak25 = dry.peak(0.0)[1], dry.peak(v0)[1]

    def force_range(surface):
        return mass * g * surface.peak(v0)[1], mass * g * surface.peak(0.0)[1]

    fr9, fr9b, fr10, fr10b = (force_range(s) for s in (dry, dry08, wet, wet04))
    # Fig. 11/12
    susp = bump.metrics.get("suspension", {})
    sv, sd = susp.get("sprung_velocity", {}), susp.get("sprung_displacement", {})
    uv, ud = susp.get("unsprung_front_velocity", {}), susp.get("unsprung_front_displacement", {})
    # Fig. 13
    c_split, t_split = F.steering_peak(steer_split)
    c_turn, t_turn = F.steering_peak(steer_turn)
    onset = steer_split.onset_s
    road13 = PAPER["fig13_angle_rad"] / ratio
    P = PAPER_TEXT
    V0 = f"{v0:g}"
    step_m = config.scenario("bump").bump_height_m
    max_corr = config.steering.max_correction_rad
    sus = config.suspension
    hop_hz = math.sqrt((sus.stiffness_front_npm + sus.tyre_stiffness_front_npm)
                       / config.vehicle.unsprung_mass_front_kg) / (2 * math.pi)

    w("## Paper against simulation")
    w("")
    w("| paper (section 4) | paper | ours | physical limit | why they differ |")
    w("|---|---:|---|---|---|")
    w(f"| Fig. 8, no controller: stopping distance | {PAPER_TEXT['fig8_distance_m']} m | "
      f"{f(m8['stopping_distance_m'], 1)} m after onset ({f(x_final, 1)} m from t = 0) | "
      f"locked {f(lock_d, 1)} m; ideal {f(m8['ideal_stopping_distance_m'], 1)} m | "
      f"the wheels lock (max slip {', '.join(f(s, 2) for s in ms8)}) and slide at μ(1, v); the paper's "
      f"own {P['fig8_accel_mps2']} m/s² from {V0} m/s gives {f(d_implied, 1)} m, not {PAPER_TEXT['fig8_distance_m']} m |")
    w(f"| Fig. 8: duration | about {PAPER_TEXT['fig8_time_s']} s | {f(m8['stopping_time_s'])} s | locked {f(lock_t)} s | "
      f"{P['fig8_accel_mps2']} m/s² from {V0} m/s takes {f(t_implied)} s: the paper's {P['fig8_time_s']} s and "
      f"{P['fig8_distance_m']} m do not fit its own deceleration |")
    w(f"| Fig. 8: deceleration | {PAPER_TEXT['fig8_accel_mps2']} m/s² | {f(acc8)} m/s² (mean over the stop) | "
      f"locked {f(-v0 / lock_t)} m/s² (mean) | {near(acc8, PAPER['fig8_accel_mps2'])} (within 10 %): a locked car on the Table 1 dry curve "
      f"(μ(1, v) = {f(dry.mu(1.0, v0), 3)} at {V0} m/s, {f(dry.mu(1.0, 0.0), 3)} at rest) |")
    w(f"| Fig. 9, ABS dry: time to stop | {PAPER_TEXT['fig9_time_s']} s | {f(md9['stopping_time_s'])} s (Table 1 dry); "
      f"{f(md9b['stopping_time_s'])} s (μ {P['table4_mu_dry']}) | ideal {f(md9['ideal_stopping_time_s'])} s (Table 1), "
      f"{f(md9b['ideal_stopping_time_s'])} s (μ {P['table4_mu_dry']}) | impossible: {V0} m/s at the paper's {P['fig9_decel_mps2']} m/s² takes "
      f"{f(t9_implied)} s, and no car on this curve stops in under {f(md9['ideal_stopping_time_s'])} s |")
    w(f"| Fig. 9: braking force | {PAPER_TEXT['fig9_force_n']} N | {f(f9, 0)} N mean, {f(f9pk, 0)} N peak (Table 1); "
      f"{f(f9b, 0)} N mean (μ {P['table4_mu_dry']}) | m g μ_max: {f(fr9[0], 0)}-{f(fr9[1], 0)} N (Table 1), "
      f"{f(fr9b[0], 0)}-{f(fr9b[1], 0)} N (μ {P['table4_mu_dry']}) | {near(f9, PAPER['fig9_force_n'])} (within 10 %): {PAPER_TEXT['fig9_force_n']} N on {mass:g} kg is "
      f"{f(a9_from_force)} m/s², {'near' if near(a9_from_force, PAPER['fig9_decel_mps2']) == 'agrees' else 'unlike'} "
      f"the paper's {P['fig9_decel_mps2']} m/s² and our {f(md9['mean_decel_mps2'])} m/s² |")
    w(f"| Fig. 9: deceleration | {PAPER_TEXT['fig9_decel_mps2']} m/s² | {f(md9['mean_decel_mps2'])} m/s² (Table 1); "
      f"{f(md9b['mean_decel_mps2'])} m/s² (μ {P['table4_mu_dry']}) | ideal mean {f(v0 / md9['ideal_stopping_time_s'])} m/s² "
      f"(Table 1), {f(v0 / md9b['ideal_stopping_time_s'])} m/s² (μ {P['table4_mu_dry']}) | {near(md9['mean_decel_mps2'], PAPER['fig9_decel_mps2'])} "
      f"(within 10 %) on the Table 1 curve, where our ABS reaches {f(100 * md9['braking_efficiency'], 1)} % "
      f"of the oracle; the paper's {P['fig9_decel_mps2']} m/s² does not fit its own {P['fig9_time_s']} s |")
    w(f"| Fig. 10, ABS wet: time to stop | {PAPER_TEXT['fig10_time_s']} s | {f(md10['stopping_time_s'])} s (Table 1 wet); "
      f"{f(md10b['stopping_time_s'])} s (μ {P['table4_mu_wet']}) | ideal {f(md10['ideal_stopping_time_s'])} s (Table 1), "
      f"{f(md10b['ideal_stopping_time_s'])} s (μ {P['table4_mu_wet']}) | {V0} m/s at the paper's {P['fig10_decel_mps2']} m/s² takes {f(t10_implied)} s; "
      f"the Table 1 wet curve peaks at μ = {f(wet_peak0, 2)}, so it stops "
      f"{'almost as fast as' if md10['stopping_time_s'] <= 1.15 * md9['stopping_time_s'] else 'slower than'} "
      f"dry ({f(md9['stopping_time_s'])} s); Table 4's "
      f"μ = {P['table4_mu_wet']} stops in about {f(md10b['stopping_time_s'], 1)} s |")
    w(f"| Fig. 10: braking force | {PAPER_TEXT['fig10_force_n']} N | {f(f10, 0)} N mean (Table 1 wet); "
      f"{f(f10b, 0)} N mean, {f(f10bpk, 0)} N peak (μ {P['table4_mu_wet']}) | m g μ_max: {f(fr10[0], 0)}-{f(fr10[1], 0)} N "
      f"(Table 1), {f(fr10b[0], 0)}-{f(fr10b[1], 0)} N (μ {P['table4_mu_wet']}) | {PAPER_TEXT['fig10_force_n']} N on {mass:g} kg "
      f"is {f(a10_from_force)} m/s², not the paper's {P['fig10_decel_mps2']} m/s² ({f(mass * PAPER['fig10_decel_mps2'], 0)} N) |")
    w(f"| Fig. 10: deceleration | {PAPER_TEXT['fig10_decel_mps2']} m/s² | {f(md10['mean_decel_mps2'])} m/s² (Table 1 wet); "
      f"{f(md10b['mean_decel_mps2'])} m/s² (μ {P['table4_mu_wet']}) | ideal mean {f(v0 / md10['ideal_stopping_time_s'])} m/s² "
      f"(Table 1), {f(v0 / md10b['ideal_stopping_time_s'])} m/s² (μ {P['table4_mu_wet']}) | the paper's number fits "
      f"μ = {P['table4_mu_wet']} (g × {P['table4_mu_wet']} = {f(g * PAPER['table4_mu_wet'])} m/s²), ours with that curve is {f(md10b['mean_decel_mps2'])} m/s² |")
    susp_why = ("the paper gives no suspension parameters and no road input; ours are assumed "
                f"(docs/model.md section 1) with a {f(1000 * step_m, 0)} mm road step, "
                "standard vertical half-car")
    w(f"| Fig. 11, sprung velocity: settling time | {PAPER_TEXT['fig11_vel_settle_s']} s | "
      f"{f(sv.get('settling_time_s'), 3)} s (2 % of peak) | - | {susp_why} |")
    w(f"| Fig. 11, sprung velocity: overshoot | {PAPER_TEXT['fig11_vel_overshoot']} | peak {f(sv.get('peak_mps'), 3)} m/s | - | "
      "a velocity returns to 0, so a relative overshoot is undefined; the paper gives no unit: we report the peak |")
    w(f"| Fig. 11, sprung displacement: settling time | {PAPER_TEXT['fig11_disp_settle_s']} s | "
      f"{f(sd.get('settling_time_s'), 3)} s (2 % of the step) | - | {susp_why} |")
    w(f"| Fig. 11, sprung displacement: overshoot | {PAPER_TEXT['fig11_disp_overshoot']} | {f(sd.get('overshoot'), 3)} "
      f"(peak {f(1000 * sd.get('peak_m', float('nan')), 1)} mm on a {f(1000 * step_m, 0)} mm step) | - | "
      "depends on the assumed suspension damping and stiffness |")
    w(f"| Fig. 12, unsprung velocity: settling time | {PAPER_TEXT['fig12_vel_settle_s']} s | "
      f"{f(uv.get('settling_time_s'), 3)} s (front axle) | - | {susp_why} |")
    w(f"| Fig. 12, unsprung velocity: overshoot | {PAPER_TEXT['fig12_vel_overshoot']} | peak {f(uv.get('peak_mps'), 3)} m/s | - | "
      "undefined for a velocity (see Fig. 11); we report the peak |")
    w(f"| Fig. 12, unsprung displacement: settling time | {PAPER_TEXT['fig12_disp_settle_s']} s | "
      f"{f(ud.get('settling_time_s'), 3)} s (front axle) | - | our front wheel hops at {f(hop_hz, 1)} Hz "
      f"(period {f(1 / hop_hz, 3)} s, from the assumed K_sf + K_tf on m_uf) and rings for "
      f"{f(ud.get('settling_time_s', 0.0) * hop_hz, 1)} periods; "
      f"the paper's {PAPER_TEXT['fig12_disp_settle_s']} s is {'shorter' if PAPER['fig12_disp_settle_s'] < 1 / hop_hz else 'longer'} "
      "than one such period |")
    w(f"| Fig. 12, unsprung displacement: overshoot | {PAPER_TEXT['fig12_disp_overshoot']} | {f(ud.get('overshoot'), 3)} "
      f"(front) | - | {susp_why} |")
    w(f"| Fig. 13: steering angle | {PAPER_TEXT['fig13_angle_rad']} rad at {PAPER_TEXT['fig13_time_s']} s | "
      f"split_mu: road wheel {f(c_split, 3)} rad ({f(math.degrees(c_split), 1)}°), steering wheel "
      f"{f(c_split * ratio)} rad, at {f(t_split)} s ({f(t_split - onset)} s after onset); brake_in_turn_dry: "
      f"correction {f(c_turn, 3)} rad at {f(t_turn)} s | correction limited to ±{max_corr:g} rad (road wheel) | "
      f"{PAPER_TEXT['fig13_angle_rad']} rad at the road wheel is {f(math.degrees(PAPER['fig13_angle_rad']), 0)}°, "
      f"beyond any steering lock; read as a steering-wheel angle (i_s = {ratio:g}) it is "
      f"{f(road13, 3)} rad at the road wheel, the same order as ours |")

    # abstract's claim
    claim_rows, verdict = _claim(results)
    w(f"| Abstract: integrated outperforms stand-alone braking and steering | claimed | {verdict['short']} | "
      f"oracle stop {f(M('split_mu', 'integrated')['oracle_stopping_distance_m'], 1)} m (split_mu), "
      f"{f(M('brake_in_turn_dry', 'integrated')['oracle_stopping_distance_m'], 1)} m (turn) | "
      "the paper shows no run that compares the modes and gives no number for this claim; see below |")
    w("")

    # ---------------------------------------------------------- claim section
    w("## The abstract's claim: integrated against stand-alone braking (abs) and steering (steer)")
    w("")
    w("Stand-alone braking is the slip PID alone (`abs`), stand-alone steering is the yaw-rate "
      "steering controller with conventional brakes (`steer`), `none` is neither. A stop counts as "
      f"under control when the sideslip stays below {CONTROL_SIDESLIP_DEG:g}°.")
    w("")
    w("| scenario | mode | stop [m] | stop [s] | efficiency | path deviation [m] | heading change [deg] | "
      "max sideslip [deg] | under control |")
    w("|---|---|---:|---:|---:|---:|---:|---:|---|")
    for line in claim_rows:
        w(line)
    w("")
    for sentence in verdict["sentences"]:
        w(f"- {sentence}")
    w("")
    w(f"Verdict: {verdict['long']}")
    w("")

    # --------------------------------------------------------- the paper's errors
    w("## Why the numbers differ: where the paper is wrong or silent")
    w("")
    w("From docs/model.md section 9, in plain words:")
    w("")
    w(f"- **Wheel spin (Eq. 22/24).** The paper divides the brake torque by a mass (m_uf) to get the "
      f"wheel's angular acceleration. Torque spins a wheel against its moment of inertia, here "
      f"I_w = {config.vehicle.wheel_inertia_kgm2:g} kg m² (the paper's own Table 4), so we use that. "
      f"With a mass of {config.vehicle.unsprung_mass_front_kg:g} kg in its place the wheel would respond "
      f"{config.vehicle.unsprung_mass_front_kg / config.vehicle.wheel_inertia_kgm2:.0f} times too slowly and the "
      "slip dynamics the ABS controls would be wrong.")
    w("- **Yaw (Eq. 16).** The paper uses the pitch inertia I_yy for turning about the vertical axis; "
      f"yaw needs I_zz (assumed {config.vehicle.yaw_inertia_kgm2:g} kg m², as the paper gives none).")
    w("- **Load transfer (Eq. 25).** The paper shifts load between the axles in proportion to the speed "
      f"V_x. Braking moves weight forward in proportion to the deceleration a_x (a car cruising at {V0} m/s "
      "has no load transfer), so we use a_x.")
    w(f"- **Fig. 9 is faster than physics.** {V0} m/s at {P['fig9_decel_mps2']} m/s² takes {f(t9_implied)} s, "
      f"not {P['fig9_time_s']} s; and "
      f"even with every wheel at the friction peak of the Table 1 dry curve (μ = {f(dry_peak25, 3)} at {V0} m/s "
      f"to {f(dry_peak0, 3)} at rest) the stop takes {f(md9['ideal_stopping_time_s'])} s. Our ABS stops in "
      f"{f(md9['stopping_time_s'])} s, {f(100 * md9['braking_efficiency'], 1)} % of the best this car can do "
      f"(oracle {f(md9['oracle_stopping_distance_m'], 1)} m, ours {f(md9['stopping_distance_m'], 1)} m).")
    w(f"- **Fig. 10 disagrees with itself.** {P['fig10_time_s']} s at {P['fig10_decel_mps2']} m/s² is impossible "
      f"({f(t10_implied)} s are needed), and {P['fig10_force_n']} N on a {mass:g} kg car is {f(a10_from_force)} m/s², "
      f"not {P['fig10_decel_mps2']}. With Table 4's μ = {P['table4_mu_wet']} we get {f(md10b['stopping_time_s'])} s at {f(md10b['mean_decel_mps2'])} m/s², consistent with "
      "the paper's deceleration but not with its time.")
    w(f"- **Fig. 8 (no controller).** The paper has {P['fig8_distance_m']} m and about {P['fig8_time_s']} s at "
      f"{P['fig8_accel_mps2']} m/s². Four locked wheels "
      f"on the Table 1 dry curve slide {f(lock_d, 1)} m in {f(lock_t)} s; our car, which rolls through the "
      f"friction peak before its wheels lock, stops in {f(m8['stopping_distance_m'], 1)} m and "
      f"{f(m8['stopping_time_s'])} s at {f(acc8)} m/s². Same order, different numbers; the paper's deceleration "
      "matches ours, its distance and time do not match its own deceleration.")
    w(f"- **Fig. 13 ({P['fig13_angle_rad']} rad).** That is {f(math.degrees(abs(PAPER['fig13_angle_rad'])), 0)}° at the "
      f"road wheel, which no car can steer. Read as a steering-wheel angle with a steering ratio of "
      f"{ratio:g} it is {f(abs(road13), 2)} rad ({f(math.degrees(abs(road13)), 1)}°) at the road wheel, "
      f"the same order as our controller's largest correction ({f(abs(c_split), 3)} rad on split-μ). The "
      "paper's explanation (forward load transfer 'causes' a negative steering angle) is not a steering "
      "input; in our model the angle is the controller's counter-steer against the yaw moment of unequal "
      "braking.")
    w(f"- **Table 4's μ_wet = {P['table4_mu_wet']} contradicts Table 1.** The paper's own wet Burckhardt curve peaks at "
      f"μ = {f(wet_peak0, 2)} (at rest), hardly below dry ({f(dry_peak0, 2)}). We run both: `straight_wet` "
      f"(Table 1) and `straight_wet_mu04` (the Table 1 curve scaled to peak {wet04.peak(0.0)[1]:g}), and likewise "
      f"`straight_dry_mu08` for μ_dry = {dry08.peak(0.0)[1]:g}.")
    w(f"- **Missing parameters.** CG height ({config.vehicle.cg_height_m:g} m), track "
      f"({config.vehicle.track_width_m:g} m), yaw inertia, suspension springs and dampers "
      f"({config.suspension.stiffness_front_npm / 1000:g}/{config.suspension.stiffness_rear_npm / 1000:g} kN/m, "
      f"{config.suspension.damping_front_nspm / 1000:g}/{config.suspension.damping_rear_nspm / 1000:g} kN s/m), "
      f"tyre stiffness, cornering stiffness, the steering ratio ({ratio:g}) and the brake actuator "
      f"(τ = {config.actuator.time_constant_s:g} s, {config.actuator.rate_limit_nmps / 1000:g} kN m/s) are "
      "not in the paper; ours are the assumed values of docs/model.md section 1, in `config/`. The "
      "suspension figures (11, 12) depend on them entirely, which is why their numbers differ most.")
    w(f"- **Locked wheels on a wet road.** The Table 1 curves have nearly the same sliding friction "
      f"(μ(1, 0) = {f(dry.mu(1.0, 0.0), 3)} dry, {f(wet.mu(1.0, 0.0), 3)} wet), so without ABS the wet stop "
      f"({f(lock_wet_d, 1)} m locked) is as long as the dry one ({f(lock_d, 1)} m).")
    w("")

    # ------------------------------------------------------------ figures
    w("## Figures")
    w("")
    for path, heading, caption in figures:
        w(f"### {heading}")
        w("")
        w(caption)
        w("")
        w(f"![{heading}]({path})")
        w("")

    # ------------------------------------------------------------ all runs
    w("## Every run")
    w("")
    w("| scenario | mode | stop [m] | stop [s] | mean decel [m/s²] | ideal [m] | oracle [m] | efficiency | "
      "path deviation [m] | heading change [deg] | max sideslip [deg] |")
    w("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for sc, mode in RUNS:
        m = M(sc, mode)
        if m.get("ideal_stopping_distance_m") is None:
            w(f"| {sc} | {mode} | no braking: suspension run, see Fig. 11/12 | | | | | | | | |")
            continue
        w(f"| {sc} | {mode} | {f(m.get('stopping_distance_m'))} | {f(m.get('stopping_time_s'))} | "
          f"{f(m.get('mean_decel_mps2'))} | {f(m.get('ideal_stopping_distance_m'))} | "
          f"{f(m.get('oracle_stopping_distance_m'))} | {f(m.get('braking_efficiency'), 3)} | "
          f"{f(m.get('path_deviation_m'), 3)} | {f(m.get('heading_change_deg'))} | {f(m.get('max_sideslip_deg'))} |")
    w("")
    w("To look at any of these runs in full: `abgs run --scenario NAME --mode MODE --out DIR` and then "
      "`abgs report DIR` (or `" + COMMAND + " --keep-runs DIR`, which keeps every run's metrics.json and "
      "timeseries.csv).")
    doc = out / "paper-reproduction.md"
    doc.write_text("\n".join(md) + "\n")
    say(f"wrote {doc} and {len(figures)} figures in {figdir} ({time.perf_counter() - t_start:.1f} s)")
    return doc


def _claim(results) -> tuple[list[str], dict]:
    """Table rows and the generated verdict for the abstract's claim."""
    rows, sentences = [], []
    scen = ("straight_dry", "brake_in_turn_dry", "split_mu")
    keys = (("stopping_distance_m", "stopping distance", "m", 1),
            ("path_deviation_m", "path deviation", "m", 2),
            ("heading_change_deg", "heading change", "deg", 1),
            ("max_sideslip_deg", "largest sideslip", "deg", 1))
    per_scenario: dict[str, dict] = {}
    losses: list[str] = []
    soft: list[str] = []  # worse only than a car that lost control

    def controlled(m):
        return bool(m.get("stopped")) and (m.get("max_sideslip_deg") or 0.0) < CONTROL_SIDESLIP_DEG

    for sc in scen:
        for mode in (m for m in MODES if (sc, m) in results):
            m = results[(sc, mode)][0]
            ok = controlled(m)
            rows.append(f"| {sc} | {mode} | {f(m.get('stopping_distance_m'))} | {f(m.get('stopping_time_s'))} | "
                        f"{f(m.get('braking_efficiency'), 3)} | {f(m.get('path_deviation_m'), 3)} | "
                        f"{f(m.get('heading_change_deg'))} | {f(m.get('max_sideslip_deg'))} | "
                        f"{'yes' if ok else 'no'} |")
        if not all((sc, m) in results for m in ("abs", "steer", "integrated")):
            continue
        integ = results[(sc, "integrated")][0]
        tally = {"win": 0, "tie": 0, "loss": 0, "soft": 0}
        parts = []
        for key, name, unit, d in keys:
            vi = integ.get(key)
            others = {m: results[(sc, m)][0].get(key) for m in ("abs", "steer")}
            if vi is None or any(v is None for v in others.values()):
                continue
            best = min(others, key=others.get)
            tol = max(1e-3, 0.005 * abs(others[best]))  # within 0.5 % (or 0.001) is a tie
            if abs(vi - others[best]) <= tol:
                state = "tie"
            elif vi < others[best]:
                state = "win"
            else:
                better = results[(sc, best)][0]
                text = (f"{name} on {sc} ({f(vi, d)} {unit} against {f(others[best], d)} {unit} for {best}, "
                        f"{f(pct(vi, others[best]) if others[best] else float('inf'), 0)} % more)")
                if controlled(better) or not controlled(integ):
                    state = "loss"
                    losses.append(text)
                else:
                    state = "soft"
                    soft.append(text + f", but {best} lost control (sideslip up to "
                                f"{f(better.get('max_sideslip_deg'), 0)}°, heading change "
                                f"{f(better.get('heading_change_deg'), 0)}°)")
            tally[state] += 1
            label = {"win": "better than both", "tie": "tied", "loss": "worse",
                     "soft": f"worse than {best}, which lost control"}[state]
            parts.append(f"{name} {f(vi, d)} {unit} against {f(others['abs'], d)} (abs) and "
                         f"{f(others['steer'], d)} (steer): {label}")
        per_scenario[sc] = tally
        sentences.append(f"**{sc}**, integrated: " + "; ".join(parts) + ".")
    wins = sum(t["win"] for t in per_scenario.values())
    ties = sum(t["tie"] for t in per_scenario.values())
    total = wins + ties + len(losses) + len(soft)
    short = (f"integrated better than both on {wins} of {total} comparisons, tied on {ties}, worse on "
             f"{len(losses)}" + (f" (and on {len(soft)} more only than a car that lost control)" if soft else ""))
    holds = [sc for sc, t in per_scenario.items() if t["win"] and not t["loss"]]
    mixed = [sc for sc, t in per_scenario.items() if t["win"] and t["loss"]]
    no_gain = [sc for sc, t in per_scenario.items() if not t["win"]]
    long_ = (f"over {', '.join(per_scenario)} and the four measures above, the integrated mode is better than "
             f"both stand-alone modes in {wins} of {total} comparisons, ties in {ties} and is worse in "
             f"{len(losses) + len(soft)}.")
    if losses:
        long_ += " Worse: " + "; ".join(losses) + "."
    if soft:
        long_ += (" Worse only than a car that lost control (a spinning car can stay near the line while "
                  "facing the wrong way): " + "; ".join(soft) + ".")
    long_ += (" The claim holds on " + (", ".join(holds) if holds else "no scenario")
              + (f"; it is mixed on {', '.join(mixed)}" if mixed else "")
              + (f"; there is no gain on {', '.join(no_gain)} (nothing for the steering to do: the "
                 "integrated mode equals abs there)" if no_gain else "") + ".")
    si, sa = results.get(("split_mu", "integrated")), results.get(("split_mu", "abs"))
    if si and sa and si[0].get("stopping_distance_m") and sa[0].get("stopping_distance_m"):
        si, sa = si[0], sa[0]
        long_ += (f" On split-μ the integrated car stops in {f(si['stopping_distance_m'], 1)} m with a heading "
                  f"change of {f(si['heading_change_deg'], 1)}°, against {f(sa['stopping_distance_m'], 1)} m and "
                  f"{f(sa['heading_change_deg'], 1)}° for ABS alone.")
    return rows, {"short": short, "long": long_, "sentences": sentences}


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m abgs_ros.reproduce",
                                description="Reproduce the paper's section 4 figures and numbers.")
    p.add_argument("--out", default="docs", help="directory for paper-reproduction.md and figures/ (default docs)")
    p.add_argument("--jobs", type=int, default=min(os.cpu_count() or 1, 4), help="parallel runs")
    p.add_argument("--keep-runs", metavar="DIR", help="also write every run's metrics.json and timeseries.csv here")
    args = p.parse_args(list(argv) if argv is not None else None)
    try:
        build(Path(args.out), max(1, args.jobs), Path(args.keep_runs) if args.keep_runs else None)
    except ConfigError as exc:
        print(f"abgs: error: {exc}", file=sys.stderr)
        return BAD_INPUT
    return 0


if __name__ == "__main__":
    sys.exit(main())
