"""Spherical LIDAR: a 15 x 15 grid of rangefinders against spheres (thesis §3.2, SPEC §5).

Ray (i, j) has elevation ``b_i`` (rows, -90° = straight down to +90° = straight up) and
azimuth ``a_j`` (columns, -168° to +168° in 24° steps; column 7 looks straight ahead), relative
to the vehicle's yaw and pitch; roll is ignored, as on a yaw-pitch gimbal. In the sensor frame
the direction is ``[cos a cos b, sin a cos b, -sin b]``; the world direction is
``Rz(ψ) Ry(θ)`` times that. Ranges are exact ray-sphere intersections, capped at the maximum
range when nothing is hit; a sensor inside a sphere reads 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from dataclasses import field

import numpy as np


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
        if self.n_azimuth < 1 or self.n_elevation < 2 or not self.max_range > 0:
            raise ValueError(
                f'LidarConfig needs n_azimuth >= 1, n_elevation >= 2 and max_range > 0, got '
                f'{self.n_azimuth}, {self.n_elevation}, {self.max_range}'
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
    positions = np.asarray(positions, dtype=float)
    n = positions.shape[0]
    centers = np.asarray(centers, dtype=float).reshape(n, -1, 3)
    radii = np.asarray(radii, dtype=float).reshape(n, -1)
    ranges = np.full((n, config.directions.shape[0]), config.max_range, dtype=np.float32)
    oc = centers - positions[:, None, :]
    dist_sq = np.einsum('nkj,nkj->nk', oc, oc)
    # Only spheres that reach into range can be hit: compact them to the front so the
    # (N, k, R) work scales with the spheres in view, not all of them.
    reach = config.max_range + radii
    visible = (radii > 0) & (dist_sq < reach * reach)
    k = int(visible.sum(axis=1).max(initial=0))
    if k == 0:
        return ranges.reshape(n, *config.shape)
    if k < radii.shape[1]:
        order = np.argsort(~visible, axis=1, kind='stable')[:, :k]
        rows = np.arange(n)[:, None]
        oc, dist_sq = oc[rows, order], dist_sq[rows, order]
        radii, visible = radii[rows, order], visible[rows, order]
    # Rotate the spheres into the sensor frame, (Rz(ψ) Ry(θ))ᵀ, instead of rotating every
    # ray: then one (N k, 3) x (3, R) product gives each ray's distance to closest approach.
    cy, sy = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    cp, sp = np.cos(pitch)[:, None], np.sin(pitch)[:, None]
    hx = cy * oc[..., 0] + sy * oc[..., 1]
    local = np.stack(
        (cp * hx - sp * oc[..., 2], cy * oc[..., 1] - sy * oc[..., 0], sp * hx + cp * oc[..., 2]),
        axis=-1,
    )
    # float32 here: ranges need no better than µm, and these (N, k, R) arrays are most of a
    # step's memory traffic. In-place operations keep it to a few passes.
    dirs = config.directions.T.astype(np.float32)
    tca = (local.reshape(-1, 3).astype(np.float32) @ dirs).reshape(n, k, -1)  # (N, k, R)
    # From outside a sphere, a ray hits it iff its distance to closest approach tca reaches
    # the tangent length sqrt(|oc|² - r²); the hit is at tca - sqrt(tca² - |oc|² + r²).
    c = (radii * radii - dist_sq).astype(np.float32)
    tangent = np.where(visible, np.sqrt(np.maximum(-c, 0.0)), np.inf).astype(np.float32)
    miss = tca < tangent[..., None]
    t = tca * tca
    t += c[..., None]
    np.maximum(t, 0.0, out=t)
    np.sqrt(t, out=t)
    np.subtract(tca, t, out=t)
    np.putmask(t, miss, np.float32(np.inf))
    np.minimum(ranges, t.min(axis=1), out=ranges)
    inside = np.any(visible & (dist_sq <= radii * radii), axis=1)
    ranges[inside] = 0.0
    return ranges.reshape(n, *config.shape)


def closeness(ranges: np.ndarray, max_range: float) -> np.ndarray:
    """Closeness ``clip(1 - d / d_max, 0, 1)`` of ranges (any shape); 1 is touching."""
    # np.minimum/maximum: several times cheaper than np.clip.
    return np.minimum(np.maximum(1.0 - np.asarray(ranges) / max_range, 0.0), 1.0)
