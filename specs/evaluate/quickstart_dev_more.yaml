# More development scenarios for the quickstart's recipe and margin: the halls of
# orncbf_cli/quickstart_specs/evaluate.yaml from seed 1001 (never reported), 80 of them. With
# quickstart_dev.yaml's 40 (seed 1000) they make 120 development runs: at 40, one model's
# collision count moves by ±3 with δ alone, too little to tell recipes apart. The checks
# (quickstart_check.yaml, seed 2000; quickstart_check_fresh.yaml, seed 2001) are never swept on.
name: quickstart_dev_more
dynamics:
  name: dubins_car
  parameters: {speed: 1.0, max_turn_rate: 0.5}
robot_radius: 0.0
goal_tolerance: 0.5
time_limit: 40.0
sets:
  - name: warehouse
    count: 80
    seed: 1001
    world: {kind: warehouse}
sensor:
  rate_hz: 20.0
control:
  rate_hz: 200.0
  alpha: 2.6
  heading_gain: 1.0
filters: [orn]
trajectory_plots: 0
