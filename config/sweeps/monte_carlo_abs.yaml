# abgs sweep config/sweeps/monte_carlo_abs.yaml --out runs/mc-abs --jobs 2
#
# A Monte Carlo of straight-line ABS stops: 10 000 cars braking fully from V_0 on
# roads from packed snow to dry asphalt.  Each sample draws its own friction peak,
# mass and initial speed (docs/sweep-example/ is what this sweep gives).
scenarios: [straight_dry]
modes: [abs]
seed: 2026
samples: 10000
set:
  # 35 m/s on a 0.2 road takes about 20 s to stop: room for the slowest stops, so that
  # "did not stop" means the controller failed, not that the clock ran out
  scenarios.straight_dry.duration_s: 40.0
random:
  # the peak of the dry Burckhardt curve at v = 0 (surfaces.yaml scale_to_peak: the
  # curve's shape kept, its height set), uniform from snow-like 0.2 to 1.0
  surfaces.asphalt_dry.scale_to_peak: {uniform: [0.2, 1.0]}
  vehicle.mass_kg: {uniform: [1200.0, 2200.0]}
  scenarios.straight_dry.initial_speed_mps: {uniform: [15.0, 35.0]}
