"""Parameters as data: the schema, the YAML loader and the validated configuration.

Every number the simulator uses comes from ``config/*.yaml`` (ROS 2 parameter-file
form, ``/**: ros__parameters: ...``), so the same files feed the in-process engine
and the nodes.  This module holds only the *schema*: for every key its type, its
allowed range or choices, its unit and a description.  Defaults live in the YAML,
never here (docs/model.md section 1: every number is data in config/).

Validation happens once, in :func:`load_config`; a bad value raises
:class:`ConfigError` naming the key and what is allowed.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import re
import stat
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

import yaml

from ..errors import BadInput

#: a parameter file is a few kB; anything this big is a wrong path, refused before reading
MAX_PARAMETER_FILE_BYTES = 1 << 20
#: aliases can make a small file expand into millions of keys; the schema has a few hundred
MAX_PARAMETERS = 100_000
CONFIG_FILES = ("vehicle.yaml", "surfaces.yaml", "controllers.yaml", "scenarios.yaml")
MODES = ("none", "abs", "steer", "integrated")


class ConfigError(BadInput, ValueError):
    """A configuration problem; ``str()`` is one line naming the key and what is allowed."""

    def __init__(self, key: str, message: str):
        self.key, self.message = key, message
        # a key read from a file may hold a newline; the report must stay one line
        shown = repr(key) if isinstance(key, str) and not key.isprintable() else key
        super().__init__(f"{shown}: {message}" if key else message)

    def __reduce__(self):  # compare's workers send it back pickled: keep both arguments
        return (type(self), (self.key, self.message))


def _shown(value: Any, limit: int = 60) -> str:
    """repr() of a refused value, cut so that a pasted blob does not flood the line."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _as_number(text: str) -> int | float | None:
    """A string Python or YAML 1.2 reads as a number (1e3, 1_500, +3, .5, nan, -.inf), or None."""
    text = text.strip()
    for parse in (int, float):
        try:
            return parse(text)
        except ValueError:
            pass
    return {".inf": math.inf, "+.inf": math.inf, "-.inf": -math.inf,
            ".nan": math.nan}.get(text.lower())


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: ``kind`` is 'float', 'int', 'bool' or 'str'."""

    key: str
    kind: str
    unit: str
    description: str
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    choices: tuple[str, ...] | None = None

    def allowed(self) -> str:
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.kind in ("float", "int"):
            lo = "-inf" if self.minimum is None else f"{self.minimum:g}"
            hi = "inf" if self.maximum is None else f"{self.maximum:g}"
            left = "(" if self.exclusive_minimum else "["
            return f"a {'number' if self.kind == 'float' else 'whole number'} in {left}{lo}, {hi}]"
        return "true or false" if self.kind == "bool" else "a string"

    def check(self, value: Any) -> Any:
        """Return ``value`` converted to the spec's type, or raise ConfigError."""
        unit = f" ({self.unit})" if self.unit else ""
        bad = ConfigError(self.key, f"got {_shown(value)}; allowed: {self.allowed()}{unit}")
        if self.kind == "bool":
            if isinstance(value, bool):
                return value
            raise bad
        if self.kind == "str":
            if not isinstance(value, str):
                raise bad
            if self.choices is not None and value not in self.choices:
                raise bad
            return value
        # --set and quoted YAML: '1e3' is as much a number as 1e3
        if isinstance(value, str) and (parsed := _as_number(value)) is not None:
            value = parsed
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad
        if isinstance(value, int) and self.kind == "int":
            number = value  # exact: float() of a 400-digit integer would overflow
        else:
            number = _finite_float(value) if isinstance(value, int) else value
            if number is None:  # an integer beyond any float is out of every range
                raise bad
            if not math.isfinite(number):
                raise ConfigError(self.key, f"got {_shown(value)}, not a finite number; "
                                            f"allowed: {self.allowed()}{unit}")
            if self.kind == "int":
                if not number.is_integer():
                    raise bad
                number = int(number)
        if self.minimum is not None:
            if number < self.minimum or (self.exclusive_minimum and number == self.minimum):
                raise bad
        if self.maximum is not None and number > self.maximum:
            raise bad
        return number


def _finite_float(value: int) -> float | None:
    try:
        return float(value)
    except OverflowError:
        return None


def _f(key, unit, desc, lo=None, hi=None, positive=False):
    return ParamSpec(key, "float", unit, desc, lo, hi, exclusive_minimum=positive)


def _s(key, desc, choices=None):
    return ParamSpec(key, "str", "", desc, choices=choices)


