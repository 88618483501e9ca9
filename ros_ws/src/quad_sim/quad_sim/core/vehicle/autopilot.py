"""The on-board loops that fly an action (docs/model.md §12).

A rate loop and mixing through the inverse of B turn a collective force and body-rate targets
into rotor forces (``rate_command`` actions stop there); above them, an LOS velocity loop and a
geometric attitude loop fly a velocity relative to the path's line of sight
(``velocity_command`` actions, and the baseline's cruise), through collision prevention where
it is on. The :class:`~quad_sim.core.vehicle.flight_controller.FlightController` runs them for the
simulator, the env and the twin's nodes.

The loops read only the vehicle side's :class:`~quad_sim.core.vehicle.sensing.Sensing` (the
navigation observation of the state estimate, and the LIDAR's returns for collision
prevention), so they run wherever a policy does. They recover the line of sight from the
observed course error, ``χ_d = χ - π χ_e`` (``χ`` from the body velocity and the attitude).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from quad_sim.core import frames
from quad_sim.core.vehicle.actions import RateCommand
from quad_sim.core.vehicle.actions import VelocityCommand
from quad_sim.core.vehicle.actions import checked_actions
from quad_sim.core.vehicle.collision_prevention import CollisionPrevention
from quad_sim.core.vehicle.collision_prevention import guide_into
from quad_sim.core.vehicle.guidance import checked_blend_speed
from quad_sim.core.vehicle.guidance import ssa_scalar
from quad_sim.core.vehicle.guidance import vehicle_course
from quad_sim.core.vehicle.observation import NAVIGATION_INDEX
from quad_sim.core.vehicle.sensing import Sensing
from quad_sim.core.world.dynamics import QuadParams


def mix(thrust: np.ndarray, moments: np.ndarray, params: QuadParams = QuadParams(),
        desaturate_yaw: bool = False) -> np.ndarray:
    """Rotor forces (N, 4) for a collective body z force ``thrust`` (N,) (negative lifts) and
    moments (N, 3), by the inverse of B, saturated to [F_min, F_max]: each rotor clipped on
    its own, or with ``desaturate_yaw`` the yaw moment cut first, to what fits beside the
    collective and the roll and pitch moments (each still clipped on its own)."""
    wrench = np.concatenate((np.asarray(thrust, dtype=float)[:, None], moments), axis=-1)
    if not desaturate_yaw:
        return np.clip(wrench @ params.mixing.T, params.force_min, params.force_max)
    yaw = wrench[:, 3:] * params.mixing[:, 3]
    wrench[:, 3] = 0.0
    rest = np.clip(wrench @ params.mixing.T, params.force_min, params.force_max)
    # The largest share of the yaw forces that keeps every rotor within its limits.
    room = np.where(yaw > 0.0, params.force_max - rest, params.force_min - rest)
    with np.errstate(divide='ignore', invalid='ignore'):
        share = np.where(yaw != 0.0, room / yaw, np.inf).min(axis=1, keepdims=True)
    return np.clip(rest + np.clip(share, 0.0, 1.0) * yaw, params.force_min, params.force_max)


def rate_control(
    rates: np.ndarray, targets: np.ndarray, gain: float | np.ndarray,
    params: QuadParams = QuadParams(),
) -> np.ndarray:
    """Moments (N, 3) that drive body rates (N, 3) to ``targets`` (N, 3) with first-order
    response ``gain`` (1/s; or one per body axis, (3,)), cancelling the gyroscopic term."""
    inertia = np.asarray(params.inertia)
    return inertia * gain * (targets - rates) + frames.cross(rates, rates * inertia)


def rate_command_to_forces(
    action: np.ndarray, rates: np.ndarray, command: RateCommand, params: QuadParams
) -> np.ndarray:
    """Rotor forces (N, 4) for ``rate_command`` actions (N, 4) at current body rates (N, 3)."""
    lift, targets = command.decode(action, params)
    return mix(-lift, rate_control(rates, targets, command.rate_gain, params), params)


@dataclass(frozen=True)
class AutopilotGains:
    """Tuning of the velocity, attitude and rate loops (and the baseline's cruise)."""

    cruise_speed: float = 5.0
    """The baseline's speed along the line of sight, m/s."""
    velocity_gain: float = 2.0
    """Velocity loop, 1/s."""
    max_accel: float = 8.0
    """Limit of the commanded acceleration, m/s²."""
    max_vertical_accel: float | None = None
    """Limit of its vertical component, m/s², applied first (None: ``max_accel`` alone), as
    PX4 bounds climb and descent apart from the horizontal (``MPC_ACC_UP_MAX``,
    ``MPC_ACC_DOWN_MAX``, ``MPC_ACC_HOR_MAX``)."""
    max_tilt_deg: float = 40.0
    """Limit of the thrust tilt from vertical, deg."""
    attitude_gain: float = 8.0
    """Attitude loop, 1/s."""
    rate_gain: float = 25.0
    """Rate loop about the body x and y axes, 1/s."""
    yaw_rate_gain: float = 25.0
    """Rate loop about the body z axis, 1/s (why apart from roll and pitch: docs/model.md
    §12.2)."""
    desaturate_yaw: bool = False
    """Cut the yaw moment first where a rotor would saturate (False: clip each rotor)."""
    max_rate: float = 6.0
    """Limit of the body-rate targets, rad/s."""
    lookahead: float = 3.0
    """Which look-ahead's errors the line of sight is recovered from, m."""
    velocity_integral: float = 0.0
    """Integral gain of the velocity loop, 1/s² (0: a P loop). A real airframe's mass, thrust
    and drag are not the nominal ones the loop assumes; the integral takes up what they
    leave, as PX4's ``MPC_XY_VEL_I_ACC`` / ``MPC_Z_VEL_I_ACC`` do."""

    def __post_init__(self) -> None:
        for name in ('cruise_speed', 'velocity_gain', 'max_accel', 'max_tilt_deg',
                     'attitude_gain', 'rate_gain', 'yaw_rate_gain', 'max_rate', 'lookahead',
                     'velocity_integral'):
            if not getattr(self, name) >= 0:
                raise ValueError(f'autopilot.{name} must be >= 0, got {getattr(self, name)}')
        if self.max_vertical_accel is not None and not self.max_vertical_accel >= 0:
            raise ValueError('autopilot.max_vertical_accel must be >= 0 or null, got '
                             f'{self.max_vertical_accel}')


class _NavIndex(NamedTuple):
    """Where the compiled loop reads the errors it steers by in the navigation vector."""

    course_error: int
    elevation_error: int
    cross_track: int
    vertical_track: int


class _Loop(NamedTuple):
    """The constants of the velocity and attitude loops, as the compiled loop takes them."""

    observed_lookahead: float
    """The look-ahead whose errors recover the line of sight, m."""
    blend_speed: float
    """The observation's course blend speed, m/s."""
    velocity_gain: float
    max_accel: float
    max_vertical_accel: float
    max_tilt_tan: float
    attitude_gain: float
    max_rate: float
    mass: float
    gravity: float
    brake: float
    """Collision prevention's planned deceleration, m/s²."""
    safety_radius: float
    """Collision prevention's margin from each return, m."""
    guide_angle: float
    """How far collision prevention may turn a command, rad."""
    integral_gain: float
    """The velocity loop's integral gain, 1/s²."""
    integral_limit: float
    """Bound of each component of the velocity loop's integral, m/s²."""
    dt: float
    """Step, s."""


class Autopilot:
    """The velocity, attitude and rate loops of one vehicle type.

    Args:
        params: the vehicle (the same as the simulator's).
        gains: tuning.
        velocity_command: what ``velocity_command`` actions mean.
        course_blend_speed: the observation's (:attr:`SimConfig.course_blend_speed`): the
            course its errors are measured from, which the line of sight is recovered with.
        safety_radius: collision prevention's margin from each LIDAR return, m (the
            collision rule's, :attr:`EpisodeRules.safety_radius`).
        prevention: collision prevention under ``velocity_command`` actions.
    """

    def __init__(
        self,
        params: QuadParams = QuadParams(),
        gains: AutopilotGains = AutopilotGains(),
        velocity_command: VelocityCommand = VelocityCommand(),
        course_blend_speed: float = 0.0,
        safety_radius: float = 0.0,
        prevention: CollisionPrevention = CollisionPrevention(),
    ) -> None:
        self.params = params
        self.gains = gains
        self.velocity_command = velocity_command
        self.prevention = prevention
        self.course_blend_speed = checked_blend_speed(course_blend_speed, 'course_blend_speed')
        self._rate_gains = np.array([gains.rate_gain, gains.rate_gain, gains.yaw_rate_gain])
        tag = f'{gains.lookahead:g}'
        self._index = _NavIndex(NAVIGATION_INDEX[f'chi_e_{tag}'],
                                NAVIGATION_INDEX[f'upsilon_e_{tag}'],
                                NAVIGATION_INDEX['cross_track_error'],
                                NAVIGATION_INDEX['vertical_track_error'])
        self._loop = _Loop(gains.lookahead, self.course_blend_speed, gains.velocity_gain,
                           gains.max_accel,
                           np.inf if gains.max_vertical_accel is None
                           else gains.max_vertical_accel,
                           np.tan(np.radians(gains.max_tilt_deg)),
                           gains.attitude_gain, gains.max_rate, params.mass, params.gravity,
                           prevention.brake, safety_radius,
                           np.radians(prevention.guide_angle_deg), gains.velocity_integral,
                           0.5 * gains.max_accel, params.step_size)

    @classmethod
    def for_config(cls, config) -> Autopilot:
        """The autopilot of a :class:`~quad_sim.core.config.SimConfig` (its gains, actions,
        collision rule and prevention)."""
        return cls(config.params, config.autopilot, config.velocity_command,
                   config.course_blend_speed, config.episode.safety_radius, config.prevention)

    def fly(self, navigation: np.ndarray, speed: np.ndarray, offsets: np.ndarray,
            lookahead: float, sensing: Sensing | None = None,
            integral: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Collective force (N,) (negative lifts) and rate targets (N, 3) that fly ``speed``
        (N,) along the line of sight of look-ahead ``lookahead`` (m) turned by course,
        elevation and heading ``offsets`` (N, 3) rad, at navigation observations (N, 17);
        with ``sensing``, through collision prevention from its LIDAR returns. ``integral``
        (N, 3), the velocity loop's integral, is advanced in place (None: from zero, not
        kept)."""
        nav = np.asarray(navigation, dtype=float)
        n = len(nav)
        thrust, targets = np.empty(n), np.empty((n, 3))
        if sensing is None:
            stop, position, returns, hit = -1.0, np.zeros((n, 3)), _NONE, _NO_HIT  # < 0: off
        else:
            stop = self.prevention.stop_distance
            position = np.asarray(sensing.estimate, dtype=float)[:, 0:3]
            returns, hit = sensing.returns, sensing.hit
        if integral is None:
            integral = np.zeros((n, 3))
        _fly_rows(nav, self._index, self._loop, lookahead, speed, offsets, position, returns,
                  hit, stop, integral, thrust, targets)
        return thrust, targets

    def rotor_forces(
        self, navigation: np.ndarray, thrust: np.ndarray, targets: np.ndarray
    ) -> np.ndarray:
        """The rate loop and mixing, at the body rates of the observations."""
        rates = np.asarray(navigation, dtype=float)[:, 3:6]
        moments = rate_control(rates, targets, self._rate_gains, self.params)
        return mix(thrust, moments, self.params, self.gains.desaturate_yaw)

    def velocity_forces(self, action: np.ndarray, sensing: Sensing,
                        integral: np.ndarray | None = None) -> np.ndarray:
        """Rotor forces (N, 4) for ``velocity_command`` actions (N, 4) from the vehicles'
        ``sensing``: its navigation observations, and its LIDAR returns where collision
        prevention is on. ``integral``: see :meth:`fly`."""
        action = checked_actions(action)
        c = self.velocity_command
        lookahead = self.gains.lookahead if c.lookahead is None else c.lookahead
        nav = np.asarray(sensing.navigation, dtype=float)
        avoid = sensing if self.prevention.active else None
        return self.rotor_forces(nav, *self.fly(nav, c.speed(action[:, 0]), c.offsets(action),
                                                lookahead, avoid, integral))


_NONE = np.zeros((0, 0, 3))
_NO_HIT = np.zeros((0, 0), dtype=bool)


@numba.njit(cache=True)
def _fly_rows(nav, index, loop, lookahead, speed, offsets, positions, returns, hit,
              stop_distance, integral, thrust, targets):
    """The loops above the rate loop, one vehicle at a time (a few dozen NumPy calls on
    (N, 3) arrays cost ~0.3 ms for one vehicle): the line of sight from the observation,
    ``χ_d = χ - π χ_e`` (exact at any speed, as χ_e is measured from χ, blended at the
    observation's blend speed) at the observed look-ahead, moved to ``lookahead``
    (docs/model.md §4: χ_d = χ_p + atan2(-e, Δ), υ_d = υ_p + atan2(h, |(e, Δ)|)) and turned by
    the offsets; the velocity loop, acceleration- and tilt-limited; the geometric attitude
    error ``e_R = ½ vee(R_dᵀ R - Rᵀ R_d)`` (Lee et al. 2010) of the attitude that gives that
    force facing the heading. Scalar code: NumPy's matrix products need SciPy in Numba. With
    ``stop_distance`` >= 0, the velocity towards the LIDAR's returns is capped, and turned
    where it is (:func:`~quad_sim.core.vehicle.collision_prevention.guide_velocity`); with an
    integral gain, the velocity loop's ``integral`` (N, 3) advances."""
    rot = np.empty((3, 3))
    desired = np.empty((3, 3))
    v = np.empty(3)
    wanted = np.empty(3)
    force = np.empty(3)
    near = np.empty((returns.shape[1], 5))  # collision prevention's scratch
    observed = loop.observed_lookahead
    for n in range(nav.shape[0]):
        frames.euler_to_matrix_into(nav[n, 6], nav[n, 7], nav[n, 8], rot)
        for i in range(3):
            v[i] = rot[i, 0] * nav[n, 0] + rot[i, 1] * nav[n, 1] + rot[i, 2] * nav[n, 2]
        course, elevation = vehicle_course(v[0], v[1], v[2], nav[n, 8], loop.blend_speed)
        chi = course - np.pi * nav[n, index.course_error]
        ups = elevation - np.pi * nav[n, index.elevation_error]
        if lookahead != observed:  # else the same bits as without the look-ahead shift
            e, h = nav[n, index.cross_track], nav[n, index.vertical_track]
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
            guide_into(positions[n], wanted, returns[n], hit[n], loop.safety_radius,
                       stop_distance, loop.brake, loop.guide_angle, near)
        for i in range(3):
            error = wanted[i] - v[i]
            force[i] = loop.velocity_gain * error
            if loop.integral_gain > 0.0:
                integral[n, i] = min(max(integral[n, i] + loop.integral_gain * error * loop.dt,
                                         -loop.integral_limit), loop.integral_limit)
                force[i] += integral[n, i]
        force[2] = min(max(force[2], -loop.max_vertical_accel), loop.max_vertical_accel)
        norm = np.sqrt(force[0] ** 2 + force[1] ** 2 + force[2] ** 2)
        limit = min(1.0, loop.max_accel / max(norm, 1e-9))
        # Specific force the rotors must produce (NED): a - g e_z, tilt-limited.
        force[0] *= limit
        force[1] *= limit
        force[2] = force[2] * limit - loop.gravity
        horizontal = np.hypot(force[0], force[1])
        scale = min(1.0, loop.max_tilt_tan * abs(force[2]) / max(horizontal, 1e-9))
        force[0] *= scale
        force[1] *= scale
        norm = np.sqrt(force[0] ** 2 + force[1] ** 2 + force[2] ** 2)
        b3 = (-force[0] / norm, -force[1] / norm, -force[2] / norm)
        face = (np.cos(heading), np.sin(heading), 0.0)
        b2 = frames.cross3(b3, face)
        norm = np.sqrt(b2[0] ** 2 + b2[1] ** 2 + b2[2] ** 2)
        b2 = (b2[0] / norm, b2[1] / norm, b2[2] / norm)
        b1 = frames.cross3(b2, b3)
        for i in range(3):
            desired[i, 0], desired[i, 1], desired[i, 2] = b1[i], b2[i], b3[i]
        for i, (j, k) in enumerate(((2, 1), (0, 2), (1, 0))):
            # (R_dᵀ R)[j, k] - (R_dᵀ R)[k, j]
            skew = 0.0
            for m in range(3):
                skew += desired[m, j] * rot[m, k] - desired[m, k] * rot[m, j]
            targets[n, i] = min(max(-loop.attitude_gain * 0.5 * skew, -loop.max_rate),
                                loop.max_rate)
        thrust[n] = loop.mass * (force[0] * rot[0, 2] + force[1] * rot[1, 2]
                                 + force[2] * rot[2, 2])
