# A check of the quickstart's model on halls nobody looked at: the world of
# orncbf_cli/quickstart_specs/evaluate.yaml, seed 2000 (never swept on), 40 scenarios (five quickstart runs'
# worth), with the margin chosen on specs/evaluate/quickstart_dev.yaml.
name: quickstart_check
dynamics:
  name: dubins_car
  parameters: {speed: 1.0, max_turn_rate: 0.5}
robot_radius: 0.0
goal_tolerance: 0.5
time_limit: 40.0
sets:
  - name: warehouse
    count: 40
    seed: 2000
    world: {kind: warehouse}
sensor:
  rate_hz: 20.0
control:
  rate_hz: 200.0
  alpha: 2.6
  heading_gain: 1.0
filters: [orn, sdf_cbf, none]
trajectory_plots: 0
