"""When an episode ends (docs/model.md §7): the task's rules, apart from the reward's weights.

The simulator checks them after every step, first match wins: a collision (a distance to a
sphere's centre within its radius plus ``safety_radius``), the path's end reached, the summed
reward below ``min_total``, the time limit. Collision prevention keeps its margin from the
LIDAR's returns at the same ``safety_radius``.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class EpisodeRules:
    """The episode's end rules; the defaults are the thesis code's."""

    min_total: float | None = -2000.0
    """r_min: the episode ends when the summed reward falls below it (None: never)."""
    max_steps: int = 10000
    """t_max: time limit, steps."""
    end_radius: float = 1.0
    """The path end counts as reached within this distance, m."""
    safety_radius: float = 1.0
    """A collision is a distance to a sphere's centre <= its radius + this, m."""

    def __post_init__(self) -> None:
        if not self.end_radius > 0:
            raise ValueError(f'end_radius must be > 0, got {self.end_radius}')
        if self.max_steps < 1 or self.safety_radius < 0:
            raise ValueError('max_steps must be >= 1 and safety_radius >= 0, got '
                             f'{self.max_steps}, {self.safety_radius}')
