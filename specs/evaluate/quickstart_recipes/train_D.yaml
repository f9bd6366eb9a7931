# Quickstart recipe candidate D (issue 11, docs/evaluation.md "The quickstart's recipe on 120
# development runs"): the ground robot's in-domain recipe (1,000 costmaps, 25 epochs, milestones 20, 24,
# every patch point, one process) with the quickstart's model, trained on the store of
# specs/evaluate/datagen_ground_robot_scenes_1000.yaml (the spec hash of the quickstart's datagen.yaml),
# compiled. What made it affordable: the run holds its samples in memory (`memory_gib`, the default).
# Adopted as orncbf_cli/quickstart_specs/train.yaml (with `compile: auto` and `calibration.min_delta: 0.3`).
name: quickstart_recipe_D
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
compile: true
