"""Reward and episode limits (thesis §3.5, Table 3.3; SPEC §7).

Per step ``r = λ_e r_pf + r_s + (1 - λ) r_ca + r_prog + r_v + r_f`` with

- path following ``r_pf = c_pf (χ_e² + υ_e²)`` at the Δ = 3 m look-ahead (errors in [-1, 1]);
- smoothness ``r_s = -Σ ω_i²`` over the body rates with ``|ω_i| > 4π`` rad/s;
- collision avoidance ``r_ca = -Σ_ij (β_ij / (γ_c max(1 - c_ij, ε_c)²))² / Σ_ij β_ij`` over the
  closeness grid, with ray weights ``β_ij = (1 - |a_j| / 180°)(1 - |b_i| / 90°) + 0.05`` that
  favour rays ahead and level;
- progress ``r_prog = c_prog Δs`` (metres of path gained this step): not in the thesis, 0 by
  default; the thesis reward has no incentive to move along the path at all;
- speed ``r_v = -c_v max(|v| - v_max, 0)²``: not in the thesis, 0 by default; a policy paid
  for progress also dodges obstacles at 15-25 m/s, and at that speed the 1 m safety radius is
  gone before it can turn (as a fine-tuning stage it did not help:
  policies/default/MODEL_CARD.md).

- force rate ``r_f = -c_f Σ_k (F_k - F_k')²`` over the rotor forces against the previous
  step's (N²): not in the thesis, 0 by default; a policy that turns its offsets the other way
  at every decision hovers beside an obstacle until r_min ends the episode. It is a term of
  the forces, not of the actions, so the twin's sim node, which gets forces, scores it alike;

and, not in the thesis either (0 by default), a one-off ``crash_penalty`` on the step of a
collision: with a reward that is negative at every step, ending early is otherwise cheap; and a
one-off ``floor_penalty`` on the step the summed reward falls below r_min (the simulator adds
it: term ``floor``): without it, a policy that cannot pass an obstacle learns to hover before
it until r_min ends the episode, at no further cost, instead of crashing into it.

``λ_e = λ (1 - k_e max_ij c_ij)`` eases the path term near obstacles (``path_easing`` k_e, 0 =
thesis): an obstacle on the path forces a detour, and a full-strength path term pulls the vehicle
back towards the obstacle the moment it is beside it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quad_sim.core.lidar import LidarConfig


@dataclass(frozen=True)
class RewardConfig:
    """Reward weights and episode limits; the defaults are the thesis code's."""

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
    path_easing: float = 0.0
    """k_e: how much the nearest obstacle's closeness eases the path term (0 = thesis)."""
    progress_coef: float = 0.0
    """c_prog: reward per metre of path progress (0 = thesis)."""
    speed_coef: float = 0.0
    """c_v: weight of the squared speed above ``speed_limit`` (0 = thesis)."""
    speed_limit: float = 10.0
    """v_max of the speed term, m/s."""
    force_rate_coef: float = 0.0
    """c_f: weight of the squared change of the rotor forces from the previous step, 1/N²
    (0 = thesis)."""
    crash_penalty: float = 0.0
    """Reward added once on the step of a collision (0 = thesis)."""
    floor_penalty: float = 0.0
    """Reward added once on the step the summed reward falls below ``min_total`` (0 =
    thesis)."""
    min_total: float | None = -2000.0
    """r_min: the episode ends when the summed reward falls below it (None: never)."""
    max_steps: int = 10000
    """t_max: time limit, steps."""
    end_radius: float = 1.0
    """The path end counts as reached within this distance, m."""
    safety_radius: float = 1.0
    """A collision is a distance to a sphere's centre <= its radius + this, m."""

    def __post_init__(self) -> None:
        for name in ('path_weight', 'path_easing'):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f'{name} must be in [0, 1], got {getattr(self, name)}')
        positive = ('lookahead', 'closeness_scale', 'closeness_eps', 'end_radius', 'speed_limit')
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f'{name} must be > 0, got {getattr(self, name)}')
        if (self.max_steps < 1 or self.safety_radius < 0 or self.rate_threshold < 0
                or self.speed_coef < 0 or self.force_rate_coef < 0):
            raise ValueError(
                'max_steps must be >= 1 and safety_radius, rate_threshold, speed_coef, '
                f'force_rate_coef >= 0, got {self.max_steps}, {self.safety_radius}, '
                f'{self.rate_threshold}, {self.speed_coef}, {self.force_rate_coef}'
            )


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
    velocity: np.ndarray,
    collided: np.ndarray,
    config: RewardConfig,
    weights: np.ndarray,
    force_change: np.ndarray,
) -> dict[str, np.ndarray]:
    """The reward terms of N vehicles.

    Args:
        course_error, elevation_error (ndarray (N,)): χ_e and υ_e at ``config.lookahead``.
        rates (ndarray (N, 3)): body rates, rad/s.
        closeness (ndarray (N, n_el, n_az)): closeness grid.
        progress_m (ndarray (N,)): path gained this step, m.
        velocity (ndarray (N, 3)): linear velocity (any frame), m/s.
        collided (ndarray (N,) bool): the state is in collision (the crash penalty applies).
        config: weights.
        weights (ndarray (n_el, n_az)): β from :func:`ray_weights`.
        force_change (ndarray (N,)): Σ_k (F_k - F_k')² against the previous step's rotor
            forces, N².

    Returns:
        dict of (N,) arrays: ``path``, ``smooth``, ``collision`` (before λ), ``progress``,
        ``speed``, ``force_rate``, ``crash`` (each with its own coefficient) and ``total``
        (the weighted sum).
    """
    r_pf = config.path_coef * (course_error**2 + elevation_error**2)
    r_s = -np.sum(np.where(np.abs(rates) > config.rate_threshold, rates * rates, 0.0), axis=-1)
    gap = np.maximum(1.0 - closeness, config.closeness_eps)
    gap *= gap
    ratio = (weights / config.closeness_scale).astype(gap.dtype) / gap
    ratio *= ratio
    r_ca = -ratio.sum(axis=(-2, -1), dtype=np.float64) / weights.sum()
    r_prog = config.progress_coef * progress_m
    if config.speed_coef:  # |v| is a cost the default reward need not pay every step
        speed = np.sqrt(np.sum(velocity * velocity, axis=-1))
        excess = np.maximum(speed - config.speed_limit, 0.0)
        r_v = -config.speed_coef * excess * excess
    else:
        r_v = np.zeros_like(r_prog)
    r_f = -config.force_rate_coef * force_change
    r_crash = np.where(collided, config.crash_penalty, 0.0)
    lam = config.path_weight
    if config.path_easing:  # the max over every ray is a cost the thesis reward need not pay
        lam_pf = lam * (1.0 - config.path_easing * closeness.max(axis=(-2, -1)))
    else:
        lam_pf = lam
    total = lam_pf * r_pf + r_s + (1.0 - lam) * r_ca + r_prog + r_v + r_f + r_crash
    return {'path': r_pf, 'smooth': r_s, 'collision': r_ca, 'progress': r_prog, 'speed': r_v,
            'force_rate': r_f, 'crash': r_crash, 'total': total}
