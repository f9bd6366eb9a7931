# The quickstart's dataset: the paper's ground robot (Dubins car, v = 1 m/s, ω ≤ 0.5 rad/s) in
# 6 m windows cropped from warehouse halls like the ones evaluate.yaml drives in, through the same
# simulated sensor (`source: scenes`: same cells, resolution and rasterisation, other worlds than the
# evaluation's), on a coarse 30×30×18 grid (0.2 m, 18 headings) so that each costmap solves in a
# fraction of a second. 1,000 costmaps × 8 symmetries = 8,000 samples, about 70 s on 2 idle cores
# (more in-domain data was the largest gain in fit per CPU minute: docs/evaluation.md); half of the
# poses lie within 1 m of an obstacle (the `scenes` default), where the filter has work to do.
name: quickstart_ground_robot
dynamics:
  name: dubins_car
  parameters: {speed: 1.0, max_turn_rate: 0.5}
grid:
  shape: [30, 30, 18]
  patch: [8, 8]
costmaps:
  source: scenes
  count: 1000
  size_m: 6.0
  resolution: 0.2
  robot_radius: 0.0
  world: {kind: warehouse}
augment: dihedral
solver:
  accuracy: high
  tolerance: 1.0e-3
  window: 0.5
  max_time: 20.0
shards:
  size: 10
seed: 0
workers:
  num_cpus: 1
  num_gpus: 0
