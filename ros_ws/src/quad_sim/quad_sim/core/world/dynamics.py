"""Quadcopter rigid-body dynamics (thesis §2.1.3, docs/model.md §2), batched over N vehicles.

    M ν̇ + C(ν) + g(η) = B u,    η̇ = [R(Θ) v ; T(Θ) ω]

Sign convention: a rotor force acts along +z of the FRD body frame, i.e. *down*. Lift is
therefore negative, and hovering level needs ``F_i = -m g / 4 = -1.22625 N`` on every rotor
(which is why ``F_min = -6 N``). Rotor 1 sits on the +x arm, 2 on -y, 3 on -x and 4 on +y, so
with ``u = [F1, F2, F3, F4]``:

    Z = F1 + F2 + F3 + F4,   L = l (F4 - F2),   M = l (F3 - F1),   N = λ (-F1 + F2 - F3 + F4).

Two models (``model`` argument):

- ``"rigid_body"`` (default): body-frame Newton-Euler, ``m (v̇ + ω × v) = F``. A digital twin
  must carry the translational Coriolis term.
- ``"thesis"``: the thesis equations exactly, without ``m ω × v``.

Integration is fixed-step RK4 on position, attitude quaternion, body velocity and body rates;
the quaternion is re-normalised after every step, so there is no Euler-angle singularity.
Body rates saturate at ``QuadParams.max_body_rate`` (far above what a real airframe or gyro
reaches): without it, RK4's stability bound on the gyroscopic term (|r| dt < 2.8) could be
crossed by a long enough spin-up, and the twin promises that no action sequence produces inf.
"""

from __future__ import annotations

from dataclasses import dataclass
from dataclasses import field
from typing import Literal

import numpy as np

from quad_sim.core import frames

MODELS = ('rigid_body', 'thesis')
"""The dynamics models, as ``SimConfig.model`` names them."""
Model = Literal[MODELS]  # (a tuple subscript is its items: Literal['rigid_body', 'thesis'])

# Layout of the packed state x (N, 13) that the integrator works on.
POSITION = slice(0, 3)
QUATERNION = slice(3, 7)
VELOCITY = slice(7, 10)
ANGULAR_VELOCITY = slice(10, 13)
STATE_SIZE = 13


@dataclass(frozen=True)
class QuadParams:
    """Physical parameters; the defaults are the thesis's Table 2.2 and 3.3."""

    mass: float = 0.5
    """Mass m, kg."""
    gravity: float = 9.81
    """Gravitational acceleration g, m/s²."""
    arm_length: float = 0.5
    """Distance l from the centre to each rotor, m."""
    inertia: tuple[float, float, float] = (0.005, 0.005, 0.01)
    """Principal moments of inertia (Ix, Iy, Iz), kg m²."""
    yaw_moment_coef: float = 0.08
    """Rotor drag-moment coefficient λ: yaw moment per newton of rotor force, m."""
    force_min: float = -6.0
    """Lower rotor-force limit F_min, N (negative is lift)."""
    force_max: float = 6.0
    """Upper rotor-force limit F_max, N."""
    step_size: float = 0.01
    """Integration step, s."""
    max_body_rate: float = 50.0
    """Saturation of each body rate, rad/s (keeps RK4 inside its stability region)."""
    allocation: np.ndarray = field(init=False, repr=False, compare=False)
    """B without its zero rows, (4, 4): rotor forces to [Z, L, M, N]."""
    mixing: np.ndarray = field(init=False, repr=False, compare=False)
    """The inverse of ``allocation``: [Z, L, M, N] to rotor forces (the inner loops mix
    through it every step)."""

    def __post_init__(self) -> None:
        checks = {
            'mass': self.mass > 0,
            'gravity': self.gravity >= 0,
            'arm_length': self.arm_length > 0,
            'inertia': len(self.inertia) == 3 and min(self.inertia) > 0,
            'yaw_moment_coef': self.yaw_moment_coef > 0,
            'force_min': self.force_min < self.force_max,
            'step_size': 0 < self.step_size <= 0.1,
            'max_body_rate': self.max_body_rate > 0,
        }
        for name, ok in checks.items():
            if not ok:
                raise ValueError(
                    f'QuadParams.{name} = {getattr(self, name)!r} is invalid: masses, lengths, '
                    'inertias and rates must be positive, force_min < force_max and '
                    '0 < step_size <= 0.1 s'
                )
        object.__setattr__(self, 'inertia', tuple(float(i) for i in self.inertia))
        lv, lam = self.arm_length, self.yaw_moment_coef
        b = np.array(
            [[1, 1, 1, 1], [0, -lv, 0, lv], [-lv, 0, lv, 0], [-lam, lam, -lam, lam]], dtype=float
        )
        mixing = np.linalg.inv(b)
        for name, matrix in (('allocation', b), ('mixing', mixing)):
            matrix.flags.writeable = False
            object.__setattr__(self, name, matrix)

    @property
    def hover_force(self) -> float:
        """Rotor force that hovers level: ``-m g / 4``, N."""
        return -self.mass * self.gravity / 4.0

    @property
    def input_matrix(self) -> np.ndarray:
        """The thesis's B (6, 4), rotor forces to body forces and moments."""
        return np.vstack((np.zeros((2, 4)), self.allocation))