# Fixed keys.  Ranges are physical plausibility bounds, wide enough for any car.
FIXED_SPECS: tuple[ParamSpec, ...] = (
    _f("vehicle.mass_kg", "kg", "vehicle mass m (Table 4)", 0.0, 50000.0, positive=True),
    _f("vehicle.unsprung_mass_front_kg", "kg", "front axle unsprung mass m_uf (Table 4)", 0.0, 5000.0, positive=True),
    _f("vehicle.unsprung_mass_rear_kg", "kg", "rear axle unsprung mass m_ur (Table 4)", 0.0, 5000.0, positive=True),
    _f("vehicle.wheel_inertia_kgm2", "kg m^2", "wheel spin inertia I_w, each wheel (Table 4)", 0.0, 100.0, positive=True),
    _f("vehicle.wheel_radius_m", "m", "wheel rolling radius r_w (Table 4)", 0.0, 2.0, positive=True),
    _f("vehicle.cg_to_front_axle_m", "m", "CG to front axle l_f (Table 4)", 0.0, 10.0, positive=True),
    _f("vehicle.cg_to_rear_axle_m", "m", "CG to rear axle l_r (Table 4)", 0.0, 10.0, positive=True),
    _f("vehicle.cg_height_m", "m", "CG height h", 0.0, 5.0),
    _f("vehicle.track_width_m", "m", "track width t_w", 0.0, 5.0, positive=True),
    _f("vehicle.yaw_inertia_kgm2", "kg m^2", "yaw inertia I_zz", 0.0, 1e6, positive=True),
    _f("vehicle.pitch_inertia_kgm2", "kg m^2", "sprung-mass pitch inertia I_yy", 0.0, 1e6, positive=True),
    _f("vehicle.gravity_mps2", "m/s^2", "gravity g (Table 4)", 0.0, 100.0, positive=True),
    _f("vehicle.steering_ratio", "-", "steering-wheel angle / road-wheel angle i_s", 0.0, 100.0, positive=True),
    _f("vehicle.drag_coefficient_ns2pm2", "N s^2/m^2", "aerodynamic drag F = c v^2 (paper: 0)", 0.0, 10.0),
    _f("vehicle.rolling_resistance", "-", "rolling resistance coefficient f_r (paper: 0)", 0.0, 0.1),
    _s("tyre.lateral_model", "combined slip (docs/model.md section 3) or the paper's linear Eq. 4",
       ("combined", "linear")),
    _f("tyre.lateral_force_factor", "-", "k_y, lateral share of the combined-slip force", 0.0, 1.0, positive=True),
    _f("tyre.cornering_stiffness_front_npr", "N/rad", "C_af per tyre, linear model (Eq. 4)", 0.0, 1e7, positive=True),
    _f("tyre.cornering_stiffness_rear_npr", "N/rad", "C_ar per tyre, linear model (Eq. 4)", 0.0, 1e7, positive=True),
    _f("tyre.min_slip_speed_mps", "m/s", "v_eps, floor of the slip denominator", 0.0, 5.0, positive=True),
    _s("suspension.model", "quasi_static load transfer (Eq. 25) or half_car (Eq. 18-20)",
       ("quasi_static", "half_car")),
    _f("suspension.stiffness_front_npm", "N/m", "K_sf per axle", 0.0, 1e8, positive=True),
    _f("suspension.stiffness_rear_npm", "N/m", "K_sr per axle", 0.0, 1e8, positive=True),
    _f("suspension.damping_front_nspm", "N s/m", "C_sf per axle", 0.0, 1e7),
    _f("suspension.damping_rear_nspm", "N s/m", "C_sr per axle", 0.0, 1e7),
    _f("suspension.tyre_stiffness_front_npm", "N/m", "K_tf per axle", 0.0, 1e9, positive=True),
    _f("suspension.tyre_stiffness_rear_npm", "N/m", "K_tr per axle", 0.0, 1e9, positive=True),
    _f("suspension.load_transfer_filter_s", "s", "first-order lag on a_x, a_y feeding load transfer", 0.0, 1.0, positive=True),
    _f("suspension.front_roll_share", "-", "front axle share of lateral load transfer", 0.0, 1.0),
    _f("actuator.time_constant_s", "s", "brake actuator first-order lag tau_b", 0.0, 1.0, positive=True),
    _f("actuator.rate_limit_nmps", "N m/s", "brake torque rate limit dT_max", 0.0, 1e7, positive=True),
    _f("actuator.max_torque_nm", "N m", "brake torque saturation T_b", 0.0, 1e5, positive=True),
    _f("sim.control_period_s", "s", "lockstep control period", 1e-5, 0.1),
    _f("sim.max_substep_s", "s", "largest physics substep", 1e-6, 0.1),
    _f("sim.stiffness_step_factor", "-", "substep <= factor / wheel-spin stiffness (both methods are stable to 2)", 0.0, 2.0, positive=True),
    _s("sim.integrator", "explicit Runge-Kutta: classical rk4 or two-stage heun", ("rk4", "heun")),
    _f("sim.stop_speed_mps", "m/s", "the run ends when the speed falls below this", 0.0, 5.0, positive=True),
    _f("sim.max_duration_s", "s", "hard limit on simulated time", 0.0, 3600.0, positive=True),
    _s("slip.target_mode", "slip target: fixed, the known surface's peak, or the estimated surface's peak",
       ("fixed", "surface_peak", "estimated_peak")),
    _f("slip.target_slip", "-", "fixed slip target lambda_ref", 0.0, 1.0, positive=True),
    _f("slip.kp_nm", "N m", "proportional gain K_p at the reference operating point, per unit slip", 0.0, 1e7),
    _f("slip.ki_nmps", "N m/s", "integral gain K_i at the reference operating point, per unit slip", 0.0, 1e9),
    _f("slip.kd_nms", "N m s", "derivative gain K_d at the reference operating point, per unit slip", 0.0, 1e5),
    _f("slip.derivative_filter_s", "s", "time constant of the derivative's low-pass", 0.0, 1.0, positive=True),
    _f("slip.gain_reference_speed_mps", "m/s", "speed of the reference operating point of the gains (0: no scheduling)", 0.0, 100.0),
    _f("slip.activation_speed_mps", "m/s", "v_on: below it, conventional braking", 0.0, 20.0),
    _f("slip.lateral_target_reduction", "-", "integrated: share of the friction-circle target s_x = sqrt(lambda*^2 - s_y^2) taken (0: the pure peak)", 0.0, 1.0),
    _f("slip.lateral_target_floor", "-", "integrated: the friction-circle target never drops below this share of lambda*", 0.0, 1.0),
    _f("slip.estimator_shared_lateral_accel_mps2", "m/s^2", "while |a_y| exceeds this, a front wheel uses the fit of the rear wheel on its side", 0.0, 100.0),
    _f("slip.estimator_max_lateral_slip", "-", "largest lateral slip the front tyres' force-ratio estimate gives", 0.0, 1.0, positive=True),
    _f("slip.yaw_moment_torque_rate_nmps", "N m/s", "integrated, split-mu: rate at which the allowed left/right torque difference builds up (yaw-moment build-up)", 0.0, 1e7, positive=True),
    _f("slip.max_side_difference_nm", "N m", "integrated, split-mu: largest left/right torque difference on the front axle", 0.0, 1e5),
    _f("slip.rear_side_difference_nm", "N m", "integrated, split-mu: largest left/right torque difference on the rear axle (0: select-low)", 0.0, 1e5),
    _f("slip.recovery_speed_mps", "m/s", "integrated, split-mu: below this speed the side differences shrink with the speed", 0.0, 100.0, positive=True),
    _f("slip.recovery_side_difference_nm", "N m", "integrated, split-mu: what the side differences shrink to at standstill", 0.0, 1e5),
    _f("slip.split_mu_ratio", "-", "integrated: a left/right torque ratio beyond this means split-mu", 1.0, 1e3),
    _s("slip.gain_schedule", "none; speed: gains with v / v_ref; speed_surface: the tuning rule's ratios kept at the "
       "estimated operating point (K_p ~ K_cr, T_i and T_d ~ P_cr of the linearised loop)",
       ("none", "speed", "speed_surface")),
    _f("slip.gain_schedule_max_scale", "-", "cap of the schedule: K_p <= this times (v / v_ref) K_p,ref (speed_surface), v / v_ref <= this (speed)", 1.0, 100.0),
    _f("slip.gain_reference_pole_per_s", "1/s", "wheel pole a = r_w^2 F_z dmu/dlambda / (I_w v) of the loop the gains were tuned on (0: at the friction peak)", -1e4, 1e4),
    _f("slip.peak_margin", "-", "peak modes: the target is lambda*(v) less this share of it", 0.0, 0.9),
    ParamSpec("slip.rate_limit_tracking", "bool", "", "the PID's integral follows the rate-limited command (back-calculation anti-windup)"),
    _f("slip.feedforward_gain", "-", "share of the estimated holding torque mu(lambda_ref) F_z r_w fed forward", 0.0, 1.5),
    ParamSpec("slip.estimator_grid_points", "int", "", "surface fit: number of C2 values on the logarithmic grid", 3, 1000),
    _f("slip.estimator_c2_min", "-", "surface fit: smallest Burckhardt C2 of the grid", 0.0, 1e4, positive=True),
    _f("slip.estimator_c2_max", "-", "surface fit: largest Burckhardt C2 of the grid", 0.0, 1e4, positive=True),
    _f("slip.estimator_speed_decay_spm", "s/m", "surface fit: Burckhardt C4 the fit assumes", 0.0, 1.0),
    _f("slip.estimator_memory_s", "s", "surface fit: time constant of the exponential forgetting", 0.0, 100.0, positive=True),
    _f("slip.estimator_min_slip", "-", "surface fit: samples below this slip are left out (too little information)", 0.0, 0.5),
    _f("slip.estimator_reset_error", "-", "surface fit: a sample this far (in mu) from the fitted curve restarts the fit", 0.0, 2.0, positive=True),
    _f("slip.estimator_min_samples", "-", "surface fit: weighted number of samples before a curve is used", 0.0, 1e6, positive=True),
    _f("slip.estimator_update_period_s", "s", "surface fit: period of the refit", 0.0, 1.0, positive=True),
    _f("slip.estimator_load_filter_s", "s", "normal-load estimate: lag on the measured a_x, a_y", 0.0, 1.0, positive=True),
    _f("slip.estimator_front_roll_share", "-", "normal-load estimate: front axle share of lateral load transfer", 0.0, 1.0),
    _s("slip.tune_surface", "abgs tune: bench surface (a name in surfaces)"),
    _f("slip.tune_speed_mps", "m/s", "abgs tune: constant wheel-centre speed of the roller bench", 0.0, 100.0, positive=True),
    _f("slip.tune_slip", "-", "abgs tune: operating slip of the bench (0: the surface's peak at that speed)", 0.0, 0.99),
    ParamSpec("slip.tune_wheel", "int", "", "abgs tune: bench wheel, 0 FL, 1 FR, 2 RL, 3 RR", 0, 3),
    _f("slip.tune_duration_s", "s", "abgs tune: simulated time of each bench trial", 0.0, 60.0, positive=True),
    _f("slip.tune_settle_s", "s", "abgs tune: start of each trial left out of the measurement", 0.0, 60.0),
    _f("slip.tune_disturbance_nm", "N m", "abgs tune zn: actuator torque offset that starts the oscillation", 0.0, 1e4, positive=True),
    _f("slip.tune_start_gain_nm", "N m", "abgs tune zn: first P gain tried, per unit slip", 0.0, 1e9, positive=True),
    _f("slip.tune_gain_factor", "-", "abgs tune zn: the P gain is raised by this factor until the loop oscillates", 1.0, 10.0, positive=True),
    _f("slip.tune_tolerance", "-", "abgs tune zn: relative width of the final K_cr bracket", 0.0, 0.5, positive=True),
    _f("slip.tune_relay_amplitude_nm", "N m", "abgs tune relay: relay amplitude d about the equilibrium torque", 0.0, 1e4, positive=True),
    _f("slip.tune_relay_hysteresis", "-", "abgs tune relay: hysteresis eps of the relay, in slip", 0.0, 0.1),
    _f("steering.kp", "rad/(rad/s)", "yaw-rate PID proportional gain", 0.0, 100.0),
    _f("steering.ki", "rad/rad", "yaw-rate PID integral gain", 0.0, 1000.0),
    _f("steering.kd", "rad s/(rad/s)", "yaw-rate PID derivative gain", 0.0, 10.0),
    _f("steering.course_weight", "-", "integral acts on heading (0) or course = heading + sideslip (1)", 0.0, 1.0),
    _f("steering.derivative_filter_s", "s", "low-pass of the derivative", 0.0, 1.0, positive=True),
    _f("steering.feedforward_gain", "-", "share of the split-mu yaw moment cancelled by feed-forward", 0.0, 2.0),
    _f("steering.front_cornering_stiffness_npr", "N/rad", "free-rolling cornering stiffness per front tyre the feed-forward assumes", 0.0, 1e7, positive=True),
    ParamSpec("steering.combined_slip_stiffness", "bool", "", "feed-forward with each braked front tyre's combined-slip stiffness k_y T / (r_w lambda) (false: the free-rolling one)"),
    _f("steering.min_stiffness_slip", "-", "slip floor of the braked-stiffness estimate", 0.0, 1.0, positive=True),
    _f("steering.stiffness_filter_s", "s", "low-pass on the front stiffness estimate", 0.0, 10.0, positive=True),
    _f("steering.min_speed_mps", "m/s", "no correction below this speed", 0.0, 20.0),
    _f("steering.max_correction_rad", "rad", "limit of |delta_correction|", 0.0, 1.0),
    _f("steering.max_rate_radps", "rad/s", "limit of the correction's rate", 0.0, 100.0, positive=True),
    _f("steering.assumed_mu", "-", "friction used to bound the yaw-rate reference mu g / v", 0.0, 2.0, positive=True),
)

