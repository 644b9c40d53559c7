"""The schema of the plant's parameters: vehicle, tyre, suspension, brake actuator,
simulation settings, and the per-name tables of ``surfaces.NAME.*`` and ``scenarios.NAME.*``.

Every entry is a :class:`~.schema.ParamSpec` (type, range, unit, description); the values
are in ``config/vehicle.yaml``, ``config/surfaces.yaml`` and ``config/scenarios.yaml``.
The ranges are physical plausibility bounds, wide enough for any car.  The controllers'
parameters are in :mod:`.schema_control`.
"""

from __future__ import annotations

from .schema import ParamSpec, positive, real, string

VEHICLE_SPECS: tuple[ParamSpec, ...] = (
    positive("vehicle.mass_kg", "kg", "vehicle mass m (Table 4)", 50000.0),
    positive(
        "vehicle.unsprung_mass_front_kg", "kg", "front axle unsprung mass m_uf (Table 4)", 5000.0
    ),
    positive(
        "vehicle.unsprung_mass_rear_kg", "kg", "rear axle unsprung mass m_ur (Table 4)", 5000.0
    ),
    positive(
        "vehicle.wheel_inertia_kgm2",
        "kg m^2",
        "wheel spin inertia I_w, each wheel (Table 4)",
        100.0,
    ),
    positive("vehicle.wheel_radius_m", "m", "wheel rolling radius r_w (Table 4)", 2.0),
    positive("vehicle.cg_to_front_axle_m", "m", "CG to front axle l_f (Table 4)", 10.0),
    positive("vehicle.cg_to_rear_axle_m", "m", "CG to rear axle l_r (Table 4)", 10.0),
    real("vehicle.cg_height_m", "m", "CG height h", 0.0, 5.0),
    positive("vehicle.track_width_m", "m", "track width t_w", 5.0),
    positive("vehicle.yaw_inertia_kgm2", "kg m^2", "yaw inertia I_zz", 1e6),
    positive("vehicle.pitch_inertia_kgm2", "kg m^2", "sprung-mass pitch inertia I_yy", 1e6),
    positive("vehicle.gravity_mps2", "m/s^2", "gravity g (Table 4)", 100.0),
    positive("vehicle.steering_ratio", "-", "steering-wheel angle / road-wheel angle i_s", 100.0),
    real(
        "vehicle.drag_coefficient_ns2pm2",
        "N s^2/m^2",
        "aerodynamic drag F = c v^2 (paper: 0)",
        0.0,
        10.0,
    ),
    real(
        "vehicle.rolling_resistance", "-", "rolling resistance coefficient f_r (paper: 0)", 0.0, 0.1
    ),
)


TYRE_SPECS: tuple[ParamSpec, ...] = (
    string(
        "tyre.lateral_model",
        "combined slip (docs/model.md section 3) or the paper's linear Eq. 4",
        ("combined", "linear"),
    ),
    positive(
        "tyre.lateral_force_factor", "-", "k_y, lateral share of the combined-slip force", 1.0
    ),
    positive(
        "tyre.cornering_stiffness_front_npr", "N/rad", "C_af per tyre, linear model (Eq. 4)", 1e7
    ),
    positive(
        "tyre.cornering_stiffness_rear_npr", "N/rad", "C_ar per tyre, linear model (Eq. 4)", 1e7
    ),
    positive("tyre.min_slip_speed_mps", "m/s", "v_eps, floor of the slip denominator", 5.0),
    ParamSpec(
        "tyre.load_sensitivity",
        "bool",
        "",
        "combined slip: cornering stiffness and lateral friction degressive in load (section 3.2)",
    ),
    real("tyre.nominal_load_n", "N", "F_z0, nominal load of the load sensitivity", 500.0, 20000.0),
    real(
        "tyre.stiffness_peak_load_ratio",
        "-",
        "p_ky2: the cornering stiffness peaks at F_z = p_ky2 F_z0 (Pacejka)",
        0.5,
        10.0,
    ),
    real(
        "tyre.friction_load_slope",
        "-",
        "p_dy2: lateral peak friction factor 1 + p_dy2 (F_z - F_z0) / F_z0 (Pacejka)",
        -0.5,
        0.0,
    ),
    real(
        "tyre.relaxation_length_x_m",
        "m",
        "sigma_x, longitudinal relaxation length of the combined-slip tyre (0: none)",
        0.0,
        3.0,
    ),
    real(
        "tyre.relaxation_length_y_m",
        "m",
        "sigma_y, lateral relaxation length of the combined-slip tyre (0: none)",
        0.0,
        3.0,
    ),
    real(
        "tyre.relaxation_fade_speed_mps",
        "m/s",
        "v_low: below it the relaxed force blends into the instantaneous one (0: never)",
        0.0,
        30.0,
    ),
)


