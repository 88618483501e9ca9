"""A Stable-Baselines3 ``VecEnv`` that steps N vehicles in one call of the core.

It behaves as ``DummyVecEnv`` over N :class:`QuadPathColavEnv` (same seeds, same episodes), at
the cost of one vectorised step instead of N Python steps: vehicle k draws its episodes from
its own generator, seeded with ``seed + k`` as SB3's ``VecEnv.seed`` does, and an episode that
ends is reset in the same step, with ``terminal_observation`` and ``TimeLimit.truncated`` in
its info (SB3's auto-reset contract).
"""

from __future__ import annotations

from collections.abc import Iterable
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from stable_baselines3.common.vec_env.base_vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

from quad_sim.core import decisions
from quad_sim.core.config import SimConfig
from quad_sim.core.simulator import BatchSimulator
from quad_sim.core.world.scenarios import ScenarioSpec
from quad_sim.core.world.scenarios import get_scenario
from quad_train import spaces


class QuadVecEnv(VecEnv):
    """N quadcopters in one batched simulator.

    Args:
        num_envs: N.
        scenario: scenario name, YAML file or spec, shared by all vehicles (change it with
            ``set_attr('scenario', ...)``: episodes that start afterwards use it; likewise
            ``set_attr('reward', RewardConfig(...))`` for the reward from the next step on,
            and any section of ``SimConfig.STAGE_FIELDS``).
        config: simulator configuration.
        seed: if given, ``seed(seed)`` is applied before the first reset.
    """

    def __init__(
        self,
        num_envs: int,
        scenario: str | ScenarioSpec = '3d',
        config: SimConfig | None = None,
        seed: int | None = None,
    ) -> None:
        self.config = config if config is not None else SimConfig()
        self.scenario_spec = get_scenario(scenario)
        self.sim = BatchSimulator(num_envs, self.config)
        self.render_mode = None  # read by VecEnv.__init__
        super().__init__(num_envs, spaces.observation_space(self.config), spaces.action_space())
        self._rngs: list[np.random.Generator | None] = [None] * num_envs
        self._actions: np.ndarray | None = None
        if seed is not None:
            self.seed(seed)

    @property
    def scenario(self) -> str:
        return self.scenario_spec.name

    @scenario.setter
    def scenario(self, value: str | ScenarioSpec) -> None:
        self.scenario_spec = get_scenario(value)

    def _draw(self, rows: Iterable[int]) -> list:
        layouts = []
        for k in rows:
            if self._rngs[k] is None:
                self._rngs[k], _ = seeding.np_random(None)
            layouts.append(self.scenario_spec.sample(self._rngs[k]))
        return layouts

    def reset(self) -> VecEnvObs:
        for k, seed in enumerate(self._seeds):
            if seed is not None:
                self._rngs[k], _ = seeding.np_random(seed)
        rows = range(self.num_envs)
        self.sim.reset(rows, self._draw(rows))
        self.reset_infos = decisions.infos(self.sim)
        self._reset_seeds()
        self._reset_options()
        return self.sim.observation(slice(None))

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs, 4):
            raise ValueError(f'actions must have shape ({self.num_envs}, 4), got {actions.shape}')
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError('call step_async() before step_wait()')
        step = decisions.step_decision(self.sim, self._actions)
        self._actions = None
        obs, infos = step.observation, step.infos
        dones = step.terminated | step.truncated
        # As DummyVecEnv: every info says whether the step was cut by the time limit alone.
        for info, flag in zip(infos, (step.truncated & ~step.terminated).tolist()):
            info['TimeLimit.truncated'] = flag
        ended = np.flatnonzero(dones)
        for k in ended:
            infos[k]['terminal_observation'] = {key: obs[key][k].copy() for key in obs}
        if ended.size:
            self.sim.reset(ended, self._draw(ended))
            for key, value in self.sim.observation(ended).items():
                obs[key][ended] = value
            for k, reset_info in zip(ended, decisions.infos(self.sim, ended)):
                self.reset_infos[k] = reset_info
        return obs, step.reward.astype(np.float32), dones, infos

    def close(self) -> None:
        """Nothing to release: the vehicles live in this process."""

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The attribute, once per index: every vehicle shares this env's settings."""
        value = (getattr(self.config, attr_name) if attr_name in SimConfig.STAGE_FIELDS
                 else getattr(self, attr_name))
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set a shared attribute (``scenario``, a section of ``SimConfig.STAGE_FIELDS``);
        it applies to every vehicle."""
        if sorted(self._get_indices(indices)) != list(range(self.num_envs)):
            raise ValueError(
                f'QuadVecEnv settings are shared by all {self.num_envs} vehicles: set '
                f'{attr_name!r} with indices=None'
            )
        if attr_name in SimConfig.STAGE_FIELDS:
            self.sim.set_sections(**{attr_name: value})
            self.config = self.sim.config
        else:
            setattr(self, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        method = getattr(self, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        """No per-vehicle rendering in the batched env; render a single env instead."""
        return [None for _ in range(self.num_envs)]


def make_vec_env(
    num_envs: int,
    scenario: str | ScenarioSpec = '3d',
    seed: int | None = 0,
    config: SimConfig | None = None,
) -> QuadVecEnv:
    """The batched env for ``num_envs`` vehicles; vehicle k is seeded with ``seed + k``."""
    return QuadVecEnv(num_envs, scenario, config, seed)