SURFACE_SPECS: tuple[ParamSpec, ...] = (
    _f("c1", "-", "Burckhardt C1 (Eq. 26)", 0.0, 5.0, positive=True),
    _f("c2", "-", "Burckhardt C2 (Eq. 26)", 0.0, 1000.0, positive=True),
    _f("c3", "-", "Burckhardt C3 (Eq. 26)", 0.0, 5.0),
    _f("c4", "s/m", "Burckhardt C4, speed decay (Eq. 26)", 0.0, 1.0),
    _f("scale_to_peak", "-", "scale the curve so its peak at v = 0 is this (0: unscaled)", 0.0, 3.0),
)

SCENARIO_SPECS: tuple[ParamSpec, ...] = (
    _s("description", "one line for `abgs scenarios`"),
    _f("initial_speed_mps", "m/s", "V_0", 0.0, 100.0, positive=True),
    _f("brake_onset_s", "s", "start of the brake request ramp", 0.0, 100.0),
    _f("brake_ramp_s", "s", "duration of the ramp to the full request", 0.0, 10.0),
    _f("brake_request_nm", "N m", "driver's full request per wheel (0: no braking)", 0.0, 1e5),
    _f("turn_radius_m", "m", "steady-turn radius held by the driver (0: straight)", 0.0, 1e5),
    _s("surface_left", "surface under the left wheels"),
    _s("surface_right", "surface under the right wheels"),
    _s("surface_after", "surface beyond surface_change_x_m ('' for none)"),
    _f("surface_change_x_m", "m", "global X of the surface change", 0.0, 1e5),
    _f("bump_height_m", "m", "road step height (0: flat road)", -1.0, 1.0),
    _f("bump_position_m", "m", "global X of the road step", 0.0, 1e5),
    _s("suspension", "suspension model for this scenario ('' = the vehicle's)", ("", "quasi_static", "half_car")),
    _f("duration_s", "s", "simulated time when the car does not stop first", 0.0, 3600.0, positive=True),
)


