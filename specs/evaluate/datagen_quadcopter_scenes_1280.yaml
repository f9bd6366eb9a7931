# In-domain data for the quadcopter evaluation: what the robot observes in the forests of the
# in_domain set of quadcopter.yaml (10 trunks of 0.5 m, 0.8 m apart, between start and goal; keep the
# two worlds equal, tests/pipelines/test_datagen_scenes.py checks it), cropped through
# the simulated sensor (24x24 cells at 0.25 m, the same rasterisation, inflation = robot_radius
# 0 m) at free poses uniform in the 14 x 4 m band, half of them within 1 m of a trunk. The scenes'
# seed streams are disjoint from the evaluation's scenario seeds. Robot, grid, patch and solver as
# in datagen_quadcopter_small.yaml (the synthetic forest windows), so the stores compare; 1,280
# costmaps (10,240 samples), twice datagen_quadcopter_scenes_640.yaml: the 640-costmap model collides
# in 3-4 % of the out-of-domain forests against issue 11's <= 2 %, and more in-domain data was the
# largest gain in fit per CPU minute for the ground robot (docs/evaluation.md, fit table).
# About 20 min on 2 idle cores.
name: quadcopter_scenes_1280
dynamics:
  name: double_integrator_2d
  parameters: {max_speed: 2.0, max_acceleration: 1.0}
grid:
  shape: [24, 24, 11, 11]
  patch: [8, 8]
costmaps:
  source: scenes
  count: 1280
  size_m: 6.0
  resolution: 0.25
  robot_radius: 0.0
  world: {kind: forest, obstacles: 10, radius: 0.5, gap: 0.8}
  near_obstacle_fraction: 0.5
  near_obstacle_distance: 1.0
augment: dihedral
solver:
  accuracy: high
  tolerance: 1.0e-3
  window: 0.5
  max_time: 20.0
shards:
  size: 8
seed: 0
workers:
  num_cpus: 1
  num_gpus: 0
