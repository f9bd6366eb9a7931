# The paper's quadcopter experiment (sec. V-C): a 2-D double integrator (|v| <= 2 m/s per axis,
# |a| <= 1 m/s^2 per axis) driven by LQR (Q = diag(10, 10, 1, 1), R = diag(1, 1)) from (0, 0) to
# (14, 0) through 10 cylinders; filter at 200 Hz with k = 0.7, observations at 5 Hz; the ECBF's K is
# tuned on the in-domain set (below; the paper's K = [1.0, 2.0] was tuned on its first environment).
# In-domain trunks have the training radius 0.5 m, out-of-domain ones 0.2-1.0 m. Both sets use seed 0,
# so scenario k places its trunks at the same centres in both (only the radii differ, where no redraw
# intervenes). Trunks keep a least gap of 0.8 m between their surfaces: the sensor marks a
# cell occupied when its closed 0.25 m square meets a trunk, so a gap g keeps at least floor(g / 0.25) - 1
# = 2 free cells (0.5 m) across where it is narrowest: the observed SDF stays positive on the passage's
# midline, so the point robot can pass; at 0.6 m one free cell may be left, and at 1.0 m 8 % of the
# in-domain trunks find no place in the 10 x 4 m band (at 0.8 m: 1.4 %; docs/evaluation.md, layout).
name: quadcopter
dynamics:
  name: double_integrator_2d
  parameters: {max_speed: 2.0, max_acceleration: 1.0}
robot_radius: 0.0        # a point robot: the cylinders are configuration-space obstacles
goal_tolerance: 0.3
time_limit: 30.0         # the straight 14 m takes about 9 s at the speed limit
stall: {speed: 0.05, duration: 3.0}   # slower than 5 cm/s for 3 s away from the goal: the LQR + CBF-QP deadlock
sets:
  - name: in_domain
    count: 200
    seed: 0
    world: {kind: forest, obstacles: 10, radius: 0.5, gap: 0.8}
  - name: out_of_domain
    count: 200
    seed: 0
    world: {kind: forest, obstacles: 10, radius_range: [0.2, 1.0], gap: 0.8}
sensor:
  rate_hz: 5.0           # cells and resolution: the checkpoint's observation
control:
  rate_hz: 200.0
  alpha: 0.7
  # tuned on the first 50 in-domain scenarios by `orncbf tune-ecbf` (grid k0 0.125-1 x k1 1-4, least collisions
  # then most successes): docs/evaluation/ecbf_tuning/results.json; the paper's [1.0, 2.0] collides in 66 % there
  ecbf_gains: [0.125, 4.0]
oracle:
  scenarios: 20
# The learned filters' margin δ (m): h − δ. 0.15 was chosen by `orncbf margin-sweep` on the development
# set specs/evaluate/quadcopter_dev.yaml (in-domain forests, seed 1, 40 scenarios; the rule: fewest
# collisions, then most successes, then the smallest δ): δ = 0 collided in 1 of 40 (ORN) and 21 (ON),
# 0.15 in 0 and 1 (docs/evaluation/safety/quad_dev_sweep.json). Out of domain was never swept on.
# The 1,280-costmap model (train_quadcopter_scenes_1280_orn.yaml) ties at 0 of 40 dev collisions for
# every δ in 0-0.3, so the sweep no longer tells margins apart; δ = 0 collides out of domain in 3.5 % /
# 2 % (seeds 0 / 7), 0.15 in 0 % / 0 %; on the fresh seed 11 (quadcopter_seed11.yaml) 5.5 % against 1.5 %:
# the preset keeps 0.15 (docs/evaluation.md, "The 1,280-costmap model").
margin: 0.15          # one HJ solve per observation: the first 20 scenarios of each set
filters: [orn, 'on', ecbf, oracle, none]
trajectory_plots: 3
