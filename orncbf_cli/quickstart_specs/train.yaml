# The quickstart's ORN-CBF: the paper's recipe (Adam, ×0.1 late, RWMSE α = β = 1, batch 16) for
# 25 epochs over the 1,000 in-domain costmaps, at a learning rate of 3e-4 instead of 1e-4 (a short
# run needs the larger steps; 1e-3 collapses the emitted main network: docs/benchmarks.md). This is
# the recipe of the ground robot's in-domain model (specs/evaluate/train_ground_robot_scenes_1000_orn.yaml);
# it fits the quickstart's ten minutes because the run holds its samples in memory (`memory_gib`) and
# compiles its forward where a C++ compiler is there (`compile: auto`): ~8 s an epoch on 2 idle cores.
# At the end the safety margin δ is calibrated on the held-out costmaps (ε = 1 %) and raised to
# 0.3 m, the closed-loop margin chosen on the development runs (quickstart_dev*.yaml, never the check
# seeds): the certified δ of a fit this good (~0.03 m) is too small for a car that cannot brake
# (docs/evaluation.md, "The quickstart's recipe on 120 development runs"). Every filter built from
# the checkpoint uses h − δ.
name: quickstart_orn
variant: orn
epochs: 25
batch_size: 16
optimizer: {lr: 3.0e-4}
schedule: {milestones: [20, 24], gamma: 0.1}
val_fraction: 0.1
seed: 0
model:
  # a smaller hypernetwork than the paper-scale default: a 30×30 observation needs three
  # stride-2 stages, not four, and a 128-wide latent is as fast here as a 64-wide one and fits better
  hyper: {channels: [16, 32, 64], pooled_size: 4, latent_dim: 128}
compile: auto
calibration: {epsilon: 0.01, confidence: 0.95, min_delta: 0.3}
