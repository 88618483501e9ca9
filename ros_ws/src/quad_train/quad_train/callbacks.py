"""The callbacks of a training run: the curriculum's stage switches, checkpoints with their
metadata, and progress lines."""

from __future__ import annotations

import sys
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from quad_sim.core.config import SimConfig
from quad_train.config import STAGE_PPO_FIELDS
from quad_train.config import PPOConfig
from quad_train.config import TrainConfig
from quad_train.run_folder import save_policy
from quad_train.run_folder import write_metadata


def callbacks(  # noqa: C901 (three small callback classes that share the run's state)
    config: TrainConfig,
    out_dir: Path,
    metadata: dict[str, Any],
    progress: bool,
    on_checkpoint: Callable[[Path, int], None] | None = None,
):
    from stable_baselines3.common.callbacks import BaseCallback

    class Curriculum(BaseCallback):
        """Switches the scenario at stage boundaries (checked before every rollout)."""

        def __init__(self) -> None:
            super().__init__()
            self.stage = -1

        def _on_rollout_start(self) -> None:
            stage = config.stage_at(self.num_timesteps)
            if stage != self.stage:
                self.stage = stage
                self.training_env.set_attr('scenario', config.stages[stage].scenario())
                sim = config.sim_at(stage)
                for name in SimConfig.STAGE_FIELDS:
                    self.training_env.set_attr(name, getattr(sim, name))
                _apply_stage_ppo(self.model, config.ppo_at(stage))
            self.logger.record('curriculum/stage', stage)

        def _on_step(self) -> bool:
            return True

    class Checkpoints(BaseCallback):
        """Model + VecNormalize every ``checkpoint_every`` steps, and the run's metadata; then
        ``on_checkpoint(file, steps)`` (a sweep's evaluation)."""

        def __init__(self) -> None:
            super().__init__()
            self.next = None

        def _on_training_start(self) -> None:
            every = config.checkpoint_every
            self.next = (self.num_timesteps // every + 1) * every

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next:
                file = save_policy(
                    self.model, out_dir / 'checkpoints' / f'step_{self.num_timesteps:09d}',
                    config.flight_config(self.num_timesteps))
                self.next += config.checkpoint_every
                write_metadata(out_dir, metadata, self.num_timesteps)
                if on_checkpoint is not None:
                    on_checkpoint(file, self.num_timesteps)
            return True

    class Progress(BaseCallback):
        """One line every ~15 s: steps, speed, ETA, stage and recent success rate."""

        def __init__(self) -> None:
            super().__init__()
            self.success: deque[float] = deque(maxlen=200)
            self.progress: deque[float] = deque(maxlen=200)
            self.last = 0.0

        def _on_training_start(self) -> None:
            self.start, self.start_steps = time.perf_counter(), self.num_timesteps
            text = yaml.safe_dump(config.to_dict(), sort_keys=False)
            self.logger.record('config', f'```yaml\n{text}```')

        def _on_step(self) -> bool:
            for info, done in zip(self.locals['infos'], self.locals['dones']):
                if done:
                    self.success.append(float(info.get('is_success', False)))
                    self.progress.append(info['progress'])
            if self.success:
                self.logger.record('rollout/success_rate', float(np.mean(self.success)))
                self.logger.record('rollout/path_progress', float(np.mean(self.progress)))
            now = time.perf_counter()
            if progress and now - self.last > 15.0:
                self.last = now
                done = self.num_timesteps - self.start_steps
                sps = done / max(now - self.start, 1e-9)
                # A run past its last stage's end (SB3 ends on a whole rollout) has none left.
                left = max(config.total_steps - self.num_timesteps, 0) / max(sps, 1e-9)
                stage = config.stage_at(self.num_timesteps)
                rate = f'{np.mean(self.success):.2f}' if self.success else '-'
                print(f'[{config.name}] {self.num_timesteps:,} / {config.total_steps:,} steps, '
                      f'{sps:,.0f} steps/s, ETA {_minutes(left)}, '
                      f'stage {stage + 1}/{len(config.stages)} '
                      f'({"+".join(config.stages[stage].scenarios)}), success {rate}, '
                      f'progress {np.mean(self.progress) if self.progress else 0:.2f}',
                      file=sys.stderr, flush=True)
            return True

    return [Curriculum(), Checkpoints(), Progress()]


def _minutes(seconds: float) -> str:
    """A duration for a progress line: minutes, or seconds below one."""
    return f'{seconds / 60:.0f} min' if seconds >= 60 else f'{seconds:.0f} s'


def _apply_stage_ppo(model, ppo: PPOConfig) -> None:
    """Apply a stage's ``STAGE_PPO_FIELDS`` to a PPO model, its rollout buffer and its
    VecNormalize (which discounts the returns it normalises rewards by)."""
    from stable_baselines3.common.utils import FloatSchedule
    from stable_baselines3.common.vec_env import VecNormalize

    for name in STAGE_PPO_FIELDS:
        setattr(model, name, getattr(ppo, name))
    model.lr_schedule = FloatSchedule(ppo.learning_rate)
    model.rollout_buffer.gamma, model.rollout_buffer.gae_lambda = ppo.gamma, ppo.gae_lambda
    if isinstance(model.get_env(), VecNormalize):
        model.get_env().gamma = ppo.gamma
