# Development scenarios for the quickstart's closed-loop margin: the halls of
# orncbf_cli/quickstart_specs/evaluate.yaml drawn from another seed (1000, never reported), 40 of them, on
# which `orncbf margin-sweep` chooses the δ the quickstart drives with (its `margin`). The
# quickstart's own scenarios (seed 0) and the checks on seeds 1-5 are never swept on.
name: quickstart_dev
dynamics:
  name: dubins_car
  parameters: {speed: 1.0, max_turn_rate: 0.5}
robot_radius: 0.0
goal_tolerance: 0.5
time_limit: 40.0
sets:
  - name: warehouse
    count: 40
    seed: 1000
    world: {kind: warehouse}
sensor:
  rate_hz: 20.0
control:
  rate_hz: 200.0
  alpha: 2.6
  heading_gain: 1.0
filters: [orn]
trajectory_plots: 0
