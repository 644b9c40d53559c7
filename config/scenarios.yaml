# Scenarios (docs/model.md section 8.1).  The driver ramps the full request in over
# brake_ramp_s from brake_onset_s; turn_radius_m > 0 holds the wheel for a steady
# left turn of that radius from t = 0 (the run starts in the steady state).
/**:
  ros__parameters:
    scenarios:
      straight_dry:
        description: "25 m/s, straight, full brake from 0.5 s, Table 1 dry asphalt"
        initial_speed_mps: 25.0
        brake_onset_s: 0.5
        brake_ramp_s: 0.15
        brake_request_nm: 1500.0
        turn_radius_m: 0.0
        surface_left: asphalt_dry
        surface_right: asphalt_dry
        surface_after: ""
        surface_change_x_m: 0.0
        bump_height_m: 0.0
        bump_position_m: 0.0
        suspension: ""
        duration_s: 20.0
      straight_wet:
        description: "25 m/s, straight, full brake from 0.5 s, Table 1 wet asphalt"
        initial_speed_mps: 25.0
        brake_onset_s: 0.5
        brake_ramp_s: 0.15
        brake_request_nm: 1500.0
        turn_radius_m: 0.0
        surface_left: asphalt_wet
        surface_right: asphalt_wet
        surface_after: ""
        surface_change_x_m: 0.0
        bump_height_m: 0.0
        bump_position_m: 0.0
        suspension: ""
        duration_s: 20.0
      straight_dry_mu08:
        description: "straight_dry on the dry curve scaled to peak 0.8 (paper Table 4)"
        initial_speed_mps: 25.0
        brake_onset_s: 0.5
        brake_ramp_s: 0.15
        brake_request_nm: 1500.0
        turn_radius_m: 0.0
        surface_left: asphalt_dry_mu08
        surface_right: asphalt_dry_mu08
        surface_after: ""
        surface_change_x_m: 0.0
        bump_height_m: 0.0
        bump_position_m: 0.0
        suspension: ""
        duration_s: 20.0
      straight_wet_mu04:
        description: "straight_wet on the wet curve scaled to peak 0.4 (paper Table 4)"
        initial_speed_mps: 25.0
        brake_onset_s: 0.5
        brake_ramp_s: 0.15
        brake_request_nm: 1500.0
        turn_radius_m: 0.0
        surface_left: asphalt_wet_mu04
        surface_right: asphalt_wet_mu04
        surface_after: ""
        surface_change_x_m: 0.0
        bump_height_m: 0.0
        bump_position_m: 0.0
        suspension: ""
        duration_s: 30.0
      brake_in_turn_dry:
        description: "steady 150 m left turn at 25 m/s, then full brake, wheel held, dry"
        initial_speed_mps: 25.0
        brake_onset_s: 0.5
        brake_ramp_s: 0.15
        brake_request_nm: 1500.0
        turn_radius_m: 150.0
        surface_left: asphalt_dry
        surface_right: asphalt_dry
        surface_after: ""
        surface_change_x_m: 0.0
        bump_height_m: 0.0
        bump_position_m: 0.0
        suspension: ""
        duration_s: 20.0
      brake_in_turn_wet:
        description: "steady 150 m left turn at 25 m/s, then full brake, wheel held, wet"
        initial_speed_mps: 25.0
        brake_onset_s: 0.5
        brake_ramp_s: 0.15
        brake_request_nm: 1500.0
        turn_radius_m: 150.0
        surface_left: asphalt_wet
        surface_right: asphalt_wet
        surface_after: ""
        surface_change_x_m: 0.0
        bump_height_m: 0.0
        bump_position_m: 0.0
        suspension: ""
        duration_s: 20.0
      split_mu:
        description: "left wheels dry asphalt, right wheels ice, straight, wheel held at 0"
        initial_speed_mps: 25.0
        brake_onset_s: 0.5
        brake_ramp_s: 0.15
        brake_request_nm: 1500.0
        turn_radius_m: 0.0
        surface_left: asphalt_dry
        surface_right: ice
        surface_after: ""
        surface_change_x_m: 0.0
        bump_height_m: 0.0
        bump_position_m: 0.0
        suspension: ""
        duration_s: 30.0
      mu_jump:
        description: "dry asphalt, then snow from X = 15 m, straight"
        initial_speed_mps: 25.0
        brake_onset_s: 0.5
        brake_ramp_s: 0.15
        brake_request_nm: 1500.0
        turn_radius_m: 0.0
        surface_left: asphalt_dry
        surface_right: asphalt_dry
        surface_after: snow
        surface_change_x_m: 15.0
        bump_height_m: 0.0
        bump_position_m: 0.0
        suspension: ""
        duration_s: 120.0
      bump:
        description: "no braking, 25 m/s over a 5 cm road step at X = 12.5 m, half-car suspension"
        initial_speed_mps: 25.0
        brake_onset_s: 0.5
        brake_ramp_s: 0.15
        brake_request_nm: 0.0
        turn_radius_m: 0.0
        surface_left: asphalt_dry
        surface_right: asphalt_dry
        surface_after: ""
        surface_change_x_m: 0.0
        bump_height_m: 0.05
        bump_position_m: 12.5
        suspension: half_car
        duration_s: 3.0