# --------------------------------------------------------------------------- data
@dataclass(frozen=True)
class Vehicle:
    mass_kg: float
    unsprung_mass_front_kg: float
    unsprung_mass_rear_kg: float
    wheel_inertia_kgm2: float
    wheel_radius_m: float
    cg_to_front_axle_m: float
    cg_to_rear_axle_m: float
    cg_height_m: float
    track_width_m: float
    yaw_inertia_kgm2: float
    pitch_inertia_kgm2: float
    gravity_mps2: float
    steering_ratio: float
    drag_coefficient_ns2pm2: float
    rolling_resistance: float

    @property
    def wheelbase_m(self) -> float:
        return self.cg_to_front_axle_m + self.cg_to_rear_axle_m

    @property
    def sprung_mass_kg(self) -> float:
        return self.mass_kg - self.unsprung_mass_front_kg - self.unsprung_mass_rear_kg

    def wheel_positions(self) -> tuple[tuple[float, float], ...]:
        """(x_i, y_i) of FL, FR, RL, RR in base_link (x forward, y left)."""
        lf, lr, half = self.cg_to_front_axle_m, self.cg_to_rear_axle_m, self.track_width_m / 2
        return ((lf, half), (lf, -half), (-lr, half), (-lr, -half))


@dataclass(frozen=True)
class Tyre:
    lateral_model: str
    lateral_force_factor: float
    cornering_stiffness_front_npr: float
    cornering_stiffness_rear_npr: float
    min_slip_speed_mps: float


