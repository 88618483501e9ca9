"""The Gymnasium observation and action spaces of a simulator config, shared by the single and
the batched environment."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from quad_sim.core.config import SimConfig
from quad_sim.core.vehicle.observation import navigation_fields


def observation_space(config: SimConfig) -> spaces.Dict:
    """Dict of ``navigation`` (17,), ``lidar`` (1, 15, 15) closeness and, with
    ``config.observe_action``, the held ``action`` (4,), float32."""
    nav_size = len(navigation_fields(config.lookaheads))
    items = {
        'navigation': spaces.Box(-np.inf, np.inf, (nav_size,), np.float32),
        'lidar': spaces.Box(0.0, 1.0, (1, *config.lidar.shape), np.float32),
    }
    if config.observe_action:
        items['action'] = action_space()
    return spaces.Dict(items)


def action_space() -> spaces.Box:
    """Four values in [-1, 1], whatever the action space (``SimConfig.action``) makes of
    them."""
    return spaces.Box(-1.0, 1.0, (4,), np.float32)
