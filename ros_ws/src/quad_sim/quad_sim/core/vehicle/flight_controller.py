"""The flight controller: where a controller's action becomes rotor forces (docs/model.md §8,
§12).

It is the vehicle's on-board computer for N vehicles, built from the flight config and handed
only the vehicle side's :class:`~quad_sim.core.vehicle.sensing.Sensing` (the state estimate and the
LIDAR's returns): it holds no sphere and no true state. It owns all the vehicle keeps from
one step to the next:

- the decisions' clock and the held action: a controller decides at an episode's first step
  and every ``decision_interval`` steps after (:meth:`FlightController.due`); its action is
  held, and flown at every step in between;
- the latency queue: the action acting at a step is the one given ``latency`` s before (an
  episode's first until then);
- the autopilot (:class:`~quad_sim.core.vehicle.autopilot.Autopilot`) of the config's action space,
  with its velocity loop's integral, and collision prevention.

The simulator (and through it the envs and the evaluation), the twin's sim node and its
policy node all fly through one, with one call a step (:meth:`FlightController.act`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from quad_sim.core.vehicle.actions import action_to_forces
from quad_sim.core.vehicle.actions import checked_actions
from quad_sim.core.vehicle.actions import held_action
from quad_sim.core.vehicle.actions import no_action
from quad_sim.core.vehicle.autopilot import Autopilot
from quad_sim.core.vehicle.autopilot import rate_command_to_forces
from quad_sim.core.vehicle.clock import DecisionClock
from quad_sim.core.vehicle.sensing import Sensing
from quad_sim.core.world.dynamics import ANGULAR_VELOCITY


class FlightController:
    """The on-board loops of N vehicles and what they keep between steps.

    Args:
        num_vehicles: N.
        config: the flight config (a :class:`~quad_sim.core.config.SimConfig`): its action
            space and scaling, autopilot, collision prevention, decision interval and
            latency.

    Every step of every vehicle goes through :meth:`act` (flown here) or :meth:`skip` (flown
    by forces from elsewhere, such as the twin's failsafe), exactly once; :meth:`reset`
    starts a vehicle's episode.

    Attributes:
        action (ndarray (N, 4) float32): the held action, as a policy observes it
            (``observe_action``): the latest decision's, clipped to [-1, 1]; zeros before an
            episode's first.
        steps (ndarray (N,) int): steps of the current episode flown so far.
        integral (ndarray (N, 3)): the velocity loop's integral, m/s².
    """

    def __init__(self, num_vehicles: int, config) -> None:
        if num_vehicles < 1:
            raise ValueError(f'num_vehicles must be >= 1, got {num_vehicles}')
        self.num_vehicles = n = num_vehicles
        self.action = no_action(n)
        self.steps = np.zeros(n, dtype=np.int64)
        self.integral = np.zeros((n, 3))
        self._command = np.zeros((n, 4))  # the held action as given (float, clipped)
        self._latency = config.disturbances.latency_steps(config.params.step_size)
        self._given = np.zeros((self._latency + 1, n, 4))
        self.configure(config)

    def configure(self, config) -> None:
        """Fly ``config`` from the next step on (a curriculum stage's autopilot, actions or
        prevention). Its latency must be the one the controller was built with."""
        latency = config.disturbances.latency_steps(config.params.step_size)
        if latency != self._latency:
            raise ValueError(f'the latency cannot change while flying: built for '
                             f'{self._latency} steps, asked for {latency}')
        self.config = config
        self.clock = DecisionClock.for_config(config)
        self.autopilot = Autopilot.for_config(config)

    def reset(self, rows: Sequence[int] | np.ndarray) -> None:
        """Start new episodes on ``rows``: no action held, the loops' state cleared."""
        rows = np.asarray(rows, dtype=np.intp).reshape(-1)
        self.action[rows] = 0.0
        self._command[rows] = 0.0
        self.steps[rows] = 0
        self.integral[rows] = 0.0

    def due(self) -> np.ndarray:
        """(N,) bool: which vehicles' controllers decide at this step."""
        return self.clock.decides(self.steps)

    def act(self, sensing: Sensing, action: np.ndarray | None = None) -> np.ndarray:
        """Rotor forces (N, 4) for this step from the vehicles' ``sensing``: with ``action``
        (N, 4) in [-1, 1], a decision given at this step, held from now on; None: the held
        action flies on. With latency, what acts is the action given ``latency`` steps
        before.

        Raises:
            ValueError: an action of the wrong shape, or NaN/inf in it.
        """
        if action is not None:
            self._command = checked_actions(action)
            if self._command.shape[0] != self.num_vehicles:
                raise ValueError(f'actions must have shape ({self.num_vehicles}, 4), got '
                                 f'{self._command.shape}')
            self.action = held_action(self._command)
        acting = self._delayed()
        self.steps += 1
        return self._forces(acting, sensing)

    def skip(self) -> None:
        """A step flown by rotor forces from elsewhere: the clock and the latency queue move
        on with the held action, the loops do not run."""
        self._delayed()
        self.steps += 1

    def _delayed(self) -> np.ndarray:
        """The action acting at this step, the held one given to the latency queue."""
        if not self._latency:
            return self._command
        every = np.arange(self.num_vehicles)
        first = self.steps == 0
        self._given[:, first] = self._command[first]  # before its first action: that action
        self._given[self.steps % (self._latency + 1), every] = self._command
        return self._given[(self.steps - self._latency) % (self._latency + 1), every]

    def _forces(self, action: np.ndarray, sensing: Sensing) -> np.ndarray:
        config = self.config
        if config.action == 'rate_command':
            return rate_command_to_forces(action, sensing.estimate[:, ANGULAR_VELOCITY],
                                          config.rate_command, config.params)
        if config.action == 'velocity_command':
            return self.autopilot.velocity_forces(action, sensing, self.integral)
        return action_to_forces(action, config.params)
