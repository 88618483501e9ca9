"""Rotations and the one place where frames change.

Conventions (used by every module of the core):

- World frame NED (x north, y east, z down), body frame FRD (x forward, y right, z down).
- Euler angles are zyx (yaw ψ, then pitch θ, then roll φ): ``R = Rz(ψ) Ry(θ) Rx(φ)`` maps body
  vectors to world vectors.
- Quaternions are arrays ``(..., 4)`` scalar first, ``(w, x, y, z)``, rotating body to world.
- ROS uses REP 103: world ENU ("map") and body FLU ("base_link"). :func:`ned_to_enu`,
  :func:`frd_to_flu` and :func:`quat_ned_frd_to_enu_flu` (with their inverses, and
  :func:`state_ned_frd_to_enu_flu` built from them) are the only conversions between the two;
  nodes call them and nothing else.

All functions broadcast over any leading batch shape, but for :func:`euler_to_matrix_into` and
:func:`cross3`, the scalar forms that compiled loops (the autopilot's) call.
"""

from __future__ import annotations

import numba
import numpy as np

_SQRT_HALF = np.sqrt(0.5)
# Rotation ENU <- NED (swap x and y, flip z) and FRD <- FLU (flip y and z), as quaternions.
_Q_ENU_NED = np.array([0.0, _SQRT_HALF, _SQRT_HALF, 0.0])
_Q_FRD_FLU = np.array([0.0, 1.0, 0.0, 0.0])


ROWS_MAX = 16
"""Batches (N, ...) up to this size go row by row in Python floats (:func:`rotate`,
:func:`quat_to_euler`, :func:`quad_sim.core.world.dynamics.step`): for one vehicle (the twin's
nodes, the single env) several times cheaper than NumPy's per-call cost, the same bits (IEEE
arithmetic in the same order as the NumPy expressions; tested). Whole env steps cross over
between 16 and 24 vehicles (2-core VM)."""


def ssa(angle: np.ndarray) -> np.ndarray:
    """Smallest signed angle: wraps ``angle`` (rad) to [-π, π)."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def _unstack(a: np.ndarray) -> list[np.ndarray]:
    """The components along the last axis (cheaper than np.moveaxis for tiny batches)."""
    a = np.asarray(a, dtype=float)
    return [a[..., i] for i in range(a.shape[-1])]


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a × b`` of vectors ``(..., 3)`` (np.cross costs ~10x more on small batches)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a ⊗ b`` of quaternions ``(..., 4)``."""
    aw, ax, ay, az = _unstack(a)
    bw, bx, by, bz = _unstack(b)
    return np.stack(
        (
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ),
        axis=-1,
    )


def euler_to_quat(euler: np.ndarray) -> np.ndarray:
    """Quaternion ``(..., 4)`` of zyx Euler angles ``(..., 3)`` = (roll, pitch, yaw), rad."""
    half = 0.5 * np.asarray(euler, dtype=float)
    cr, cp, cy = _unstack(np.cos(half))
    sr, sp, sy = _unstack(np.sin(half))
    return np.stack(
        (
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ),
        axis=-1,
    )


def quat_conjugate(quat: np.ndarray) -> np.ndarray:
    """The inverse rotation of unit quaternions ``(..., 4)``."""
    return np.asarray(quat, dtype=float) * np.array([1.0, -1.0, -1.0, -1.0])


def quat_to_euler(quat: np.ndarray) -> np.ndarray:
    """Zyx Euler angles ``(..., 3)`` = (roll, pitch, yaw) of unit quaternions ``(..., 4)``.

    Defined everywhere: at pitch ±90° the roll/yaw split is arbitrary but finite.
    """
    q = np.asarray(quat, dtype=float)
    if q.ndim == 2 and 0 < len(q) <= ROWS_MAX:
        return _quat_to_euler_rows(q.tolist())
    w, x, y, z = _unstack(q)
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.stack((roll, pitch, yaw), axis=-1)


def _quat_to_euler_rows(quats: list) -> np.ndarray:
    """:func:`quat_to_euler` of a few quaternions: the arguments in floats, one NumPy call per
    function (NumPy's arctan2 and arcsin give each element the same bits at any position and
    length, and differ from the math module's in the last bit for ~7 % of them)."""
    num, den, sin_pitch = [], [], []
    for w, x, y, z in quats:
        num += (2.0 * (w * x + y * z), 2.0 * (w * z + x * y))
        den += (1.0 - 2.0 * (x * x + y * y), 1.0 - 2.0 * (y * y + z * z))
        sin_pitch.append(min(max(2.0 * (w * y - z * x), -1.0), 1.0))
    out = np.empty((len(quats), 3))
    out[:, ::2] = np.arctan2(num, den).reshape(-1, 2)
    out[:, 1] = np.arcsin(sin_pitch)
    return out


