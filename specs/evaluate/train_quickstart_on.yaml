# The ON-CBF ablation of the quickstart's model, for the MPC horizon sweep
# (ground_robot_mpc_sweep.yaml needs an orn and an on checkpoint): the quickstart's recipe and
# store (`orncbf quickstart`'s datagen.yaml, 500 warehouse-scene costmaps), with h the main network
# itself instead of d̂ − r̂. Trained on the same split, so the two differ only in the variant.
name: quickstart_on
variant: "on"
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
