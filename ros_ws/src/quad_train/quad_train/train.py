"""PPO training through a curriculum (thesis §3.7), with checkpoints and resume.

A run is configured by a :class:`TrainConfig` (presets: ``quad_train/presets/*.yaml``) and
writes into its folder::

    config.yaml              the full configuration, as run
    metadata.json            seed, git commit, steps, wall time, machine (updated as it goes)
    checkpoints/step_N.zip   model every ``checkpoint_every`` steps, with
    checkpoints/step_N_vecnormalize.pkl   its normalisation statistics and
    checkpoints/step_N_sim.yaml           its flight config (the simulator config it flies)
    model.zip, model_vecnormalize.pkl, model_sim.yaml   the final policy
    tb/                      TensorBoard logs (rollout/, train/, curriculum/)

``quad_train train --resume RUN/checkpoints/step_N.zip`` continues a run from any checkpoint
(same config, same curriculum position, same normalisation statistics).
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable
from pathlib import Path

import yaml

from quad_policy.files import normalization_beside
from quad_train.callbacks import callbacks
from quad_train.config import TrainConfig
from quad_train.run_folder import git_commit
from quad_train.run_folder import machine
from quad_train.run_folder import save_policy
from quad_train.run_folder import write_metadata


def build_model(config: TrainConfig, out_dir: Path, resume: Path | None):
    """The VecNormalize'd batched env and the PPO model (new, or loaded from ``resume``)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from quad_policy.extractors import EXTRACTORS
    from quad_train.vec_env import QuadVecEnv

    torch.set_num_threads(config.torch_threads)
    stage = config.stage_at(0)
    venv = QuadVecEnv(config.n_envs, config.stages[stage].scenario(), config.sim, config.seed)
    if resume is not None:
        stats = normalization_beside(resume)
        env = VecNormalize.load(str(stats), venv) if stats.is_file() else venv
        model = PPO.load(resume, env=env, device='cpu', tensorboard_log=str(out_dir / 'tb'))
        return model
    env = VecNormalize(venv, norm_obs=config.normalize_obs, norm_reward=config.normalize_reward,
                       norm_obs_keys=['navigation'], gamma=config.ppo_at(0).gamma)
    activation = {'tanh': torch.nn.Tanh, 'relu': torch.nn.ReLU}[config.policy.activation]
    policy_kwargs = dict(
        features_extractor_class=EXTRACTORS[config.policy.extractor],
        net_arch=dict(pi=list(config.policy.pi), vf=list(config.policy.vf)),
        activation_fn=activation,
        log_std_init=config.policy.log_std_init,
    )
    return PPO('MultiInputPolicy', env, policy_kwargs=policy_kwargs, seed=config.seed,
               device='cpu', tensorboard_log=str(out_dir / 'tb'), verbose=0,
               **dataclasses.asdict(config.ppo_at(0)))


def train(
    config: TrainConfig,
    out_dir: str | Path,
    resume: str | Path | None = None,
    progress: bool = True,
    on_checkpoint: Callable[[Path, int], None] | None = None,
) -> Path:
    """Train (or continue) a run; returns the path of the final ``model.zip``.
    ``on_checkpoint(file, steps)`` runs after each checkpoint is saved."""
    out_dir = Path(out_dir)
    resume = Path(resume) if resume is not None else None
    if resume is not None and not resume.is_file():
        raise FileNotFoundError(f'checkpoint not found: {resume}')
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / 'config.yaml').write_text(yaml.safe_dump(config.to_dict(), sort_keys=False))
    old = out_dir / 'metadata.json'
    earlier = json.loads(old.read_text()) if resume and old.exists() else {}
    before = earlier.get('wall_time_s', 0.0)
    commit = git_commit()
    metadata = {'preset': config.name, 'seed': config.seed, 'git_commit': commit,
                # the code a resumed run started with (the commit above resumed it)
                'git_commit_at_start': earlier.get('git_commit_at_start',
                                                   earlier.get('git_commit', commit)),
                'machine': machine(), 'total_steps': config.total_steps,
                'resumed_from': str(resume) if resume else None,
                'wall_time_before_s': before, '_t0': time.time()}
    model = build_model(config, out_dir, resume)
    remaining = config.total_steps - model.num_timesteps
    if remaining > 0:
        model.learn(remaining,
                    callback=callbacks(config, out_dir, metadata, progress, on_checkpoint),
                    reset_num_timesteps=resume is None, tb_log_name='ppo')
    final = save_policy(model, out_dir / 'model', config.flight_config(model.num_timesteps))
    write_metadata(out_dir, metadata, model.num_timesteps)
    return final
