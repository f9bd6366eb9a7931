# Development scenarios for the quadcopter's closed-loop margin: the in-domain forests of
# quadcopter.yaml drawn from another seed (1, never reported), 40 of them, on which
# `orncbf margin-sweep` chooses the δ the learned filters drive with (quadcopter.yaml's `margin`).
# The out-of-domain set is not swept on at all: it stays out of domain for the margin too.
name: quadcopter_dev
dynamics:
  name: double_integrator_2d
  parameters: {max_speed: 2.0, max_acceleration: 1.0}
robot_radius: 0.0
goal_tolerance: 0.3
time_limit: 30.0
stall: {speed: 0.05, duration: 3.0}
sets:
  - name: in_domain
    count: 40
    seed: 1
    world: {kind: forest, obstacles: 10, radius: 0.5, gap: 0.8}
sensor:
  rate_hz: 5.0
control:
  rate_hz: 200.0
  alpha: 0.7
  ecbf_gains: [0.125, 4.0]
filters: [orn, 'on']
trajectory_plots: 0