def quat_to_matrix(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` (body to world) of unit quaternions ``(..., 4)``."""
    w, x, y, z = _unstack(quat)
    return np.stack(
        (
            np.stack((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)), -1),
            np.stack((2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)), -1),
            np.stack((2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)), -1),
        ),
        axis=-2,
    )


def euler_to_matrix(euler: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` ``Rz(ψ) Ry(θ) Rx(φ)`` of Euler angles ``(..., 3)``."""
    return quat_to_matrix(euler_to_quat(euler))


def euler_rate_matrix(roll: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """``T(φ, θ)`` ``(..., 3, 3)`` with ``Θ̇ = T ω`` (thesis eq. 2.3); singular at θ = ±90°."""
    sr, cr = np.sin(roll), np.cos(roll)
    tp, cp = np.tan(pitch), np.cos(pitch)
    zero, one = np.zeros_like(sr), np.ones_like(sr)
    return np.stack(
        (
            np.stack((one, sr * tp, cr * tp), -1),
            np.stack((zero, cr, -sr), -1),
            np.stack((zero, sr / cp, cr / cp), -1),
        ),
        axis=-2,
    )


def _rotate_row(w, x, y, z, v0, v1, v2):
    """``v + w t + u × t`` with ``t = 2 u × v``, ``u = (x, y, z)``, on floats."""
    t0, t1, t2 = 2.0 * (y * v2 - z * v1), 2.0 * (z * v0 - x * v2), 2.0 * (x * v1 - y * v0)
    return (v0 + w * t0 + (y * t2 - z * t1), v1 + w * t1 + (z * t0 - x * t2),
            v2 + w * t2 + (x * t1 - y * t0))


def rotate(quat: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """Rotate vectors ``(..., 3)`` from body to world by unit quaternions ``(..., 4)``."""
    q = np.asarray(quat, dtype=float)
    vec = np.asarray(vec, dtype=float)
    if q.ndim == vec.ndim == 2 and 0 < len(q) == len(vec) <= ROWS_MAX:
        return np.array([_rotate_row(*a, *b) for a, b in zip(q.tolist(), vec.tolist())])
    u = q[..., 1:]
    t = 2.0 * cross(u, vec)
    return vec + q[..., :1] * t + cross(u, t)


def ned_to_enu(vec: np.ndarray) -> np.ndarray:
    """World vectors ``(..., 3)`` NED to ENU (its own inverse)."""
    v = np.asarray(vec, dtype=float)
    return np.stack((v[..., 1], v[..., 0], -v[..., 2]), axis=-1)


enu_to_ned = ned_to_enu


def ned_to_neu(vec: np.ndarray) -> np.ndarray:
    """World vectors ``(..., 3)`` NED to north-east-up (z flipped), the view the figures draw
    so that up is up on the page."""
    return np.asarray(vec, dtype=float) * np.array([1.0, 1.0, -1.0])


def frd_to_flu(vec: np.ndarray) -> np.ndarray:
    """Body vectors ``(..., 3)`` FRD to FLU (its own inverse)."""
    v = np.asarray(vec, dtype=float)
    return np.stack((v[..., 0], -v[..., 1], -v[..., 2]), axis=-1)


flu_to_frd = frd_to_flu


def quat_ned_frd_to_enu_flu(quat: np.ndarray) -> np.ndarray:
    """Attitude FRD->NED ``(..., 4)`` to the attitude FLU->ENU used on ROS topics."""
    return quat_multiply(quat_multiply(_Q_ENU_NED, quat), _Q_FRD_FLU)


# Both fixed rotations are half turns, so the map is its own inverse.
quat_enu_flu_to_ned_frd = quat_ned_frd_to_enu_flu


def _packed_state_map() -> np.ndarray:
    """Row i: the ROS form of the i-th unit state (every part of the map is linear)."""
    eye = np.eye(13)
    return np.concatenate((ned_to_enu(eye[:, 0:3]), quat_ned_frd_to_enu_flu(eye[:, 3:7]),
                           frd_to_flu(eye[:, 7:10]), frd_to_flu(eye[:, 10:13])), axis=-1)


_PACKED_STATE_MAP = _packed_state_map()


def state_ned_frd_to_enu_flu(x: np.ndarray) -> np.ndarray:
    """A packed state ``(..., 13)`` [position, quaternion, velocity, body rates] NED/FRD to
    ENU/FLU in one product: the per-part conversions above, at a tenth of their cost for the
    one vehicle a ROS message carries."""
    return np.asarray(x, dtype=float) @ _PACKED_STATE_MAP


state_enu_flu_to_ned_frd = state_ned_frd_to_enu_flu


@numba.njit(cache=True)
def euler_to_matrix_into(roll, pitch, yaw, out):
    """``Rz(ψ) Ry(θ) Rx(φ)`` (body to NED) of one attitude into ``out`` (3, 3)."""
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    out[0, 0], out[0, 1], out[0, 2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    out[1, 0], out[1, 1], out[1, 2] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    out[2, 0], out[2, 1], out[2, 2] = -sp, cp * sr, cp * cr


@numba.njit(cache=True)
def cross3(a, b):
    """``a × b`` of two 3-tuples."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])
