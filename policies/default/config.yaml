name: robust
seed: 1
n_envs: 64
stages:
- scenarios:
  - 3d
  - 3d-offset
  - 3d-obstacles
  - 3d-walls
  steps: 7500000
  weights:
  - 0.15
  - 0.35
  - 0.3
  - 0.2
  reward: null
  episode: null
  ppo: null
  velocity_command: null
  prevention: null
  autopilot: null
- scenarios:
  - 3d
  - 3d-offset
  - 3d-obstacles
  - 3d-walls
  steps: 2500000
  weights:
  - 0.15
  - 0.35
  - 0.3
  - 0.2
  reward: null
  episode: null
  ppo:
    learning_rate: 0.0001
  velocity_command: null
  prevention: null
  autopilot: null
- scenarios:
  - 3d
  - 3d-offset
  - 3d-obstacles
  - 3d-walls
  steps: 1500000
  weights:
  - 0.15
  - 0.35
  - 0.3
  - 0.2
  reward:
    progress_coef: 3.0
  episode: null
  ppo: null
  velocity_command: null
  prevention: null
  autopilot: null
- scenarios:
  - 3d
  - 3d-offset
  - 3d-obstacles
  - 3d-walls
  steps: 1500000
  weights:
  - 0.15
  - 0.35
  - 0.3
  - 0.2
  reward: null
  episode: null
  ppo: null
  velocity_command:
    lookahead: 20.0
  prevention: null
  autopilot: null
- scenarios:
  - 3d
  - 3d-offset
  - 3d-obstacles
  - 3d-walls
  steps: 1500000
  weights:
  - 0.15
  - 0.35
  - 0.3
  - 0.2
  reward:
    progress_coef: 5.0
    action_rate_coef: -0.05
  episode: null
  ppo: null
  velocity_command: null
  prevention: null
  autopilot: null
- scenarios:
  - 3d
  - 3d-offset
  - 3d-obstacles
  - 3d-walls
  steps: 500000
  weights:
  - 0.15
  - 0.35
  - 0.3
  - 0.2
  reward: null
  episode: null
  ppo:
    learning_rate: 5.0e-05
  velocity_command: null
  prevention: null
  autopilot: null
- scenarios:
  - 3d
  - 3d-offset
  - 3d-obstacles
  - 3d-walls
  steps: 2000000
  weights:
  - 0.15
  - 0.35
  - 0.3
  - 0.2
  reward: null
  episode: null
  ppo: null
  velocity_command: {}
  prevention:
    stop_distance: 1.5
    brake: 3.0
  autopilot: null
sim:
  params:
    mass: 0.5
    gravity: 9.81
    arm_length: 0.5
    inertia:
    - 0.005
    - 0.005
    - 0.01
    yaw_moment_coef: 0.08
    force_min: -6.0
    force_max: 6.0
    step_size: 0.01
    max_body_rate: 50.0
  model: rigid_body
  lidar:
    n_azimuth: 15
    n_elevation: 15
    max_range: 25.0
  reward:
    path_weight: 0.6
    path_coef: -6.0
    lookahead: 3.0
    rate_threshold: 12.566370614359172
    closeness_scale: 12.5
    closeness_eps: 0.05
    progress_coef: 1.0
    action_rate_coef: 0.0
    crash_penalty: -2000.0
    floor_penalty: -500.0
  episode:
    min_total: -2000.0
    max_steps: 10000
    end_radius: 1.0
    safety_radius: 1.0
  lookaheads:
  - 1.0
  - 3.0
  - 5.0
  action: velocity_command
  rate_command:
    max_rates:
    - 3.0
    - 3.0
    - 2.0
    rate_gain: 25.0
  velocity_command:
    max_speed: 6.0
    min_speed: 4.0
    max_course_offset: 1.5707963267948966
    max_elevation_offset: 1.5707963267948966
    max_heading_offset: 1.5707963267948966
    lookahead: null
  prevention:
    stop_distance: null
    brake: 3.0
    guide_angle_deg: 45.0
  autopilot:
    cruise_speed: 5.0
    velocity_gain: 2.0
    max_accel: 12.0
    max_vertical_accel: 6.0
    max_tilt_deg: 50.0
    attitude_gain: 8.0
    rate_gain: 25.0
    yaw_rate_gain: 10.0
    desaturate_yaw: true
    max_rate: 6.0
    lookahead: 3.0
    velocity_integral: 1.0
  disturbances:
    wind:
      mean_speed:
      - 0.0
      - 5.0
      turbulence:
      - 1.0
      - 2.0
      altitude: 10.0
    aero:
      rotor_drag:
      - 0.45
      - 0.45
      - 0.0
      parasitic_drag:
      - 0.005
      - 0.005
      - 0.01
    airframe:
      rotor_time_constant: 0.03
      mass:
      - 0.85
      - 1.15
      inertia:
      - 0.85
      - 1.15
      arm_length:
      - 0.95
      - 1.05
      thrust:
      - 0.9
      - 1.1
      torque:
      - 0.9
      - 1.1
    estimate:
      position: 0.05
      velocity: 0.1
      attitude: 1.0
      rate: 0.02
      position_bias: 0.1
      velocity_bias: 0.05
      attitude_bias: 0.5
      rate_bias: 0.005
      bias_time: 60.0
    lidar:
      range_sigma: 0.03
      dropout: 0.02
      spurious: 0.001
    latency: 0.02
    name: realistic
  decision_interval: 10
  observe_action: true
  course_blend_speed: 2.0
policy:
  extractor: flat
  pi:
  - 256
  - 128
  - 64
  vf:
  - 256
  - 128
  - 64
  activation: tanh
  log_std_init: -1.0
ppo:
  n_steps: 256
  learning_rate: 0.0003
  batch_size: 1024
  gae_lambda: 0.95
  gamma: 0.97
  n_epochs: 4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
normalize_obs: true
normalize_reward: true
checkpoint_every: 500000
torch_threads: 1
