"""The schema of the controllers' parameters: the wheel-slip controller and its surface
estimator and tuning bench (``slip.*``), and the steering correction (``steering.*``).

Every entry is a :class:`~.schema.ParamSpec` (type, range, unit, description); the values
are in ``config/controllers.yaml``.  The plant's parameters are in :mod:`.schema_plant`.
"""

from __future__ import annotations

from .schema import ParamSpec, positive, real, string

SLIP_SPECS: tuple[ParamSpec, ...] = (
    string(
        "slip.target_mode",
        "slip target: fixed, the known surface's peak, or the estimated surface's peak",
        ("fixed", "surface_peak", "estimated_peak"),
    ),
    positive("slip.target_slip", "-", "fixed slip target lambda_ref", 1.0),
    real(
        "slip.kp_nm",
        "N m",
        "proportional gain K_p at the reference operating point, per unit slip",
        0.0,
        1e7,
    ),
    real(
        "slip.ki_nmps",
        "N m/s",
        "integral gain K_i at the reference operating point, per unit slip",
        0.0,
        1e9,
    ),
    real(
        "slip.kd_nms",
        "N m s",
        "derivative gain K_d at the reference operating point, per unit slip",
        0.0,
        1e5,
    ),
    positive("slip.derivative_filter_s", "s", "time constant of the derivative's low-pass", 1.0),
    real(
        "slip.gain_reference_speed_mps",
        "m/s",
        "speed of the reference operating point of the gains (0: no scheduling)",
        0.0,
        100.0,
    ),
    real("slip.activation_speed_mps", "m/s", "v_on: below it, conventional braking", 0.0, 20.0),
    real(
        "slip.wheel_speed_filter_alpha",
        "-",
        "tone-wheel tracker: share of a new reading's error taken into the speed",
        0.0,
        1.0,
    ),
    real(
        "slip.wheel_speed_filter_beta",
        "-",
        "tone-wheel tracker: share of it taken into the wheel acceleration",
        0.0,
        2.0,
    ),
    real(
        "slip.sensor_delay_teeth",
        "-",
        "delay of the wheel speed the slip loop sees, in tooth intervals (gain schedule)",
        0.0,
        10.0,
    ),
    real(
        "slip.lateral_target_reduction",
        "-",
        "integrated: share of the friction-circle target s_x = sqrt(lambda*^2 - s_y^2) taken "
        "(0: the pure peak)",
        0.0,
        1.0,
    ),
    real(
        "slip.lateral_target_floor",
        "-",
        "integrated: the friction-circle target never drops below this share of lambda*",
        0.0,
        1.0,
    ),
    real(
        "slip.estimator_shared_lateral_accel_mps2",
        "m/s^2",
        "while |a_y| exceeds this, a front wheel uses the fit of the rear wheel on its side",
        0.0,
        100.0,
    ),
    positive(
        "slip.estimator_max_lateral_slip",
        "-",
        "largest lateral slip the front tyres' force-ratio estimate gives",
        1.0,
    ),
    positive(
        "slip.yaw_moment_torque_rate_nmps",
        "N m/s",
        "integrated, split-mu: rate at which the allowed left/right torque difference builds up "
        "(yaw-moment build-up)",
        1e7,
    ),
    real(
        "slip.max_side_difference_nm",
        "N m",
        "integrated, split-mu: largest left/right torque difference on the front axle",
        0.0,
        1e5,
    ),
    real(
        "slip.rear_side_difference_nm",
        "N m",
        "integrated, split-mu: largest left/right torque difference on the rear axle "
        "(0: select-low)",
        0.0,
        1e5,
    ),
    positive(
        "slip.recovery_speed_mps",
        "m/s",
        "integrated, split-mu: below this speed the side differences shrink with the speed",
        100.0,
    ),
    real(
        "slip.recovery_side_difference_nm",
        "N m",
        "integrated, split-mu: what the side differences shrink to at standstill",
        0.0,
        1e5,
    ),
    real(
        "slip.split_mu_ratio",
        "-",
        "integrated: a left/right torque ratio beyond this means split-mu",
        1.0,
        1e3,
    ),
    string(
        "slip.gain_schedule",
        "none; speed: gains with v / v_ref; speed_surface: the tuning rule's ratios kept at the "
        "estimated operating point (K_p ~ K_cr, T_i and T_d ~ P_cr of the linearised loop)",
        ("none", "speed", "speed_surface"),
    ),
    real(
        "slip.gain_schedule_max_scale",
        "-",
        "cap of the schedule: K_p <= this times (v / v_ref) K_p,ref (speed_surface), "
        "v / v_ref <= this (speed)",
        1.0,
        100.0,
    ),
    real(
        "slip.gain_reference_pole_per_s",
        "1/s",
        "wheel pole a = r_w^2 F_z dmu/dlambda / (I_w v) of the loop the gains were tuned on "
        "(0: at the friction peak)",
        -1e4,
        1e4,
    ),
    real(
        "slip.peak_margin",
        "-",
        "peak modes: the target is lambda*(v) less this share of it",
        0.0,
        0.9,
    ),
    ParamSpec(
        "slip.rate_limit_tracking",
        "bool",
        "",
        "the PID's integral follows the rate-limited command (back-calculation anti-windup)",
    ),
    real(
        "slip.feedforward_gain",
        "-",
        "share of the estimated holding torque mu(lambda_ref) F_z r_w fed forward",
        0.0,
        1.5,
    ),
    ParamSpec(
        "slip.estimator_grid_points",
        "int",
        "",
        "surface fit: number of C2 values on the logarithmic grid",
        3,
        1000,
    ),
    positive("slip.estimator_c2_min", "-", "surface fit: smallest Burckhardt C2 of the grid", 1e4),
    positive("slip.estimator_c2_max", "-", "surface fit: largest Burckhardt C2 of the grid", 1e4),
    real(
        "slip.estimator_speed_decay_spm",
        "s/m",
        "surface fit: Burckhardt C4 the fit assumes",
        0.0,
        1.0,
    ),
    positive(
        "slip.estimator_memory_s",
        "s",
        "surface fit: time constant of the exponential forgetting",
        100.0,
    ),
    real(
        "slip.estimator_min_slip",
        "-",
        "surface fit: samples below this slip are left out (too little information)",
        0.0,
        0.5,
    ),
    positive(
        "slip.peak_confirm_slip",
        "-",
        "surface fit, tone wheels: a fit steers the target only once the wheel's slip has "
        "reached its peak and at least this (or the fixed target)",
        1.0,
    ),
    real(
        "slip.min_peak_slip",
        "-",
        "surface fit, tone wheels: the slip target (and the fitted peak it comes from) is at "
        "least this",
        0.0,
        0.5,
    ),
    positive(
        "slip.estimator_reset_error",
        "-",
        "surface fit: a sample this far (in mu) from the fitted curve restarts the fit",
        2.0,
    ),
    real(
        "slip.estimator_reset_filter_s",
        "s",
        "surface fit, tone wheels: time constant of the reset test's residual low-pass",
        0.0,
        1.0,
    ),
    real(
        "slip.estimator_min_speed_mps",
        "m/s",
        "surface fit, tone wheels: below this wheel speed the fit is held",
        0.0,
        30.0,
    ),
    positive(
        "slip.estimator_min_samples",
        "-",
        "surface fit: weighted number of samples before a curve is used",
        1e6,
    ),
    positive("slip.estimator_update_period_s", "s", "surface fit: period of the refit", 1.0),
    positive(
        "slip.estimator_load_filter_s",
        "s",
        "normal-load estimate: lag on the measured a_x, a_y",
        1.0,
    ),
    real(
        "slip.estimator_front_roll_share",
        "-",
        "normal-load estimate: front axle share of lateral load transfer",
        0.0,
        1.0,
    ),
    string("slip.tune_surface", "abgs tune: bench surface (a name in surfaces)"),
    positive(
        "slip.tune_speed_mps",
        "m/s",
        "abgs tune: constant wheel-centre speed of the roller bench",
        100.0,
    ),
    real(
        "slip.tune_slip",
        "-",
        "abgs tune: operating slip of the bench (0: the surface's peak at that speed)",
        0.0,
        0.99,
    ),
    ParamSpec("slip.tune_wheel", "int", "", "abgs tune: bench wheel, 0 FL, 1 FR, 2 RL, 3 RR", 0, 3),
    positive("slip.tune_duration_s", "s", "abgs tune: simulated time of each bench trial", 60.0),
    real(
        "slip.tune_settle_s",
        "s",
        "abgs tune: start of each trial left out of the measurement",
        0.0,
        60.0,
    ),
    positive(
        "slip.tune_disturbance_nm",
        "N m",
        "abgs tune zn: actuator torque offset that starts the oscillation",
        1e4,
    ),
    positive(
        "slip.tune_start_gain_nm", "N m", "abgs tune zn: first P gain tried, per unit slip", 1e9
    ),
    real(
        "slip.tune_gain_factor",
        "-",
        "abgs tune zn: the P gain is raised by this factor until the loop oscillates",
        1.0,
        10.0,
        positive=True,
    ),
    positive(
        "slip.tune_tolerance", "-", "abgs tune zn: relative width of the final K_cr bracket", 0.5
    ),
    positive(
        "slip.tune_relay_amplitude_nm",
        "N m",
        "abgs tune relay: relay amplitude d about the equilibrium torque",
        1e4,
    ),
    real(
        "slip.tune_relay_hysteresis",
        "-",
        "abgs tune relay: hysteresis eps of the relay, in slip",
        0.0,
        0.1,
    ),
)


