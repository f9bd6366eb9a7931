# A small ORN-CBF for the quickstart: the paper's recipe (Adam, ×0.1 late, RWMSE α = β = 1,
# batch 16) shortened to 15 epochs over 500 in-domain costmaps (more costmaps beat more epochs
# for the same CPU time: docs/evaluation.md), at a learning rate of 3e-4 instead of 1e-4 (a
# short run needs the larger steps; 1e-3 collapses the emitted main network: docs/benchmarks.md).
# About 17 s an epoch on 2 idle cores. At the end the safety margin δ is calibrated on the
# held-out costmaps (ε = 1 %, the default `calibration`), and every filter built from it uses h − δ.
name: quickstart_orn
variant: orn
epochs: 15
batch_size: 16
optimizer: {lr: 3.0e-4}
schedule: {milestones: [11, 14], gamma: 0.1}
val_fraction: 0.1
seed: 0
model:
  # a smaller hypernetwork than the paper-scale default: a 30×30 observation needs three
  # stride-2 stages, not four, and a 128-wide latent is as fast here as a 64-wide one and fits better
  hyper: {channels: [16, 32, 64], pooled_size: 4, latent_dim: 128}
