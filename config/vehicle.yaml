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
    suspension:
      model: quasi_static            # quasi_static | half_car
      stiffness_front_npm: 60000.0   # K_sf per axle
      stiffness_rear_npm: 55000.0    # K_sr per axle
      damping_front_nspm: 5000.0     # C_sf per axle
      damping_rear_nspm: 4500.0      # C_sr per axle
      tyre_stiffness_front_npm: 400000.0  # K_tf per axle
      tyre_stiffness_rear_npm: 400000.0   # K_tr per axle
      load_transfer_filter_s: 0.02   # lag that breaks the a_x -> F_z -> a_x loop
      front_roll_share: 0.5          # front axle's share of lateral load transfer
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