STEERING_SPECS: tuple[ParamSpec, ...] = (
    real("steering.kp", "rad/(rad/s)", "yaw-rate PID proportional gain", 0.0, 100.0),
    real("steering.ki", "rad/rad", "yaw-rate PID integral gain", 0.0, 1000.0),
    real("steering.kd", "rad s/(rad/s)", "yaw-rate PID derivative gain", 0.0, 10.0),
    real(
        "steering.course_weight",
        "-",
        "integral acts on heading (0) or course = heading + sideslip (1)",
        0.0,
        1.0,
    ),
    positive("steering.derivative_filter_s", "s", "low-pass of the derivative", 1.0),
    real(
        "steering.feedforward_gain",
        "-",
        "share of the split-mu yaw moment cancelled by feed-forward",
        0.0,
        2.0,
    ),
    positive(
        "steering.front_cornering_stiffness_npr",
        "N/rad",
        "free-rolling cornering stiffness per front tyre the feed-forward assumes",
        1e7,
    ),
    ParamSpec(
        "steering.combined_slip_stiffness",
        "bool",
        "",
        "feed-forward with each braked front tyre's combined-slip stiffness k_y T / (r_w lambda) "
        "(false: the free-rolling one)",
    ),
    positive(
        "steering.min_stiffness_slip", "-", "slip floor of the braked-stiffness estimate", 1.0
    ),
    positive("steering.stiffness_filter_s", "s", "low-pass on the front stiffness estimate", 10.0),
    real("steering.min_speed_mps", "m/s", "no correction below this speed", 0.0, 20.0),
    real("steering.max_correction_rad", "rad", "limit of |delta_correction|", 0.0, 1.0),
    positive("steering.max_rate_radps", "rad/s", "limit of the correction's rate", 100.0),
    positive(
        "steering.assumed_mu", "-", "friction used to bound the yaw-rate reference mu g / v", 2.0
    ),
    ParamSpec(
        "steering.delay_compensation",
        "bool",
        "",
        "no ground-speed sensor: predict the yaw rate and v_y over the IMU's delay with a "
        "single-track model of the commands",
    ),
    positive(
        "steering.rear_cornering_stiffness_npr",
        "N/rad",
        "cornering stiffness per rear tyre of the delay compensation's model",
        1e7,
    ),
    real(
        "steering.relaxation_length_m",
        "m",
        "lateral relaxation length of the delay compensation's model (0: none)",
        0.0,
        5.0,
    ),
)

#: every fixed controller key
CONTROL_SPECS: tuple[ParamSpec, ...] = (*SLIP_SPECS, *STEERING_SPECS)
