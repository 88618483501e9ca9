"""Anything that flies, by name, with the simulator config it flies with.

``baseline`` is the classical controller (:mod:`quad_sim.core.vehicle.baseline`); any other
name is a trained policy (:func:`quad_policy.find_policy`: a shipped policy's name such as
``default``, a policy folder or a ``.zip``), which flies the config it was trained with, its
flight config.
Every tool (the evaluation, the twin and its policy node, the scripts) resolves a controller
here, so ``--controller default`` is all any of them needs.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Protocol

import numpy as np

from quad_sim.core.config import SimConfig
from quad_sim.core.vehicle.baseline import BaselineController

BASELINE = 'baseline'


class Controller(Protocol):
    def predict(
        self,
        observation: dict[str, np.ndarray],
        state: object = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, object]: ...


def flight_config_file(name: str | Path) -> Path | None:
    """The flight config (``SimConfig`` YAML) of controller ``name``; None for the baseline,
    which flies any config.

    Raises:
        FileNotFoundError: no such policy, or one without its flight config.
    """
    if str(name) == BASELINE:
        return None
    return _quad_policy().find_policy(name).flight_config


def check_flies(name: str, trained: SimConfig, config: SimConfig) -> None:
    """Raises ValueError where ``config`` gives a policy trained with ``trained`` actions or
    observations that mean something else: another action space or its scaling, decision
    interval, observed action, course blend, look-aheads, LIDAR grid or vehicle (whose mass
    scales a rate command's collective). Collision prevention may differ: it is the
    autopilot's, under the actions (a policy may fly with it off, or with another guide)."""
    scaling = {'velocity_command', 'rate_command'} & {trained.action}
    for field in ('action', 'decision_interval', 'observe_action', 'course_blend_speed',
                  'lookaheads', 'lidar', 'params', *sorted(scaling)):
        ours, theirs = getattr(trained, field), getattr(config, field)
        if ours != theirs:
            where = ''
            if dataclasses.is_dataclass(ours):
                where = ' (' + ', '.join(
                    f'{field}.{f.name}: {getattr(ours, f.name)!r} against '
                    f'{getattr(theirs, f.name)!r}' for f in dataclasses.fields(ours)
                    if not np.array_equal(getattr(ours, f.name), getattr(theirs, f.name))) + ')'
            raise ValueError(
                f'controller {name} was trained with {field} {getattr(trained, field)!r} but '
                f'the config says {getattr(config, field)!r}{where}: give no config (it flies '
                'its own flight config) or one with the same value')


def load_controller(
    name: str | Path, config: SimConfig | None = None, threads: int | None = None
) -> tuple[Controller, SimConfig]:
    """The controller ``name`` and the simulator config to fly it with: ``config`` where
    given (checked with :func:`check_flies` for a policy), else a policy's flight config,
    else (the baseline) the thesis's defaults. ``threads``: a policy's torch threads.

    Raises:
        FileNotFoundError: no such policy, or one without its flight config.
        ValueError: a corrupt policy, or a config it cannot fly.
    """
    if str(name) == BASELINE:
        config = config if config is not None else SimConfig()
        return BaselineController.for_config(config), config
    quad_policy = _quad_policy()
    files = quad_policy.find_policy(name)
    trained = SimConfig.from_yaml(files.flight_config)
    if config is None:
        config = trained
    else:
        check_flies(str(name), trained, config)
    return quad_policy.PolicyController.from_files(files, threads), config


def _quad_policy():
    """The quad_policy package (torch and SB3 load only when a policy flies)."""
    try:
        import quad_policy
    except ImportError as err:
        raise ValueError(f'trained policies need the quad_policy package: {err}') from err
    return quad_policy
