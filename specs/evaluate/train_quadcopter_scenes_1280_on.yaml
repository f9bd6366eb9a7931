# on model for the quadcopter evaluation, on the in-domain store of datagen_quadcopter_scenes_1280.yaml
# (crops of the evaluation forests through the sensor): the recipe of train_quadcopter_small_on.yaml
# (omega_0 = 10, lr 3e-4, 1152 of each sample's 7744 patch points per step) for 15 epochs, as
# train_quadcopter_scenes_640_on.yaml: twice its steps on twice its data (about 30 min on one thread).
name: quadcopter_scenes_1280_on
variant: "on"
epochs: 15
batch_size: 16
optimizer: {lr: 3.0e-4}
schedule: {milestones: [12, 14], gamma: 0.1}
val_fraction: 0.1
seed: 0
points_per_sample: 1152
model:
  main: {omega_0: 10.0}
  hyper: {channels: [16, 32, 64], pooled_size: 4, latent_dim: 128}
device: cpu
tensorboard: false
