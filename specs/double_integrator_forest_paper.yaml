# The paper's quadcopter dataset: planar double integrator (|v| ≤ 2 m/s per axis, |a| ≤ 1 m/s²)
# on 2,000 forest costmaps of 6×6 m at 0.075 m (80×80 cells, trunks of radius 0.5 m), solved on
# an 80×80×20×20 grid and augmented ×8 (all 8 symmetries exact: 1 solve per costmap), 16×16 patch.
# Every value here is the default but one: the positional edges are `along_failure` (V beyond the
# grid is its edge value moved as F is extrapolated), not hj_reachability's extrapolation of V,
# under which this grid's edges run away and the solve never settles; of the two edges that
# converge, it is the closer to a larger world (docs/benchmarks.md, "Which edge the paper spec uses").
name: double_integrator_forest_paper
dynamics:
  name: double_integrator_2d
  parameters: {max_speed: 2.0, max_acceleration: 1.0}
grid:
  shape: [80, 80, 20, 20]
  patch: [16, 16]
costmaps:
  source: forest
  count: 2000
  size_m: 6.0
  resolution: 0.075
  radius: 0.5
  count_per_map: 10
augment: dihedral
solver:
  accuracy: high
  tolerance: 1.0e-3
  window: 0.5
  max_time: 20.0
  position_boundary: along_failure
shards:
  size: 10
seed: 0
workers:
  num_cpus: 1
  num_gpus: 0
