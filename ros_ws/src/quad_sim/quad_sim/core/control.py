"""Actions, inner control loops and the classical baseline controller.

Actions are four values in [-1, 1] (:data:`ACTIONS`): the thesis's rotor forces (SPEC §8),
mapped affinely to [F_min, F_max]; collective thrust and body rates (:class:`RateCommand`); or a
velocity relative to the path's line of sight (:class:`VelocityCommand`). The inner loops
(body-rate control and mixing through the inverse of B) turn a collective force and body-rate
targets into rotor forces; :class:`BaselineController` puts an LOS velocity loop and a geometric
attitude loop on top of them, and flies velocity commands with the same loops.

The baseline reads only the observation, exactly what a policy sees, so it can fly wherever a
policy does (the Gymnasium env, the evaluation, the ROS policy node). It recovers the desired
course from the observed error, ``χ_d = χ - π χ_e`` (``χ`` from the body velocity and the
attitude), flies at a cruise speed along it, and faces where it goes. It does not avoid
obstacles: it is the path-following reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from quad_sim.core import frames
from quad_sim.core.dynamics import QuadParams
from quad_sim.core.guidance import checked_blend_speed
from quad_sim.core.guidance import ssa_scalar
from quad_sim.core.guidance import vehicle_course
from quad_sim.core.observation import NAVIGATION_INDEX


def action_to_forces(action: np.ndarray, params: QuadParams = QuadParams()) -> np.ndarray:
    """Rotor forces (N, 4), N, of actions (N, 4) in [-1, 1] (values outside are clipped).

    Raises:
        ValueError: a shape other than (N, 4), or NaN/inf (names the rows).
    """
    half = 0.5 * (params.force_max - params.force_min)
    return params.force_min + half * (_checked(action) + 1.0)


@dataclass(frozen=True)
class RateCommand:
    """The higher-level action the thesis proposes (§4.4): collective thrust and body rates.

    Action ``a`` in [-1, 1]⁴: ``a[0]`` sets the collective lift to ``m g (1 + a[0])``
    (0 to 2 g), ``a[1:]`` the body-rate targets ``a[1:] * max_rates``; a rate loop and mixing
    through the inverse of B (the baseline's inner loops) turn them into rotor forces.
    """

    max_rates: tuple[float, float, float] = (3.0, 3.0, 2.0)
    """Body-rate targets at |a| = 1, rad/s."""
    rate_gain: float = 25.0
    """Rate loop, 1/s."""


def rate_command_to_forces(
    action: np.ndarray, rates: np.ndarray, command: RateCommand, params: QuadParams
) -> np.ndarray:
    """Rotor forces (N, 4) for rate-command actions (N, 4) at current body rates (N, 3)."""
    action = _checked(action)
    lift = params.mass * params.gravity * (1.0 + action[:, 0])
    targets = action[:, 1:] * np.asarray(command.max_rates)
    return mix(-lift, rate_control(rates, targets, command.rate_gain, params), params)


def rate_action(
    thrust: np.ndarray, targets: np.ndarray, command: RateCommand, params: QuadParams
) -> np.ndarray:
    """Inverse of the action decoding of :func:`rate_command_to_forces`: the actions (N, 4),
    clipped to [-1, 1], that ask for collective body z forces ``thrust`` (N,) (negative lifts)
    and body-rate targets (N, 3)."""
    lift = -np.asarray(thrust, dtype=float) / (params.mass * params.gravity) - 1.0
    rates = np.asarray(targets, dtype=float) / np.asarray(command.max_rates)
    return np.clip(np.concatenate((lift[:, None], rates), axis=-1), -1.0, 1.0)


@dataclass(frozen=True)
class VelocityCommand:
    """A still higher-level action: the velocity to fly, relative to the path's line of sight.

    Action ``a`` in [-1, 1]⁴: speed from ``min_speed`` at a[0] = -1 to ``max_speed`` at 1;
    course and elevation those
    of the line of sight (the baseline's, at its look-ahead) plus ``a[1] max_course_offset``
    and ``a[2] max_elevation_offset``; heading the course plus ``a[3] max_heading_offset``.
    The baseline's velocity, attitude and rate loops fly it, so ``a = 0`` is the baseline at
    the middle speed and a policy learns only where to leave the path and how fast to go.
    """

    max_speed: float = 10.0
    """Speed at a[0] = 1, m/s."""
    min_speed: float = 0.0
    """Speed at a[0] = -1, m/s (above 0 a policy cannot stop and wait)."""
    max_course_offset: float = 0.5 * np.pi
    """Course offset at |a[1]| = 1, rad."""
    max_elevation_offset: float = 0.5 * np.pi
    """Elevation offset at |a[2]| = 1, rad (the sum is clipped to ±90°)."""
    max_heading_offset: float = 0.5 * np.pi
    """Heading offset from the course at |a[3]| = 1, rad."""
    lookahead: float | None = None
    """Look-ahead Δ of the line of sight that the offsets turn, m; None: the baseline's
    (:attr:`BaselineGains.lookahead`). Beside an obstacle on the path, the line of sight of a
    short look-ahead points back across the path, into the obstacle (at 11 m off the path,
    75° off the path's direction with Δ = 3 m, 48° with 10 m), so a policy must hold a large
    offset all the way round; a longer one leaves more of the speed along the path."""
    stop_distance: float | None = None
    """Collision prevention (None: off): the autopilot caps the commanded velocity's component
    towards each sphere at ``sqrt(2 brake (gap - stop_distance))``, ``gap`` the distance to the
    sphere's safety radius, whatever the action says (the flight controllers' collision
    prevention: PX4's ``CP_DIST``). What flies along the surface stays, so the vehicle slides
    along a sphere, and plans to come to rest ``stop_distance`` m short of one head on (the
    velocity loop's lag takes up most of that); it is the only way to fly below
    ``min_speed``."""
    brake: float = 3.0
    """The deceleration that cap plans for, m/s² (below the velocity loop's limit, which also
    has to absorb its lag)."""

    def __post_init__(self) -> None:
        if self.stop_distance is not None and not self.stop_distance >= 0:
            raise ValueError(f'stop_distance must be >= 0 (or None), got {self.stop_distance}')
        if not self.brake > 0:
            raise ValueError(f'brake must be > 0, got {self.brake}')
        for name in ('max_speed', 'min_speed', 'max_course_offset', 'max_elevation_offset',
                     'max_heading_offset'):
            if not getattr(self, name) >= 0:
                raise ValueError(f'{name} must be >= 0, got {getattr(self, name)}')
        if self.lookahead is not None and not self.lookahead > 0:
            raise ValueError(f'lookahead must be > 0 (or None), got {self.lookahead}')
        if self.min_speed > self.max_speed:
            raise ValueError(f'min_speed {self.min_speed} is above max_speed {self.max_speed}')

    def speed(self, a: np.ndarray) -> np.ndarray:
        """The speed asked for by a[0] values in [-1, 1], m/s."""
        return self.min_speed + 0.5 * (self.max_speed - self.min_speed) * (a + 1.0)


class Obstacles(NamedTuple):
    """The spheres around N vehicles, as collision prevention needs them."""

    positions: np.ndarray
    """(N, 3) vehicle positions, NED, m."""
    centers: np.ndarray
    """(N, K, 3) sphere centres, NED, m."""
    radii: np.ndarray
    """(N, K) sphere radii, m (0: no sphere)."""
    safety_radius: float
    """Distance from a sphere's surface that counts as a collision, m."""


_NO_OBSTACLES = Obstacles(np.zeros((0, 3)), np.zeros((0, 0, 3)), np.zeros((0, 0)), 0.0)


ACTIONS = ('rotor_forces', 'rate_command', 'velocity_command')
"""The action spaces, as ``SimConfig.action`` names them."""

ACTION_FIELDS: dict[str, tuple[str, str, str, str]] = {
    'rotor_forces': ('rotor_1', 'rotor_2', 'rotor_3', 'rotor_4'),
    'rate_command': ('collective', 'roll_rate', 'pitch_rate', 'yaw_rate'),
    'velocity_command': ('speed', 'course_offset', 'elevation_offset', 'heading_offset'),
}
"""What the four values of each action space's action stand for, in order."""


def _checked(action: np.ndarray) -> np.ndarray:
    """``action`` as (N, 4) floats in [-1, 1]; raises on a bad shape or NaN/inf."""
    action = np.asarray(action, dtype=float)
    if action.ndim != 2 or action.shape[1] != 4:
        raise ValueError(f'actions must have shape (N, 4), got {action.shape}')
    if not np.isfinite(action).all():
        bad = np.flatnonzero(~np.isfinite(action).all(axis=1))
        raise ValueError(f'actions contain NaN or inf for vehicles {bad}')
    return np.minimum(np.maximum(action, -1.0), 1.0)


def forces_to_action(forces: np.ndarray, params: QuadParams = QuadParams()) -> np.ndarray:
    """Inverse of :func:`action_to_forces`, clipped to [-1, 1]."""
    half = 0.5 * (params.force_max - params.force_min)
    return np.clip((np.asarray(forces, dtype=float) - params.force_min) / half - 1.0, -1, 1)


def mix(thrust: np.ndarray, moments: np.ndarray, params: QuadParams = QuadParams()) -> np.ndarray:
    """Rotor forces (N, 4) for a collective body z force ``thrust`` (N,) (negative lifts) and
    moments (N, 3), by the inverse of B, saturated to [F_min, F_max]."""
    wrench = np.concatenate((np.asarray(thrust, dtype=float)[:, None], moments), axis=-1)
    forces = wrench @ params.mixing.T
    return np.clip(forces, params.force_min, params.force_max)


def rate_control(
    rates: np.ndarray, targets: np.ndarray, gain: float, params: QuadParams = QuadParams()
) -> np.ndarray:
    """Moments (N, 3) that drive body rates (N, 3) to ``targets`` (N, 3) with first-order
    response ``gain`` (1/s), cancelling the gyroscopic term."""
    inertia = np.asarray(params.inertia)
    return inertia * gain * (targets - rates) + frames.cross(rates, rates * inertia)


@dataclass(frozen=True)
class BaselineGains:
    """Tuning of :class:`BaselineController`."""

    cruise_speed: float = 5.0
    """Speed along the desired course, m/s."""
    velocity_gain: float = 2.0
    """Velocity loop, 1/s."""
    max_accel: float = 8.0
    """Limit of the commanded acceleration, m/s²."""
    max_tilt_deg: float = 40.0
    """Limit of the thrust tilt from vertical, deg."""
    attitude_gain: float = 8.0
    """Attitude loop, 1/s."""
    rate_gain: float = 25.0
    """Rate loop, 1/s."""
    max_rate: float = 6.0
    """Limit of the body-rate targets, rad/s."""
    lookahead: float = 3.0
    """Which look-ahead's errors steer, m."""


class BaselineController:
    """LOS guidance, velocity loop, geometric attitude loop, rate loop and mixing.

    Args:
        params: the vehicle (the same as the simulator's).
        gains: tuning.
        action: the action space to answer in: ``'rotor_forces'`` (the rate loop and mixing
            run here), ``'rate_command'`` (collective and rate targets, scaled by
            ``rate_command``; the simulator's inner loop runs them) or ``'velocity_command'``
            (its cruise speed along the line of sight, scaled by ``velocity_command``).
        rate_command: scaling of ``rate_command`` actions.
        velocity_command: scaling of ``velocity_command`` actions.
        course_blend_speed: the observation's (:attr:`SimConfig.course_blend_speed`): the
            course its errors are measured from, which the line of sight is recovered with.

    ``predict`` follows SB3's ``BasePolicy.predict``, so the evaluation and the twin can fly
    this controller or a trained policy alike.
    """

    def __init__(
        self,
        params: QuadParams = QuadParams(),
        gains: BaselineGains = BaselineGains(),
        action: str = 'rotor_forces',
        rate_command: RateCommand = RateCommand(),
        velocity_command: VelocityCommand = VelocityCommand(),
        course_blend_speed: float = 0.0,
    ) -> None:
        if action not in ACTIONS:
            raise ValueError(f'action must be one of {ACTIONS}, got {action!r}')
        self.params = params
        self.gains = gains
        self.action = action
        self.rate_command = rate_command
        self.velocity_command = velocity_command
        self.course_blend_speed = checked_blend_speed(course_blend_speed, 'course_blend_speed')
        tag = f'{gains.lookahead:g}'
        self._chi = NAVIGATION_INDEX[f'chi_e_{tag}']
        self._ups = NAVIGATION_INDEX[f'upsilon_e_{tag}']
        self._track = (NAVIGATION_INDEX['cross_track_error'],
                       NAVIGATION_INDEX['vertical_track_error'])

    @classmethod
    def for_config(cls, config, gains: BaselineGains = BaselineGains()) -> BaselineController:
        """The baseline for a :class:`~quad_sim.core.config.SimConfig`: its vehicle and its
        action space."""
        return cls(config.params, gains, config.action, config.rate_command,
                   config.velocity_command, config.course_blend_speed)

    def commands(self, navigation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Collective body z force (N,) (negative lifts) and body-rate targets (N, 3) for
        navigation observations (N, 17): cruise along the line of sight, facing it."""
        nav = np.asarray(navigation, dtype=float)
        return self._fly(nav, np.full(len(nav), self.gains.cruise_speed), np.zeros((len(nav), 3)),
                         self.gains.lookahead)

    def velocity_forces(
        self, action: np.ndarray, navigation: np.ndarray, obstacles: Obstacles | None = None
    ) -> np.ndarray:
        """Rotor forces (N, 4) for ``velocity_command`` actions (N, 4) (scaled by
        ``self.velocity_command``) at navigation observations (N, 17); its collision
        prevention, where on, needs the ``obstacles`` around the vehicles.

        Raises:
            ValueError: collision prevention is on and no obstacles are given.
        """
        action = _checked(action)
        c = self.velocity_command
        speed = c.speed(action[:, 0])
        offsets = action[:, 1:] * np.array([c.max_course_offset, c.max_elevation_offset,
                                            c.max_heading_offset])
        nav = np.asarray(navigation, dtype=float)
        lookahead = self.gains.lookahead if c.lookahead is None else c.lookahead
        if c.stop_distance is None:
            obstacles = None
        elif obstacles is None:
            raise ValueError('velocity_command.stop_distance (collision prevention) needs the '
                             'obstacles around the vehicles')
        return self._rotor_forces(nav, *self._fly(nav, speed, offsets, lookahead, obstacles))

    def _fly(self, nav: np.ndarray, speed: np.ndarray, offsets: np.ndarray,
             lookahead: float, obstacles: Obstacles | None = None
             ) -> tuple[np.ndarray, np.ndarray]:
        """Collective force and rate targets that fly ``speed`` (N,) along the line of sight
        of look-ahead ``lookahead`` (m) turned by course, elevation and heading ``offsets``
        (N, 3) rad; with ``obstacles``, through ``self.velocity_command``'s collision
        prevention."""
        g, p = self.gains, self.params
        thrust, targets = np.empty(len(nav)), np.empty((len(nav), 3))
        c = self.velocity_command
        stop = -1.0 if obstacles is None else c.stop_distance  # < 0: off
        obstacles = _NO_OBSTACLES if obstacles is None else obstacles
        _fly_rows(nav, self._chi, self._ups, *self._track, g.lookahead, lookahead,
                  self.course_blend_speed, speed, offsets, g.velocity_gain, g.max_accel,
                  np.tan(np.radians(g.max_tilt_deg)), g.attitude_gain, g.max_rate, p.mass,
                  p.gravity,
                  np.asarray(obstacles.positions, dtype=float),
                  np.asarray(obstacles.centers, dtype=float),
                  np.asarray(obstacles.radii, dtype=float), obstacles.safety_radius, stop,
                  c.brake, thrust, targets)
        return thrust, targets

    def forces(self, navigation: np.ndarray) -> np.ndarray:
        """Rotor forces (N, 4) for navigation observations (N, 17)."""
        return self._rotor_forces(navigation, *self.commands(navigation))

    def _rotor_forces(
        self, navigation: np.ndarray, thrust: np.ndarray, targets: np.ndarray
    ) -> np.ndarray:
        """The rate loop and mixing, at the body rates of the observations."""
        rates = np.asarray(navigation, dtype=float)[:, 3:6]
        return mix(thrust, rate_control(rates, targets, self.gains.rate_gain, self.params),
                   self.params)

    def predict(
        self,
        observation: dict[str, np.ndarray],
        state: object = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """Actions in [-1, 1] for an observation dict (batched (N, 17) or single (17,))."""
        nav = np.atleast_2d(np.asarray(observation['navigation']))
        if self.action == 'rate_command':
            action = rate_action(*self.commands(nav), self.rate_command, self.params)
        elif self.action == 'velocity_command':
            action = np.zeros((len(nav), 4))
            c = self.velocity_command
            action[:, 0] = np.clip(2.0 * (self.gains.cruise_speed - c.min_speed)
                                   / max(c.max_speed - c.min_speed, 1e-9) - 1.0, -1.0, 1.0)
        else:
            action = forces_to_action(self.forces(nav), self.params)
        single = np.ndim(observation['navigation']) == 1
        return (action[0] if single else action).astype(np.float32), None


@numba.njit(cache=True)
def _fly_rows(nav, chi_index, ups_index, e_index, h_index, observed, lookahead, blend_speed,
              speed, offsets, velocity_gain, max_accel, max_tilt_tan, attitude_gain, max_rate,
              mass, gravity, positions, centers, radii, safety_radius, stop_distance, brake,
              thrust, targets):
    """The baseline's loops above the rate loop, one vehicle at a time (a few dozen NumPy
    calls on (N, 3) arrays cost ~0.3 ms for one vehicle): the line of sight from the
    observation, ``χ_d = χ - π χ_e`` (exact at any speed, as χ_e is measured from χ, blended
    at ``blend_speed`` as the observation's) at the
    ``observed`` look-ahead, moved to ``lookahead`` (SPEC §4: χ_d = χ_p + atan2(-e, Δ),
    υ_d = υ_p + atan2(h, |(e, Δ)|)) and turned by the offsets; the velocity loop,
    acceleration- and tilt-limited; the geometric attitude error
    ``e_R = ½ vee(R_dᵀ R - Rᵀ R_d)`` (Lee et al. 2010) of the attitude that gives that
    force facing the heading. Scalar code: NumPy's matrix products need SciPy in Numba.
    With ``stop_distance`` >= 0, the velocity towards the spheres (``radii`` 0: none) is
    capped (:func:`_prevent_collisions`)."""
    rot = np.empty((3, 3))
    desired = np.empty((3, 3))
    v = np.empty(3)
    wanted = np.empty(3)
    force = np.empty(3)
    for n in range(nav.shape[0]):
        _rotation(nav[n, 6], nav[n, 7], nav[n, 8], rot)
        for i in range(3):
            v[i] = rot[i, 0] * nav[n, 0] + rot[i, 1] * nav[n, 1] + rot[i, 2] * nav[n, 2]
        course, elevation = vehicle_course(v[0], v[1], v[2], nav[n, 8], blend_speed)
        chi = course - np.pi * nav[n, chi_index]
        ups = elevation - np.pi * nav[n, ups_index]
        if lookahead != observed:  # else the same bits as before this option existed
            e, h = nav[n, e_index], nav[n, h_index]
            chi += math.atan2(-e, lookahead) - math.atan2(-e, observed)
            ups += (math.atan2(h, math.hypot(e, lookahead))
                    - math.atan2(h, math.hypot(e, observed)))
        chi += offsets[n, 0]
        ups = min(max(ups + offsets[n, 1], -0.5 * np.pi), 0.5 * np.pi)
        heading = chi + offsets[n, 2]
        # The geometric attitude error is sin θ of the rotation θ from the desired attitude:
        # it weakens past 90° and vanishes at 180°, where a heading turned round by the
        # offsets left the thrust direction uncontrolled (a vehicle dived at 11 m/s into a
        # sphere, 180° off its heading). So the desired heading is at most 90° from the yaw.
        turn = ssa_scalar(heading - nav[n, 8])
        if abs(turn) > 0.5 * np.pi:
            heading = nav[n, 8] + math.copysign(0.5 * np.pi, turn)
        wanted[0] = speed[n] * np.cos(ups) * np.cos(chi)
        wanted[1] = speed[n] * np.cos(ups) * np.sin(chi)
        wanted[2] = -speed[n] * np.sin(ups)
        if stop_distance >= 0.0:
            _prevent_collisions(positions[n], wanted, centers[n], radii[n], safety_radius,
                                stop_distance, brake)
        for i in range(3):
            force[i] = velocity_gain * (wanted[i] - v[i])
        norm = np.sqrt(force[0] ** 2 + force[1] ** 2 + force[2] ** 2)
        limit = min(1.0, max_accel / max(norm, 1e-9))
        # Specific force the rotors must produce (NED): a - g e_z, tilt-limited.
        force[0] *= limit
        force[1] *= limit
        force[2] = force[2] * limit - gravity
        horizontal = np.hypot(force[0], force[1])
        scale = min(1.0, max_tilt_tan * abs(force[2]) / max(horizontal, 1e-9))
        force[0] *= scale
        force[1] *= scale
        norm = np.sqrt(force[0] ** 2 + force[1] ** 2 + force[2] ** 2)
        b3 = (-force[0] / norm, -force[1] / norm, -force[2] / norm)
        face = (np.cos(heading), np.sin(heading), 0.0)
        b2 = _cross(b3, face)
        norm = np.sqrt(b2[0] ** 2 + b2[1] ** 2 + b2[2] ** 2)
        b2 = (b2[0] / norm, b2[1] / norm, b2[2] / norm)
        b1 = _cross(b2, b3)
        for i in range(3):
            desired[i, 0], desired[i, 1], desired[i, 2] = b1[i], b2[i], b3[i]
        for i, (j, k) in enumerate(((2, 1), (0, 2), (1, 0))):
            # (R_dᵀ R)[j, k] - (R_dᵀ R)[k, j]
            skew = 0.0
            for m in range(3):
                skew += desired[m, j] * rot[m, k] - desired[m, k] * rot[m, j]
            targets[n, i] = min(max(-attitude_gain * 0.5 * skew, -max_rate), max_rate)
        thrust[n] = mass * (force[0] * rot[0, 2] + force[1] * rot[1, 2] + force[2] * rot[2, 2])


@numba.njit(cache=True)
def _prevent_collisions(position, wanted, centers, radii, safety_radius, stop_distance, brake):
    """Caps, in place, the component of the velocity ``wanted`` (3,) towards each sphere of
    ``centers`` (K, 3) and ``radii`` (K,) (0: none) at ``sqrt(2 brake (gap -
    stop_distance))``, ``gap`` the distance from ``position`` (3,) to its surface grown by
    ``safety_radius``; what is left along the surface stays (PX4's collision prevention: the
    vehicle slides along an obstacle and stops short of it head on)."""
    for k in range(centers.shape[0]):
        if radii[k] <= 0.0:
            continue
        dx = centers[k, 0] - position[0]
        dy = centers[k, 1] - position[1]
        dz = centers[k, 2] - position[2]
        dist = math.sqrt(dx * dx + dy * dy + dz * dz)
        if dist <= 0.0:
            continue
        towards = (wanted[0] * dx + wanted[1] * dy + wanted[2] * dz) / dist
        reach = radii[k] + safety_radius
        allowed = math.sqrt(2.0 * brake * max(dist - reach - stop_distance, 0.0))
        if towards > allowed:
            excess = (towards - allowed) / dist
            wanted[0] -= excess * dx
            wanted[1] -= excess * dy
            wanted[2] -= excess * dz


@numba.njit(cache=True)
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@numba.njit(cache=True)
def _rotation(roll, pitch, yaw, out):
    """``Rz(ψ) Ry(θ) Rx(φ)`` (body to NED) into ``out`` (3, 3)."""
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    out[0, 0], out[0, 1], out[0, 2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    out[1, 0], out[1, 1], out[1, 2] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    out[2, 0], out[2, 1], out[2, 2] = -sp, cp * sr, cp * cr