@dataclass(frozen=True)
class Suspension:
    model: str
    stiffness_front_npm: float
    stiffness_rear_npm: float
    damping_front_nspm: float
    damping_rear_nspm: float
    tyre_stiffness_front_npm: float
    tyre_stiffness_rear_npm: float
    load_transfer_filter_s: float
    front_roll_share: float


@dataclass(frozen=True)
class Actuator:
    time_constant_s: float
    rate_limit_nmps: float
    max_torque_nm: float


@dataclass(frozen=True)
class SimSettings:
    control_period_s: float
    max_substep_s: float
    stiffness_step_factor: float
    integrator: str
    stop_speed_mps: float
    max_duration_s: float


@dataclass(frozen=True)
class SlipControl:
    target_mode: str
    target_slip: float
    kp_nm: float
    ki_nmps: float
    kd_nms: float
    derivative_filter_s: float
    gain_reference_speed_mps: float
    activation_speed_mps: float
    lateral_target_reduction: float
    lateral_target_floor: float
    estimator_shared_lateral_accel_mps2: float
    estimator_max_lateral_slip: float
    yaw_moment_torque_rate_nmps: float
    max_side_difference_nm: float
    rear_side_difference_nm: float
    recovery_speed_mps: float
    recovery_side_difference_nm: float
    split_mu_ratio: float
    gain_schedule: str
    gain_schedule_max_scale: float
    gain_reference_pole_per_s: float
    peak_margin: float
    rate_limit_tracking: bool
    feedforward_gain: float
    estimator_grid_points: int
    estimator_c2_min: float
    estimator_c2_max: float
    estimator_speed_decay_spm: float
    estimator_memory_s: float
    estimator_min_slip: float
    estimator_reset_error: float
    estimator_min_samples: float
    estimator_update_period_s: float
    estimator_load_filter_s: float
    estimator_front_roll_share: float
    tune_surface: str
    tune_speed_mps: float
    tune_slip: float
    tune_wheel: int
    tune_duration_s: float
    tune_settle_s: float
    tune_disturbance_nm: float
    tune_start_gain_nm: float
    tune_gain_factor: float
    tune_tolerance: float
    tune_relay_amplitude_nm: float
    tune_relay_hysteresis: float


