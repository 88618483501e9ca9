"""Path-following errors and look-ahead guidance (thesis §2.3, §3.3; docs/model.md §4).

Signs: the cross-track error e > 0 when the vehicle is to the *right* of the path and the
vertical-track error h > 0 when it is *below* (NED z is down). The desired course and
elevation steer back: ``χ_r = atan2(-e, Δ)``, ``υ_r = atan2(h, sqrt(e² + Δ²))``.
The course and elevation errors are ``ssa(χ - χ_d) / π`` and ``ssa(υ - υ_d) / π``, in [-1, 1].

The vehicle's course χ and elevation υ are its velocity's (docs/model.md §4), which is
undefined at rest and turns by tens of degrees with every small change of a slow velocity: a
policy slowed in front of an obstacle saw its errors flip sign from one decision to the next
and answered each with the opposite command (a vertical column: elevation offset +0.6, -1.0,
+0.6, ... for 10 s at 0.5 m/s). :func:`vehicle_course` can blend them towards the heading below
a speed instead. """

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from quad_sim.core.path import QPMI
from quad_sim.core.path import azimuth_elevation
from quad_sim.core.path import gauss_newton
from quad_sim.core.path import point_and_tangent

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


# Each formula once, compiled for one vehicle; the batch functions below and the fused
# per-step tracking (:func:`track`) loop over it.

@numba.njit(cache=True)
def _frenet(dx, dy, dz, azimuth, elevation):
    ca, sa = math.cos(azimuth), math.sin(azimuth)
    ce, se = math.cos(elevation), math.sin(elevation)
    # Ry(υ) with υ the pitch of the tangent: its x axis is [cos υ, 0, -sin υ] (climbing up).
    horizontal = ca * dx + sa * dy
    return ce * horizontal - se * dz, -sa * dx + ca * dy, se * horizontal + ce * dz


@numba.njit(cache=True)
def ssa_scalar(angle):
    """:func:`quad_sim.core.frames.ssa` of one angle, for Numba code (the same bits)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@numba.njit(cache=True)
def _lookahead(course, elevation, path_azimuth, path_elevation, e, h, delta):
    chi_d = path_azimuth + math.atan2(-e, delta)
    ups_d = path_elevation + math.atan2(h, math.sqrt(e * e + delta * delta))
    # ssa lies in [-π, π), so the model's clip to [-1, 1] never binds.
    return ssa_scalar(course - chi_d) / math.pi, ssa_scalar(elevation - ups_d) / math.pi


@numba.njit(cache=True)
def _frenet_rows(d, azimuth, elevation, out):
    for i in range(d.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = _frenet(d[i, 0], d[i, 1], d[i, 2], azimuth[i],
                                                  elevation[i])


@numba.njit(cache=True)
def vehicle_course(vx, vy, vz, yaw, blend_speed):
    """Course and elevation of a vehicle of NED velocity (vx, vy, vz) and yaw: its velocity's
    (docs/model.md §4) or, below ``blend_speed`` > 0 (m/s), those of ``v + (blend_speed - |v|) h``,
    ``h`` the level heading (cos ψ, sin ψ, 0): the heading at rest, the velocity's from
    ``blend_speed`` up, continuous in between. (No continuous blend can be regular
    everywhere: this one is undefined flying backwards at ``blend_speed / 2``.)"""
    if blend_speed > 0.0:
        missing = blend_speed - math.sqrt(vx * vx + vy * vy + vz * vz)
        if missing > 0.0:
            vx += missing * math.cos(yaw)
            vy += missing * math.sin(yaw)
    return azimuth_elevation(vx, vy, vz)


@numba.njit(cache=True)
def _course_rows(v, yaw, blend_speed, course, elevation):
    for i in range(v.shape[0]):
        course[i], elevation[i] = vehicle_course(v[i, 0], v[i, 1], v[i, 2], yaw[i],
                                                 blend_speed)


@numba.njit(cache=True)
def _lookahead_rows(course, elevation, path_azimuth, path_elevation, e, h, deltas, chi, ups):
    for i in range(course.shape[0]):
        for k in range(deltas.shape[0]):
            chi[i, k], ups[i, k] = _lookahead(course[i], elevation[i], path_azimuth[i],
                                              path_elevation[i], e[i], h[i], deltas[k])


def serret_frenet_errors(
    position: np.ndarray, path_point: np.ndarray, azimuth: np.ndarray, elevation: np.ndarray
) -> np.ndarray:
    """ε = R_sfᵀ (position - p(s*)) with R_sf = Rz(χ_p) Ry(υ_p); returns ε (N, 3) = [along, e, h].

    Args:
        position, path_point (ndarray (N, 3)): NED, m.
        azimuth, elevation (ndarray (N,)): χ_p and υ_p, rad.
    """
    d = np.asarray(position, dtype=float) - path_point
    out = np.empty_like(d)
    _frenet_rows(d, np.asarray(azimuth, dtype=float), np.asarray(elevation, dtype=float), out)
    return out


def course_and_elevation(
    velocity_ned: np.ndarray, yaw: np.ndarray | None = None, blend_speed: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Course χ = atan2(ẏ, ẋ) and flight-path elevation υ = atan2(-ż, |(ẋ, ẏ)|) (N,) of N
    velocities (N, 3), rad; with ``blend_speed`` > 0, blended towards the ``yaw`` (N,) below
    it (:func:`vehicle_course`)."""
    v = np.asarray(velocity_ned, dtype=float)
    course, elevation = np.empty(len(v)), np.empty(len(v))
    _course_rows(v, _yaw_for(yaw, blend_speed, len(v)), float(blend_speed), course, elevation)
    return course, elevation


