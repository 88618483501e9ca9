# Candidate training world: realistic's sensors, rotor lag and latency, with harsh's spread of
# wind and airframe (a mean wind up to 8 m/s, mass and inertia ±30 %, arm ±10 %, thrust and
# torque coefficients ±20 %), so that the worlds harsh draws were drawn in training too.
name: wide
wind:
  mean_speed: [0.0, 8.0]
  turbulence: [1.0, 3.0]
  altitude: 10.0
aero:
  rotor_drag: [0.45, 0.45, 0.0]
  parasitic_drag: [0.005, 0.005, 0.01]
airframe:
  rotor_time_constant: 0.03
  mass: [0.7, 1.3]
  inertia: [0.7, 1.3]
  arm_length: [0.9, 1.1]
  thrust: [0.8, 1.2]
  torque: [0.8, 1.2]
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
