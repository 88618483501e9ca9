# A world with the departures a real vehicle meets, each figure from real hardware or a
# standard (docs/model.md §13 has the table and the sources).
name: realistic
wind:
  # Steady wind up to 5 m/s, a fresh breeze at low altitude.
  mean_speed: [0.0, 5.0]
  # Dryden turbulence, MIL-F-8785C / MIL-HDBK-1797 low altitude: sigma_w = 0.1 W times 1-2
  # (the specification's relation up to twice it: light to moderate).
  turbulence: [1.0, 2.0]
  altitude: 10.0
aero:
  # RotorPy's AscTec Hummingbird (0.5 kg; Folk et al. 2023): rotor drag k_d = 1.19e-4
  # N/(rad/s m/s) at its hover rotor speed sqrt(m g / (4 k_eta)) = 469 rad/s
  # (k_eta = 5.57e-6 N/(rad/s)^2): 4 k_d omega / m = 0.45 1/s in the rotor plane.
  rotor_drag: [0.45, 0.45, 0.0]
  # Its parasitic drag c_Dx, c_Dy, c_Dz, N/(m/s)^2.
  parasitic_drag: [0.005, 0.005, 0.01]
airframe:
  # Brushless rotors of this size answer a step in 20-50 ms; PX4's SIH simulator models
  # 50 ms (SIH_T_TAU), RotorPy's Hummingbird 5 ms. 30 ms here.
  rotor_time_constant: 0.03
  # Payload and battery change mass and inertia by +-15 %; arm length +-5 % (where the
  # motors sit); motor-to-motor thrust and the torque coefficient +-10 % (a motor and
  # propeller batch's spread).
  mass: [0.85, 1.15]
  inertia: [0.85, 1.15]
  arm_length: [0.95, 1.05]
  thrust: [0.9, 1.1]
  torque: [0.9, 1.1]
estimate:
  # A PX4 EKF2-class estimate with RTK GNSS and a MEMS IMU: 5 cm position, 0.1 m/s
  # velocity (a u-blox F9P-class receiver's 0.05 m/s, doubled through the filter), 1 deg
  # attitude, 0.02 rad/s rates (the gyro after its 30 Hz filter), 1 sigma.
  position: 0.05
  velocity: 0.1
  attitude: 1.0
  rate: 0.02
  # Slowly drifting biases (the filter's slow errors: GNSS multipath, IMU bias), 1 sigma,
  # correlated over a minute.
  position_bias: 0.1
  velocity_bias: 0.05
  attitude_bias: 0.5
  rate_bias: 0.005
  bias_time: 60.0
lidar:
  # Ouster OS1 / Livox Mid-360 class: range precision 1-3 cm (1 sigma), 3 cm here; 2 % of
  # rays with no return (dark or specular surfaces); one in a thousand spurious (dust).
  range_sigma: 0.03
  dropout: 0.02
  spurious: 0.001
# 20 ms from the state a decision sees to its command acting (a LIDAR frame's transfer,
# inference and the link to the flight controller).
latency: 0.02