@dataclass(frozen=True)
class SteeringControl:
    kp: float
    ki: float
    kd: float
    course_weight: float
    derivative_filter_s: float
    feedforward_gain: float
    front_cornering_stiffness_npr: float
    combined_slip_stiffness: bool
    min_stiffness_slip: float
    stiffness_filter_s: float
    min_speed_mps: float
    max_correction_rad: float
    max_rate_radps: float
    assumed_mu: float


@dataclass(frozen=True)
class SurfaceParams:
    name: str
    c1: float
    c2: float
    c3: float
    c4: float
    scale_to_peak: float


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    initial_speed_mps: float
    brake_onset_s: float
    brake_ramp_s: float
    brake_request_nm: float
    turn_radius_m: float
    surface_left: str
    surface_right: str
    surface_after: str
    surface_change_x_m: float
    bump_height_m: float
    bump_position_m: float
    suspension: str
    duration_s: float

    @property
    def brakes(self) -> bool:
        return self.brake_request_nm > 0.0

    @property
    def straight(self) -> bool:
        return self.turn_radius_m == 0.0


@dataclass(frozen=True)
class Config:
    """The resolved, validated configuration of one run."""

    vehicle: Vehicle
    tyre: Tyre
    suspension: Suspension
    actuator: Actuator
    sim: SimSettings
    slip: SlipControl
    steering: SteeringControl
    surfaces: Mapping[str, SurfaceParams]
    scenarios: Mapping[str, Scenario]
    flat: Mapping[str, Any] = field(repr=False, compare=False, default_factory=dict)

    def sha256(self) -> str:
        """Digest of the resolved parameters (metrics.json ``parameters_sha256``)."""
        text = json.dumps(dict(sorted(self.flat.items())), sort_keys=True, default=repr)
        return hashlib.sha256(text.encode()).hexdigest()

    def scenario(self, name: str) -> Scenario:
        if name not in self.scenarios:
            raise ConfigError("scenario", f"unknown scenario {name!r}; allowed: "
                              + ", ".join(sorted(self.scenarios)))
        return self.scenarios[name]


# ---------------------------------------------------------------------- loading
def default_config_dir() -> Path:
    """config/ of this source tree, or share/abgs_ros/config of an installed package."""
    here = Path(__file__).resolve().parents[2] / "config"
    if (here / CONFIG_FILES[0]).is_file():
        return here
    try:  # installed by colcon: share/abgs_ros/config
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory("abgs_ros")) / "config"
    except Exception:  # noqa: BLE001 - ament_index absent or package not installed
        return here


