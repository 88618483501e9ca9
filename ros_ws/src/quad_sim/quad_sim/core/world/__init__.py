"""The world side of the core: what is true whatever the vehicle believes.

The rigid-body dynamics and the disturbances (wind, drag, the airframe's error, sensor noise),
the LIDAR's ray cast against the spheres, the scenarios that lay out a path and its spheres,
and what is measured on the truth: the reward, the episode's end rules and the metrics. The
vehicle side (:mod:`quad_sim.core.vehicle`) never reads it.
"""
