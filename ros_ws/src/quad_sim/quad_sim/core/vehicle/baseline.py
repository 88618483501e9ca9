"""The classical baseline controller: the autopilot cruising along the path's line of sight.

It reads only the observation, exactly what a policy sees, so it flies wherever a policy does
(the Gymnasium env, the evaluation, the ROS policy node). It recovers the desired course from
the observed error, ``χ_d = χ - π χ_e``, flies at a cruise speed along it, and faces where it
goes. It does not avoid obstacles: it is the path-following reference.
"""

from __future__ import annotations

import numpy as np

from quad_sim.core.vehicle.actions import ACTIONS
from quad_sim.core.vehicle.actions import RateCommand
from quad_sim.core.vehicle.actions import VelocityCommand
from quad_sim.core.vehicle.actions import forces_to_action
from quad_sim.core.vehicle.actions import rate_action
from quad_sim.core.vehicle.autopilot import Autopilot
from quad_sim.core.vehicle.autopilot import AutopilotGains
from quad_sim.core.world.dynamics import QuadParams


class BaselineController:
    """LOS guidance, velocity loop, geometric attitude loop, rate loop and mixing.

    Args:
        params: the vehicle (the same as the simulator's).
        gains: tuning of the autopilot's loops and the cruise speed.
        action: the action space to answer in: ``'rotor_forces'`` (the rate loop and mixing
            run here), ``'rate_command'`` (collective and rate targets, scaled by
            ``rate_command``; the simulator's autopilot runs the rate loop) or
            ``'velocity_command'`` (its cruise speed along the line of sight, scaled by
            ``velocity_command``).
        rate_command: scaling of ``rate_command`` actions.
        velocity_command: scaling of ``velocity_command`` actions.
        course_blend_speed: the observation's (:attr:`SimConfig.course_blend_speed`).

    ``predict`` follows SB3's ``BasePolicy.predict``, so the evaluation and the twin can fly
    this controller or a trained policy alike.
    """

    def __init__(
        self,
        params: QuadParams = QuadParams(),
        gains: AutopilotGains = AutopilotGains(),
        action: str = 'rotor_forces',
        rate_command: RateCommand = RateCommand(),
        velocity_command: VelocityCommand = VelocityCommand(),
        course_blend_speed: float = 0.0,
    ) -> None:
        if action not in ACTIONS:
            raise ValueError(f'action must be one of {ACTIONS}, got {action!r}')
        self.action = action
        self.rate_command = rate_command
        self.autopilot = Autopilot(params, gains, velocity_command, course_blend_speed)

    @classmethod
    def for_config(cls, config) -> BaselineController:
        """The baseline for a :class:`~quad_sim.core.config.SimConfig`: its vehicle, its
        autopilot's tuning and its action space."""
        return cls(config.params, config.autopilot, config.action, config.rate_command,
                   config.velocity_command, config.course_blend_speed)

    def commands(self, navigation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Collective body z force (N,) (negative lifts) and body-rate targets (N, 3) for
        navigation observations (N, 17): cruise along the line of sight, facing it."""
        nav = np.asarray(navigation, dtype=float)
        gains = self.autopilot.gains
        return self.autopilot.fly(nav, np.full(len(nav), gains.cruise_speed),
                                  np.zeros((len(nav), 3)), gains.lookahead)

    def forces(self, navigation: np.ndarray) -> np.ndarray:
        """Rotor forces (N, 4) for navigation observations (N, 17)."""
        return self.autopilot.rotor_forces(navigation, *self.commands(navigation))

    def predict(
        self,
        observation: dict[str, np.ndarray],
        state: object = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """Actions in [-1, 1] for an observation dict (batched (N, 17) or single (17,))."""
        nav = np.atleast_2d(np.asarray(observation['navigation']))
        params = self.autopilot.params
        if self.action == 'rate_command':
            action = rate_action(*self.commands(nav), self.rate_command, params)
        elif self.action == 'velocity_command':
            action = np.zeros((len(nav), 4))
            action[:, 0] = self.autopilot.velocity_command.action_for_speed(
                self.autopilot.gains.cruise_speed)
        else:
            action = forces_to_action(self.forces(nav), params)
        single = np.ndim(observation['navigation']) == 1
        return (action[0] if single else action).astype(np.float32), None
