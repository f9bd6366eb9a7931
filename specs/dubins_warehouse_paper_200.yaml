# The first 200 costmaps of the paper's ground-robot dataset (dubins_warehouse_paper.yaml, the same
# seed, grid and solver): the measured run behind docs/benchmarks.md's paper-grid datagen rate on
# 2 Ray workers and its extrapolation to the paper's 20,000 samples (1,600 samples here).
name: dubins_warehouse_paper_200
costmaps:
  source: warehouse
  count: 200
  size_m: 6.0
  resolution: 0.06
