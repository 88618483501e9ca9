"""Spaces and per-vehicle ``info`` shared by the single and the batched environment."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from quad_sim.core.config import SimConfig
from quad_sim.core.metrics import FAILURE_PROGRESS
from quad_sim.core.simulator import BatchSimulator
from quad_sim.core.simulator import EndReason
from quad_sim.core.simulator import StepResult


def observation_space(config: SimConfig) -> spaces.Dict:
    """Dict of ``navigation`` (17,) and ``lidar`` (1, 15, 15) closeness, float32."""
    nav_size = 9 + 2 * len(config.lookaheads) + 2
    return spaces.Dict(
        {
            'navigation': spaces.Box(-np.inf, np.inf, (nav_size,), np.float32),
            'lidar': spaces.Box(0.0, 1.0, (1, *config.lidar.shape), np.float32),
        }
    )


def action_space() -> spaces.Box:
    """Four rotor forces scaled to [-1, 1]."""
    return spaces.Box(-1.0, 1.0, (4,), np.float32)


def observation(sim: BatchSimulator, row: int | slice) -> dict[str, np.ndarray]:
    """Copies of the observation of ``row`` (one vehicle) or a slice of vehicles."""
    return {'navigation': sim.navigation[row].copy(), 'lidar': sim.closeness[row].copy()}


def infos(
    sim: BatchSimulator, rows: np.ndarray | None = None, result: StepResult | None = None
) -> list[dict[str, Any]]:
    """The ``info`` of each vehicle in ``rows`` (default all): tracking, collision and, after a
    step, the unweighted reward terms, ``end_reason`` (None while running) and, at the end,
    ``is_success``. Built column-wise: one dict per vehicle per step is the VecEnv's cost."""
    rows = np.arange(sim.num_vehicles) if rows is None else np.asarray(rows)
    tr = sim.tracking
    columns: dict[str, list] = {
        'progress': tr.progress[rows].tolist(),
        'cross_track_error': tr.cross_track[rows].tolist(),
        'vertical_track_error': tr.vertical_track[rows].tolist(),
        'collision': sim.collided[rows].tolist(),
    }
    if result is not None:
        for name, value in result.terms.items():
            columns[f'reward_{name}'] = value[rows].tolist()
        columns['end_reason'] = [_REASON_LABELS[r] for r in result.reason[rows].tolist()]
    out = [dict(zip(columns, values)) for values in zip(*columns.values())]
    if result is not None:
        success = (tr.progress[rows] >= FAILURE_PROGRESS) & ~sim.collided[rows]
        for i in np.flatnonzero(result.reason[rows] != EndReason.NONE):
            out[i]['is_success'] = bool(success[i])
    return out


_REASON_LABELS = [None if r == EndReason.NONE else r.label for r in EndReason]
