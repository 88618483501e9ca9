name: thesis
seed: 0
n_envs: 16
stages:
- scenarios:
  - simple-1d
  steps: 30000000
  weights: null
  reward: null
  episode: null
  ppo: null
  velocity_command: null
  prevention: null
  autopilot: null
- scenarios:
  - 1d
  steps: 30000000
  weights: null
  reward: null
  episode: null
  ppo: null
  velocity_command: null
  prevention: null
  autopilot: null
- scenarios:
  - 2d
  steps: 30000000
  weights: null
  reward: null
  episode: null
  ppo: null
  velocity_command: null
  prevention: null
  autopilot: null
- scenarios:
  - 3d
  steps: 30000000
  weights: null
  reward: null
  episode: null
  ppo: null
  velocity_command: null
  prevention: null
  autopilot: null
- scenarios:
  - 3d-obstacles
  steps: 30000000
  weights: null
  reward: null
  episode: null
  ppo: null
  velocity_command: null
  prevention: null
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
    progress_coef: 0.0
    action_rate_coef: 0.0
    crash_penalty: 0.0
    floor_penalty: 0.0
  episode:
    min_total: -2000.0
    max_steps: 10000
    end_radius: 1.0
    safety_radius: 1.0
  lookaheads:
  - 1.0
  - 3.0
  - 5.0
  action: rotor_forces
  rate_command:
    max_rates:
    - 3.0
    - 3.0
    - 2.0
    rate_gain: 25.0
  velocity_command:
    max_speed: 10.0
    min_speed: 0.0
    max_course_offset: 1.5707963267948966
    max_elevation_offset: 1.5707963267948966
    max_heading_offset: 1.5707963267948966
    lookahead: null
  prevention:
    stop_distance: null
    brake: 3.0
    guide_angle_deg: 0.0
  autopilot:
    cruise_speed: 5.0
    velocity_gain: 2.0
    max_accel: 8.0
    max_vertical_accel: null
    max_tilt_deg: 40.0
    attitude_gain: 8.0
    rate_gain: 25.0
    yaw_rate_gain: 25.0
    desaturate_yaw: false
    max_rate: 6.0
    lookahead: 3.0
    velocity_integral: 0.0
  disturbances:
    wind:
      mean_speed:
      - 0.0
      - 0.0
      turbulence:
      - 0.0
      - 0.0
      altitude: 10.0
    aero:
      rotor_drag:
      - 0.0
      - 0.0
      - 0.0
      parasitic_drag:
      - 0.0
      - 0.0
      - 0.0
    airframe:
      rotor_time_constant: 0.0
      mass:
      - 1.0
      - 1.0
      inertia:
      - 1.0
      - 1.0
      arm_length:
      - 1.0
      - 1.0
      thrust:
      - 1.0
      - 1.0
      torque:
      - 1.0
      - 1.0
    estimate:
      position: 0.0
      velocity: 0.0
      attitude: 0.0
      rate: 0.0
      position_bias: 0.0
      velocity_bias: 0.0
      attitude_bias: 0.0
      rate_bias: 0.0
      bias_time: 60.0
    lidar:
      range_sigma: 0.0
      dropout: 0.0
      spurious: 0.0
    latency: 0.0
    name: ''
  decision_interval: 1
  observe_action: false
  course_blend_speed: 0.0
policy:
  extractor: thesis_cnn
  pi:
  - 128
  - 64
  - 32
  vf:
  - 128
  - 64
  - 32
  activation: tanh
  log_std_init: 0.0
ppo:
  n_steps: 1024
  learning_rate: 0.00025
  batch_size: 64
  gae_lambda: 0.95
  gamma: 0.99
  n_epochs: 4
  clip_range: 0.2
  ent_coef: 0.001
  vf_coef: 0.5
  max_grad_norm: 0.5
normalize_obs: true
normalize_reward: true
checkpoint_every: 1000000
torch_threads: 1
