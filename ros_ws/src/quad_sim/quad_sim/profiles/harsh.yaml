# About twice the realistic profile (realistic.yaml has the source of every figure): wind
# up to 8 m/s with moderate to severe turbulence, a noisier estimate and LIDAR, a wider
# airframe spread, slower rotors, twice the delay.
name: harsh
wind:
  mean_speed: [0.0, 8.0]
  turbulence: [2.0, 3.0]
  altitude: 10.0
aero:
  rotor_drag: [0.45, 0.45, 0.0]
  parasitic_drag: [0.005, 0.005, 0.01]
airframe:
  rotor_time_constant: 0.06
  mass: [0.7, 1.3]
  inertia: [0.7, 1.3]
  arm_length: [0.9, 1.1]
  thrust: [0.8, 1.2]
  torque: [0.8, 1.2]
estimate:
  position: 0.1
  velocity: 0.2
  attitude: 2.0
  rate: 0.04
  position_bias: 0.2
  velocity_bias: 0.1
  attitude_bias: 1.0
  rate_bias: 0.01
  bias_time: 60.0
lidar:
  range_sigma: 0.06
  dropout: 0.04
  spurious: 0.002
latency: 0.04
