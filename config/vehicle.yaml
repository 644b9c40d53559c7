# Vehicle, tyre, suspension, actuator and integrator settings (docs/model.md sections 1-6).
# ROS 2 parameter-file form: `/**` applies to every node of the graph.
/**:
  ros__parameters:
    vehicle:
      mass_kg: 1500.0                # m, Table 4
      unsprung_mass_front_kg: 220.0  # m_uf per axle, Table 4
      unsprung_mass_rear_kg: 250.0   # m_ur per axle, Table 4
      wheel_inertia_kgm2: 1.2        # I_w each wheel, Table 4
      wheel_radius_m: 0.28           # r_w, Table 4
      cg_to_front_axle_m: 1.52       # l_f, Table 4
      cg_to_rear_axle_m: 1.83        # l_r, Table 4
      cg_height_m: 0.60              # h, assumed (SUV)
      track_width_m: 1.55            # t_w, assumed
      yaw_inertia_kgm2: 3000.0       # I_zz, assumed
      pitch_inertia_kgm2: 2200.0     # I_yy, assumed
      gravity_mps2: 9.81
      steering_ratio: 16.0           # i_s, assumed (Fig. 13)
      drag_coefficient_ns2pm2: 0.0   # the paper disregards drag (section 2.3)
      rolling_resistance: 0.0        # and rolling resistance
    tyre:
      lateral_model: combined        # combined | linear (Eq. 4)
      lateral_force_factor: 0.95     # k_y
      cornering_stiffness_front_npr: 65000.0  # C_af per tyre (linear model)
      cornering_stiffness_rear_npr: 65000.0   # C_ar per tyre
      min_slip_speed_mps: 0.1        # v_eps
      # load sensitivity of the combined-slip tyre (docs/model.md section 3.2)
      load_sensitivity: true         # false: stiffness and friction proportional to F_z
      nominal_load_n: 4000.0         # F_z0: passenger-car MF data sets' reference; static front wheel 4019 N
      stiffness_peak_load_ratio: 1.7 # p_ky2: K_y peaks at 1.7 F_z0; published passenger-car sets 1.5-2.2
      friction_load_slope: -0.15     # p_dy2: mu_y -15 % per F_z0 of extra load; published sets -0.1 to -0.28
      # relaxation (section 3.3): about one to two wheel radii; 0 turns it off
      relaxation_length_x_m: 0.3     # sigma_x: longitudinal, shorter (tread, stiff in the rolling direction)
      relaxation_length_y_m: 0.5     # sigma_y: lateral (carcass lateral compliance)
      relaxation_fade_speed_mps: 8.0 # v_low: low-speed damping: the lateral mode keeps zeta >= 0.45 to rest
    suspension:
      model: quasi_static            # quasi_static | half_car
      stiffness_front_npm: 60000.0   # K_sf per axle
      stiffness_rear_npm: 55000.0    # K_sr per axle
      damping_front_nspm: 5000.0     # C_sf per axle
      damping_rear_nspm: 4500.0      # C_sr per axle
      tyre_stiffness_front_npm: 400000.0  # K_tf per axle
      tyre_stiffness_rear_npm: 400000.0   # K_tr per axle
      load_transfer_filter_s: 0.02   # lag that breaks the a_x -> F_z -> a_x loop
      front_roll_share: 0.6          # chi_f: front anti-roll bar, as on most cars (0.55-0.65; section 5.1)
      # lateral-force compliance steer of the front axle (section 3.4): bushings and the
      # steering system's torsion under the aligning torque take road-wheel angle off
      front_compliance_steer_radpn: 3.5e-6  # c_f = 0.2 deg per kN of front axle force
      compliance_steer_lag_s: 0.02   # tau_c: the deflection follows the force (steering mode ~8 Hz)
    actuator:
      time_constant_s: 0.02          # tau_b
      rate_limit_nmps: 25000.0       # dT_max
      max_torque_nm: 1500.0          # T_b, Table 4
    sim:
      control_period_s: 0.001        # lockstep period
      max_substep_s: 0.001           # physics substep ceiling
      stiffness_step_factor: 1.0     # substep <= factor * I_w v / (r_w^2 F_z C1 C2)
      integrator: heun               # heun (2-stage, default) | rk4
      stop_speed_mps: 0.05
      max_duration_s: 300.0
      turn_settling: hold_speed      # a turn settles at V_0 (hold_speed) or coasting (coast)
