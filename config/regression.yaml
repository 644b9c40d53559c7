# Today's model, for the regression test (test/test_regression.py): loaded after the
# default files, it switches off every later addition to the physics and the sensing,
# so that every scenario gives the numbers of the commit named in
# test/data/ideal_baseline.json bit for bit.
/**:
  ros__parameters:
    tyre:
      load_sensitivity: false
      relaxation_length_x_m: 0.0
      relaxation_length_y_m: 0.0
    suspension:
      front_roll_share: 0.5
      front_compliance_steer_radpn: 0.0
    sim:
      turn_settling: coast
    # the load estimate's roll share follows the car's
    slip:
      estimator_front_roll_share: 0.5
    # ideal sensing: the true values and a perfect ground-speed sensor
    sensing:
      model: ideal
