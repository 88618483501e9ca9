"""The vehicle side of the core: what the quadcopter's own computer holds and does.

It is handed only a :class:`~quad_sim.core.vehicle.sensing.Sensing` (its state estimate and
its LIDAR's returns) and its config: the observation a policy sees, path tracking, the action
spaces, the autopilot and collision prevention, the baseline, the decisions' clock and the
:class:`~quad_sim.core.vehicle.flight_controller.FlightController` that holds them. From the
world side (:mod:`quad_sim.core.world`) it takes types and config only, and the LIDAR's
geometry (its rays' directions and the grid it reports); a test holds it to that.
"""
