"""The "Paper against simulation" table of docs/paper-reproduction.md: one function per
figure of the paper (its rows), and one for the abstract's claim.

Every cell is the paper's value (``PAPER_TEXT``), ours from the runs, the physical limit
where there is one, and why they differ, all computed from :class:`~reproduce_runs.Numbers`.
"""

from __future__ import annotations

import math

import numpy as np
from reproduce_runs import PAPER, PAPER_TEXT, Numbers, f, near

from abgs_ros.io import figures as F


def paper_table(n: Numbers, verdict: dict) -> list[str]:
    """The table's lines, headed; ``verdict`` is the claim's (reproduce_text.claim)."""
    return [
        "## Paper against simulation",
        "",
        "| paper (section 4) | paper | ours | physical limit | why they differ |",
        "|---|---:|---|---|---|",
        *fig8_rows(n),
        *fig9_rows(n),
        *fig10_rows(n),
        *suspension_rows(n),
        *fig13_rows(n),
        *claim_rows(n, verdict),
        "",
    ]


def fig8_rows(n: Numbers) -> list[str]:
    """Fig. 8, no controller: stopping distance, duration, deceleration."""
    P, V0, m8, v0 = PAPER_TEXT, n.V0, n.m8, n.v0
    x_final = float(n.none.distance()[-1])
    ms8 = m8["max_slip"]
    t_implied = v0 / abs(PAPER["fig8_accel_mps2"])
    d_implied = v0**2 / (2 * abs(PAPER["fig8_accel_mps2"]))
    return [
        f"| Fig. 8, no controller: stopping distance | {P['fig8_distance_m']} m | "
        f"{f(m8['stopping_distance_m'], 1)} m after onset ({f(x_final, 1)} m from t = 0) | "
        f"locked {f(n.lock_d, 1)} m; ideal {f(m8['ideal_stopping_distance_m'], 1)} m | "
        f"the wheels lock (max slip {', '.join(f(s, 2) for s in ms8)}) and slide at μ(1, v); "
        f"the paper's own {P['fig8_accel_mps2']} m/s² from {V0} m/s gives {f(d_implied, 1)} m, "
        f"not {P['fig8_distance_m']} m |",
        f"| Fig. 8: duration | about {P['fig8_time_s']} s | {f(m8['stopping_time_s'])} s | "
        f"locked {f(n.lock_t)} s | "
        f"{P['fig8_accel_mps2']} m/s² from {V0} m/s takes {f(t_implied)} s: the paper's "
        f"{P['fig8_time_s']} s and {P['fig8_distance_m']} m do not fit its own deceleration |",
        f"| Fig. 8: deceleration | {P['fig8_accel_mps2']} m/s² | {f(n.acc8)} m/s² (mean over "
        f"the stop) | locked {f(-v0 / n.lock_t)} m/s² (mean) | "
        f"{near(n.acc8, PAPER['fig8_accel_mps2'])} (within 10 %): a locked car on the Table 1 "
        f"dry curve (μ(1, v) = {f(n.dry.mu(1.0, v0), 3)} at {V0} m/s, "
        f"{f(n.dry.mu(1.0, 0.0), 3)} at rest) |",
    ]


def _force_stats(n: Numbers, run) -> tuple[float, float]:
    """(mean, peak) braking force m a_x of a run after brake onset."""
    i0 = run.onset_index
    return (n.mass * run.metrics["mean_decel_mps2"], float(np.max(-n.mass * run.a["ax_mps2"][i0:])))


def _force_range(n: Numbers, surface) -> tuple[float, float]:
    """m g mu_max at V_0 and at rest: the largest braking force on ``surface``."""
    return n.mass * n.g * surface.peak(n.v0)[1], n.mass * n.g * surface.peak(0.0)[1]


