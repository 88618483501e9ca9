"""The action spaces and what their four values in [-1, 1] mean (docs/model.md §8, §12).

- ``rotor_forces``: the thesis's action, the four rotor forces mapped affinely to
  [F_min, F_max];
- ``rate_command``: collective thrust and body rates (:class:`RateCommand`), the higher-level
  action the thesis proposes (§4.4);
- ``velocity_command``: a speed and offsets of course, elevation and heading from the path's
  line of sight (:class:`VelocityCommand`).

This module only decodes actions; :mod:`quad_sim.core.vehicle.autopilot` flies them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar
from typing import Literal

import numpy as np

from quad_sim.core.world.dynamics import QuadParams

ACTIONS = ('rotor_forces', 'rate_command', 'velocity_command')
"""The action spaces, as ``SimConfig.action`` names them."""
ActionSpace = Literal[ACTIONS]

ACTION_FIELDS: dict[str, tuple[str, str, str, str]] = {
    'rotor_forces': ('rotor_1', 'rotor_2', 'rotor_3', 'rotor_4'),
    'rate_command': ('collective', 'roll_rate', 'pitch_rate', 'yaw_rate'),
    'velocity_command': ('speed', 'course_offset', 'elevation_offset', 'heading_offset'),
}
"""What the four values of each action space's action stand for, in order."""


def checked_actions(action: np.ndarray) -> np.ndarray:
    """``action`` as (N, 4) floats clipped to [-1, 1].

    Raises:
        ValueError: a shape other than (N, 4), a value that is not a number, or NaN/inf
            (names the rows).
    """
    try:
        action = np.asarray(action, dtype=float)
    except (TypeError, ValueError) as err:
        raise ValueError(f'actions must be numbers: {err}') from err
    if action.ndim != 2 or action.shape[1] != 4:
        raise ValueError(f'actions must have shape (N, 4), got {action.shape}')
    if not np.isfinite(action).all():
        bad = np.flatnonzero(~np.isfinite(action).all(axis=1))
        raise ValueError(f'actions contain NaN or inf for vehicles {bad}')
    return np.minimum(np.maximum(action, -1.0), 1.0)


def action_to_forces(action: np.ndarray, params: QuadParams = QuadParams()) -> np.ndarray:
    """Rotor forces (N, 4), N, of ``rotor_forces`` actions (N, 4) in [-1, 1] (values outside
    are clipped).

    Raises:
        ValueError: a shape other than (N, 4), or NaN/inf (names the rows).
    """
    half = 0.5 * (params.force_max - params.force_min)
    return params.force_min + half * (checked_actions(action) + 1.0)


def forces_to_action(forces: np.ndarray, params: QuadParams = QuadParams()) -> np.ndarray:
    """Inverse of :func:`action_to_forces`, clipped to [-1, 1]."""
    half = 0.5 * (params.force_max - params.force_min)
    return np.clip((np.asarray(forces, dtype=float) - params.force_min) / half - 1.0, -1, 1)


@dataclass(frozen=True)
class RateCommand:
    """The higher-level action the thesis proposes (§4.4): collective thrust and body rates.

    Action ``a`` in [-1, 1]⁴: ``a[0]`` sets the collective lift to ``m g (1 + a[0])``
    (0 to 2 g), ``a[1:]`` the body-rate targets ``a[1:] * max_rates``; the autopilot's rate
    loop and mixing (:func:`quad_sim.core.vehicle.autopilot.rate_command_to_forces`) turn them into
    rotor forces.
    """

    max_rates: tuple[float, float, float] = (3.0, 3.0, 2.0)
    """Body-rate targets at |a| = 1, rad/s."""
    rate_gain: float = 25.0
    """Rate loop, 1/s."""

    def decode(self, action: np.ndarray, params: QuadParams) -> tuple[np.ndarray, np.ndarray]:
        """Collective lift (N,) (positive up, N) and body-rate targets (N, 3) of actions
        (N, 4)."""
        action = checked_actions(action)
        return (params.mass * params.gravity * (1.0 + action[:, 0]),
                action[:, 1:] * np.asarray(self.max_rates))


def rate_action(
    thrust: np.ndarray, targets: np.ndarray, command: RateCommand, params: QuadParams
) -> np.ndarray:
    """Inverse of :meth:`RateCommand.decode`: the actions (N, 4), clipped to [-1, 1], that
    ask for collective body z forces ``thrust`` (N,) (negative lifts) and body-rate targets
    (N, 3)."""
    lift = -np.asarray(thrust, dtype=float) / (params.mass * params.gravity) - 1.0
    rates = np.asarray(targets, dtype=float) / np.asarray(command.max_rates)
    return np.clip(np.concatenate((lift[:, None], rates), axis=-1), -1.0, 1.0)


@dataclass(frozen=True)
class VelocityCommand:
    """A still higher-level action: the velocity to fly, relative to the path's line of sight.

    Action ``a`` in [-1, 1]⁴: speed from ``min_speed`` at a[0] = -1 to ``max_speed`` at 1;
    course and elevation those of the line of sight (the autopilot's, at its look-ahead) plus
    ``a[1] max_course_offset`` and ``a[2] max_elevation_offset``; heading the course plus
    ``a[3] max_heading_offset``. The autopilot's velocity, attitude and rate loops fly it, so
    ``a = 0`` is the baseline at the middle speed and a policy learns only where to leave the
    path and how fast to go.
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
    """Look-ahead Δ of the line of sight that the offsets turn, m; None: the autopilot's
    (:attr:`~quad_sim.core.vehicle.autopilot.AutopilotGains.lookahead`). Beside an obstacle on the
    path, the line of sight of a short look-ahead points back across the path, into the
    obstacle (at 11 m off the path, 75° off the path's direction with Δ = 3 m, 48° with
    10 m), so a policy must hold a large offset all the way round; a longer one leaves more of
    the speed along the path."""

    MOVED_FIELDS: ClassVar[dict[str, str]] = {
        'stop_distance': 'prevention', 'brake': 'prevention', 'guide_angle_deg': 'prevention'}
    """Fields that moved to another section of a :class:`~quad_sim.core.config.SimConfig`
    in 0.6.0 (collision prevention's,
    :class:`~quad_sim.core.vehicle.collision_prevention.CollisionPrevention`): a config that has
    them here still loads, with a warning."""

    def __post_init__(self) -> None:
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

    def action_for_speed(self, speed: float) -> float:
        """The a[0] in [-1, 1] that asks for ``speed`` (clipped to the band)."""
        return float(np.clip(2.0 * (speed - self.min_speed)
                             / max(self.max_speed - self.min_speed, 1e-9) - 1.0, -1.0, 1.0))

    def offsets(self, action: np.ndarray) -> np.ndarray:
        """Course, elevation and heading offsets (N, 3), rad, of actions (N, 4)."""
        return action[:, 1:] * np.array([self.max_course_offset, self.max_elevation_offset,
                                         self.max_heading_offset])


def held_action(actions: np.ndarray) -> np.ndarray:
    """The action (N, 4) as it is held between decisions and observed with
    ``observe_action``: clipped to [-1, 1], float32 as a policy's output."""
    return np.clip(actions, -1.0, 1.0).astype(np.float32)


def no_action(n: int) -> np.ndarray:
    """The held action (n, 4) before an episode's first decision: zeros."""
    return np.zeros((n, 4), dtype=np.float32)
