"""The observation layout (thesis §3.3, docs/model.md §8), defined once.

``navigation`` (N, 17), float32:

====  =========================  =====================================  ======
idx   name                       meaning                                unit
====  =========================  =====================================  ======
0-2   u, v, w                    body velocity (FRD)                    m/s
3-5   p, q, r                    body rates                             rad/s
6-8   roll, pitch, yaw           zyx Euler angles (NED)                 rad
9-14  chi_e_1 .. upsilon_e_5     course / elevation errors, Δ = 1, 3, 5  [-1, 1]
15    cross_track_error          e (right of the path positive)         m
16    vertical_track_error       h (below the path positive)            m
====  =========================  =====================================  ======

``lidar`` (N, 1, 15, 15), float32: the closeness grid (rows elevation -90° to 90°, columns
azimuth -168° to 168° relative to the heading), 0 = nothing within range, 1 = touching.

``action`` (N, 4), float32, only with ``SimConfig.observe_action``: the action (in [-1, 1])
held over the last decision, zeros at the start of an episode.
"""

from __future__ import annotations

import numpy as np

from quad_sim.core import frames
from quad_sim.core.path import QPMI
from quad_sim.core.vehicle.guidance import LOOKAHEADS_M
from quad_sim.core.vehicle.guidance import Tracking
from quad_sim.core.vehicle.guidance import track
from quad_sim.core.world.dynamics import POSITION
from quad_sim.core.world.dynamics import QUATERNION
from quad_sim.core.world.dynamics import VELOCITY
from quad_sim.core.world.lidar import closeness


def navigation_fields(lookaheads: tuple[float, ...] = LOOKAHEADS_M) -> tuple[str, ...]:
    """Names of the navigation entries, in order."""
    errors = []
    for d in lookaheads:
        tag = f'{d:g}'
        errors += [f'chi_e_{tag}', f'upsilon_e_{tag}']
    return ('u', 'v', 'w', 'p', 'q', 'r', 'roll', 'pitch', 'yaw', *errors,
            'cross_track_error', 'vertical_track_error')


NAVIGATION_FIELDS: tuple[str, ...] = navigation_fields()
NAVIGATION_INDEX: dict[str, int] = {name: i for i, name in enumerate(NAVIGATION_FIELDS)}
NAV = slice(0, 6)
EULER = slice(6, 9)


def navigation(nu: np.ndarray, euler: np.ndarray, tracking: Tracking) -> np.ndarray:
    """The navigation vector (N, 9 + 2K + 2) of body velocities ``nu`` (N, 6), Euler angles
    ``euler`` (N, 3) and the path tracking of K look-aheads."""
    k = tracking.course_error.shape[1]
    # Filled in place: a stack, a concatenation and a cast cost ~4x as much for one vehicle.
    out = np.empty((len(nu), 11 + 2 * k), dtype=np.float32)
    out[:, :6] = nu
    out[:, 6:9] = euler
    out[:, 9:9 + 2 * k:2] = tracking.course_error
    out[:, 10:10 + 2 * k:2] = tracking.elevation_error
    out[:, 9 + 2 * k] = tracking.cross_track
    out[:, 10 + 2 * k] = tracking.vertical_track
    return out


def observe_navigation(
    path: QPMI,
    states: np.ndarray,
    lookaheads: tuple[float, ...],
    previous: Tracking | None = None,
    euler: np.ndarray | None = None,
    course_blend_speed: float = 0.0,
) -> tuple[Tracking, np.ndarray]:
    """The tracking and the navigation vector (N, 17) of N packed states (N, 13): the
    vehicle's estimates (the simulator also tracks the truth with it, for the reward).
    ``previous`` is the last step's tracking, which seeds the closest-point search; None at
    the start of an episode, where the search starts at s = 0. ``euler`` (N, 3) are the
    states' Euler angles if the caller has them already (the LIDAR needs them too).
    ``course_blend_speed``: :attr:`SimConfig.course_blend_speed`."""
    quat = states[:, QUATERNION]
    velocity_ned = frames.rotate(quat, states[:, VELOCITY])
    s_hint = np.zeros(len(states)) if previous is None else previous.s
    euler = frames.quat_to_euler(quat) if euler is None else euler
    tracking = track(path, states[:, POSITION], velocity_ned, s_hint, lookaheads, previous,
                     euler[:, 2], course_blend_speed)
    return tracking, navigation(states[:, VELOCITY.start:], euler, tracking)


def lidar_grid(ranges: np.ndarray, max_range: float) -> np.ndarray:
    """The ``lidar`` observation (N, 1, H, W) float32 of ranges (N, H, W)."""
    return closeness(ranges, max_range)[:, None]


def observe(
    path: QPMI,
    states: np.ndarray,
    ranges: np.ndarray,
    lookaheads: tuple[float, ...],
    max_range: float,
    previous: Tracking | None = None,
    euler: np.ndarray | None = None,
    course_blend_speed: float = 0.0,
) -> tuple[Tracking, np.ndarray, np.ndarray]:
    """The observation of N packed states (N, 13) with LIDAR ranges (N, H, W):
    (tracking, navigation (N, 17), closeness (N, 1, H, W) float32), from
    :func:`observe_navigation` and :func:`lidar_grid`. The simulator and the ROS policy node
    both build it from these, so a policy sees the same numbers in training and on the
    twin."""
    tracking, nav = observe_navigation(path, states, lookaheads, previous, euler,
                                       course_blend_speed)
    return tracking, nav, lidar_grid(ranges, max_range)


def observation_dict(
    navigation: np.ndarray, closeness: np.ndarray, action: np.ndarray, observe_action: bool
) -> dict[str, np.ndarray]:
    """The observation a controller is asked with: ``navigation`` and ``lidar``, and the held
    ``action`` where the config observes it (``SimConfig.observe_action``)."""
    obs = {'navigation': navigation, 'lidar': closeness}
    if observe_action:
        obs['action'] = action
    return obs
