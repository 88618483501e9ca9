"""The envs' step: one decision of N vehicles, and what it produced (docs/model.md §8).

:func:`step_decision` gives the simulator's flight controller an action at a decision's first
step and flies it held for the rest (the flight controller holds it); :func:`infos` is the
envs' per-vehicle ``info``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from quad_sim.core.simulator import BatchSimulator
from quad_sim.core.simulator import EndReason
from quad_sim.core.simulator import StepResult
from quad_sim.core.world.metrics import FAILURE_PROGRESS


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


@dataclass(frozen=True)
class Decision:
    """What one decision (``decision_interval`` simulator steps with the action held)
    produced for N vehicles. A vehicle whose episode ended during it has the observation,
    info and flags of the step it ended on, and the reward summed to it."""

    observation: dict[str, np.ndarray]
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    infos: list[dict[str, Any]]


def step_decision(sim: BatchSimulator, actions: np.ndarray) -> Decision:
    """Hold ``actions`` (N, 4) for ``sim.config.decision_interval`` steps, or until every
    episode has ended. Reward terms in the infos are summed over the steps, like the reward.
    A vehicle that ended early keeps flying to the decision's end (the VecEnv resets it
    then); the single env's one vehicle stops where it ended."""
    n, interval = sim.num_vehicles, sim.config.decision_interval
    obs = {key: np.empty((n, *value.shape[1:]), value.dtype)
           for key, value in sim.observation(slice(0, 0)).items()}
    reward, terms = np.zeros(n), None
    terminated, truncated = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
    out: list[dict[str, Any] | None] = [None] * n
    live = np.ones(n, dtype=bool)
    for step in range(interval):
        result = sim.step_actions(actions if step == 0 else None)
        if terms is None:
            reward, terms = result.reward.copy(), dict(result.terms)
        else:
            reward += np.where(live, result.reward, 0.0)
            terms = {k: v + np.where(live, result.terms[k], 0.0) for k, v in terms.items()}
        done = result.terminated | result.truncated
        closing = live if step == interval - 1 else live & done
        rows = np.flatnonzero(closing)
        if rows.size:
            if rows.size == n:  # every vehicle at once (always so with one step a decision)
                obs = sim.observation(slice(None))
            else:
                for key, value in sim.observation(rows).items():
                    obs[key][rows] = value
            summed = StepResult(reward, terms, result.terminated, result.truncated,
                                result.reason)
            for k, info in zip(rows.tolist(), infos(sim, rows, summed)):
                out[k] = info
            terminated[rows] = result.terminated[rows]
            truncated[rows] = result.truncated[rows]
            live &= ~closing
        if not live.any():
            break
    return Decision(obs, reward, terminated, truncated, out)
