"""A trained SB3 PPO policy behind the ``predict(observation) -> (actions, state)`` interface
that every controller of the project has (SB3's)."""

from __future__ import annotations

import pickle
import sys
from pathlib import Path

import numpy as np

from quad_policy.files import PolicyFiles
from quad_policy.files import normalization_beside


class PolicyController:
    """An SB3 PPO policy with the observation normalisation it was trained with.

    It flies its network in float64, so that an observation's action does not depend on what
    else is in its batch: in float32, a batch of one and one of four already round the same
    observation's action differently (by up to 3e-7), and over a 7,000-step episode of the
    realistic world that alone moved where the vehicle ended by 0.2 m and its length by 219
    steps. In float64 those differences stay below the float32 action's rounding.

    Args:
        model_file: the ``.zip`` saved by SB3.
        normalize_file: the pickled ``VecNormalize`` of its training (default
            ``<model stem>_vecnormalize.pkl`` beside the model, if there is one).
        threads: torch's intra-op threads for this process (None: leave torch's default).

    Raises:
        FileNotFoundError: a file that is not there.
        ValueError: a file that is not a policy or its statistics (corrupt, truncated).
    """

    def __init__(self, model_file: str | Path, normalize_file: str | Path | None = None,
                 threads: int | None = None):
        import torch
        from stable_baselines3 import PPO

        from quad_policy import extractors

        if threads is not None:
            if threads < 1:
                raise ValueError(f'threads must be >= 1, got {threads}')
            torch.set_num_threads(threads)  # for the whole process, as torch has it
        model_file = Path(model_file)
        if not model_file.is_file():
            raise FileNotFoundError(f'policy file not found: {model_file}')
        # A model saved before 0.5.0 names its extractor by the module it had then.
        sys.modules.setdefault('quad_train.policies', extractors)
        try:
            self.model = PPO.load(model_file, device='cpu')
        except Exception as err:  # SB3 raises many types for a corrupt zip
            raise ValueError(f'cannot load policy {model_file}: {err}') from err
        self._keys = frozenset(self.model.observation_space.spaces)
        self.model.policy.double()
        self.normalizer = None
        if normalize_file is None:
            beside = normalization_beside(model_file)
            normalize_file = beside if beside.is_file() else None
        if normalize_file is not None:
            self._load_normalization(Path(normalize_file))

    @classmethod
    def from_files(cls, files: PolicyFiles, threads: int | None = None) -> PolicyController:
        """The policy of :func:`~quad_policy.files.find_policy`'s files."""
        return cls(files.model, files.normalization, threads)

    def _load_normalization(self, file: Path) -> None:
        if not file.is_file():
            raise FileNotFoundError(f'normalisation file not found: {file}')
        try:
            with open(file, 'rb') as f:
                vec_normalize = pickle.load(f)
        except Exception as err:
            raise ValueError(f'cannot load normalisation stats {file}: {err}') from err
        if getattr(vec_normalize, 'norm_obs', False):
            self.normalizer = vec_normalize  # its normalize_obs works without a wrapped env

    @property
    def obs_rms(self):
        """The observation statistics of training (None when it normalised none)."""
        return None if self.normalizer is None else self.normalizer.obs_rms

    def normalize(self, observation: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        if self.normalizer is None:
            return observation
        return self.normalizer.normalize_obs(observation)

    def predict(
        self,
        observation: dict[str, np.ndarray],
        state: object = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """SB3's ``PPO.predict`` of the normalised observation, batched ``(N, ...)`` or single,
        without its per-call space checks and conversions: on one observation (the policy
        node's every step) they cost as much as the network. In float64 (see the class), the
        same actions to float32's rounding (tested)."""
        import torch

        missing = self._keys - observation.keys()
        if missing:
            raise ValueError(f'observation lacks {sorted(missing)}: this policy was trained on '
                             f'{sorted(self._keys)}')
        obs = self.normalize(observation)
        single = np.ndim(obs['navigation']) == 1
        tensors = {k: torch.as_tensor(np.asarray(v, dtype=float)[None] if single else v,
                                      dtype=torch.float64) for k, v in obs.items()}
        policy = self.model.policy
        with torch.no_grad():
            # SB3's own path would cast the observation to float32 (preprocess_obs); the
            # observation spaces are float Boxes, which it only casts.
            latent = policy.mlp_extractor.forward_actor(policy.pi_features_extractor(tensors))
            actions = policy._get_action_dist_from_latent(latent).get_actions(deterministic)
        actions = actions.numpy().astype(np.float32)
        space = self.model.action_space
        actions = np.clip(actions.reshape(-1, *space.shape), space.low, space.high)
        return (actions[0] if single else actions), None
