# A candidate recipe, not shipped: robust.yaml trained with the settings the shipped default
# flies with (the softer yaw with desaturation, the 30 degree guide, the 50 degree / 12 m/s^2
# velocity loop), from scratch: quad_train train --preset <this> --seed 1 --out runs/robust_flown
# (the preset was given by an absolute path then; config.yaml has it resolved). To go on from
# the kept checkpoint:
#   quad_train train --preset runs/robust_flown/config.yaml \
#       --resume runs/robust_flown/checkpoints/step_008500032.zip --out runs/robust_flown
name: robust_flown
seed: 0
n_envs: 64
stages:
  - {scenarios: &mix [3d, 3d-offset, 3d-obstacles, 3d-walls], weights: &weights [0.15, 0.35, 0.3, 0.2],
     steps: 7500000}
  - {scenarios: *mix, weights: *weights, steps: 2500000, ppo: {learning_rate: 0.0001}}
  - {scenarios: *mix, weights: *weights, steps: 1500000, reward: {progress_coef: 3.0}}
  - {scenarios: *mix, weights: *weights, steps: 1500000, velocity_command: {lookahead: 20.0}}
  - {scenarios: *mix, weights: *weights, steps: 1500000, reward: {progress_coef: 5.0}}
  - {scenarios: *mix, weights: *weights, steps: 500000, ppo: {learning_rate: 0.00005}}
  - {scenarios: *mix, weights: *weights, steps: 2000000,
     velocity_command: {stop_distance: 1.5, brake: 3.0}}
sim:
  action: velocity_command
  velocity_command: {min_speed: 4.0, max_speed: 6.0, guide_angle_deg: 30.0}
  decision_interval: 10
  observe_action: true
  course_blend_speed: 2.0
  autopilot: {velocity_integral: 1.0, yaw_rate_gain: 10.0, desaturate_yaw: true,
              max_tilt_deg: 50.0, max_accel: 12.0}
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
