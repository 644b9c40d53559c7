# The car's sensors (docs/model.md "Sensors and the speed estimator"; abgs_ros/model/sensors.py).
# What the controllers read instead of the ground truth.  sensing.model: ideal (the
# default) gives the controllers the true values and a perfect optical ground-speed
# sensor (what the paper assumes); realistic gives them what a production car's ABS/ESC
# ECU has, with the values below.  Not yet the default: mode abs copes with it on the
# straights, mode integrated not yet in turns and on split-mu (docs/model.md section
# 11.4); abgs compare runs both side by side.
/**:
  ros__parameters:
    sensing:
      model: ideal                  # ideal | realistic
      seed: 1                       # noise, biases, tone-wheel phases: same seed, same run
      # Optical ground-speed sensors (Correvit-type) are test equipment, not production
      # parts: none is fitted.  If one is, about 0.1 % of 25 m/s of noise.
      ground_speed_sensor: false
      ground_speed_noise_mps: 0.02
      # Tone wheels: 48 teeth (or 48 pole pairs of a magnetic encoder ring) is the usual
      # count on passenger cars; the ECU timestamps every edge of the active (Hall/AMR)
      # sensor with an input-capture timer (1 MHz or faster) and measures the speed as
      # teeth / time between edges.  2 us is about 0.1 % of the edge period at 25 m/s,
      # the order of an active sensor's switching jitter plus the timer's resolution.
      tone_wheel_teeth: 48
      tone_wheel_jitter_s: 2.0e-6
      # No edge for 50 ms: the wheel reads 0.  With 48 teeth and r_w = 0.28 m that is
      # 0.73 m/s (2.6 km/h), about where production ABS stops reporting a speed.
      tone_wheel_timeout_s: 0.05
      # IMU: a Bosch-class automotive MEMS inertial sensor (ESC cluster / airbag-ECU class).
      # 200 Hz output behind a 50 Hz internal low-pass (anti-aliasing below the 100 Hz
      # Nyquist frequency).
      imu_rate_hz: 200.0
      imu_bandwidth_hz: 50.0
      # accelerometer: about 120 ug/sqrt(Hz) of sensor noise gives 0.01 m/s^2 in 50 Hz; the
      # body's vibration (road, drivetrain) raises what the ECU sees to about 0.05 m/s^2
      imu_accel_noise_mps2: 0.05
      # offset over temperature and life after compensation (about 10 mg) together with a
      # half-degree mounting tilt (g sin 0.5 deg = 0.09 m/s^2): 0.1 m/s^2 per axis, drawn
      # once per run; a fixed bias can be added on each axis
      imu_accel_bias_std_mps2: 0.1
      imu_accel_bias_x_mps2: 0.0
      imu_accel_bias_y_mps2: 0.0
      # yaw-rate sensor: about 0.015 deg/s/sqrt(Hz) -> 0.1 deg/s (0.002 rad/s) in 50 Hz;
      # offset after the ECU's standstill compensation about 0.3 deg/s (0.005 rad/s)
      imu_gyro_noise_rps: 0.002
      imu_gyro_bias_std_rps: 0.005
      imu_gyro_bias_rps: 0.0
      # steering-wheel angle sensor (Bosch LWS class): 0.1 deg resolution at the steering
      # wheel; the road-wheel angle is that over vehicle.steering_ratio
      steering_resolution_deg: 0.1
      steering_noise_deg: 0.05
