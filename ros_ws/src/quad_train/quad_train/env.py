"""``QuadPathColav-v0``: one quadcopter following a 3D path among spheres (Sundøen 2022)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from quad_sim.core import decisions
from quad_sim.core.config import SimConfig
from quad_sim.core.simulator import BatchSimulator
from quad_sim.core.world.scenarios import Scenario
from quad_sim.core.world.scenarios import ScenarioSpec
from quad_sim.core.world.scenarios import get_scenario
from quad_train import spaces


class QuadPathColavEnv(gym.Env):
    """Path following and collision avoidance for a quadcopter with a spherical LIDAR.

    ## Description
    A quadcopter (thesis Table 2.2; rigid-body dynamics, RK4 at 0.01 s) starts at rest near the
    start of a path through random waypoints (QPMI-interpolated) and must follow it to the end,
    avoiding spheres, with a 15 x 15 rangefinder grid. Frames are NED/FRD; the core is
    :mod:`quad_sim.core` and this env is a batch of one of :class:`BatchSimulator`.

    ## Action Space
    ``Box(-1, 1, (4,), float32)``, whose meaning ``config.action`` sets (docs/model.md §8, §12;
    values outside [-1, 1] are clipped). Each action is held for ``config.decision_interval``
    simulator steps of 0.01 s (one ``step``), flown by the autopilot where it is not rotor
    forces:

    | ``config.action`` | a[0] | a[1] | a[2] | a[3] |
    |---|---|---|---|---|
    | ``rotor_forces`` (thesis) | F1 (+x arm) | F2 (-y arm) | F3 (-x arm) | F4 (+y) |
    | ``rate_command`` | collective lift, 0-2 m g | roll rate | pitch rate | yaw rate |
    | ``velocity_command`` | speed in the band | course offset | elevation offset | heading |

    Rotor forces are scaled affinely to [-6, 6] N. A rotor force acts along +z body (down):
    lift is negative, and hover is ``F_i = -m g / 4 = -1.226 N`` (action ≈ -0.204). Rates are
    ``a * rate_command.max_rates`` rad/s; the velocity command's speed band and offsets are
    ``velocity_command``'s, turning the path's line of sight.

    ## Observation Space
    ``Dict``:

    - ``navigation`` ``Box(-inf, inf, (17,), float32)``:

      | idx   | observation                         | unit   |
      |-------|-------------------------------------|--------|
      | 0-2   | body velocity u, v, w (FRD)         | m/s    |
      | 3-5   | body rates p, q, r                  | rad/s  |
      | 6-8   | roll, pitch, yaw (zyx, NED)         | rad    |
      | 9-14  | χ_e, υ_e at look-aheads 1, 3, 5 m   | [-1, 1]|
      | 15    | cross-track error e (right +)       | m      |
      | 16    | vertical-track error h (below +)    | m      |

    - ``lidar`` ``Box(0, 1, (1, 15, 15), float32)``: closeness 1 - d / 25 m; rows elevation
      -90° to +90°, columns azimuth -168° to +168° relative to the heading (col 7 ahead).
    - ``action`` ``Box(-1, 1, (4,), float32)``, only with ``config.observe_action``: the
      action held over the last decision (clipped), zeros after ``reset``.

    ## Rewards
    ``r = λ r_pf + r_s + (1 - λ) r_ca + r_prog`` with λ = 0.6, summed over the decision's
    steps (docs/model.md §7):

    - ``r_pf = -6 (χ_e² + υ_e²)`` at Δ = 3 m: path following (``info['reward_path']``);
    - ``r_s = -Σ ω_i²`` over body rates above 4π rad/s: smoothness (``reward_smooth``);
    - ``r_ca``: closeness-weighted collision-avoidance penalty (``reward_collision``);
    - ``r_prog = c_prog Δs``: progress, 0 in the thesis config (``reward_progress``);
    - ``r_a = c_a |a_k - a_(k-1)|²`` at each decision: action rate, 0 in the thesis config
      (``reward_action_rate``);
    - a one-off crash penalty on collision, 0 in the thesis config (``reward_crash``);
    - a one-off penalty when the summed reward falls below r_min, 0 in the thesis config
      (``reward_floor``).

    ## Starting State
    At rest and level at the path start plus a random offset (uniform length in the
    scenario's ``start_offset_m``, uniform direction), heading along the path.

    ## Episode End
    Termination: a collision (within radius + 1 m of a sphere centre), reaching the end of
    the path (within 1 m of it, or past the plane through it), or the summed reward falling
    below r_min = -2000 (a failure the task defines). Truncation: t_max = 10,000 steps.
    ``info['end_reason']`` says which (``collision``, ``reached_end``, ``reward_below_min``,
    ``time_limit``) and ``info['is_success']`` whether >= 90 % of the path was flown
    without a collision.

    ## Arguments
    | argument | type | default | description |
    |----------|------|---------|-------------|
    | scenario | str, path or spec | ``'3d'`` | a built-in name (see below) or a YAML file |
    | config | SimConfig | thesis values | vehicle, LIDAR, reward, action space and decisions |
    | render_mode | str or None | None | ``'rgb_array'`` for :meth:`render` |

    Built-in scenarios: ``simple-1d``, ``1d``, ``2d``, ``3d``, ``3d-obstacles`` (training),
    ``sphere``, ``dead-end``, ``vertical``, ``horizontal`` (unseen), and the project's own
    training scenarios ``3d-walls`` and ``3d-offset`` (docs/model.md §6).
    ``reset(options={'scenario': Scenario})`` flies a given layout instead of a drawn one.

    ## Version History
    - v0: the thesis's task, with the action spaces, decision interval and observed action of
      ``SimConfig`` (CHANGELOG.md has the project's releases).
    """

    metadata = {'render_modes': ['rgb_array'], 'render_fps': 4}

    def __init__(
        self,
        scenario: str | ScenarioSpec = '3d',
        config: SimConfig | None = None,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata['render_modes']:
            raise ValueError(f'render_mode must be None or "rgb_array", got {render_mode!r}')
        self.scenario_spec = get_scenario(scenario)
        self.config = config if config is not None else SimConfig()
        self.render_mode = render_mode
        self.sim = BatchSimulator(1, self.config)
        self.observation_space = spaces.observation_space(self.config)
        self.action_space = spaces.action_space()
        self._trajectory: list[np.ndarray] = []
        self._started = False

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        layout = (options or {}).get('scenario')
        if layout is None:
            layout = self.scenario_spec.sample(self.np_random)
        elif not isinstance(layout, Scenario):
            raise TypeError(f"options['scenario'] must be a Scenario, got {type(layout)}")
        self.sim.reset([0], [layout])
        self._trajectory = [self.sim.x[0, :3].copy()]
        self._started = True
        return self.sim.observation(0), decisions.infos(self.sim)[0]

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        if not self._started:
            raise RuntimeError('call reset() before step()')
        action = np.asarray(action)
        if action.shape != (4,):
            raise ValueError(f'action must have shape (4,), got {action.shape}')
        step = decisions.step_decision(self.sim, action[None, :])
        self._trajectory.append(self.sim.x[0, :3].copy())
        terminated, truncated = bool(step.terminated[0]), bool(step.truncated[0])
        if terminated or truncated:
            self._started = False
        return (
            {key: value[0] for key, value in step.observation.items()},
            float(step.reward[0]),
            terminated,
            truncated,
            step.infos[0],
        )

    def render(self) -> np.ndarray | None:
        """An RGB image (H, W, 3) of the path, the spheres and the trajectory so far."""
        if self.render_mode != 'rgb_array':
            return None
        from quad_sim.plots import render_episode

        scenario = self.sim.scenarios[0]
        if scenario is None:
            raise RuntimeError('call reset() before render()')
        return render_episode(scenario, np.array(self._trajectory))
