"""Where a policy's files are: shipped folders by name, any folder, or a model ``.zip``."""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from pathlib import Path

MODEL = 'model.zip'
FLIGHT_CONFIG = 'sim.yaml'


def normalization_beside(model: Path) -> Path:
    """Where the observation normalisation of a model ``<stem>.zip`` is saved:
    ``<stem>_vecnormalize.pkl`` beside it."""
    return model.with_name(f'{model.stem}_vecnormalize.pkl')


def flight_config_beside(model: Path) -> Path:
    """Where the flight config of a model ``<stem>.zip`` is saved: ``<stem>_sim.yaml``
    beside it (a shipped folder has the folder's ``sim.yaml`` instead)."""
    return model.with_name(f'{model.stem}_{FLIGHT_CONFIG}')


@dataclass(frozen=True)
class PolicyFiles:
    """The files of one policy."""

    model: Path
    """SB3's ``.zip``."""
    normalization: Path | None
    """``<model stem>_vecnormalize.pkl``, the pickled ``VecNormalize`` of its training (None:
    it normalised nothing)."""
    flight_config: Path
    """The simulator config (``SimConfig`` YAML) it flies with."""


def policy_dirs() -> list[Path]:
    """Where policies are looked for by name, in order: ``$QUAD_POLICY_DIR``, ``policies/``
    in the working directory (a source checkout, the Docker image's /ws), and the shipped
    policies this package installed (``share/quad_policy/policies`` of each ament prefix, then
    of this Python's prefix), so that ``default`` flies from any directory."""
    dirs = [Path(os.environ['QUAD_POLICY_DIR'])] if 'QUAD_POLICY_DIR' in os.environ else []
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    installed = [Path(p) / 'share' / 'quad_policy' / 'policies' for p in [*prefixes, sys.prefix]]
    return [*dirs, Path.cwd() / 'policies', *dict.fromkeys(installed)]


def _flight_config(model: Path) -> Path | None:
    """``<model stem>_sim.yaml`` beside the model (what training writes with every model it
    saves), else the folder's ``sim.yaml`` (a shipped policy's), if either exists."""
    for file in (flight_config_beside(model), model.with_name(FLIGHT_CONFIG)):
        if file.is_file():
            return file
    return None


def find_policy(name: str | Path) -> PolicyFiles:
    """The files of the policy ``name``: a shipped policy's folder name (``default``,
    ``thesis``, ... in :func:`policy_dirs`), a policy folder, or a model ``.zip`` (a run's
    ``model.zip`` or a checkpoint ``step_N.zip``, whose flight config and normalisation are
    ``step_N_sim.yaml`` and ``step_N_vecnormalize.pkl`` beside it; a shipped folder's flight
    config is its ``sim.yaml``).

    Raises:
        FileNotFoundError: no such policy, or a policy without its flight config (a model
            copied without its ``sim.yaml``).
    """
    path = Path(name)
    if path.suffix == '.zip':
        model = path
    elif path.is_dir():
        model = path / MODEL
    elif len(path.parts) == 1:
        folders = [d / str(name) for d in policy_dirs()]
        model = next((f / MODEL for f in folders if (f / MODEL).is_file()), None)
        if model is None:
            raise FileNotFoundError(
                f'no policy {name!r} ({name}/{MODEL}) in {[str(d) for d in policy_dirs()]}; '
                "use 'baseline', a shipped policy's name, a policy folder or a .zip")
    else:
        raise FileNotFoundError(f'no policy folder or .zip {name}')
    if not model.is_file():
        raise FileNotFoundError(f'policy file not found: {model}')
    config = _flight_config(model)
    if config is None:
        raise FileNotFoundError(
            f'policy {model} has no flight config: {flight_config_beside(model).name} or '
            f'{FLIGHT_CONFIG} beside it (the simulator config it was trained with; training '
            'writes it, and a shipped policy folder carries it; for a run trained before '
            f'0.5.0: quad_train flight-config {model})')
    normalization = normalization_beside(model)
    return PolicyFiles(model, normalization if normalization.is_file() else None, config)
