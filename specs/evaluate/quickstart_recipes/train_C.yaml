# Quickstart recipe candidate C (issue 11, docs/evaluation.md "The quickstart's recipe on 120
# development runs"): the quickstart's model (orncbf_cli/quickstart_specs/train.yaml) on the
# 1,000-costmap in-domain store of specs/evaluate/datagen_ground_robot_scenes_1000.yaml (the same spec
# hash as the quickstart's datagen with count 1000 and half of the poses within 1 m of an obstacle),
# 20 epochs (milestones 16, 19), 576 of the 1,152 patch points per sample and step, Ray Train with 2
# single-threaded workers.
name: quickstart_recipe_C
variant: orn
epochs: 20
batch_size: 16
optimizer: {lr: 3.0e-4}
schedule: {milestones: [16, 19], gamma: 0.1}
val_fraction: 0.1
seed: 0
model:
  # a smaller hypernetwork than the paper-scale default: a 30×30 observation needs three
  # stride-2 stages, not four, and a 128-wide latent is as fast here as a 64-wide one and fits better
  hyper: {channels: [16, 32, 64], pooled_size: 4, latent_dim: 128}
points_per_sample: 576
num_workers: 2
