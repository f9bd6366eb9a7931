# Candidate D (train_D.yaml) with another training seed (initial weights, validation split, data order):
# the spread between two models of one recipe.
name: quickstart_recipe_D_seed1
variant: orn
epochs: 25
batch_size: 16
optimizer: {lr: 3.0e-4}
schedule: {milestones: [20, 24], gamma: 0.1}
val_fraction: 0.1
seed: 1
model:
  # a smaller hypernetwork than the paper-scale default: a 30×30 observation needs three
  # stride-2 stages, not four, and a 128-wide latent is as fast here as a 64-wide one and fits better
  hyper: {channels: [16, 32, 64], pooled_size: 4, latent_dim: 128}
compile: true