def _check_model(model: str) -> bool:
    """Returns whether ``model`` carries the Coriolis term; raises on an unknown name."""
    if model not in MODELS:
        raise ValueError(f'unknown dynamics model {model!r}; expected one of {MODELS}')
    return model == 'rigid_body'


def _wrench(f1, f2, f3, f4, lv, lam, inertia) -> tuple:
    """Collective body force Z and the moments over the inertias [L/Ix, M/Iy, N/Iz] of the
    rotor forces, for arm length ``lv``, drag-moment coefficient ``lam`` and inertias: plain
    arithmetic, so floats or (N,) rows alike."""
    ix, iy, iz = inertia
    return (f1 + f2 + f3 + f4, lv * (f4 - f2) / ix, lv * (f3 - f1) / iy,
            lam * (-f1 + f2 - f3 + f4) / iz)


def derivative(
    eta: np.ndarray,
    nu: np.ndarray,
    forces: np.ndarray,
    params: QuadParams = QuadParams(),
    model: Model = 'rigid_body',
) -> tuple[np.ndarray, np.ndarray]:
    """The equations of motion in the thesis's Euler-angle form.

    Args:
        eta (ndarray (N, 6)): [x, y, z] NED position, m, and [φ, θ, ψ] zyx Euler angles, rad.
        nu (ndarray (N, 6)): [u, v, w] body velocity, m/s, and [p, q, r] body rates, rad/s.
        forces (ndarray (N, 4)): rotor forces [F1..F4], N, used as given (not clipped).
        params: physical parameters.
        model: ``"rigid_body"`` (with ``m ω × v``) or ``"thesis"``.

    Returns:
        eta_dot (ndarray (N, 6)) and nu_dot (ndarray (N, 6)). Singular at θ = ±90°, as the
        thesis's T(Θ) is; :func:`step` integrates a quaternion instead.
    """
    coriolis = _check_model(model)
    eta, nu, forces = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (eta, nu, forces))
    # The same equations as the integrator's (one implementation of the physics), evaluated
    # at the attitude these Euler angles describe; Θ̇ = T(Θ) ω on top.
    x = QuadState.at_rest(eta[:, :3], eta[:, 3:6]).x
    x[:, VELOCITY.start:] = nu
    thrust, *ang_accel = _wrench(*forces.T, params.arm_length, params.yaw_moment_coef,
                                 params.inertia)
    x_dot = np.stack(_packed_derivative(list(x.T), thrust / params.mass, ang_accel,
                                        params.gravity, params.inertia, coriolis), axis=-1)
    euler_dot = np.einsum('nij,nj->ni', frames.euler_rate_matrix(eta[:, 3], eta[:, 4]),
                          nu[:, 3:6])
    return np.concatenate((x_dot[:, POSITION], euler_dot), axis=-1), x_dot[:, VELOCITY.start:]


