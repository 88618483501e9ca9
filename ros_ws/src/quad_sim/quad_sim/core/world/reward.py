"""Reward (thesis §3.5, Table 3.3; docs/model.md §7); the episode's end rules are
:mod:`quad_sim.core.world.episode`'s.

Per step ``r = λ r_pf + r_s + (1 - λ) r_ca + r_prog + r_crash`` with

- path following ``r_pf = c_pf (χ_e² + υ_e²)`` at the Δ = 3 m look-ahead (errors in [-1, 1]);
- smoothness ``r_s = -Σ ω_i²`` over the body rates with ``|ω_i| > 4π`` rad/s;
- collision avoidance ``r_ca = -Σ_ij (β_ij / (γ_c max(1 - c_ij, ε_c)²))² / Σ_ij β_ij`` over the
  closeness grid, with ray weights ``β_ij = (1 - |a_j| / 180°)(1 - |b_i| / 90°) + 0.05`` that
  favour rays ahead and level;
- progress ``r_prog = c_prog Δs`` (metres of path gained this step): not in the thesis, 0 by
  default; the thesis reward has no incentive to move along the path at all;

and, not in the thesis either (0 by default), a one-off ``crash_penalty`` on the step of a
collision (``r_crash``): with a reward that is negative at every step, ending early is
otherwise cheap; and a
one-off ``floor_penalty`` on the step the summed reward falls below r_min (the simulator adds
it: term ``floor``): without it, a policy that cannot pass an obstacle learns to hover before
it until r_min ends the episode, at no further cost, instead of crashing into it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from quad_sim.core.world.lidar import LidarConfig


@dataclass(frozen=True)
class RewardConfig:
    """Reward weights; the defaults are the thesis code's."""

    path_weight: float = 0.6
    """λ: weight of path following against collision avoidance."""
    path_coef: float = -6.0
    """c_pf."""
    lookahead: float = 3.0
    """Δ of the errors that r_pf uses, m."""
    rate_threshold: float = 4.0 * np.pi
    """Body rates above this are penalised by r_s, rad/s."""
    closeness_scale: float = 12.5
    """γ_c (d_max / 2 in the thesis)."""
    closeness_eps: float = 0.05
    """ε_c: floor of 1 - c in r_ca."""
    progress_coef: float = 0.0
    """c_prog: reward per metre of path progress (0 = thesis)."""
    action_rate_coef: float = 0.0
    """c_a: reward per unit of the squared change of the action from one decision to the
    next, <= 0 (0 = thesis)."""
    crash_penalty: float = 0.0
    """Reward added once on the step of a collision (0 = thesis)."""
    floor_penalty: float = 0.0
    """Reward added once on the step the summed reward falls below ``episode.min_total`` (0 =
    thesis)."""

    REMOVED_FIELDS: ClassVar[dict[str, float]] = {
        'path_easing': 0.0, 'speed_coef': 0.0, 'speed_limit': 10.0, 'force_rate_coef': 0.0}
    """Terms no preset used, removed in 0.5.0, with the values that left them off."""
    MOVED_FIELDS: ClassVar[dict[str, str]] = {
        'min_total': 'episode', 'max_steps': 'episode', 'end_radius': 'episode',
        'safety_radius': 'episode'}
    """The episode's end rules, a section of their own from 0.6.0
    (:class:`~quad_sim.core.world.episode.EpisodeRules`): a config that has them here still
    loads, with a warning."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.path_weight <= 1.0:
            raise ValueError(f'path_weight must be in [0, 1], got {self.path_weight}')
        for name in ('lookahead', 'closeness_scale', 'closeness_eps'):
            if not getattr(self, name) > 0:
                raise ValueError(f'{name} must be > 0, got {getattr(self, name)}')
        if not self.action_rate_coef <= 0:
            raise ValueError(f'action_rate_coef must be <= 0, got {self.action_rate_coef}')
        if not self.rate_threshold >= 0:
            raise ValueError(f'rate_threshold must be >= 0, got {self.rate_threshold}')


def ray_weights(lidar: LidarConfig) -> np.ndarray:
    """β (n_elevation, n_azimuth) of the r_ca term."""
    az = 1.0 - np.abs(lidar.azimuth) / np.pi
    el = 1.0 - np.abs(lidar.elevation) / (np.pi / 2)
    return el[:, None] * az[None, :] + 0.05


def reward_terms(
    course_error: np.ndarray,
    elevation_error: np.ndarray,
    rates: np.ndarray,
    closeness: np.ndarray,
    progress_m: np.ndarray,
    action_change: np.ndarray,
    collided: np.ndarray,
    config: RewardConfig,
    weights: np.ndarray,
) -> dict[str, np.ndarray]:
    """The reward terms of N vehicles.

    Args:
        course_error, elevation_error (ndarray (N,)): χ_e and υ_e at ``config.lookahead``.
        rates (ndarray (N, 3)): body rates, rad/s.
        closeness (ndarray (N, n_el, n_az)): closeness grid.
        progress_m (ndarray (N,)): path gained this step, m.
        action_change (ndarray (N,)): squared norm of the change of the held action at this
            step (nonzero only where a decision changed it).
        collided (ndarray (N,) bool): the state is in collision (the crash penalty applies).
        config: weights.
        weights (ndarray (n_el, n_az)): β from :func:`ray_weights`.

    Returns:
        dict of (N,) arrays: ``path``, ``smooth``, ``collision`` (before λ), ``progress``,
        ``action_rate``, ``crash`` (each with its own coefficient) and ``total`` (the weighted
        sum).
    """
    r_pf = config.path_coef * (course_error**2 + elevation_error**2)
    r_s = -np.sum(np.where(np.abs(rates) > config.rate_threshold, rates * rates, 0.0), axis=-1)
    gap = np.maximum(1.0 - closeness, config.closeness_eps)
    gap *= gap
    ratio = (weights / config.closeness_scale).astype(gap.dtype) / gap
    ratio *= ratio
    r_ca = -ratio.sum(axis=(-2, -1), dtype=np.float64) / weights.sum()
    r_prog = config.progress_coef * progress_m
    r_act = config.action_rate_coef * action_change
    r_crash = np.where(collided, config.crash_penalty, 0.0)
    lam = config.path_weight
    total = lam * r_pf + r_s + (1.0 - lam) * r_ca + r_prog + r_act + r_crash
    return {'path': r_pf, 'smooth': r_s, 'collision': r_ca, 'progress': r_prog,
            'action_rate': r_act, 'crash': r_crash, 'total': total}
