# The paper's ground-robot horizon sweep (sec. V-B, its success-rate figure): SDF-MPC alone,
# DCBF-MPC (gamma 0.1, tuned on the held-out seed 1000) and ORN-CBF / ON-CBF at 200 Hz with
# k = 2.6 over SDF-MPC, each at N = 5, 10, 15, 20 steps of 0.1 s, replanned at 20 Hz, on the same
# warehouse scenarios (seed 0) as ground_robot.yaml. Needs `pip install 'orncbf[mpc]'` and the
# orn and on checkpoints (--checkpoint, twice); drop orn+sdf_mpc / on+sdf_mpc without them. The
# documented runs (docs/evaluation.md) use train_ground_robot_scenes_1000_{orn,on}.yaml's models with
# --margin 0.12 (ground_robot.yaml's δ), and the quickstart's with their calibrated δ.
name: ground_robot_mpc_sweep
dynamics:
  name: dubins_car
  parameters: {speed: 1.0, max_turn_rate: 0.5}
robot_radius: 0.0
goal_tolerance: 0.5
time_limit: 60.0
sets:
  - name: warehouse
    count: 50
    seed: 0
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
