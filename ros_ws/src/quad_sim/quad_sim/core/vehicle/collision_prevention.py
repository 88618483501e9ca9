"""Collision prevention in the autopilot (docs/model.md §12), after PX4's ``CP_DIST``, from
what the LIDAR returned.

As PX4's works from its distance sensors, this one works from the latest scan's returns
(:class:`~quad_sim.core.vehicle.sensing.Sensing`), held between scans: the commanded velocity's
component towards each return is capped at ``sqrt(2 brake (gap - stop_distance))``, ``gap``
the distance to the return less the safety radius. What flies across the returns stays, so
the vehicle slides along a surface and stops short of one head on. Its settings are their own
config section, :class:`CollisionPrevention` (``prevention``), as PX4's ``CP_*`` parameters
are apart from its velocity loop's ``MPC_*``; it is on where ``prevention.stop_distance`` is
set, for ``velocity_command`` actions.

Head on, nothing flies across, and the vehicle waits in front of the obstacle for as long as
it is asked to fly into it. As PX4's ``CP_GUIDE_ANG`` lets its prevention do, the autopilot
may then turn the commanded direction by up to ``prevention.guide_angle_deg``
(:func:`guide_velocity`): to the direction, of those it tries on two cones round the command,
whose capped velocity keeps the most speed along the way it was turned, ``|v| cos(turn)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np


@dataclass(frozen=True)
class CollisionPrevention:
    """Collision prevention's settings (docs/model.md §12.3): where the autopilot caps and
    turns a commanded velocity from the LIDAR's returns, whatever the action says."""

    stop_distance: float | None = None
    """None: off. Else the commanded velocity's component towards each return is capped at
    ``sqrt(2 brake (gap - stop_distance))``, ``gap`` the distance to the return less the
    safety radius (PX4's ``CP_DIST``). What flies along the surface stays, so the vehicle
    slides along a sphere, and plans to come to rest ``stop_distance`` m short of one head on
    (the velocity loop's lag takes up most of that); it is the only way to fly below a
    velocity command's ``min_speed``."""
    brake: float = 3.0
    """The deceleration that cap plans for, m/s² (below the velocity loop's limit, which also
    has to absorb its lag)."""
    guide_angle_deg: float = 0.0
    """How far it may turn a command it caps, deg (after PX4's ``CP_GUIDE_ANG``;
    :func:`guide_velocity`): to the direction, of those it tries, that keeps the most speed
    along the way it was turned, so that a vehicle sent head on into a sphere goes round it
    rather than waiting in front of it. 0: never turned."""

    def __post_init__(self) -> None:
        if self.stop_distance is not None and not self.stop_distance >= 0:
            raise ValueError(f'stop_distance must be >= 0 (or None), got {self.stop_distance}')
        if not self.brake > 0:
            raise ValueError(f'brake must be > 0, got {self.brake}')
        if not 0 <= self.guide_angle_deg <= 90:
            raise ValueError(f'guide_angle_deg must be in [0, 90], got {self.guide_angle_deg}')

    @property
    def active(self) -> bool:
        return self.stop_distance is not None


@numba.njit(cache=True)
def cap_velocity(position, wanted, returns, hit, safety_radius, stop_distance, brake):
    """Caps, in place, the component of the velocity ``wanted`` (3,) towards each return of
    ``returns`` (R, 3) that ``hit`` (R,) flags at ``sqrt(2 brake (gap - stop_distance))``,
    ``gap`` the distance from ``position`` (3,) to the return less ``safety_radius``; what is
    left across it stays. (The autopilot caps through :func:`guide_into`, with a scratch it
    allocates once a batch.)"""
    near = np.empty((returns.shape[0], 5))
    speed = math.sqrt(wanted[0] ** 2 + wanted[1] ** 2 + wanted[2] ** 2)
    _cap(wanted, near, _near_returns(position, returns, hit, safety_radius, stop_distance,
                                     brake, speed, near))


@numba.njit(cache=True)
def _near_returns(position, returns, hit, safety_radius, stop_distance, brake, speed, near):
    """Writes to ``near`` (R, 5), in the scan's order, the offset (3), distance and allowed
    speed of each return that can cap a velocity of at most ``speed``, and returns how many.
    A cap never raises a speed, so a return that allows more than it is passed over."""
    # The margin covers the guide's tries, whose speed exceeds the command's by up to 5e-7
    # where its cross vectors are not quite orthogonal to it (a command within 1e-6 of
    # vertical); keeping a row that cannot cap changes nothing.
    reach = speed * (1.0 + 1e-5)
    m = 0
    for k in range(returns.shape[0]):
        if not hit[k]:
            continue
        dx = returns[k, 0] - position[0]
        dy = returns[k, 1] - position[1]
        dz = returns[k, 2] - position[2]
        dist = math.sqrt(dx * dx + dy * dy + dz * dz)
        if dist <= 0.0:
            continue
        allowed = math.sqrt(2.0 * brake * max(dist - safety_radius - stop_distance, 0.0))
        if allowed > reach:
            continue
        near[m, 0], near[m, 1], near[m, 2], near[m, 3], near[m, 4] = dx, dy, dz, dist, allowed
        m += 1
    return m


