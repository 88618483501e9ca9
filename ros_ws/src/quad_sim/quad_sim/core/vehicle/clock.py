"""When a controller decides: the decisions' grid (docs/model.md §8, §12).

A controller decides on the first step of an episode and every ``decision_interval`` steps
after (steps 0, N, 2N, ... of the episode); the vehicle's LIDAR scans at the same steps. The
simulator, the env, the VecEnv, the evaluation and the twin's nodes all time their decisions
with :class:`DecisionClock`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class DecisionClock:
    """The decisions' grid of a simulator config: every ``interval`` steps of ``step_size`` s.

    The twin's sim stamps step k of its clock with ``k step_size`` and starts every episode
    on the grid (:meth:`episode_start`), so every node tells a decision's step from a
    message's stamp alone (:meth:`tick`, :meth:`decides`), whenever it joined.
    """

    interval: int
    """Simulator steps per decision."""
    step_size: float
    """Seconds per simulator step."""

    @classmethod
    def for_config(cls, config) -> DecisionClock:
        """The clock of a :class:`~quad_sim.core.config.SimConfig`."""
        return cls(config.decision_interval, config.params.step_size)

    @property
    def period(self) -> float:
        """Seconds between two decisions."""
        return self.interval * self.step_size

    def decides(self, step):
        """Whether step ``step`` (of an episode, or a tick of the twin's clock; int or int
        array) starts a decision."""
        return step % self.interval == 0

    def tick(self, stamp: tuple[int, int]) -> int:
        """The step of the twin's clock that a stamp (sec, nanosec) marks."""
        return round((stamp[0] + stamp[1] * 1e-9) / self.step_size)

    def starts_episode(self, last_tick: int | None, tick: int) -> bool:
        """Whether a state at ``tick`` after one at ``last_tick`` (None: none yet) is the
        first of a new episode: a step back, or a gap of a second or more (what
        :meth:`episode_start` leaves between episodes); a shorter gap is a lost state."""
        return (last_tick is None or tick < last_tick
                or tick - last_tick >= round(1.0 / self.step_size))

    def episode_start(self, last_tick: int) -> int:
        """The tick a new episode starts on after one that ended at ``last_tick``: on a
        whole second at least one second later (every node sees the episode boundary as a
        gap in the stamps) and on the decisions' grid."""
        second = round(1.0 / self.step_size)
        unit = math.lcm(second, self.interval)
        return -(-(last_tick + second) // unit) * unit