SUSPENSION_SPECS: tuple[ParamSpec, ...] = (
    string(
        "suspension.model",
        "quasi_static load transfer (Eq. 25) or half_car (Eq. 18-20)",
        ("quasi_static", "half_car"),
    ),
    positive("suspension.stiffness_front_npm", "N/m", "K_sf per axle", 1e8),
    positive("suspension.stiffness_rear_npm", "N/m", "K_sr per axle", 1e8),
    real("suspension.damping_front_nspm", "N s/m", "C_sf per axle", 0.0, 1e7),
    real("suspension.damping_rear_nspm", "N s/m", "C_sr per axle", 0.0, 1e7),
    positive("suspension.tyre_stiffness_front_npm", "N/m", "K_tf per axle", 1e9),
    positive("suspension.tyre_stiffness_rear_npm", "N/m", "K_tr per axle", 1e9),
    positive(
        "suspension.load_transfer_filter_s",
        "s",
        "first-order lag on a_x, a_y feeding load transfer",
        1.0,
    ),
    real("suspension.front_roll_share", "-", "front axle share of lateral load transfer", 0.0, 1.0),
    real(
        "suspension.front_compliance_steer_radpn",
        "rad/N",
        "c_f, front road-wheel angle lost per N of front axle lateral force (0: rigid)",
        0.0,
        1e-4,
    ),
    positive(
        "suspension.compliance_steer_lag_s",
        "s",
        "tau_c, first-order lag of the compliance steer behind the force",
        1.0,
    ),
)


ACTUATOR_SPECS: tuple[ParamSpec, ...] = (
    positive("actuator.time_constant_s", "s", "brake actuator first-order lag tau_b", 1.0),
    positive("actuator.rate_limit_nmps", "N m/s", "brake torque rate limit dT_max", 1e7),
    positive("actuator.max_torque_nm", "N m", "brake torque saturation T_b", 1e5),
)


SIM_SPECS: tuple[ParamSpec, ...] = (
    real("sim.control_period_s", "s", "lockstep control period", 1e-5, 0.1),
    real("sim.max_substep_s", "s", "largest physics substep", 1e-6, 0.1),
    positive(
        "sim.stiffness_step_factor",
        "-",
        "substep <= factor / wheel-spin stiffness (both methods are stable to 2)",
        2.0,
    ),
    string(
        "sim.integrator", "explicit Runge-Kutta: classical rk4 or two-stage heun", ("rk4", "heun")
    ),
    positive("sim.stop_speed_mps", "m/s", "the run ends when the speed falls below this", 5.0),
    positive("sim.max_duration_s", "s", "hard limit on simulated time", 3600.0),
    string(
        "sim.turn_settling",
        "how a turn reaches its steady state before t = 0: speed held at V_0, or coasting",
        ("hold_speed", "coast"),
    ),
)


#: every fixed plant key (the loader looks keys up in this and the controllers' table)
PLANT_SPECS: tuple[ParamSpec, ...] = (
    *VEHICLE_SPECS,
    *TYRE_SPECS,
    *SUSPENSION_SPECS,
    *ACTUATOR_SPECS,
    *SIM_SPECS,
)

# the keys below are relative: surfaces.NAME.c1, scenarios.NAME.initial_speed_mps
SURFACE_SPECS: tuple[ParamSpec, ...] = (
    positive("c1", "-", "Burckhardt C1 (Eq. 26)", 5.0),
    positive("c2", "-", "Burckhardt C2 (Eq. 26)", 1000.0),
    real("c3", "-", "Burckhardt C3 (Eq. 26)", 0.0, 5.0),
    real("c4", "s/m", "Burckhardt C4, speed decay (Eq. 26)", 0.0, 1.0),
    real(
        "scale_to_peak", "-", "scale the curve so its peak at v = 0 is this (0: unscaled)", 0.0, 3.0
    ),
)


SCENARIO_SPECS: tuple[ParamSpec, ...] = (
    string("description", "one line for `abgs scenarios`"),
    positive("initial_speed_mps", "m/s", "V_0", 100.0),
    real("brake_onset_s", "s", "start of the brake request ramp", 0.0, 100.0),
    real("brake_ramp_s", "s", "duration of the ramp to the full request", 0.0, 10.0),
    real("brake_request_nm", "N m", "driver's full request per wheel (0: no braking)", 0.0, 1e5),
    real("turn_radius_m", "m", "steady-turn radius held by the driver (0: straight)", 0.0, 1e5),
    string("surface_left", "surface under the left wheels"),
    string("surface_right", "surface under the right wheels"),
    string("surface_after", "surface beyond surface_change_x_m ('' for none)"),
    real("surface_change_x_m", "m", "global X of the surface change", 0.0, 1e5),
    real("bump_height_m", "m", "road step height (0: flat road)", -1.0, 1.0),
    real("bump_position_m", "m", "global X of the road step", 0.0, 1e5),
    string(
        "suspension",
        "suspension model for this scenario ('' = the vehicle's)",
        ("", "quasi_static", "half_car"),
    ),
    positive("duration_s", "s", "simulated time when the car does not stop first", 3600.0),
)