def fig9_rows(n: Numbers) -> list[str]:
    """Fig. 9, ABS dry: time to stop, braking force, deceleration."""
    P, V0, md9, md9b, v0, mu = PAPER_TEXT, n.V0, n.md9, n.md9b, n.v0, PAPER_TEXT["table4_mu_dry"]
    f9, f9pk = _force_stats(n, n.dry_runs[0])
    f9b, _ = _force_stats(n, n.dry_runs[1])
    fr9, fr9b = _force_range(n, n.dry), _force_range(n, n.dry08)
    like = "near" if near(n.a9_from_force, PAPER["fig9_decel_mps2"]) == "agrees" else "unlike"
    return [
        f"| Fig. 9, ABS dry: time to stop | {P['fig9_time_s']} s | "
        f"{f(md9['stopping_time_s'])} s (Table 1 dry); {f(md9b['stopping_time_s'])} s (μ {mu}) | "
        f"ideal {f(md9['ideal_stopping_time_s'])} s (Table 1), "
        f"{f(md9b['ideal_stopping_time_s'])} s (μ {mu}) | impossible: {V0} m/s at the paper's "
        f"{P['fig9_decel_mps2']} m/s² takes {f(n.t9_implied)} s, and no car on this curve stops "
        f"in under {f(md9['ideal_stopping_time_s'])} s |",
        f"| Fig. 9: braking force | {P['fig9_force_n']} N | {f(f9, 0)} N mean, {f(f9pk, 0)} N "
        f"peak (Table 1); {f(f9b, 0)} N mean (μ {mu}) | m g μ_max: {f(fr9[0], 0)}-{f(fr9[1], 0)} "
        f"N (Table 1), {f(fr9b[0], 0)}-{f(fr9b[1], 0)} N (μ {mu}) | "
        f"{near(f9, PAPER['fig9_force_n'])} (within 10 %): {P['fig9_force_n']} N on "
        f"{n.mass:g} kg is {f(n.a9_from_force)} m/s², {like} the paper's "
        f"{P['fig9_decel_mps2']} m/s² and our {f(md9['mean_decel_mps2'])} m/s² |",
        f"| Fig. 9: deceleration | {P['fig9_decel_mps2']} m/s² | "
        f"{f(md9['mean_decel_mps2'])} m/s² (Table 1); {f(md9b['mean_decel_mps2'])} m/s² "
        f"(μ {mu}) | ideal mean "
        f"{f(v0 / md9['ideal_stopping_time_s'])} m/s² (Table 1), "
        f"{f(v0 / md9b['ideal_stopping_time_s'])} m/s² (μ {mu}) | "
        f"{near(md9['mean_decel_mps2'], PAPER['fig9_decel_mps2'])} (within 10 %) on the Table 1 "
        f"curve, where our ABS reaches {f(100 * md9['braking_efficiency'], 1)} % of the oracle; "
        f"the paper's {P['fig9_decel_mps2']} m/s² does not fit its own {P['fig9_time_s']} s |",
    ]


def fig10_rows(n: Numbers) -> list[str]:
    """Fig. 10, ABS wet: time to stop, braking force, deceleration."""
    P, V0, md10, md10b, v0 = PAPER_TEXT, n.V0, n.md10, n.md10b, n.v0
    mu = PAPER_TEXT["table4_mu_wet"]
    f10, _ = _force_stats(n, n.wet_runs[0])
    f10b, f10bpk = _force_stats(n, n.wet_runs[1])
    fr10, fr10b = _force_range(n, n.wet), _force_range(n, n.wet04)
    dry_s = n.md9["stopping_time_s"]
    than = "almost as fast as" if md10["stopping_time_s"] <= 1.15 * dry_s else "slower than"
    return [
        f"| Fig. 10, ABS wet: time to stop | {P['fig10_time_s']} s | "
        f"{f(md10['stopping_time_s'])} s (Table 1 wet); {f(md10b['stopping_time_s'])} s "
        f"(μ {mu}) | ideal {f(md10['ideal_stopping_time_s'])} s (Table 1), "
        f"{f(md10b['ideal_stopping_time_s'])} s (μ {mu}) | {V0} m/s at the paper's "
        f"{P['fig10_decel_mps2']} m/s² takes {f(n.t10_implied)} s; the Table 1 wet curve peaks "
        f"at μ = {f(n.wet_peak0, 2)}, so it stops {than} dry ({f(dry_s)} s); Table 4's "
        f"μ = {mu} stops in about {f(md10b['stopping_time_s'], 1)} s |",
        f"| Fig. 10: braking force | {P['fig10_force_n']} N | {f(f10, 0)} N mean (Table 1 wet); "
        f"{f(f10b, 0)} N mean, {f(f10bpk, 0)} N peak (μ {mu}) | m g μ_max: "
        f"{f(fr10[0], 0)}-{f(fr10[1], 0)} N (Table 1), {f(fr10b[0], 0)}-{f(fr10b[1], 0)} N "
        f"(μ {mu}) | {P['fig10_force_n']} N on {n.mass:g} kg is {f(n.a10_from_force)} m/s², not "
        f"the paper's {P['fig10_decel_mps2']} m/s² "
        f"({f(n.mass * PAPER['fig10_decel_mps2'], 0)} N) |",
        f"| Fig. 10: deceleration | {P['fig10_decel_mps2']} m/s² | "
        f"{f(md10['mean_decel_mps2'])} m/s² (Table 1 wet); {f(md10b['mean_decel_mps2'])} m/s² "
        f"(μ {mu}) | ideal mean {f(v0 / md10['ideal_stopping_time_s'])} m/s² (Table 1), "
        f"{f(v0 / md10b['ideal_stopping_time_s'])} m/s² (μ {mu}) | the paper's number fits "
        f"μ = {mu} (g × {mu} = {f(n.g * PAPER['table4_mu_wet'])} m/s²), ours with that curve is "
        f"{f(md10b['mean_decel_mps2'])} m/s² |",
    ]


