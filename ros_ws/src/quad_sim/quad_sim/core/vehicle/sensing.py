"""What the vehicle side is handed: its state estimate and what its LIDAR returned.

The vehicle's loops (:mod:`autopilot`, :mod:`collision_prevention`), the baseline and a policy
take a :class:`Sensing` and nothing else of the simulator: it holds no sphere and no true
state, so no function on that side can read them (docs/model.md §12, §13). The simulator and
the twin's nodes build it from the estimate and the latest scan (:func:`scan_returns`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from quad_sim.core import frames
from quad_sim.core.world.lidar import LidarConfig
from quad_sim.core.world.lidar import ray_directions


class Sensing(NamedTuple):
    """The vehicle side's view of N vehicles."""

    estimate: np.ndarray
    """(N, 13) the packed state estimate (:class:`~quad_sim.core.world.dynamics.QuadState`)."""
    navigation: np.ndarray
    """(N, 17) the navigation observation of the estimate."""
    returns: np.ndarray
    """(N, R, 3) the latest scan's returns, NED, m: where each ray hit, placed by the estimate
    of the scan's moment; held until the next scan."""
    hit: np.ndarray
    """(N, R) bool: which rays of that scan returned (the others read the maximum range)."""


def scan_returns(ranges: np.ndarray, estimate: np.ndarray,
                 config: LidarConfig) -> tuple[np.ndarray, np.ndarray]:
    """The returns (N, R, 3) and hit flags (N, R) of scans ``ranges`` (N, H, W) taken at
    estimated states ``estimate`` (N, 13): each ray's direction by the estimated yaw and
    pitch, out to its range from the estimated position."""
    n = len(ranges)
    flat = np.asarray(ranges, dtype=float).reshape(n, -1)
    euler = frames.quat_to_euler(estimate[:, 3:7])
    dirs = ray_directions(euler[:, 2], euler[:, 1], config)
    points = estimate[:, None, 0:3] + dirs * flat[:, :, None]
    return points, flat < config.max_range


def no_returns(n: int, config: LidarConfig) -> tuple[np.ndarray, np.ndarray]:
    """Returns and hit flags of N vehicles before their first scan: none."""
    rays = config.n_azimuth * config.n_elevation
    return np.zeros((n, rays, 3)), np.zeros((n, rays), dtype=bool)
