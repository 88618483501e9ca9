"""A training run's configuration: the curriculum's stages, the network, PPO's settings and
the simulator config, loaded from a preset (``quad_train/presets/*.yaml``) or any YAML file of
:class:`TrainConfig` fields."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from dataclasses import field
from pathlib import Path
from typing import Any
from typing import Literal

import numpy as np

from quad_sim.core.config import SimConfig
from quad_sim.core.config import from_mapping
from quad_sim.core.config import load_yaml
from quad_sim.core.config import moved_fields
from quad_sim.core.config import to_mapping
from quad_sim.core.world.disturbances import Disturbances
from quad_sim.core.world.episode import EpisodeRules
from quad_sim.core.world.scenarios import ScenarioMix
from quad_sim.core.world.scenarios import get_scenario

PRESET_DIR = Path(__file__).with_name('presets')
STAGE_SIM_FIELDS = SimConfig.STAGE_FIELDS
"""The SimConfig sections a curriculum stage can change (a :class:`Stage` field each)."""


@dataclass(frozen=True)
class Stage:
    """One curriculum stage: its scenarios (several = each episode draws one), its length and,
    optionally, changes to the run's reward, velocity-command scaling, autopilot tuning and PPO
    settings from its start on. Changes accumulate: a stage's config is the run's with the
    changes of every stage up to it, so a preset states each change once, in the stage it
    starts."""

    scenarios: tuple[str, ...]
    """Scenario names or YAML files."""
    steps: int
    """Environment steps in this stage."""
    weights: tuple[float, ...] | None = None
    """Mixture weights of ``scenarios`` (default uniform)."""
    reward: dict[str, Any] | None = None
    """RewardConfig fields that change from this stage on."""
    episode: dict[str, Any] | None = None
    """EpisodeRules fields that change from this stage on."""
    ppo: dict[str, Any] | None = None
    """PPO fields that change from this stage on: only those a running PPO can change (see
    ``STAGE_PPO_FIELDS``)."""
    velocity_command: dict[str, Any] | None = None
    """VelocityCommand fields that change from this stage on (its look-ahead, offsets, speed
    band): what a ``velocity_command`` action means."""
    prevention: dict[str, Any] | None = None
    """CollisionPrevention fields that change from this stage on (its stop distance, brake,
    guide angle)."""
    autopilot: dict[str, Any] | None = None
    """AutopilotGains fields that change from this stage on: the loops that fly an action, so
    that a policy can be trained on with the autopilot it is to fly with."""

    def __post_init__(self) -> None:
        if not self.scenarios or self.steps < 1:
            raise ValueError(f'a stage needs scenarios and steps >= 1, got {self}')
        if self.weights is not None and len(self.weights) != len(self.scenarios):
            raise ValueError(f'stage {self.scenarios}: one weight per scenario')
        for name in ('ppo', *STAGE_SIM_FIELDS):
            if getattr(self, name) is not None and not isinstance(getattr(self, name), dict):
                raise ValueError(f'stage {self.scenarios}: {name} must be a mapping of fields, '
                                 f'got {getattr(self, name)!r}')
        given = {n: getattr(self, n) for n in STAGE_SIM_FIELDS if getattr(self, n) is not None}
        sections = moved_fields({n: type(getattr(SimConfig(), n)) for n in STAGE_SIM_FIELDS},
                                given, f'stage {self.scenarios}')
        for name in STAGE_SIM_FIELDS:  # a field given in its old section, moved
            object.__setattr__(self, name, sections.get(name))
        unknown = sorted(set(self.ppo or ()) - set(STAGE_PPO_FIELDS), key=str)
        if unknown:
            raise ValueError(f'stage {self.scenarios}: ppo {unknown} cannot change between '
                             f'stages; these can: {list(STAGE_PPO_FIELDS)}')

    def scenario(self) -> Any:
        specs = tuple(get_scenario(s) for s in self.scenarios)
        if len(specs) == 1:
            return specs[0]
        weights = self.weights or (1.0,) * len(specs)
        return ScenarioMix('+'.join(s.name for s in specs), specs, tuple(weights))


@dataclass(frozen=True)
class PolicyConfig:
    """Network: a feature extractor, then separate policy and value MLPs."""

    extractor: Literal['thesis_cnn', 'flat'] = 'thesis_cnn'
    """``thesis_cnn`` (§3.6) or ``flat`` (navigation + flattened grid)."""
    pi: tuple[int, ...] = (128, 64, 32)
    """Policy head layer sizes."""
    vf: tuple[int, ...] = (128, 64, 32)
    """Value head layer sizes."""
    activation: Literal['tanh', 'relu'] = 'tanh'
    """Activation of the heads (SB3's default is tanh)."""
    log_std_init: float = 0.0
    """Initial log standard deviation of the Gaussian actions (SB3's default 0: σ = 1, the
    whole action range)."""


@dataclass(frozen=True)
class PPOConfig:
    """Stable-Baselines3 PPO hyper-parameters; the defaults are the thesis's Table 3.1."""

    n_steps: int = 1024
    learning_rate: float = 2.5e-4
    batch_size: int = 64
    gae_lambda: float = 0.95
    gamma: float = 0.99
    n_epochs: int = 4
    clip_range: float = 0.2
    ent_coef: float = 0.001
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5

    def __post_init__(self) -> None:
        sizes = {'n_steps': self.n_steps, 'batch_size': self.batch_size,
                 'n_epochs': self.n_epochs}
        if min(sizes.values()) < 1:
            raise ValueError(f'ppo sizes must be >= 1, got {sizes}')


STAGE_PPO_FIELDS = ('gamma', 'gae_lambda', 'ent_coef', 'learning_rate')
"""The PPO fields a stage may change: plain attributes of a running PPO, and the learning rate,
whose constant schedule is rebuilt (the others size its buffers or are schedules built once)."""


def _thesis_stages() -> tuple[Stage, ...]:
    names = ('simple-1d', '1d', '2d', '3d', '3d-obstacles')
    return tuple(Stage((n,), 30_000_000) for n in names)


@dataclass(frozen=True)
class TrainConfig:
    """A training run; the defaults are the thesis's (docs/model.md §9)."""

    name: str = 'thesis'
    """Preset name, used in run folder names."""
    seed: int = 0
    """Seeds PPO and the environments (vehicle k gets seed + k)."""
    n_envs: int = 16
    """Vehicles stepped together."""
    stages: tuple[Stage, ...] = field(default_factory=_thesis_stages)
    """The curriculum, in order."""
    sim: SimConfig = SimConfig()
    """Simulator: action space, reward, vehicle."""
    policy: PolicyConfig = PolicyConfig()
    """Network."""
    ppo: PPOConfig = PPOConfig()
    """PPO hyper-parameters."""
    normalize_obs: bool = True
    """Running normalisation of the navigation vector (the grid is already in [0, 1])."""
    normalize_reward: bool = True
    """Running normalisation of the reward by its discounted return."""
    checkpoint_every: int = 1_000_000
    """Checkpoint interval, steps."""
    torch_threads: int = 1
    """torch CPU threads (1 is fastest for small batches on 2 cores)."""

    def __post_init__(self) -> None:
        if self.n_envs < 1 or self.checkpoint_every < 1 or not self.stages:
            raise ValueError('n_envs and checkpoint_every must be >= 1 and stages non-empty')
        for k in range(len(self.stages)):
            self.sim_at(k), self.ppo_at(k)  # a bad override fails now, not hours into a run
        if (self.n_envs * self.ppo.n_steps) % self.ppo.batch_size:
            raise ValueError(
                f'n_envs * n_steps = {self.n_envs * self.ppo.n_steps} is not a multiple of '
                f'batch_size {self.ppo.batch_size}: PPO would drop a partial mini-batch'
            )

    @property
    def total_steps(self) -> int:
        return sum(s.steps for s in self.stages)

    def stage_at(self, step: int) -> int:
        """Index of the stage that step ``step`` falls in (the last one past the end)."""
        edges = np.cumsum([s.steps for s in self.stages])
        return int(min(np.searchsorted(edges, step, side='right'), len(self.stages) - 1))

    def sim_at(self, stage: int) -> SimConfig:
        """The simulator config of stage ``stage``: ``sim`` with the reward, velocity-command
        and autopilot changes of every stage up to it."""
        sim = self.sim
        for k in range(stage + 1):
            changes = {name: _changed(getattr(sim, name), fields, f'stages[{k}].{name}')
                       for name in STAGE_SIM_FIELDS
                       if (fields := getattr(self.stages[k], name))}
            sim = dataclasses.replace(sim, **changes) if changes else sim
        return sim

    def flight_config(self, steps: int) -> SimConfig:
        """The simulator config a policy of this run flies with after ``steps`` steps: that of
        the stage its last step fell in, but for the safety radius, which stays the task's
        (docs/model.md §7) whatever margin the training kept, so that a policy is judged,
        and flies the twin, by the same rule as any other; and in the ideal world, which
        the tools change with a profile."""
        sim = self.sim_at(self.stage_at(max(steps - 1, 0)))
        episode = dataclasses.replace(sim.episode, safety_radius=EpisodeRules.safety_radius)
        # The world is chosen where a policy flies (evaluate --profile), not carried with it.
        return dataclasses.replace(sim, episode=episode, disturbances=Disturbances())

    def ppo_at(self, stage: int) -> PPOConfig:
        """The PPO hyper-parameters of stage ``stage``: ``ppo`` with the changes of every
        stage up to it."""
        ppo = self.ppo
        for k in range(stage + 1):
            if self.stages[k].ppo:
                ppo = _changed(ppo, self.stages[k].ppo, f'stages[{k}].ppo')
        return ppo

    @classmethod
    def load(cls, preset_or_file: str | Path) -> TrainConfig:
        """A preset by name (``thesis``, ``fast``) or a YAML file of TrainConfig fields."""
        file = Path(preset_or_file)
        if not file.suffix:
            file = PRESET_DIR / f'{preset_or_file}.yaml'
            if not file.is_file():
                known = sorted(p.stem for p in PRESET_DIR.glob('*.yaml'))
                raise ValueError(f'unknown preset {preset_or_file!r}; known: {known}')
        return from_mapping(cls, load_yaml(file), str(file))

    def to_dict(self) -> dict[str, Any]:
        return to_mapping(self)


def _changed(config: Any, changes: dict[str, Any], where: str) -> Any:
    """``config`` with some fields changed, checked as a config file's would be."""
    return from_mapping(type(config), {**to_mapping(config), **changes}, where)