def checked_blend_speed(value: float, name: str = 'blend_speed') -> float:
    """A course blend speed (m/s, 0: none) as a float; ValueError naming ``name`` unless
    it is >= 0."""
    if not value >= 0:
        raise ValueError(f'{name} must be >= 0, got {value}')
    return float(value)


def _yaw_for(yaw: np.ndarray | None, blend_speed: float, n: int) -> np.ndarray:
    """The yaw (N,) a blend needs, checked (zeros when there is no blend)."""
    if checked_blend_speed(blend_speed) == 0:
        return np.zeros(n)
    if yaw is None:
        raise ValueError('a course blend (blend_speed > 0) needs the yaw')
    return np.asarray(yaw, dtype=float)


def lookahead_errors(
    course: np.ndarray,
    elevation: np.ndarray,
    path_azimuth: np.ndarray,
    path_elevation: np.ndarray,
    cross_track: np.ndarray,
    vertical_track: np.ndarray,
    lookaheads: tuple[float, ...] = LOOKAHEADS_M,
) -> tuple[np.ndarray, np.ndarray]:
    """Normalised course and elevation errors (N, K) at each look-ahead Δ (docs/model.md §4)."""
    args = [np.asarray(a, dtype=float) for a in (course, elevation, path_azimuth,
                                                 path_elevation, cross_track, vertical_track)]
    deltas = np.asarray(lookaheads, dtype=float)
    chi, ups = np.empty((len(args[0]), len(deltas))), np.empty((len(args[0]), len(deltas)))
    _lookahead_rows(*args, deltas, chi, ups)
    return chi, ups


@numba.njit(cache=True)
def _track(knots, cubics, length, last, rows, position, velocity, yaw, blend_speed, s_hint,
           seed_point, seed_tangent, deltas, s_out, eps, chi, ups, azimuth, elevation, point,
           tangent):
    for i in range(position.shape[0]):
        x, y, z = position[i, 0], position[i, 1], position[i, 2]
        if seed_point.shape[0]:  # p(s) and p'(s) at the hint, from the last call
            px, py, pz = seed_point[i, 0], seed_point[i, 1], seed_point[i, 2]
            tx, ty, tz = seed_tangent[i, 0], seed_tangent[i, 1], seed_tangent[i, 2]
        else:
            px, py, pz, tx, ty, tz = point_and_tangent(knots, cubics, length, last, rows[i],
                                                       s_hint[i])
        s = gauss_newton(s_hint[i], length[rows[i]], x, y, z, px, py, pz, tx, ty, tz)
        px, py, pz, tx, ty, tz = point_and_tangent(knots, cubics, length, last, rows[i], s)
        az, el = azimuth_elevation(tx, ty, tz)
        along, e, h = _frenet(x - px, y - py, z - pz, az, el)
        course, climb = vehicle_course(velocity[i, 0], velocity[i, 1], velocity[i, 2], yaw[i],
                                       blend_speed)
        for k in range(deltas.shape[0]):
            chi[i, k], ups[i, k] = _lookahead(course, climb, az, el, e, h, deltas[k])
        s_out[i], azimuth[i], elevation[i] = s, az, el
        eps[i, 0], eps[i, 1], eps[i, 2] = along, e, h
        point[i, 0], point[i, 1], point[i, 2] = px, py, pz
        tangent[i, 0], tangent[i, 1], tangent[i, 2] = tx, ty, tz


def track(
    path: QPMI,
    position: np.ndarray,
    velocity_ned: np.ndarray,
    s_hint: np.ndarray,
    lookaheads: tuple[float, ...] = LOOKAHEADS_M,
    previous: Tracking | None = None,
    yaw: np.ndarray | None = None,
    blend_speed: float = 0.0,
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
        yaw (ndarray (N,)), blend_speed: the course the errors are measured from blends
            towards the yaw below ``blend_speed`` (m/s; 0: the velocity's, docs/model.md §4), as in
            :func:`vehicle_course`.
    """
    # One Gauss-Newton iteration per call: seeded by the previous step's s (< 0.3 m behind),
    # the lag it leaves is about κ d δ / (1 - κ d) for curvature κ, distance d and step δ,
    # i.e. millimetres near the path and ~0.1 m of s at 15 m off a tight bend.
    position = np.asarray(position, dtype=float)
    n, k = len(position), len(lookaheads)
    s_hint = np.asarray(s_hint, dtype=float)
    rows = path.rows_of(s_hint)
    none = np.zeros((0, 3))
    seed = (none, none) if previous is None else (previous.path_point, previous.path_tangent)
    s, eps = np.empty(n), np.empty((n, 3))
    chi_e, ups_e = np.empty((n, k)), np.empty((n, k))
    azimuth, elevation = np.empty(n), np.empty(n)
    point, tangent = np.empty((n, 3)), np.empty((n, 3))
    _track(*path.arrays, rows, position, np.asarray(velocity_ned, dtype=float),
           _yaw_for(yaw, blend_speed, n), float(blend_speed), s_hint, *seed,
           np.asarray(lookaheads, dtype=float), s, eps, chi_e, ups_e, azimuth, elevation,
           point, tangent)
    return Tracking(
        s, s / path.length[rows], eps[:, 0], eps[:, 1], eps[:, 2], chi_e, ups_e, azimuth,
        elevation, point, tangent,
    )
