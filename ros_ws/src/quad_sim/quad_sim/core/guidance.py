"""Path-following errors and look-ahead guidance (thesis §2.3, §3.3; SPEC §4).

Signs: the cross-track error e > 0 when the vehicle is to the *right* of the path and the
vertical-track error h > 0 when it is *below* (NED z is down). The desired course and
elevation steer back: ``χ_r = atan2(-e, Δ)``, ``υ_r = atan2(h, sqrt(e² + Δ²))``.
The course and elevation errors are ``ssa(χ - χ_d) / π`` and ``ssa(υ - υ_d) / π``, in [-1, 1].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quad_sim.core.frames import ssa
from quad_sim.core.path import QPMI

LOOKAHEADS_M: tuple[float, ...] = (1.0, 3.0, 5.0)
"""The look-ahead distances Δ of the observation, m; Δ = 3 m drives the reward."""


@dataclass(frozen=True)
class Tracking:
    """Where N vehicles are relative to their paths.

    Attributes:
        s (ndarray (N,)): path parameter of the closest point, m.
        progress (ndarray (N,)): s / L.
        along_track (ndarray (N,)): distance ahead of the closest point along the tangent, m
            (> 0 only past the end of the path).
        cross_track (ndarray (N,)): e, m (right of the path positive).
        vertical_track (ndarray (N,)): h, m (below the path positive).
        course_error (ndarray (N, K)): χ_e at each look-ahead, in [-1, 1].
        elevation_error (ndarray (N, K)): υ_e at each look-ahead, in [-1, 1].
        path_azimuth, path_elevation (ndarray (N,)): χ_p and υ_p at s, rad.
        path_point, path_tangent (ndarray (N, 3)): p(s) and p'(s), the start of the next
            call's closest-point step.
    """

    s: np.ndarray
    progress: np.ndarray
    along_track: np.ndarray
    cross_track: np.ndarray
    vertical_track: np.ndarray
    course_error: np.ndarray
    elevation_error: np.ndarray
    path_azimuth: np.ndarray
    path_elevation: np.ndarray
    path_point: np.ndarray
    path_tangent: np.ndarray


def serret_frenet_errors(
    position: np.ndarray, path_point: np.ndarray, azimuth: np.ndarray, elevation: np.ndarray
) -> np.ndarray:
    """ε = R_sfᵀ (position - p(s*)) with R_sf = Rz(χ_p) Ry(υ_p); returns ε (N, 3) = [along, e, h].

    Args:
        position, path_point (ndarray (N, 3)): NED, m.
        azimuth, elevation (ndarray (N,)): χ_p and υ_p, rad.
    """
    d = np.asarray(position, dtype=float) - path_point
    ca, sa = np.cos(azimuth), np.sin(azimuth)
    ce, se = np.cos(elevation), np.sin(elevation)
    # Ry(υ) with υ the pitch of the tangent: its x axis is [cos υ, 0, -sin υ] (climbing up).
    horizontal = ca * d[:, 0] + sa * d[:, 1]
    along = ce * horizontal - se * d[:, 2]
    cross = -sa * d[:, 0] + ca * d[:, 1]
    vertical = se * horizontal + ce * d[:, 2]
    return np.stack((along, cross, vertical), axis=-1)


def course_and_elevation(velocity_ned: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Course χ = atan2(ẏ, ẋ) and flight-path elevation υ = atan2(-ż, |(ẋ, ẏ)|), rad."""
    v = np.asarray(velocity_ned, dtype=float)
    return np.arctan2(v[:, 1], v[:, 0]), np.arctan2(-v[:, 2], np.hypot(v[:, 0], v[:, 1]))


def lookahead_errors(
    course: np.ndarray,
    elevation: np.ndarray,
    path_azimuth: np.ndarray,
    path_elevation: np.ndarray,
    cross_track: np.ndarray,
    vertical_track: np.ndarray,
    lookaheads: tuple[float, ...] = LOOKAHEADS_M,
) -> tuple[np.ndarray, np.ndarray]:
    """Normalised course and elevation errors (N, K) at each look-ahead Δ (SPEC §4)."""
    delta = np.asarray(lookaheads, dtype=float)[None, :]
    e, h = cross_track[:, None], vertical_track[:, None]
    chi_d = path_azimuth[:, None] + np.arctan2(-e, delta)
    ups_d = path_elevation[:, None] + np.arctan2(h, np.sqrt(e * e + delta * delta))
    # ssa lies in [-π, π), so the SPEC's clip to [-1, 1] never binds.
    chi_e = ssa(course[:, None] - chi_d) / np.pi
    ups_e = ssa(elevation[:, None] - ups_d) / np.pi
    return chi_e, ups_e


def track(
    path: QPMI,
    position: np.ndarray,
    velocity_ned: np.ndarray,
    s_hint: np.ndarray,
    lookaheads: tuple[float, ...] = LOOKAHEADS_M,
    previous: Tracking | None = None,
) -> Tracking:
    """Closest point, path errors and look-ahead errors of N vehicles.

    Args:
        path: B = N paths, or one path shared by all vehicles.
        position (ndarray (N, 3)): NED, m.
        velocity_ned (ndarray (N, 3)): world velocity, m/s.
        s_hint (ndarray (N,)): the previous closest s, m (0 at the start).
        lookaheads: Δ values, m.
        previous: the tracking at ``s_hint`` (the last call's), if there is one: its path
            point and tangent save evaluating them again (the result is the same).
    """
    # One Gauss-Newton iteration per call: seeded by the previous step's s (< 0.3 m behind),
    # the lag it leaves is about κ d δ / (1 - κ d) for curvature κ, distance d and step δ,
    # i.e. millimetres near the path and ~0.1 m of s at 15 m off a tight bend.
    if previous is None:
        s = path.closest(position, s_hint, iterations=1)
    else:
        s = path.gauss_newton_step(position, s_hint, previous.path_point, previous.path_tangent)
    point, tangent, azimuth, elevation_p = path.point_and_direction(s)
    eps = serret_frenet_errors(position, point, azimuth, elevation_p)
    course, elevation = course_and_elevation(velocity_ned)
    chi_e, ups_e = lookahead_errors(
        course, elevation, azimuth, elevation_p, eps[:, 1], eps[:, 2], lookaheads
    )
    length = path.length if path.batch_size > 1 else path.length[0]
    return Tracking(
        s, s / length, eps[:, 0], eps[:, 1], eps[:, 2], chi_e, ups_e, azimuth, elevation_p,
        point, tangent,
    )
