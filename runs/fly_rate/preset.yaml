# A finding, not shipped: robust.yaml's recipe with the action-rate term (-0.05) and the shipped
# flight autopilot (50 deg, 12 m/s^2, yaw rate gain 10, desaturation) from 13 M and the 30 deg
# guide from 15 M, so that the policy trains on what it flies. Its first 13 M decisions are
# the shipped run's, bit for bit; resumed from that run's kept 12.5 M checkpoint (git
# history, commit 23ba952, runs/robust_seed1):
#   quad_train train --preset runs/fly_rate/preset.yaml --seed 1 \
#       --resume <runs/robust_seed1/checkpoints/step_012500032.zip> --out runs/fly_rate
# It stood before the horizontal wall far more (docs/training.md, "Trained on with the
# flight autopilot from 13 M").
# The shipped default's recipe, trained from scratch in one run in the realistic world
# (quad_sim/profiles/realistic.yaml: wind and turbulence through drag, a randomised
# airframe, slow rotors, a noisy drifting state estimate, a noisy LIDAR, 20 ms latency),
# every episode drawing its own world, from the first step (domain randomisation).
# The action, observation, reward and network are fast.yaml's (which says what each was
# measured against); what differs:
# - the world: `disturbances: realistic`;
# - the autopilot's velocity loop has an integral (velocity_integral 1 1/s^2): a P loop left
#   the vehicle a fifth slow against the drag (3.9 m/s for 5), and a heavier one sagging;
# - the stages, shorter, to fit 3 h on 2 cores with the costlier world (17 M decisions of
#   0.1 s): the learning rate at 1e-4 from 7.5 M, +3 per metre of path from 10 M, the offsets
#   on a 20 m line of sight from 11.5 M, +5 per metre from 13 M, the learning rate at 5e-5
#   from 14.5 M and collision prevention (from the LIDAR's returns: stop 1.5 m short, brake
#   3 m/s^2) from 15 M, for 2 M decisions;
# - no stage of course offsets up to 180 deg: in a run of fast's stages from scratch here the
#   switch (at 14.5 M) took training success from 0.73 to 0.10, and 2.5 M decisions later
#   it had not come back (0.21): the 17 M policy failed 94 % of 3d-obstacles episodes (ideal
#   world), the 13.5 M one before the switch 18 % (realistic, no collision prevention).
name: robust
seed: 0
n_envs: 64
stages:
  - {scenarios: &mix [3d, 3d-offset, 3d-obstacles, 3d-walls], weights: &weights [0.15, 0.35, 0.3, 0.2],
     steps: 7500000}
  - {scenarios: *mix, weights: *weights, steps: 2500000, ppo: {learning_rate: 0.0001}}
  - {scenarios: *mix, weights: *weights, steps: 1500000, reward: {progress_coef: 3.0}}
  - {scenarios: *mix, weights: *weights, steps: 1500000, velocity_command: {lookahead: 20.0}}
  - {scenarios: *mix, weights: *weights, steps: 1500000,
     reward: {progress_coef: 5.0, action_rate_coef: -0.05},
     autopilot: {desaturate_yaw: true, max_accel: 12.0, max_tilt_deg: 50.0, yaw_rate_gain: 10.0}}
  - {scenarios: *mix, weights: *weights, steps: 500000, ppo: {learning_rate: 0.00005}}
  - {scenarios: *mix, weights: *weights, steps: 2000000,
     velocity_command: {stop_distance: 1.5, brake: 3.0, guide_angle_deg: 30.0}}
sim:
  action: velocity_command
  velocity_command: {min_speed: 4.0, max_speed: 6.0}
  decision_interval: 10
  observe_action: true
  course_blend_speed: 2.0
  autopilot: {velocity_integral: 1.0}
  disturbances: realistic
  reward: {progress_coef: 1.0, crash_penalty: -2000.0, floor_penalty: -500.0}
policy: {extractor: flat, pi: [256, 128, 64], vf: [256, 128, 64], activation: tanh,
         log_std_init: -1.0}
ppo:
  n_steps: 256
  learning_rate: 0.0003
  batch_size: 1024
  gae_lambda: 0.95
  gamma: 0.97
  n_epochs: 4
  clip_range: 0.2
  ent_coef: 0.0
normalize_obs: true
normalize_reward: true
checkpoint_every: 500000
torch_threads: 1