def _packed_derivative(s: list, accel_z, ang_accel, gravity, inertia, coriolis: bool,
                       air=None) -> list:
    """ẋ of the packed state, component by component.

    ``s`` holds the 13 components of x (attitude as a quaternion), ``accel_z`` is Z / m and
    ``ang_accel`` the three moments over the inertias: each an (N,) row for a batch, or a plain
    float for one vehicle. Arithmetic only, so one body of equations serves both: for the
    single env or a ROS node, NumPy's per-call overhead, not arithmetic, is what a step costs,
    and Python floats cost a fraction of it. ``air`` (wind, D, c_D / m) adds the drag of
    :class:`~quad_sim.core.world.disturbances.Aero` on the airspeed.
    """
    w, qx, qy, qz, u, v, wz, p, q, r = s[3:]
    # Position rate R v, by v + w t + q_v × t with t = 2 q_v × v.
    tx = 2.0 * (qy * wz - qz * v)
    ty = 2.0 * (qz * u - qx * wz)
    tz = 2.0 * (qx * v - qy * u)
    hp, hq, hr = 0.5 * p, 0.5 * q, 0.5 * r
    # Gravity along the world z axis seen in the body frame: g times the third row of R.
    g, g2 = gravity, 2.0 * gravity
    du = g2 * (qx * qz - w * qy)
    dv = g2 * (qy * qz + w * qx)
    dw = g - g2 * (qx * qx + qy * qy) + accel_z
    if coriolis:
        du = du - (q * wz - r * v)
        dv = dv - (r * u - p * wz)
        dw = dw - (p * v - q * u)
    if air is not None:
        (ax, ay, az), (d1, d2, d3), (c1, c2, c3) = air
        # The wind in the body frame, Rᵀ w, by w + w0 t' - q_v × t' with t' = -2 q_v × w.
        sx = -2.0 * (qy * az - qz * ay)
        sy = -2.0 * (qz * ax - qx * az)
        sz = -2.0 * (qx * ay - qy * ax)
        bx = ax + w * sx - (qy * sz - qz * sy)
        by = ay + w * sy - (qz * sx - qx * sz)
        bz = az + w * sz - (qx * sy - qy * sx)
        ru, rv, rw = u - bx, v - by, wz - bz
        airspeed = (ru * ru + rv * rv + rw * rw) ** 0.5
        du = du - (d1 + c1 * airspeed) * ru
        dv = dv - (d2 + c2 * airspeed) * rv
        dw = dw - (d3 + c3 * airspeed) * rw
    # Euler's equations, I ω̇ = τ - ω × I ω, with I diagonal.
    ix, iy, iz = inertia
    return [
        u + w * tx + qy * tz - qz * ty,
        v + w * ty + qz * tx - qx * tz,
        wz + w * tz + qx * ty - qy * tx,
        -(qx * hp + qy * hq + qz * hr),
        w * hp + qy * hr - qz * hq,
        w * hq - qx * hr + qz * hp,
        w * hr + qx * hq - qy * hp,
        du,
        dv,
        dw,
        ang_accel[0] - ((iz - iy) / ix) * q * r,
        ang_accel[1] - ((ix - iz) / iy) * r * p,
        ang_accel[2] - ((iy - ix) / iz) * p * q,
    ]


def _rk4(s: list, forces, params: QuadParams, coriolis: bool, body=None, air=None) -> list:
    """One RK4 step of the components ``s`` (rows or floats) under constant rotor forces;
    ``body`` (mass, arm, λ, Ix, Iy, Iz; rows or floats) stands in for ``params``' values where
    the airframe is randomised, ``air`` (wind NED (3), rotor drag D (3), parasitic drag c_D
    over the mass (3)) adds drag on the airspeed."""
    if body is None:
        mass, arm, lam = params.mass, params.arm_length, params.yaw_moment_coef
        inertia = params.inertia
    else:
        mass, arm, lam, *inertia = body
    thrust, *ang_accel = _wrench(*forces, arm, lam, inertia)
    accel_z = thrust / mass
    dt = params.step_size
    h = 0.5 * dt

    def rates(state):
        return _packed_derivative(state, accel_z, ang_accel, params.gravity, inertia, coriolis,
                                  air)

    k1 = rates(s)
    k2 = rates([a + h * b for a, b in zip(s, k1)])
    k3 = rates([a + h * b for a, b in zip(s, k2)])
    k4 = rates([a + dt * b for a, b in zip(s, k3)])
    c = dt / 6.0
    return [a + c * (b1 + 2.0 * (b2 + b3) + b4) for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4)]


