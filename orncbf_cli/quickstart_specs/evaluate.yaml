# The quickstart's closed-loop check: the ground robot in a handful of warehouse halls,
# the learned ORN-CBF against the hand-made SDF-CBF and no filter at all.
name: quickstart_ground_robot
dynamics:
  name: dubins_car
  parameters: {speed: 1.0, max_turn_rate: 0.5}
robot_radius: 0.0
goal_tolerance: 0.5
time_limit: 40.0
sets:
  - name: warehouse
    count: 8
    seed: 0
    world: {kind: warehouse}
sensor:
  rate_hz: 20.0
control:
  rate_hz: 200.0
  alpha: 2.6
  heading_gain: 1.0
filters: [orn, sdf_cbf, none]
trajectory_plots: 2