def default_config_files() -> list[Path]:
    directory = Path(os.environ.get("ABGS_CONFIG_DIR", default_config_dir()))
    return [directory / name for name in CONFIG_FILES]


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested dicts to dotted keys, as ROS 2 does with parameter files."""
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        dotted = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, dotted + "."))
        else:
            flat[dotted] = value
        if len(flat) > MAX_PARAMETERS:  # stop alias expansion before it eats the memory
            raise ConfigError("", f"more than {MAX_PARAMETERS} parameters")
    return flat


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader, plus the floats of YAML 1.2 (and of rcl's parameter parser)
    that YAML 1.1 reads as strings: 1e3, 1E3, 1.0e3."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?$"),
    list("-+0123456789."))


def _yaml_load(text: str) -> Any:
    return yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass


def _one_line(text: Any) -> str:
    return " ".join(str(text).split())


def _read_text(path: Path) -> str:
    """The file's text; a directory, a huge file or non-UTF-8 bytes is a ConfigError."""
    limit = MAX_PARAMETER_FILE_BYTES
    try:
        info = path.stat()
        if stat.S_ISDIR(info.st_mode):
            raise ConfigError(str(path), "is a directory, not a parameter file")
        if info.st_size > limit:
            raise ConfigError(str(path), f"{info.st_size} bytes; a parameter file may have at "
                                         f"most {limit} bytes (1 MiB)")
        with open(path, "rb") as fh:
            data = fh.read(limit + 1)  # a pipe or device has no size to check
    except OSError as exc:
        raise ConfigError(str(path), f"cannot read parameter file ({exc.strerror})") from None
    if len(data) > limit:
        raise ConfigError(str(path), f"a parameter file may have at most {limit} bytes (1 MiB)")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(str(path), f"not UTF-8 text (byte {exc.start}: "
                                     f"{data[exc.start:exc.start + 1]!r})") from None


def read_parameter_file(path: Path) -> dict[str, Any]:
    """Read a ROS 2 parameter file; merge every node section's ``ros__parameters``."""
    path = Path(path)
    text = _read_text(path)
    try:
        document = _yaml_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or getattr(exc, "reason", None) or exc
        raise ConfigError(str(path), f"malformed YAML{where}: {_one_line(problem)}") from None
    except RecursionError:
        raise ConfigError(str(path), "malformed YAML: nested too deeply") from None
    if document is None:
        return {}
    if not isinstance(document, Mapping):
        raise ConfigError(str(path), "a parameter file must map node names to {ros__parameters: ...}")
    flat: dict[str, Any] = {}
    for node, section in document.items():
        if not isinstance(section, Mapping) or "ros__parameters" not in section:
            raise ConfigError(f"{path}:{node}", "expected a 'ros__parameters' mapping under each node name")
        params = section["ros__parameters"]
        if not isinstance(params, Mapping):
            raise ConfigError(f"{path}:{node}.ros__parameters", "expected a mapping")
        try:
            flat.update(flatten(params))
        except RecursionError:  # aliases can nest a mapping in itself
            raise ConfigError(str(path), "parameters nested too deeply") from None
        except ConfigError as exc:
            raise ConfigError(str(path), exc.message) from None
    return flat


def parse_override(text: str) -> tuple[str, Any]:
    """``key=value`` from ``--set``; the value is read as YAML (numbers, true/false, strings)."""
    if "=" not in text:
        raise ConfigError(text, "--set takes key=value, e.g. vehicle.mass_kg=1600")
    key, raw = text.split("=", 1)
    key = key.strip()
    if not key:
        raise ConfigError(text, "--set takes key=value with a key, e.g. vehicle.mass_kg=1600")
    try:
        value = _yaml_load(raw) if raw.strip() else ""
    except (yaml.YAMLError, RecursionError):
        value = raw
    return key, value


def spec_for(key: str, surfaces: Iterable[str] = (), scenarios: Iterable[str] = ()) -> ParamSpec | None:
    """The spec of a dotted key (fixed, ``surfaces.NAME.x`` or ``scenarios.NAME.x``)."""
    for spec in FIXED_SPECS:
        if spec.key == key:
            return spec
    parts = key.split(".")
    if len(parts) == 3 and parts[0] in ("surfaces", "scenarios"):
        table = SURFACE_SPECS if parts[0] == "surfaces" else SCENARIO_SPECS
        for spec in table:
            if spec.key == parts[2]:
                return dataclasses.replace(spec, key=key)
    return None


