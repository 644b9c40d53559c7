"""The validated configuration as data: one frozen dataclass per section of the
parameter files (``vehicle``, ``tyre``, ``suspension``, ``actuator``, ``sim``, ``slip``,
``steering``), one per surface and per scenario, and :class:`Config`, which holds them all.

A field's name is its key's last part (``Vehicle.mass_kg`` is ``vehicle.mass_kg``):
:func:`.params.load_config` fills the fields from the checked keys by that rule, so a
new parameter needs a spec (:mod:`.schema_plant`, :mod:`.schema_control`), a field here
and a value in ``config/*.yaml``.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from .schema import ConfigError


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
    load_sensitivity: bool
    nominal_load_n: float
    stiffness_peak_load_ratio: float
    friction_load_slope: float
    relaxation_length_x_m: float
    relaxation_length_y_m: float
    relaxation_fade_speed_mps: float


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
    front_compliance_steer_radpn: float
    compliance_steer_lag_s: float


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
    turn_settling: str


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
    wheel_speed_filter_alpha: float
    wheel_speed_filter_beta: float
    sensor_delay_teeth: float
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
    estimator_reset_filter_s: float
    estimator_min_speed_mps: float
    peak_confirm_slip: float
    min_peak_slip: float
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
    delay_compensation: bool
    rear_cornering_stiffness_npr: float
    relaxation_length_m: float


@dataclass(frozen=True)
class Sensing:
    """The car's sensors (model/sensors.py, config/sensors.yaml)."""

    model: str
    seed: int
    ground_speed_sensor: bool
    ground_speed_noise_mps: float
    tone_wheel_teeth: int
    tone_wheel_jitter_s: float
    tone_wheel_timeout_s: float
    imu_rate_hz: float
    imu_bandwidth_hz: float
    imu_accel_noise_mps2: float
    imu_accel_bias_std_mps2: float
    imu_accel_bias_x_mps2: float
    imu_accel_bias_y_mps2: float
    imu_gyro_noise_rps: float
    imu_gyro_bias_std_rps: float
    imu_gyro_bias_rps: float
    steering_resolution_deg: float
    steering_noise_deg: float

    @property
    def realistic(self) -> bool:
        """Tone wheels, a noisy IMU and no exact speed: what the controllers' sensor
        handling (wheel-speed tracker, delay-aware gains, delay compensation) is for."""
        return self.model == "realistic"


@dataclass(frozen=True)
class SpeedEstimation:
    """The reference-speed estimator (control/speed_estimator.py)."""

    brake_threshold_nm: float
    release_hold_s: float
    speed_prior_mps: float
    speed_process_noise_mps: float
    wheel_distance_noise_m: float
    accel_bias_prior_mps2: float
    accel_bias_drift_mps2: float
    max_accel_bias_mps2: float
    gyro_bias_time_constant_s: float
    max_gyro_bias_rps: float
    wheel_filter_s: float
    wheel_rise_filter_s: float
    wheel_rise_gain_per_s: float
    wheel_rise_margin: float
    imu_delay_s: float
    standstill_accel_mps2: float
    standstill_time_s: float
    lateral_bias_time_constant_s: float
    reference_accel_tolerance_mps2: float
    lateral_model_time_constant_s: float
    rear_cornering_stiffness_per_load: float
    min_speed_mps: float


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
    sensing: Sensing
    speed_estimator: SpeedEstimation
    surfaces: Mapping[str, SurfaceParams]
    scenarios: Mapping[str, Scenario]
    flat: Mapping[str, Any] = field(repr=False, compare=False, default_factory=dict)

    def sha256(self) -> str:
        """Digest of the resolved parameters (metrics.json ``parameters_sha256``)."""
        text = json.dumps(dict(sorted(self.flat.items())), sort_keys=True, default=repr)
        return hashlib.sha256(text.encode()).hexdigest()

    def scenario(self, name: str) -> Scenario:
        if name not in self.scenarios:
            raise ConfigError(
                "scenario",
                f"unknown scenario {name!r}; allowed: " + ", ".join(sorted(self.scenarios)),
            )
        return self.scenarios[name]
