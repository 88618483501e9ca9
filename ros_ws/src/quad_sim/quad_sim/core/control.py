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

from dataclasses import dataclass

import numpy as np

from quad_sim.core import frames
from quad_sim.core.dynamics import QuadParams
from quad_sim.core.guidance import course_and_elevation
from quad_sim.core.observation import EULER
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

    Action ``a`` in [-1, 1]⁴: speed ``(a[0] + 1) max_speed / 2``; course and elevation those
    of the line of sight (the baseline's, at its look-ahead) plus ``a[1] max_course_offset``
    and ``a[2] max_elevation_offset``; heading the course plus ``a[3] max_heading_offset``.
    The baseline's velocity, attitude and rate loops fly it, so ``a = 0`` is the baseline at
    ``max_speed / 2`` and a policy learns only where to leave the path and how fast to go.
    """

    max_speed: float = 10.0
    """Speed at a[0] = 1, m/s."""
    max_course_offset: float = 0.5 * np.pi
    """Course offset at |a[1]| = 1, rad."""
    max_elevation_offset: float = 0.5 * np.pi
    """Elevation offset at |a[2]| = 1, rad (the sum is clipped to ±90°)."""
    max_heading_offset: float = 0.5 * np.pi
    """Heading offset from the course at |a[3]| = 1, rad."""

    def __post_init__(self) -> None:
        for name in ('max_speed', 'max_course_offset', 'max_elevation_offset',
                     'max_heading_offset'):
            if not getattr(self, name) >= 0:
                raise ValueError(f'{name} must be >= 0, got {getattr(self, name)}')


ACTIONS = ('rotor_forces', 'rate_command', 'velocity_command')
"""The action spaces, as ``SimConfig.action`` names them."""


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


def attitude_rate_targets(
    rotation: np.ndarray, desired: np.ndarray, gain: float
) -> np.ndarray:
    """Body-rate targets (N, 3) towards ``desired`` (N, 3, 3) from ``rotation`` (N, 3, 3), by
    the geometric error ``e_R = ½ vee(R_dᵀ R - Rᵀ R_d)`` (Lee et al. 2010)."""
    err = np.einsum('nji,njk->nik', desired, rotation)
    skew = 0.5 * (err - np.swapaxes(err, 1, 2))
    return -gain * np.stack((skew[:, 2, 1], skew[:, 0, 2], skew[:, 1, 0]), axis=-1)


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
    ) -> None:
        if action not in ACTIONS:
            raise ValueError(f'action must be one of {ACTIONS}, got {action!r}')
        self.params = params
        self.gains = gains
        self.action = action
        self.rate_command = rate_command
        self.velocity_command = velocity_command
        tag = f'{gains.lookahead:g}'
        self._chi = NAVIGATION_INDEX[f'chi_e_{tag}']
        self._ups = NAVIGATION_INDEX[f'upsilon_e_{tag}']

    @classmethod
    def for_config(cls, config, gains: BaselineGains = BaselineGains()) -> BaselineController:
        """The baseline for a :class:`~quad_sim.core.config.SimConfig`: its vehicle and its
        action space."""
        return cls(config.params, gains, config.action, config.rate_command,
                   config.velocity_command)

    def line_of_sight(
        self, navigation: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Attitude (N, 3, 3), velocity (N, 3) in NED, and the course and elevation (N,) of the
        line of sight at the steering look-ahead, recovered from navigation observations
        (N, 17) as ``χ_d = χ - π χ_e``: exact at any speed, since χ_e is measured from χ."""
        nav = np.asarray(navigation, dtype=float)
        rotation = frames.euler_to_matrix(nav[:, EULER])
        velocity = np.einsum('nij,nj->ni', rotation, nav[:, 0:3])
        course, elevation = course_and_elevation(velocity)
        return (rotation, velocity, course - np.pi * nav[:, self._chi],
                elevation - np.pi * nav[:, self._ups])

    def fly_velocity(
        self, rotation: np.ndarray, velocity: np.ndarray, v_des: np.ndarray,
        heading: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Collective body z force (N,) (negative lifts) and body-rate targets (N, 3) that
        drive the velocity (N, 3) to ``v_des`` (N, 3) (NED) facing ``heading`` (N,) rad."""
        g, p = self.gains, self.params
        accel = g.velocity_gain * (v_des - velocity)
        norm = np.linalg.norm(accel, axis=1, keepdims=True)
        accel *= np.minimum(1.0, g.max_accel / np.maximum(norm, 1e-9))
        # Specific force the rotors must produce (NED): a - g e_z, tilt-limited.
        force = accel - np.array([0.0, 0.0, p.gravity])
        horizontal = np.linalg.norm(force[:, :2], axis=1, keepdims=True)
        limit = np.tan(np.radians(g.max_tilt_deg)) * np.abs(force[:, 2:3])
        force[:, :2] *= np.minimum(1.0, limit / np.maximum(horizontal, 1e-9))
        b3 = -force / np.linalg.norm(force, axis=1, keepdims=True)
        facing = np.stack((np.cos(heading), np.sin(heading), np.zeros_like(heading)), -1)
        b2 = frames.cross(b3, facing)
        b2 /= np.linalg.norm(b2, axis=1, keepdims=True)
        desired = np.stack((frames.cross(b2, b3), b2, b3), axis=-1)
        targets = np.clip(attitude_rate_targets(rotation, desired, g.attitude_gain),
                          -g.max_rate, g.max_rate)
        thrust = p.mass * np.einsum('ni,ni->n', force, rotation[:, :, 2])
        return thrust, targets

    def commands(self, navigation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Collective body z force (N,) (negative lifts) and body-rate targets (N, 3) for
        navigation observations (N, 17): cruise along the line of sight, facing it."""
        rotation, velocity, chi_d, ups_d = self.line_of_sight(navigation)
        v_des = self.gains.cruise_speed * _direction(chi_d, ups_d)
        return self.fly_velocity(rotation, velocity, v_des, chi_d)

    def velocity_forces(self, action: np.ndarray, navigation: np.ndarray) -> np.ndarray:
        """Rotor forces (N, 4) for ``velocity_command`` actions (N, 4) (scaled by
        ``self.velocity_command``) at navigation observations (N, 17)."""
        action = _checked(action)
        command = self.velocity_command
        rotation, velocity, chi_los, ups_los = self.line_of_sight(navigation)
        speed = 0.5 * command.max_speed * (action[:, 0] + 1.0)
        chi = chi_los + command.max_course_offset * action[:, 1]
        ups = np.clip(ups_los + command.max_elevation_offset * action[:, 2],
                      -0.5 * np.pi, 0.5 * np.pi)
        heading = chi + command.max_heading_offset * action[:, 3]
        thrust, targets = self.fly_velocity(rotation, velocity,
                                            speed[:, None] * _direction(chi, ups), heading)
        return self._rotor_forces(navigation, thrust, targets)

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
            action[:, 0] = min(2.0 * self.gains.cruise_speed
                               / max(self.velocity_command.max_speed, 1e-9) - 1.0, 1.0)
        else:
            action = forces_to_action(self.forces(nav), self.params)
        single = np.ndim(observation['navigation']) == 1
        return (action[0] if single else action).astype(np.float32), None


def _direction(course: np.ndarray, elevation: np.ndarray) -> np.ndarray:
    """Unit vectors (N, 3), NED, of a course and an elevation (climbing positive)."""
    return np.stack((np.cos(elevation) * np.cos(course), np.cos(elevation) * np.sin(course),
                     -np.sin(elevation)), -1)
