# The ON-CBF ablation of train_ground_robot_scenes_1000_orn.yaml, on the same in-domain store and split
# (datagen_ground_robot_scenes_1000.yaml): the recipe unchanged, h the main network itself instead of
# d̂ − r̂, so the two differ only in the variant (the MPC horizon sweep's on+sdf_mpc).
name: ground_robot_scenes_1000_on
variant: "on"
epochs: 25
batch_size: 16
optimizer: {lr: 3.0e-4}
schedule: {milestones: [20, 24], gamma: 0.1}
val_fraction: 0.1
seed: 0
model:
  main: {omega_0: 10.0}
  hyper: {channels: [16, 32, 64], pooled_size: 4, latent_dim: 128}
device: cpu
tensorboard: false
