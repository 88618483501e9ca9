"""N quadcopters, each on its own path among its own spheres, stepped in one call.

This is the one loop the Gymnasium env, the batched VecEnv and the evaluation all run:
dynamics (:mod:`dynamics`), path tracking (:mod:`guidance`), LIDAR (:mod:`lidar`), reward
(:mod:`reward`), the disturbances (:mod:`disturbances`) and the episode-end rules of
docs/model.md §7. It never resets by itself: callers reset the rows that ended (auto-reset
is the VecEnv's job).

It holds both sides apart: the world (the true state, the spheres, the wind; collisions,
reward and metrics are measured on it) and the vehicle's
:class:`~quad_sim.core.vehicle.flight_controller.FlightController`, handed only the vehicle side's
:class:`Sensing` (the state estimate, the LIDAR's returns of its latest scan, taken at each
decision): actions go in through it, and only rotor forces come out.

Episode end, checked after every step, first match wins:

1. ``collision``: distance to a sphere centre <= radius + safety radius (terminated);
2. ``reached_end``: within ``end_radius`` of the last waypoint, or past the plane through it
   normal to the path (terminated);
3. ``reward_below_min``: summed reward < r_min, if set (terminated: a failure the task
   defines);
4. ``time_limit``: t >= t_max steps (truncated).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from dataclasses import replace
from enum import IntEnum
from typing import Any

import numpy as np

from quad_sim.core.config import SimConfig
from quad_sim.core.path import QPMI
from quad_sim.core.vehicle.flight_controller import FlightController
from quad_sim.core.vehicle.guidance import Tracking
from quad_sim.core.vehicle.observation import lidar_grid
from quad_sim.core.vehicle.observation import navigation_fields
from quad_sim.core.vehicle.observation import observation_dict
from quad_sim.core.vehicle.observation import observe_navigation
from quad_sim.core.vehicle.sensing import Sensing
from quad_sim.core.vehicle.sensing import no_returns
from quad_sim.core.vehicle.sensing import scan_returns
from quad_sim.core.world import dynamics
from quad_sim.core.world import lidar
from quad_sim.core.world.disturbances import WorldState
from quad_sim.core.world.disturbances import noisy_ranges
from quad_sim.core.world.noise import episode_key
from quad_sim.core.world.reward import ray_weights
from quad_sim.core.world.reward import reward_terms
from quad_sim.core.world.scenarios import Scenario


class EndReason(IntEnum):
    """Why an episode ended (``NONE`` while it runs)."""

    NONE = 0
    COLLISION = 1
    REACHED_END = 2
    REWARD_BELOW_MIN = 3
    TIME_LIMIT = 4

    @property
    def label(self) -> str:
        return self.name.lower()


@dataclass(frozen=True)
class StepResult:
    """What one step of N vehicles produced (all arrays (N,))."""

    reward: np.ndarray
    terms: dict[str, np.ndarray]
    """Unweighted reward terms ``path``, ``smooth``, ``collision``, ``progress``,
    ``crash``, ``floor``."""
    terminated: np.ndarray
    truncated: np.ndarray
    reason: np.ndarray
    """:class:`EndReason` values."""


class BatchSimulator:
    """State, paths and obstacles of N vehicles.

    Args:
        num_vehicles: N.
        config: vehicle, LIDAR and reward configuration.

    Attributes (after :meth:`reset` of every row):
        x (ndarray (N, 13)): packed state, see :class:`dynamics.QuadState`.
        paths (QPMI): one path per vehicle.
        centers (ndarray (N, K, 3)), radii (ndarray (N, K)): spheres; radius 0 is no sphere.
        steps (ndarray (N,) int), total_reward (ndarray (N,)): per-episode counters.
        tracking (Tracking), ranges (ndarray (N, 15, 15)): the true path errors and LIDAR
            ranges of the current state.
        estimate (ndarray (N, 13)): the vehicle side's estimate of ``x``.
        navigation (ndarray (N, 17) float32): the observation of the estimate;
        closeness (ndarray (N, 1, 15, 15) float32): that of the latest decision's scan, as
            the LIDAR reported it.
        collided (ndarray (N,) bool): the current state is in collision.
        controller (FlightController): the vehicles' on-board loops, which every action
            goes through (:meth:`forces`).
    """

    def __init__(self, num_vehicles: int, config: SimConfig = SimConfig()) -> None:
        if num_vehicles < 1:
            raise ValueError(f'num_vehicles must be >= 1, got {num_vehicles}')
        self.num_vehicles = n = num_vehicles
        self.config = config
        self._weights = ray_weights(config.lidar)
        self._reward_index = config.lookaheads.index(config.reward.lookahead)
        self.x = dynamics.QuadState.at_rest(np.zeros((n, 3))).x
        self.paths: QPMI | None = None
        self.centers = np.zeros((n, 0, 3))
        self.radii = np.zeros((n, 0))
        self.steps = np.zeros(n, dtype=np.int64)
        self.total_reward = np.zeros(n)
        self.collided = np.zeros(n, dtype=bool)
        self.scenarios: list[Scenario | None] = [None] * n
        self._unevaluated = False  # integrate() has moved x on and evaluate() is due
        nav_size = len(navigation_fields(config.lookaheads))
        self.navigation = np.zeros((n, nav_size), dtype=np.float32)
        self.closeness = np.zeros((n, 1, *config.lidar.shape), dtype=np.float32)
        self.controller = FlightController(n, config)
        self._action_change = np.zeros(n)  # of the step forces() was called for, until scored
        self.ranges = np.full((n, *config.lidar.shape), config.lidar.max_range, np.float32)
        self._true_closeness = np.zeros((n, *config.lidar.shape), dtype=np.float32)
        self.path_end = np.zeros((n, 3))
        self.tracking = _zero_tracking(n, len(config.lookaheads))
        self.world = WorldState(n, config.disturbances, config.params)
        self._estimate = self.x.copy()
        self._estimated_tracking = (_zero_tracking(n, len(config.lookaheads))
                                    if config.disturbances.estimate.active else self.tracking)
        self.returns, self.hit = no_returns(n, config.lidar)

    @property
    def state(self) -> dynamics.QuadState:
        return dynamics.QuadState(self.x)

    @property
    def action(self) -> np.ndarray:
        """(N, 4) float32: the held action, clipped to [-1, 1]; zeros after :meth:`reset`
        (observed with ``config.observe_action``)."""
        return self.controller.action

    def set_sections(self, **sections: Any) -> None:
        """Config sections for every step from the next on, a curriculum stage's: any of
        :attr:`SimConfig.STAGE_FIELDS` (the reward and episode limits, what velocity
        commands mean, collision prevention, the autopilot's tuning), each a whole section.

        Raises:
            ValueError: a section a running simulator cannot change, or one of the wrong
                type.
        """
        for name, value in sections.items():
            if name not in SimConfig.STAGE_FIELDS:
                raise ValueError(f'{name!r} cannot change while a simulator runs; these can: '
                                 f'{list(SimConfig.STAGE_FIELDS)}')
            kind = type(getattr(self.config, name))
            if not isinstance(value, kind):
                raise ValueError(f'{name} must be a {kind.__name__}, got {value!r}')
        config = replace(self.config, **sections)
        self._reward_index = config.lookaheads.index(config.reward.lookahead)
        self.controller.configure(config)
        self.config = config

    def reset(self, rows: Sequence[int], scenarios: Sequence[Scenario]) -> None:
        """Start new episodes on ``rows`` from the given layouts (at rest, level, on heading)."""
        rows = np.asarray(rows, dtype=np.intp).reshape(-1)
        if len(rows) != len(scenarios):
            raise ValueError(f'{len(rows)} rows but {len(scenarios)} scenarios')
        if len(rows) == 0:
            return
        for r, sc in zip(rows, scenarios):
            self.scenarios[r] = sc
        if self.paths is None:
            if any(sc is None for sc in self.scenarios):
                raise ValueError('the first reset must cover every vehicle')
            self.paths = QPMI([sc.waypoints for sc in self.scenarios])
        else:
            self.paths.replace(rows, [sc.waypoints for sc in scenarios])
        self.path_end[rows] = [sc.waypoints[-1] for sc in scenarios]
        k = max(len(sc.radii) for sc in scenarios)
        if k > self.radii.shape[1]:
            pad = k - self.radii.shape[1]
            self.centers = np.pad(self.centers, ((0, 0), (0, pad), (0, 0)))
            self.radii = np.pad(self.radii, ((0, 0), (0, pad)))
        self.centers[rows] = 0.0
        self.radii[rows] = 0.0
        for r, sc in zip(rows, scenarios):
            self.centers[r, : len(sc.radii)] = sc.centers
            self.radii[r, : len(sc.radii)] = sc.radii
        starts = np.array([sc.start_position for sc in scenarios])
        euler = np.zeros((len(rows), 3))
        euler[:, 2] = [sc.start_yaw for sc in scenarios]
        self.x[rows] = dynamics.QuadState.at_rest(starts, euler).x
        self.steps[rows] = 0
        self.total_reward[rows] = 0.0
        self.controller.reset(rows)
        self.world.reset(rows, np.array([episode_key(sc.start_position, sc.waypoints)
                                         for sc in scenarios], dtype=np.uint64))
        if self.config.disturbances.estimate.active:
            self._estimate[rows] = self.world.estimate(self.x[rows], self.steps[rows], rows)
        self._sense(rows)

    def _sense(self, rows: np.ndarray | slice) -> None:
        """Scan, track and observe ``rows`` at their current step; updates the stored
        sensing in place: the truth every step, the vehicle's scan at its decisions."""
        cfg = self.config
        x = self.x[rows]
        pos = x[:, dynamics.POSITION]
        full = isinstance(rows, slice)
        centers, radii = self.centers[rows], self.radii[rows]
        ranges, euler = lidar.scan_states(x, centers, radii, cfg.lidar)
        paths = self.paths if full else self.paths.take(rows)
        # After a step the stored tracking seeds the search; rows are reset (a new episode).
        tracking, nav = observe_navigation(paths, x, cfg.lookaheads,
                                           self.tracking if full else None, euler,
                                           cfg.course_blend_speed)
        steps = self.steps[rows]
        estimating = cfg.disturbances.estimate.active
        if estimating:
            est = self._estimate[rows]
            seen, nav = observe_navigation(paths, est, cfg.lookaheads,
                                           self._estimated_tracking if full else None, None,
                                           cfg.course_blend_speed)
        else:
            est, seen = x, tracking
        self.ranges[rows] = ranges
        self.navigation[rows] = nav
        self._true_closeness[rows] = lidar_grid(ranges, cfg.lidar.max_range)[:, 0]
        scanning = np.flatnonzero(self.controller.clock.decides(steps))
        if scanning.size:
            index = scanning if full else np.asarray(rows)[scanning]
            seen_ranges = ranges[scanning]
            if cfg.disturbances.lidar.active:
                seen_ranges = noisy_ranges(seen_ranges, self.world.keys[index], steps[scanning],
                                           cfg.disturbances.lidar, cfg.lidar.max_range)
                self.closeness[index] = lidar_grid(seen_ranges, cfg.lidar.max_range)
            else:  # the scan is the true one, whose grid is already computed
                self.closeness[index, 0] = self._true_closeness[index]
            if cfg.prevents_collisions:  # the only reader of the returns
                self.returns[index], self.hit[index] = scan_returns(seen_ranges,
                                                                    est[scanning], cfg.lidar)
        if full:
            self.tracking = tracking
            self._estimated_tracking = seen
        else:
            _assign(self.tracking, rows, tracking)
            if estimating:
                _assign(self._estimated_tracking, rows, seen)
        gap_sq = np.sum((centers - pos[:, None, :]) ** 2, axis=-1)
        limit = radii + cfg.episode.safety_radius
        self.collided[rows] = np.any((gap_sq <= limit * limit) & (radii > 0), axis=1)

    @property
    def estimate(self) -> np.ndarray:
        """(N, 13) the vehicle side's estimate of ``x`` (``x`` itself without estimate
        noise)."""
        return self._estimate if self.config.disturbances.estimate.active else self.x

    def sensing(self) -> Sensing:
        """The vehicle side's view (views: valid until the next step or reset)."""
        return Sensing(self.estimate, self.navigation, self.returns, self.hit)

    def observation(self, rows: int | np.ndarray | slice) -> dict[str, np.ndarray]:
        """Copies of the observation of ``rows`` as a controller is asked with it
        (:func:`observation_dict`)."""
        return observation_dict(self.navigation[rows].copy(), self.closeness[rows].copy(),
                                self.action[rows].copy(), self.config.observe_action)

    def step_actions(self, actions: np.ndarray | None = None) -> StepResult:
        """:meth:`step` with policy actions (N, 4) in [-1, 1] given at this step, or None to
        fly the held ones on (:meth:`forces`)."""
        return self.step(self.forces(actions))

    def forces(self, actions: np.ndarray | None = None) -> np.ndarray:
        """The rotor forces (N, 4) the flight controller flies at this step from the
        vehicle side's :meth:`sensing` (:meth:`FlightController.act`): with ``actions`` (N,
        4) in [-1, 1], a decision given now, which becomes :attr:`action` and whose change
        is the action-rate term's at this step; None, the held action flies on. Call once
        per step, before :meth:`integrate` (:meth:`skip` for a step flown by other forces).

        Raises:
            ValueError: actions of the wrong shape, or NaN/inf among them.
        """
        before = self.controller.action
        forces = self.controller.act(self.sensing(), actions)
        if actions is not None and self.config.reward.action_rate_coef:
            change = self.controller.action - before
            # An episode's first decision changes nothing: the zeros before it never flew.
            self._action_change = np.where(self.steps > 0, np.sum(change * change, axis=1),
                                           0.0)
        return forces

    def skip(self) -> None:
        """Tell the flight controller that this step flies rotor forces from elsewhere (the
        twin's failsafe): its clock and latency queue move on, its loops do not run. Call
        instead of :meth:`forces`, before :meth:`integrate`."""
        self.controller.skip()

    def step(self, forces: np.ndarray) -> StepResult:
        """Apply rotor forces (N, 4), N, for one step and evaluate the new state:
        :meth:`integrate` then :meth:`evaluate`.

        Raises:
            ValueError: forces of the wrong shape, or NaN/inf among them (names the rows).
            FloatingPointError: a non-finite state (names the rows; should never happen).
        """
        self.integrate(forces)
        return self.evaluate()

    def integrate(self, forces: np.ndarray) -> None:
        """The dynamics half of :meth:`step`: ``x`` moves on by one step, while the sensing,
        tracking and counters still describe the previous state until :meth:`evaluate`. The
        twin's sim node publishes the new state in between, so the other nodes start on it
        while the sim scores it."""
        if self.paths is None:
            raise RuntimeError('call reset() for every vehicle before step()')
        forces = np.asarray(forces, dtype=float)
        if forces.shape != (self.num_vehicles, 4):
            raise ValueError(
                f'forces must have shape ({self.num_vehicles}, 4), got {forces.shape}'
            )
        if not np.isfinite(forces).all():
            bad = np.flatnonzero(~np.isfinite(forces).all(axis=1))
            raise ValueError(f'non-finite rotor forces for vehicles {bad}')
        cfg = self.config
        body = air = None
        if cfg.disturbances.world:
            forces = self.world.rotor_forces(forces)
            if cfg.disturbances.airframe.randomised:
                body = self.world.body
            if cfg.disturbances.aero.active:
                aero = cfg.disturbances.aero
                air = (self.world.wind(self.steps), aero.rotor_drag, aero.parasitic_drag)
        x = dynamics.step(self.x, forces, cfg.params, cfg.model, body, air)
        if not np.isfinite(x).all():
            bad = np.flatnonzero(~np.isfinite(x).all(axis=1))
            raise FloatingPointError(f'non-finite state for vehicles {bad}')
        self.x = x
        if cfg.disturbances.estimate.active:
            # The estimate of the new state (its step is the next one), with the state: the
            # twin publishes both before the step is scored.
            self._estimate = self.world.estimate(x, self.steps + 1)
        self._unevaluated = True

    def evaluate(self) -> StepResult:
        """The sensing, reward and episode-end half of :meth:`step`, for the state that
        :meth:`integrate` reached (once: a second call would count the step twice)."""
        if not self._unevaluated:
            raise RuntimeError('evaluate() follows each integrate() exactly once')
        self._unevaluated = False
        cfg = self.config
        s_before = self.tracking.s
        self.steps += 1
        self._sense(slice(None))
        tr = self.tracking
        terms = reward_terms(
            tr.course_error[:, self._reward_index],
            tr.elevation_error[:, self._reward_index],
            self.x[:, dynamics.ANGULAR_VELOCITY],
            self._true_closeness,
            tr.s - s_before,
            self._action_change,
            self.collided,
            cfg.reward,
            self._weights,
        )
        self._action_change[:] = 0.0  # a step flown by forces alone changes no action
        reward = terms.pop('total')
        self.total_reward += reward
        to_end = self.x[:, dynamics.POSITION] - self.path_end
        at_end = np.sum(to_end * to_end, axis=1) <= cfg.episode.end_radius**2
        past_end = (tr.s >= self.paths.length - 1e-9) & (tr.along_track > 0.0)
        reached = at_end | past_end
        floor = cfg.episode.min_total
        below = self.total_reward < (floor if floor is not None else -np.inf)
        # The floor penalty goes to episodes that end by r_min alone (first match wins).
        terms['floor'] = np.where(below & ~self.collided & ~reached, cfg.reward.floor_penalty,
                                  0.0)
        if cfg.reward.floor_penalty:
            reward += terms['floor']
            self.total_reward += terms['floor']
        terminated = self.collided | reached | below
        truncated = ~terminated & (self.steps >= cfg.episode.max_steps)
        # In order of precedence (np.select costs several times more on one vehicle).
        reason = np.where(truncated, EndReason.TIME_LIMIT, EndReason.NONE).astype(np.int8)
        reason[below] = EndReason.REWARD_BELOW_MIN
        reason[reached] = EndReason.REACHED_END
        reason[self.collided] = EndReason.COLLISION
        return StepResult(reward, terms, terminated, truncated, reason)


def _assign(tracking: Tracking, rows: np.ndarray, value: Tracking) -> None:
    for name, column in vars(value).items():
        getattr(tracking, name)[rows] = column


def _zero_tracking(n: int, k: int) -> Tracking:
    return Tracking(*(np.zeros(n) for _ in range(5)), np.zeros((n, k)), np.zeros((n, k)),
                    np.zeros(n), np.zeros(n), np.zeros((n, 3)), np.zeros((n, 3)))
