"""Spherical LIDAR: a 15 x 15 grid of rangefinders against spheres (thesis §3.2, docs/model.md §5).

Ray (i, j) has elevation ``b_i`` (rows, -90° = straight down to +90° = straight up) and
azimuth ``a_j`` (columns, -168° to +168° in 24° steps; column 7 looks straight ahead), relative
to the vehicle's yaw and pitch; roll is ignored, as on a yaw-pitch gimbal. In the sensor frame
the direction is ``[cos a cos b, sin a cos b, -sin b]``; the world direction is
``Rz(ψ) Ry(θ)`` times that. Ranges are exact ray-sphere intersections, capped at the maximum
range when nothing is hit; a sensor inside a sphere reads 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from dataclasses import field

import numba
import numpy as np

from quad_sim.core import frames

MAX_RAYS_PER_AXIS = 1000
"""The most rays a grid has along each axis: far beyond any sensor's 15 x 15 here, and far
below the gigabytes a typo of a few zeros would have the rays allocate."""


@dataclass(frozen=True)
class LidarConfig:
    """Geometry of the rangefinder grid; the defaults are the thesis's."""

    n_azimuth: int = 15
    """Columns: azimuths evenly spaced over 360° without repeating ±180°."""
    n_elevation: int = 15
    """Rows: elevations from -90° to +90° inclusive."""
    max_range: float = 25.0
    """Maximum range d_max, m."""
    azimuth: np.ndarray = field(init=False, repr=False, compare=False)
    """(n_azimuth,) column azimuths, rad."""
    elevation: np.ndarray = field(init=False, repr=False, compare=False)
    """(n_elevation,) row elevations, rad."""
    directions: np.ndarray = field(init=False, repr=False, compare=False)
    """(n_elevation * n_azimuth, 3) sensor-frame unit ray directions, row-major."""

    def __post_init__(self) -> None:
        if (not 1 <= self.n_azimuth <= MAX_RAYS_PER_AXIS
                or not 2 <= self.n_elevation <= MAX_RAYS_PER_AXIS or not self.max_range > 0):
            raise ValueError(
                f'LidarConfig needs n_azimuth in [1, {MAX_RAYS_PER_AXIS}], n_elevation in [2, '
                f'{MAX_RAYS_PER_AXIS}] and max_range > 0, got {self.n_azimuth}, '
                f'{self.n_elevation}, {self.max_range}'
            )
        step = 2.0 * np.pi / self.n_azimuth
        az = -np.pi + step * (np.arange(self.n_azimuth) + 0.5)
        el = np.linspace(-np.pi / 2, np.pi / 2, self.n_elevation)
        b, a = np.meshgrid(el, az, indexing='ij')
        dirs = np.stack(
            (np.cos(a) * np.cos(b), np.sin(a) * np.cos(b), -np.sin(b)), axis=-1
        ).reshape(-1, 3)
        for name, value in (('azimuth', az), ('elevation', el), ('directions', dirs)):
            value.flags.writeable = False
            object.__setattr__(self, name, value)

    @property
    def shape(self) -> tuple[int, int]:
        return (self.n_elevation, self.n_azimuth)


def ray_directions(yaw: np.ndarray, pitch: np.ndarray, config: LidarConfig) -> np.ndarray:
    """World (NED) unit directions (N, R, 3) of every ray for N sensors."""
    cy, sy = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    cp, sp = np.cos(pitch)[:, None], np.sin(pitch)[:, None]
    dx, dy, dz = config.directions.T
    # Ry(θ) then Rz(ψ).
    px = cp * dx + sp * dz
    pz = -sp * dx + cp * dz
    return np.stack((cy * px - sy * dy, sy * px + cy * dy, pz), axis=-1)


def scan(
    positions: np.ndarray,
    yaw: np.ndarray,
    pitch: np.ndarray,
    centers: np.ndarray,
    radii: np.ndarray,
    config: LidarConfig = LidarConfig(),
) -> np.ndarray:
    """Ranges of the grid against spheres.

    Args:
        positions (ndarray (N, 3)): sensor positions, NED, m.
        yaw, pitch (ndarray (N,)): sensor yaw and pitch, rad.
        centers (ndarray (N, K, 3)): sphere centres, NED, m.
        radii (ndarray (N, K)): sphere radii, m; 0 means no sphere.
        config: grid geometry.

    Returns:
        ndarray (N, n_elevation, n_azimuth) float32: range of each ray, m, in [0, max_range].
    """
    positions = np.ascontiguousarray(positions, dtype=float)
    n = positions.shape[0]
    centers = np.ascontiguousarray(centers, dtype=float).reshape(n, -1, 3)
    radii = np.ascontiguousarray(radii, dtype=float).reshape(n, -1)
    yaw = np.ascontiguousarray(yaw, dtype=float).reshape(n)
    pitch = np.ascontiguousarray(pitch, dtype=float).reshape(n)
    ranges = np.empty((n, config.directions.shape[0]), dtype=np.float32)
    _cast(positions, yaw, pitch, centers, radii, config.directions, config.max_range, ranges)
    return ranges.reshape(n, *config.shape)


