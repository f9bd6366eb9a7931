# A fourth check of the quickstart's model on halls nobody looked at: the world of
# orncbf_cli/quickstart_specs/evaluate.yaml, seed 2003 (never run before the 2026-12-21 recipe and its
# margin were fixed on the development runs of quickstart_dev.yaml and quickstart_dev_more.yaml),
# 40 scenarios, with the HJ oracle on the same observations as the reference for what they allow.
name: quickstart_check_seed2003
dynamics:
  name: dubins_car
  parameters: {speed: 1.0, max_turn_rate: 0.5}
robot_radius: 0.0
goal_tolerance: 0.5
time_limit: 40.0
sets:
  - name: warehouse
    count: 40
    seed: 2003
    world: {kind: warehouse}
sensor:
  rate_hz: 20.0
control:
  rate_hz: 200.0
  alpha: 2.6
  heading_gain: 1.0
filters: [orn, oracle, sdf_cbf]
trajectory_plots: 0
