# The project's own recipe for this 2-core machine (policies/default/README.md has what each
# choice was measured against):
# - velocity_command actions: a speed and offsets of course, elevation and heading from the
#   path's line of sight, flown by the autopilot's loops (a = 0 is the baseline), so a policy
#   follows the path from its first step and learns only where to leave it;
# - a speed band of 4-6 m/s: with a discounted crash penalty, slowing down to put off a crash
#   paid, and every run whose speed could drop towards 0 slowed until it timed out or hovered
#   before the first sphere;
# - decisions at 10 Hz (decision_interval 10; steps below are decisions, 0.1 s each), gamma
#   0.97 (a 3.3 s horizon, the time from seeing a sphere to reaching it at 5-6 m/s);
# - a crash penalty of -2000 and -500 for falling below r_min (hovering until r_min cost
#   nothing more than flying on), plus a reward per metre of path: with a -500 crash, 33-40 %
#   of the on-path spheres were hit and every dead end, where lingering costs more closeness
#   penalty than that;
# - the observation carries the action held over the last decision (observe_action);
# - spheres on the path (3d-obstacles), off it by up to 1.3 radii (3d-offset: some need a small
#   detour, some none) and walls (3d-walls), mixed from the first step, with plain 3d paths;
# - an MLP [256, 128, 64] on the navigation vector, the held action and the flattened
#   closeness grid, PPO with 64 envs, n_steps 256, batch 1024, initial action sigma 0.37.
# The stages (each change stated once, in force from its stage on):
# - the learning rate at 1e-4 from 9 M decisions on;
# - +3 per metre of path from 12.5 M (with the crash at -2000 alone it flew slowly, below the
#   band, and 45 % of its 3d-obstacles episodes ended by r_min), +5 from 16.5 M;
# - the offsets turn the line of sight of a 20 m look-ahead from 14.5 M instead of the
#   autopilot's 3 m (beside an on-path sphere the 3 m one points back into it, and the policy
#   stalled there), and course offsets of up to 180 deg from 18.5 M (from a 20 m line of
#   sight a 90 deg offset never turns the vehicle back);
# - the learning rate at 5e-5 from 19 M;
# - the autopilot's collision prevention from 19.5 M (stop_distance 1.5 m, brake 3 m/s^2: the
#   velocity towards each sphere capped, so the vehicle slides along spheres and stops short
#   of walls and of the dead end's cup).
# The default shipped before robust.yaml's was the 20.5 M decision of a lineage of runs with
# these stages, whose first stages ran before the autopilot's heading limit, shipped to fly
# with course_blend_speed 2.0, which no stage trains with (`scripts/ship_policy.py ... --set
# course_blend_speed=2.0`); a run of this preset retraces that lineage, not its bits.
name: fast
seed: 0
n_envs: 64
stages:
  - {scenarios: &mix [3d, 3d-offset, 3d-obstacles, 3d-walls], weights: &weights [0.15, 0.35, 0.3, 0.2],
     steps: 9000000}
  - {scenarios: *mix, weights: *weights, steps: 3500000, ppo: {learning_rate: 0.0001}}
  - {scenarios: *mix, weights: *weights, steps: 2000000, reward: {progress_coef: 3.0}}
  - {scenarios: *mix, weights: *weights, steps: 2000000, velocity_command: {lookahead: 20.0}}
  - {scenarios: *mix, weights: *weights, steps: 2000000, reward: {progress_coef: 5.0}}
  - {scenarios: *mix, weights: *weights, steps: 500000,
     velocity_command: {max_course_offset: 3.141592653589793}}
  - {scenarios: *mix, weights: *weights, steps: 500000, ppo: {learning_rate: 0.00005}}
  - {scenarios: *mix, weights: *weights, steps: 1000000,
     prevention: {stop_distance: 1.5, brake: 3.0}}
sim:
  action: velocity_command
  velocity_command: {min_speed: 4.0, max_speed: 6.0}
  decision_interval: 10
  observe_action: true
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
