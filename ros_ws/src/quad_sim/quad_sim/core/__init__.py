"""The simulation core: NumPy, with its per-vehicle loops (LIDAR rays, path evaluation and
tracking, the autopilot's velocity and attitude loops) compiled by Numba; no ROS, no torch;
batched over a leading axis of N vehicles.

Two sides, kept apart (a test holds the rule):

- :mod:`~quad_sim.core.world`: what is true: :mod:`~.world.dynamics` (rigid body, RK4),
  :mod:`~.world.disturbances` and :mod:`~.world.noise`, :mod:`~.world.lidar` (the ray
  cast), :mod:`~.world.scenarios`, :mod:`~.world.reward`, :mod:`~.world.episode` (the end
  rules), :mod:`~.world.metrics`;
- :mod:`~quad_sim.core.vehicle`: what the vehicle holds, handed only its
  :mod:`~.vehicle.sensing`: :mod:`~.vehicle.observation`, :mod:`~.vehicle.guidance` (path
  errors), :mod:`~.vehicle.actions` (the action spaces), :mod:`~.vehicle.autopilot`,
  :mod:`~.vehicle.collision_prevention`, :mod:`~.vehicle.baseline` (the classical
  controller), :mod:`~.vehicle.clock` and the :mod:`~.vehicle.flight_controller` that flies
  them;

and what ties them: :mod:`frames` (rotations, NED/ENU) and :mod:`path` (QPMI), which both
sides use, :mod:`config`, :mod:`simulator` (the world and one flight controller, stepped)
and :mod:`decisions` (the envs' step).
"""
