"""Collision prevention in the autopilot (docs/model.md §12), after PX4's ``CP_DIST``, from
what the LIDAR returned.

As PX4's works from its distance sensors, this one works from the latest scan's returns
(:class:`~quad_sim.core.sensing.Sensing`), held between scans: the commanded velocity's
component towards each return is capped at ``sqrt(2 brake (gap - stop_distance))``, ``gap``
the distance to the return less the safety radius. What flies across the returns stays, so
the vehicle slides along a surface and stops short of one head on. It is on where
``velocity_command.stop_distance`` is set (:class:`~quad_sim.core.actions.VelocityCommand`).
"""

from __future__ import annotations

import math

import numba


@numba.njit(cache=True)
def cap_velocity(position, wanted, returns, hit, safety_radius, stop_distance, brake):
    """Caps, in place, the component of the velocity ``wanted`` (3,) towards each return of
    ``returns`` (R, 3) that ``hit`` (R,) flags at ``sqrt(2 brake (gap - stop_distance))``,
    ``gap`` the distance from ``position`` (3,) to the return less ``safety_radius``; what is
    left across it stays."""
    for k in range(returns.shape[0]):
        if not hit[k]:
            continue
        dx = returns[k, 0] - position[0]
        dy = returns[k, 1] - position[1]
        dz = returns[k, 2] - position[2]
        dist = math.sqrt(dx * dx + dy * dy + dz * dz)
        if dist <= 0.0:
            continue
        towards = (wanted[0] * dx + wanted[1] * dy + wanted[2] * dz) / dist
        allowed = math.sqrt(2.0 * brake * max(dist - safety_radius - stop_distance, 0.0))
        if towards > allowed:
            excess = (towards - allowed) / dist
            wanted[0] -= excess * dx
            wanted[1] -= excess * dy
            wanted[2] -= excess * dz
