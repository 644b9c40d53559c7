# Controller gains and limits (MODEL.md section 7).  Gains are per unit slip and
# scale with v / gain_reference_speed_mps (the slip loop's gain goes as 1 / v).
/**:
  ros__parameters:
    slip:
      target_mode: fixed            # fixed | surface_peak | estimated_peak
      target_slip: 0.15             # 0.2 loses ~7 % on the wet curve (MODEL.md 8)
      kp_nm: 8000.0
      ki_nmps: 200000.0
      kd_nms: 20.0
      derivative_filter_s: 0.005
      gain_reference_speed_mps: 25.0
      activation_speed_mps: 1.0     # v_on
      lateral_target_reduction: 0.3
      yaw_moment_torque_rate_nmps: 3000.0
      max_side_difference_nm: 600.0
      split_mu_ratio: 3.0
    steering:
      kp: 1.0
      ki: 10.0
      kd: 0.0
      course_weight: 0.8
      derivative_filter_s: 0.01
      feedforward_gain: 1.0
      front_cornering_stiffness_npr: 30000.0
      max_correction_rad: 0.15
      max_rate_radps: 2.0
      assumed_mu: 0.9
