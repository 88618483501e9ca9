"""The simulation core: NumPy, with its per-vehicle loops (LIDAR rays, path evaluation and
tracking, the baseline's velocity and attitude loops) compiled by Numba; no ROS, no torch;
batched over a leading axis of N vehicles.

Modules: :mod:`frames` (rotations, NED/ENU), :mod:`dynamics` (rigid body, RK4),
:mod:`path` (QPMI), :mod:`guidance` (path errors), :mod:`lidar` (rangefinder grid),
:mod:`scenarios`, :mod:`reward`, :mod:`metrics`, :mod:`observation`, :mod:`control`
(actions, inner loops and the baseline controller), :mod:`config` and :mod:`simulator` (the step
loop that ties them together).
"""
