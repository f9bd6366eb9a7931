# The held-out set on which DCBF-MPC's γ is tuned once (docs/evaluation.md, "MPC baselines"):
# the horizon sweep's world and settings, a seed the sweep never uses (1000), 20 scenarios, N = 10.
# One run per γ (mpc.gamma); the γ with the fewest collisions, then the most successes, is the
# sweep's (ground_robot_mpc_sweep.yaml).
name: dcbf_gamma_tuning
dynamics:
  name: dubins_car
  parameters: {speed: 1.0, max_turn_rate: 0.5}
robot_radius: 0.0
goal_tolerance: 0.5
time_limit: 60.0
sets:
  - name: warehouse
    count: 20
    seed: 1000
    world: {kind: warehouse}
sensor:
  rate_hz: 20.0
  cells: 30
  resolution: 0.2
control:
  rate_hz: 200.0
  alpha: 2.6
mpc:
  horizons: [10]
  gamma: 0.1
filters: [dcbf_mpc]
trajectory_plots: 0
