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
#   on a 20 m line of sight from 11.5 M, +5 per metre and an action-rate term (-0.05 per unit
#   of squared action change a decision) from 13 M, the learning rate at 5e-5
#   from 14.5 M and collision prevention (from the LIDAR's returns: stop 1.5 m short, brake
#   3 m/s^2) from 15 M, for 2 M decisions;
# - the action-rate term, from 13 M only: it prices the offsets' swing from one side to the
#   other between decisions, which held the policy without it in front of walls and on open
#   paths until time ran out; later (from 15 M) or larger (-0.1, -0.25) it did worse on the
#   same draws (docs/training.md);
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
     reward: {progress_coef: 5.0, action_rate_coef: -0.05}}
  - {scenarios: *mix, weights: *weights, steps: 500000, ppo: {learning_rate: 0.00005}}
  - {scenarios: *mix, weights: *weights, steps: 2000000,
     prevention: {stop_distance: 1.5, brake: 3.0}}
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