@numba.njit(cache=True)
def _cap(wanted, near, m):
    """The cap of :func:`cap_velocity`, in place, from the first ``m`` rows of ``near``
    (:func:`_near_returns`)."""
    for j in range(m):
        dx, dy, dz, dist, allowed = near[j, 0], near[j, 1], near[j, 2], near[j, 3], near[j, 4]
        towards = (wanted[0] * dx + wanted[1] * dy + wanted[2] * dz) / dist
        if towards > allowed:
            excess = (towards - allowed) / dist
            wanted[0] -= excess * dx
            wanted[1] -= excess * dy
            wanted[2] -= excess * dz


GUIDE_DIRECTIONS = (0.0, 1.0, 0.5, 1.5, 0.25, 1.25, 0.75, 1.75)
"""Where the guide tries a turned command on each of its two cones (at half and all of its
angle), as angles round the command, in units of pi, from its horizontal: to either side
first, then either way across in the command's vertical plane, then between."""


@numba.njit(cache=True)
def guide_velocity(position, wanted, returns, hit, safety_radius, stop_distance, brake,
                   guide_angle):
    """:func:`cap_velocity`, in place, of ``wanted`` (3,) turned by at most ``guide_angle``
    (rad): of the command and the directions :data:`GUIDE_DIRECTIONS` on each of the cones of
    half and all of that angle round it, the one whose capped speed times the cosine of its
    turn is the largest (a turn costs what it takes off the speed along the command, so a
    cap that takes little is not worth one); the first tried of those that tie. A command
    the cap leaves as it was is not turned."""
    guide_into(position, wanted, returns, hit, safety_radius, stop_distance, brake,
               guide_angle, np.empty((returns.shape[0], 5)))


@numba.njit(cache=True)
def guide_into(position, wanted, returns, hit, safety_radius, stop_distance, brake,
               guide_angle, near):
    """:func:`guide_velocity` with ``near`` as its scratch (at least as many rows as
    ``returns``, 5 columns): the returns that can cap the command are found once, and all its
    tries are capped by those alone."""
    if near.shape[0] < returns.shape[0] or near.shape[1] != 5:
        raise ValueError('guide_into: near must have shape (>= R, 5)')
    w0, w1, w2 = wanted[0], wanted[1], wanted[2]
    speed = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    # Every try has the command's speed: the same returns can cap each.
    m = _near_returns(position, returns, hit, safety_radius, stop_distance, brake, speed,
                      near)
    _cap(wanted, near, m)
    kept = math.sqrt(wanted[0] ** 2 + wanted[1] ** 2 + wanted[2] ** 2)
    # Relative margins: a cap that barely acts, or a tie, must not turn on a rounding.
    if guide_angle <= 0.0 or speed <= 0.0 or kept >= speed * (1.0 - 1e-9):
        return
    d0, d1, d2 = w0 / speed, w1 / speed, w2 / speed
    # Two unit vectors across d: one horizontal, one in d's vertical plane.
    horizontal = math.hypot(d0, d1)
    if horizontal > 1e-6:
        s0, s1, s2 = -d1 / horizontal, d0 / horizontal, 0.0
    else:  # straight up or down
        s0, s1, s2 = 0.0, 1.0, 0.0
    n0, n1, n2 = d1 * s2 - d2 * s1, d2 * s0 - d0 * s2, d0 * s1 - d1 * s0
    b0, b1, b2 = wanted[0], wanted[1], wanted[2]
    trial = np.empty(3)
    for ring in (0.5 * guide_angle, guide_angle):
        c, s = math.cos(ring), math.sin(ring)
        for turn in GUIDE_DIRECTIONS:
            a, b = math.cos(math.pi * turn), math.sin(math.pi * turn)
            trial[0] = speed * (c * d0 + s * (a * s0 + b * n0))
            trial[1] = speed * (c * d1 + s * (a * s1 + b * n1))
            trial[2] = speed * (c * d2 + s * (a * s2 + b * n2))
            _cap(trial, near, m)
            score = c * math.sqrt(trial[0] ** 2 + trial[1] ** 2 + trial[2] ** 2)
            if score > kept * (1.0 + 1e-9):
                kept = score
                b0, b1, b2 = trial[0], trial[1], trial[2]
    wanted[0], wanted[1], wanted[2] = b0, b1, b2
