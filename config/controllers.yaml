# Controller gains and limits (docs/model.md section 7; control/slip.py, steering.py,
# estimator.py, tuning.py).  Slip gains are per unit slip.
/**:
  ros__parameters:
    slip:
      target_mode: estimated_peak   # fixed | surface_peak | estimated_peak
      target_slip: 0.15             # fixed mode, and until a wheel has a fitted curve
      peak_margin: 0.0              # peak modes: target = (1 - margin) lambda*(v)
      # PID at the tuning bench's point (25 m/s, friction peak): Tyreus-Luyben from the
      # linearised loop's K_cr = 216 kN m, P_cr = 19.95 ms (abgs tune --rule tyreus-luyben);
      # Table 3 (Ziegler-Nichols) gains limit-cycle against the actuator's rate limit
      kp_nm: 67500.0
      ki_nmps: 1538000.0
      kd_nms: 214.0
      derivative_filter_s: 0.005
      gain_schedule: speed_surface  # none | speed | speed_surface
      gain_reference_speed_mps: 25.0
      gain_reference_pole_per_s: 0.0  # the gains above hold at the friction peak
      gain_schedule_max_scale: 2.0
      feedforward_gain: 1.0         # holding torque mu(lambda_ref) F_z r_w fed forward
      rate_limit_tracking: true     # integral follows the rate-limited command
      activation_speed_mps: 0.1     # v_on (the slip estimate holds down to v_eps)
      # the tone wheels' readings through an alpha-beta tracker (control/wheel_speed_filter.py;
      # only with sensing.model realistic)
      wheel_speed_filter_alpha: 0.5
      wheel_speed_filter_beta: 0.15
      # the delay of that speed, in tooth intervals (half of one: the reading is the mean
      # over it; half on average: it is held until the next edge); the gain schedule
      # lowers the gains with it (realistic sensing only)
      sensor_delay_teeth: 1.0
      # AB-GS, mode integrated: friction-circle targets and split-mu regulation
      lateral_target_reduction: 1.0
      lateral_target_floor: 0.3
      split_mu_ratio: 3.0
      yaw_moment_torque_rate_nmps: 15000.0
      max_side_difference_nm: 1500.0   # front: individual regulation
      rear_side_difference_nm: 550.0   # rear: close to select-low
      recovery_speed_mps: 8.0
      recovery_side_difference_nm: 0.0
      # surface (mu) estimator
      estimator_grid_points: 32
      estimator_c2_min: 5.0
      estimator_c2_max: 400.0
      estimator_speed_decay_spm: 0.035
      estimator_memory_s: 0.2
      estimator_min_slip: 0.002
      estimator_reset_error: 0.15
      estimator_reset_filter_s: 0.01  # realistic sensing: the test on a 10 ms mean of the error
      estimator_min_speed_mps: 13.0   # realistic sensing: the fit is held below (2.8 ms per tooth)
      # realistic sensing: a fit is trusted for the target once the wheel's slip has reached
      # its peak and at least this much (or the fixed target): from the brake ramp's noisy
      # samples a fit can peak at 1-2 % slip, which a wheel held there never shows wrong
      # (0.1 holds the wet_mu04 wheels at the fixed target too long: 0.95-0.97)
      peak_confirm_slip: 0.06
      # realistic sensing: no tyre peaks below about 2 % slip (ice at 25-35 m/s: 1.8-1.9 %);
      # a fit that puts the peak lower is noise, and a target there (the friction circle
      # shrinks it further) leaves the wheel unbraked: peak and target are at least this
      min_peak_slip: 0.03
      estimator_min_samples: 10.0
      estimator_update_period_s: 0.005
      estimator_load_filter_s: 0.02
      estimator_front_roll_share: 0.6  # the car's (suspension.front_roll_share)
      estimator_max_lateral_slip: 0.3
      estimator_shared_lateral_accel_mps2: 1.0
      # abgs tune: roller-bench experiment
      tune_surface: asphalt_dry
      tune_speed_mps: 25.0
      tune_slip: 0.0                # 0: the surface's peak slip at tune_speed_mps
      tune_wheel: 0                 # FL
      tune_duration_s: 0.6
      tune_settle_s: 0.05
      tune_disturbance_nm: 5.0
      tune_start_gain_nm: 10000.0
      tune_gain_factor: 1.5
      tune_tolerance: 0.002
      tune_relay_amplitude_nm: 20.0
      tune_relay_hysteresis: 0.0
    steering:
      kp: 2.0
      ki: 25.0
      kd: 0.0
      course_weight: 1.0            # hold the course (path); the heading follows the sideslip
      derivative_filter_s: 0.01
      feedforward_gain: 1.0
      front_cornering_stiffness_npr: 60000.0  # free rolling, per tyre (about k_y C1 C2 F_z dry)
      combined_slip_stiffness: true
      min_stiffness_slip: 0.02
      stiffness_filter_s: 0.02
      min_speed_mps: 1.0
      max_correction_rad: 0.25
      max_rate_radps: 2.0
      assumed_mu: 0.9
      # no ground-speed sensor: the IMU's yaw rate and the v_y integrated from it are
      # ~6 ms old (low-pass, hold, a step), too late for this loop; a single-track model
      # driven by the commands predicts what changed since (see control/steering.py)
      delay_compensation: true
      rear_cornering_stiffness_npr: 60000.0   # per tyre, the model's
      relaxation_length_m: 0.5      # the model's tyre lag sigma_y / v
    # reference-speed estimator (control/speed_estimator.py): the velocity from the
    # wheel speeds and the IMU when no ground-speed sensor is fitted
    speed_estimator:
      # a wheel whose command stays under this rolls freely: 50 N m slips a tyre by 0.1-0.3 %;
      # the PID's pokes of a few N m on a released wheel must not reset its release hold
      brake_threshold_nm: 50.0
      release_hold_s: 0.2           # after a release, the wheels spin back up first
      # while other wheels brake, a released wheel is a reference (rolls at the car's speed)
      # once its acceleration is within this of the car's: on snow a wheel takes longer
      # than release_hold_s to spin back up
      reference_accel_tolerance_mps2: 0.5
      # v_x: Kalman filter of (v_x, b_x) on the free-rolling wheels; while braking the
      # calibrated accelerometer alone
      speed_prior_mps: 0.001        # the first reading (the sensors start in a steady state)
      speed_process_noise_mps: 0.01  # a_x noise 0.05 m/s^2 held 5 ms: 0.0035, and model error
      # the wheels' distance (the integral of their speeds): jitter telescopes to microns;
      # 1 mm covers the readings' hold and the CG transfer
      wheel_distance_noise_m: 0.001
      accel_bias_prior_mps2: 0.15   # about 1.5 times the sensors' bias std
      accel_bias_drift_mps2: 0.001  # temperature drift: tiny over a stop
      max_accel_bias_mps2: 0.5
      gyro_bias_time_constant_s: 2.0  # brakes off: rear-wheel yaw rate calibrates the gyro
      max_gyro_bias_rps: 0.05
      wheel_filter_s: 0.005         # tone-wheel jitter
      # braking: never far below the fastest wheel, over an ABS cycle (a wheel spinning back
      # up overshoots the car's speed for some 20 ms with tyre relaxation)
      wheel_rise_filter_s: 0.1
      wheel_rise_gain_per_s: 20.0
      wheel_rise_margin: 0.1
      imu_delay_s: 0.0057           # 200 Hz hold (2.5 ms) + 50 Hz low-pass (3.2 ms)
      # standstill: every wheel reads 0 (below 0.73 m/s, the tone wheels' floor) and the
      # car does not decelerate (a locked wheel slides at mu g, 0.5 m/s^2 even on ice):
      # the estimate decays to 0 with this time constant
      standstill_accel_mps2: 0.3
      standstill_time_s: 0.1
      # v_y: the kinematic integral of a_y - b_y - r v_x.  No wheel braked, b_y is the
      # running mean of a_y - r v_x (v_y' = 0 on average: in a steady turn a_y = r v_x
      # whatever the tyres), over at most this long
      lateral_bias_time_constant_s: 2.0
      # the integral is pulled towards the single-track steady state with this time
      # constant (the tyres' lateral stiffness is only roughly the model's)
      lateral_model_time_constant_s: 20.0
      # C_r / F_zr: a Burckhardt curve's k_y mu(s) / s at about 2 deg (12 dry to 27 wet)
      rear_cornering_stiffness_per_load: 14.0
      min_speed_mps: 1.0