def suspension_rows(n: Numbers) -> list[str]:
    """Fig. 11 and 12, the road step: settling times and overshoots, body and wheels."""
    P, config = PAPER_TEXT, n.config
    susp = n.bump.metrics.get("suspension", {})
    sv, sd = susp.get("sprung_velocity", {}), susp.get("sprung_displacement", {})
    uv, ud = susp.get("unsprung_front_velocity", {}), susp.get("unsprung_front_displacement", {})
    step_m = config.scenario("bump").bump_height_m
    sus = config.suspension
    hop_hz = math.sqrt(
        (sus.stiffness_front_npm + sus.tyre_stiffness_front_npm)
        / config.vehicle.unsprung_mass_front_kg
    ) / (2 * math.pi)
    why = (
        "the paper gives no suspension parameters and no road input; ours are assumed "
        f"(docs/model.md section 1) with a {f(1000 * step_m, 0)} mm road step, "
        "standard vertical half-car"
    )
    than = "shorter" if PAPER["fig12_disp_settle_s"] < 1 / hop_hz else "longer"
    return [
        f"| Fig. 11, sprung velocity: settling time | {P['fig11_vel_settle_s']} s | "
        f"{f(sv.get('settling_time_s'), 3)} s (2 % of peak) | - | {why} |",
        f"| Fig. 11, sprung velocity: overshoot | {P['fig11_vel_overshoot']} | peak "
        f"{f(sv.get('peak_mps'), 3)} m/s | - | a velocity returns to 0, so a relative overshoot "
        "is undefined; the paper gives no unit: we report the peak |",
        f"| Fig. 11, sprung displacement: settling time | {P['fig11_disp_settle_s']} s | "
        f"{f(sd.get('settling_time_s'), 3)} s (2 % of the step) | - | {why} |",
        f"| Fig. 11, sprung displacement: overshoot | {P['fig11_disp_overshoot']} | "
        f"{f(sd.get('overshoot'), 3)} (peak {f(1000 * sd.get('peak_m', float('nan')), 1)} mm on "
        f"a {f(1000 * step_m, 0)} mm step) | - | depends on the assumed suspension damping and "
        "stiffness |",
        f"| Fig. 12, unsprung velocity: settling time | {P['fig12_vel_settle_s']} s | "
        f"{f(uv.get('settling_time_s'), 3)} s (front axle) | - | {why} |",
        f"| Fig. 12, unsprung velocity: overshoot | {P['fig12_vel_overshoot']} | peak "
        f"{f(uv.get('peak_mps'), 3)} m/s | - | undefined for a velocity (see Fig. 11); we report "
        "the peak |",
        f"| Fig. 12, unsprung displacement: settling time | {P['fig12_disp_settle_s']} s | "
        f"{f(ud.get('settling_time_s'), 3)} s (front axle) | - | our front wheel hops at "
        f"{f(hop_hz, 1)} Hz (period {f(1 / hop_hz, 3)} s, from the assumed K_sf + K_tf on m_uf) "
        f"and rings for {f(ud.get('settling_time_s', 0.0) * hop_hz, 1)} periods; the paper's "
        f"{P['fig12_disp_settle_s']} s is {than} than one such period |",
        f"| Fig. 12, unsprung displacement: overshoot | {P['fig12_disp_overshoot']} | "
        f"{f(ud.get('overshoot'), 3)} (front) | - | {why} |",
    ]


def fig13_rows(n: Numbers) -> list[str]:
    """Fig. 13: the steering angle, against the controller's correction."""
    P, ratio, c_split, t_split = PAPER_TEXT, n.ratio, n.c_split, n.t_split
    c_turn, t_turn = F.steering_peak(n.steer_turn)
    onset = n.steer_split.onset_s
    max_corr = n.config.steering.max_correction_rad
    return [
        f"| Fig. 13: steering angle | {P['fig13_angle_rad']} rad at {P['fig13_time_s']} s | "
        f"split_mu: road wheel {f(c_split, 3)} rad ({f(math.degrees(c_split), 1)}°), steering "
        f"wheel {f(c_split * ratio)} rad, at {f(t_split)} s ({f(t_split - onset)} s after "
        f"onset); brake_in_turn_dry: correction {f(c_turn, 3)} rad at {f(t_turn)} s | "
        f"correction limited to ±{max_corr:g} rad (road wheel) | {P['fig13_angle_rad']} rad at "
        f"the road wheel is {f(math.degrees(PAPER['fig13_angle_rad']), 0)}°, beyond any "
        f"steering lock; read as a steering-wheel angle (i_s = {ratio:g}) it is "
        f"{f(n.road13, 3)} rad at the road wheel, the same order as ours |",
    ]


def claim_rows(n: Numbers, verdict: dict) -> list[str]:
    """The abstract's claim, in one row; the section after the table has the detail."""
    split = n.ctx.metrics("split_mu", "integrated")["oracle_stopping_distance_m"]
    turn = n.ctx.metrics("brake_in_turn_dry", "integrated")["oracle_stopping_distance_m"]
    return [
        "| Abstract: integrated outperforms stand-alone braking and steering | claimed | "
        f"{verdict['short']} | oracle stop {f(split, 1)} m (split_mu), {f(turn, 1)} m (turn) | "
        "the paper shows no run that compares the modes and gives no number for this claim; "
        "see below |",
    ]
