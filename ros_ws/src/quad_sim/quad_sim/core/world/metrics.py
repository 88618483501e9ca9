"""Evaluation metrics (thesis §3.8, docs/model.md §10).

- ``Err_t = sqrt(e_t² + h_t²)``; ``APE_t`` is its mean over the episodes still running at
  step t, and the *median APE* is the median of that series.
- An episode *fails* when it ends with less than 90 % of the path traversed; FR is the
  fraction of failed episodes, CR the fraction with a collision.
- An episode *succeeds* when it neither fails nor collides.
"""

from __future__ import annotations

import numpy as np

FAILURE_PROGRESS = 0.9


def ape_series(errors: np.ndarray, running: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard deviation of the path error over the running episodes.

    Args:
        errors (ndarray (T, N)): Err_t of N episodes, m.
        running (ndarray (T, N) bool): whether episode n was running at step t.

    Returns:
        (mean, std), each (T',): up to the last step at which any episode ran.
    """
    errors = np.asarray(errors, dtype=float)
    running = np.asarray(running, dtype=bool)
    if errors.shape != running.shape or errors.ndim != 2:
        raise ValueError(f'errors and running must both be (T, N), got {errors.shape}, '
                         f'{running.shape}')
    count = running.sum(axis=1)
    last = np.flatnonzero(count)
    t_end = last[-1] + 1 if last.size else 0
    count = np.maximum(count[:t_end], 1)
    e = np.where(running, errors, 0.0)[:t_end]
    mean = e.sum(axis=1) / count
    var = np.where(running[:t_end], (errors[:t_end] - mean[:, None]) ** 2, 0.0).sum(1) / count
    return mean, np.sqrt(var)


def median_ape(errors: np.ndarray, running: np.ndarray) -> float:
    """Median over time of APE_t, m (NaN when no episode ran)."""
    mean, _ = ape_series(errors, running)
    return float(np.median(mean)) if mean.size else float('nan')


def summarize(
    progress: np.ndarray,
    collided: np.ndarray,
    errors: np.ndarray,
    running: np.ndarray,
    step_size: float,
) -> dict[str, float | int]:
    """The thesis's metrics and ours for N finished episodes.

    Args:
        progress (ndarray (N,)): final s / L of each episode.
        collided (ndarray (N,) bool): whether it collided.
        errors, running (ndarray (T, N)): as in :func:`ape_series`.
        step_size: seconds per step.

    Returns:
        dict with ``episodes``, ``failure_rate``, ``collision_rate``, ``median_ape_m``,
        ``success_rate``, ``mean_progress`` and ``mean_episode_time_s``.
    """
    progress = np.asarray(progress, dtype=float)
    collided = np.asarray(collided, dtype=bool)
    failed = progress < FAILURE_PROGRESS
    steps = np.asarray(running, dtype=bool).sum(axis=0)
    return {
        'episodes': int(progress.size),
        'failure_rate': float(failed.mean()),
        'collision_rate': float(collided.mean()),
        'median_ape_m': median_ape(errors, running),
        'success_rate': float((~failed & ~collided).mean()),
        'mean_progress': float(progress.mean()),
        'mean_episode_time_s': float(steps.mean() * step_size),
    }
