# The horizon sweep (ground_robot_mpc_sweep.yaml) on scenarios nobody looked at: seed 3000, never used
# to tune γ (seed 1000, dcbf_gamma_tuning.yaml), the margin (seed 1) or anything else; every other
# setting the sweep's. Needs the orn and on checkpoints (--checkpoint, twice).
name: ground_robot_mpc_sweep_check
dynamics:
  name: dubins_car
  parameters: {speed: 1.0, max_turn_rate: 0.5}
robot_radius: 0.0
goal_tolerance: 0.5
time_limit: 60.0
sets:
  - name: warehouse
    count: 50
    seed: 3000
    world: {kind: warehouse}
sensor:
  rate_hz: 20.0
control:
  rate_hz: 200.0
  alpha: 2.6
mpc:
  horizons: [5, 10, 15, 20]
  gamma: 0.1
filters: [sdf_mpc, dcbf_mpc, orn+sdf_mpc, on+sdf_mpc]
trajectory_plots: 2