def scan_states(
    x: np.ndarray, centers: np.ndarray, radii: np.ndarray, config: LidarConfig = LidarConfig()
) -> tuple[np.ndarray, np.ndarray]:
    """The scans of N vehicles at packed states ``x`` (N, 13) (position and attitude; see
    :class:`~quad_sim.core.world.dynamics.QuadState`): the one way a state is scanned, by the
    simulator and by the twin's LIDAR node alike.

    Returns:
        ranges (ndarray (N, n_elevation, n_azimuth) float32, m) and the Euler angles
        (ndarray (N, 3), rad) of the attitudes, which the sensor's yaw and pitch are.
    """
    euler = frames.quat_to_euler(x[:, 3:7])
    return scan(x[:, 0:3], euler[:, 2], euler[:, 1], centers, radii, config), euler


# Compiled: NumPy's version of this loop cost 5-20x more (a dozen calls on (N, K, R)
# temporaries for N = 1024, call overhead for N = 1; scripts/bench_env.py), and the LIDAR was
# the largest part of a step. Cached on disk, so only the first process after an install
# compiles it.
@numba.njit(cache=True)
def _cast(positions, yaw, pitch, centers, radii, directions, max_range, out):
    n, k = radii.shape
    rays = directions.shape[0]
    for i in range(n):
        out[i, :] = max_range
        cy, sy = math.cos(yaw[i]), math.sin(yaw[i])
        cp, sp = math.cos(pitch[i]), math.sin(pitch[i])
        for j in range(k):
            r = radii[i, j]
            ox = centers[i, j, 0] - positions[i, 0]
            oy = centers[i, j, 1] - positions[i, 1]
            oz = centers[i, j, 2] - positions[i, 2]
            dist_sq = ox * ox + oy * oy + oz * oz
            if r <= 0.0 or dist_sq >= (max_range + r) ** 2:
                continue  # no sphere, or out of reach of every ray
            if dist_sq <= r * r:
                out[i, :] = 0.0  # the sensor is inside it
                break
            # The sphere in the sensor frame, (Rz(ψ) Ry(θ))ᵀ (oc), instead of every ray in
            # the world: then a ray's distance to closest approach is one dot product.
            hx = cy * ox + sy * oy
            lx, ly, lz = cp * hx - sp * oz, cy * oy - sy * ox, sp * hx + cp * oz
            # From outside, a ray hits iff its distance to closest approach tca reaches the
            # tangent length sqrt(|oc|² - r²); the hit is at tca - sqrt(tca² - |oc|² + r²).
            c = r * r - dist_sq
            tangent = math.sqrt(-c)
            for ray in range(rays):
                tca = lx * directions[ray, 0] + ly * directions[ray, 1] + lz * directions[ray, 2]
                if tca >= tangent:
                    hit = tca - math.sqrt(max(tca * tca + c, 0.0))
                    if hit < out[i, ray]:
                        out[i, ray] = hit


def closeness(ranges: np.ndarray, max_range: float) -> np.ndarray:
    """Closeness ``clip(1 - d / d_max, 0, 1)`` float32 of ranges (any shape); 1 is touching."""
    ranges = np.ascontiguousarray(ranges)
    out = np.empty(ranges.shape, dtype=np.float32)
    _closeness(ranges.reshape(-1), max_range, out.reshape(-1))
    return out


# Compiled: NumPy's four passes and a cast over N x 225 ranges cost a step at N = 1024 more
# than the ray cast (scripts/bench_env.py); the arithmetic is NumPy's, in float64.
@numba.njit(cache=True)
def _closeness(ranges, max_range, out):
    for i in range(ranges.shape[0]):
        out[i] = min(max(1.0 - ranges[i] / max_range, 0.0), 1.0)