def load_flat(files: Iterable[Path] | None = None, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """config/*.yaml, then each of ``files`` on top (later files win), then ``overrides``."""
    flat: dict[str, Any] = {}
    for path in [*default_config_files(), *(files or [])]:
        flat.update(read_parameter_file(Path(path)))
    for key, value in (overrides or {}).items():
        if key not in flat and spec_for(key) is None:
            raise ConfigError(key, "unknown parameter; see config/*.yaml for the keys")
        flat[key] = value
    return flat


def load_config(files: Iterable[Path] | None = None, overrides: Mapping[str, Any] | None = None,
                flat: Mapping[str, Any] | None = None) -> Config:
    """Load, merge and validate.  Raises ConfigError on the first problem."""
    if flat is None:
        flat = load_flat(files, overrides)
    flat = dict(flat)
    # scenario selection and mode travel with node parameters; they are not physics
    for extra in ("run.scenario", "run.mode", "run.surface_known", "use_sim_time"):
        flat.pop(extra, None)
    checked: dict[str, Any] = {}
    surface_names = sorted({k.split(".")[1] for k in flat if k.startswith("surfaces.") and k.count(".") == 2})
    scenario_names = sorted({k.split(".")[1] for k in flat if k.startswith("scenarios.") and k.count(".") == 2})
    for key, value in flat.items():
        spec = spec_for(key)
        if spec is None:
            raise ConfigError(key, "unknown parameter; see config/*.yaml for the keys")
        checked[key] = spec.check(value)

    def section(cls, prefix):
        values = {}
        for f in dataclasses.fields(cls):
            key = f"{prefix}.{f.name}"
            if key not in checked:
                raise ConfigError(key, "missing; every parameter needs a value in config/")
            values[f.name] = checked[key]
        return cls(**values)

    def table(cls, prefix, names):
        items = {}
        for name in names:
            values = {"name": name}
            for f in dataclasses.fields(cls):
                if f.name == "name":
                    continue
                key = f"{prefix}.{name}.{f.name}"
                if key not in checked:
                    raise ConfigError(key, "missing")
                values[f.name] = checked[key]
            items[name] = cls(**values)
        return items

    surfaces = table(SurfaceParams, "surfaces", surface_names)
    scenarios = table(Scenario, "scenarios", scenario_names)
    for sc in scenarios.values():
        for which in ("surface_left", "surface_right", "surface_after"):
            name = getattr(sc, which)
            if which == "surface_after" and name == "":
                continue
            if name not in surfaces:
                raise ConfigError(f"scenarios.{sc.name}.{which}",
                                  f"unknown surface {name!r}; allowed: {', '.join(surface_names)}")
    config = Config(
        vehicle=section(Vehicle, "vehicle"), tyre=section(Tyre, "tyre"),
        suspension=section(Suspension, "suspension"), actuator=section(Actuator, "actuator"),
        sim=section(SimSettings, "sim"), slip=section(SlipControl, "slip"),
        steering=section(SteeringControl, "steering"), surfaces=surfaces, scenarios=scenarios,
        flat=checked)
    v = config.vehicle
    if v.sprung_mass_kg <= 0:
        raise ConfigError("vehicle.mass_kg", "must exceed the two unsprung masses together")
    if config.sim.max_substep_s > config.sim.control_period_s:
        raise ConfigError("sim.max_substep_s", "must not exceed sim.control_period_s")
    for sc in config.scenarios.values():
        # braking that starts when the run is over has nothing to measure
        if sc.brakes and sc.brake_onset_s >= sc.duration_s:
            raise ConfigError(f"scenarios.{sc.name}.brake_onset_s",
                              f"{sc.brake_onset_s:g} s; allowed: before the scenario's "
                              f"duration_s ({sc.duration_s:g} s)")
    return config


def parameter_file(config: Config, run: Mapping[str, Any]) -> dict:
    """A ROS 2 parameter-file mapping (``/**: ros__parameters``) that reproduces this
    configuration and these run values on every node; nested as config/*.yaml is."""
    params: dict[str, Any] = {"use_sim_time": True}
    for key, value in {**config.flat, **run}.items():
        branch = params
        *parents, leaf = key.split(".")
        for part in parents:
            branch = branch.setdefault(part, {})
        branch[leaf] = value
    return {"/**": {"ros__parameters": params}}