def step(
    x: np.ndarray,
    forces: np.ndarray,
    params: QuadParams = QuadParams(),
    model: Model = 'rigid_body',
    body=None,
    air=None,
) -> np.ndarray:
    """Advance the packed state by one RK4 step of ``params.step_size``.

    Args:
        x (ndarray (N, 13)): packed state, see :class:`QuadState`.
        forces (ndarray (N, 4)): rotor forces, N; clipped to [force_min, force_max] as in the
            thesis, and held constant over the step.
        params: physical parameters.
        model: ``"rigid_body"`` or ``"thesis"``.
        body: per-vehicle mass, arm, λ and inertias
            (:class:`~quad_sim.core.world.disturbances.Body`), where they differ from ``params``.
        air: (wind (N, 3) NED m/s, rotor drag D (3,) 1/s, parasitic drag c_D (3,) N/(m/s)²),
            the wind held over the step; None: no drag.

    Returns:
        ndarray (N, 13): the next state, unit quaternion, body rates saturated.
    """
    coriolis = _check_model(model)
    # np.minimum/maximum: np.clip costs several times more on tiny arrays.
    forces = np.minimum(np.maximum(forces, params.force_min), params.force_max)
    # Row by row in Python floats for small batches (frames.ROWS_MAX): a float RK4 step costs
    # ~20 us a vehicle, the NumPy one ~450 us whatever the size up to a few hundred.
    small = 0 < len(x) <= frames.ROWS_MAX
    bodies = airs = None
    if body is not None:
        bodies = body.rows() if small else [np.asarray(b) for b in body]
    if air is not None:
        wind, drag, parasitic = air
        mass = np.asarray(body.mass if body is not None else np.full(len(x), params.mass))
        per_mass = np.asarray(parasitic, dtype=float)[None, :] / mass[:, None]
        if small:
            airs = [(tuple(wr), tuple(drag), tuple(cr))
                    for wr, cr in zip(np.asarray(wind).tolist(), per_mass.tolist())]
        else:
            airs = (tuple(np.asarray(wind).T), tuple(float(d) for d in drag),
                    tuple(per_mass.T))
    if small:
        nxt = np.array([_rk4(row, f, params, coriolis,
                             None if bodies is None else bodies[i],
                             None if airs is None else airs[i])
                        for i, (row, f) in enumerate(zip(x.tolist(), forces.tolist()))])
    else:
        nxt = np.stack(_rk4(list(np.ascontiguousarray(x.T)), forces.T, params, coriolis,
                            bodies, airs), axis=-1)
    q = nxt[:, QUATERNION]
    q /= np.sqrt(np.sum(q * q, axis=1, keepdims=True))
    rates = nxt[:, ANGULAR_VELOCITY]
    np.minimum(np.maximum(rates, -params.max_body_rate, out=rates), params.max_body_rate,
               out=rates)
    return nxt


@dataclass(frozen=True)
class QuadState:
    """Named view of the packed state ``x`` (N, 13) = [position, quaternion, velocity, rates].

    position: NED, m; quaternion: FRD to NED, (w, x, y, z); velocity: body FRD, m/s;
    angular_velocity: body FRD [p, q, r], rad/s.
    """

    x: np.ndarray

    @classmethod
    def at_rest(
        cls, position: np.ndarray, euler: np.ndarray | None = None
    ) -> QuadState:
        """Vehicles at rest at ``position`` (N, 3), attitude ``euler`` (N, 3) (default level)."""
        position = np.atleast_2d(np.asarray(position, dtype=float))
        x = np.zeros((position.shape[0], STATE_SIZE))
        x[:, POSITION] = position
        x[:, QUATERNION] = (
            frames.euler_to_quat(euler) if euler is not None else np.array([1.0, 0, 0, 0])
        )
        return cls(x)

    @property
    def position(self) -> np.ndarray:
        return self.x[:, POSITION]

    @property
    def quaternion(self) -> np.ndarray:
        return self.x[:, QUATERNION]

    @property
    def velocity(self) -> np.ndarray:
        return self.x[:, VELOCITY]

    @property
    def angular_velocity(self) -> np.ndarray:
        return self.x[:, ANGULAR_VELOCITY]

    @property
    def euler(self) -> np.ndarray:
        """(N, 3) zyx Euler angles [φ, θ, ψ], rad."""
        return frames.quat_to_euler(self.quaternion)

    @property
    def velocity_ned(self) -> np.ndarray:
        """(N, 3) world-frame velocity, m/s."""
        return frames.rotate(self.quaternion, self.velocity)

    @property
    def eta(self) -> np.ndarray:
        """(N, 6) thesis pose [x, y, z, φ, θ, ψ]."""
        return np.concatenate((self.position, self.euler), axis=-1)

    @property
    def nu(self) -> np.ndarray:
        """(N, 6) thesis velocities [u, v, w, p, q, r]."""
        return self.x[:, VELOCITY.start:]
