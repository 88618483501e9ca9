"""Reward terms and metrics against hand-computed values (docs/model.md §7, §10)."""

import numpy as np
import pytest

from quad_sim.core.world import metrics
from quad_sim.core.world.episode import EpisodeRules
from quad_sim.core.world.lidar import LidarConfig
from quad_sim.core.world.reward import RewardConfig
from quad_sim.core.world.reward import ray_weights
from quad_sim.core.world.reward import reward_terms

CFG = RewardConfig()
BETA = ray_weights(LidarConfig())


def terms(chi=0.0, ups=0.0, rates=(0, 0, 0), closeness=None, ds=0.0, change=0.0,
          collided=False, config=CFG):
    c = np.zeros((1, 15, 15)) if closeness is None else closeness[None]
    return reward_terms(np.array([chi]), np.array([ups]), np.array([rates], float), c,
                        np.array([ds]), np.array([change]), np.array([collided]), config,
                        BETA)


def test_ray_weights_favour_ahead_and_level():
    assert BETA[7, 7] == pytest.approx((1 - 0) * (1 - 0) + 0.05)
    assert BETA[0, 7] == pytest.approx(0.05)  # straight down
    assert BETA[7, 0] == pytest.approx((1 - 168 / 180) + 0.05)


def test_path_term_is_c_pf_times_squared_errors():
    t = terms(chi=0.5, ups=-0.25)
    assert t['path'][0] == pytest.approx(-6.0 * (0.25 + 0.0625))


def test_smoothness_penalises_only_rates_above_4pi():
    assert terms(rates=(12.0, -12.5, 0.0))['smooth'][0] == 0.0
    assert terms(rates=(13.0, -14.0, 1.0))['smooth'][0] == pytest.approx(-(169.0 + 196.0))


def test_collision_term_by_hand():
    empty = terms()['collision'][0]
    assert empty == pytest.approx(-np.sum((BETA / 12.5) ** 2) / BETA.sum())
    c = np.zeros((15, 15))
    c[7, 7] = 0.99  # 1 - c = 0.01 < ε_c: floored at 0.05
    one = terms(closeness=c)['collision'][0]
    expected = empty - ((BETA[7, 7] / (12.5 * 0.05**2)) ** 2
                        - (BETA[7, 7] / 12.5) ** 2) / BETA.sum()
    assert one == pytest.approx(expected)


def test_total_weights_the_terms():
    c = np.full((15, 15), 0.5)
    t = terms(chi=0.2, ups=0.1, rates=(15.0, 0, 0), closeness=c, ds=0.3, change=2.0,
              collided=True, config=RewardConfig(progress_coef=2.0, action_rate_coef=-0.25,
                                                 crash_penalty=-100.0))
    # By hand: r_pf = -6 (0.2² + 0.1²) = -0.3; r_s = -15² (above 4π); every ray at closeness
    # 0.5: r_ca = -Σ (β / (12.5 · 0.5²))² / Σ β; r_prog = 2 · 0.3; r_a = -0.25 · 2; the
    # crash -100.
    r_ca = -np.sum((BETA / 3.125) ** 2) / BETA.sum()
    assert t['progress'][0] == pytest.approx(0.6) and t['crash'][0] == -100.0
    assert t['action_rate'][0] == -0.5
    assert t['total'][0] == pytest.approx(0.6 * -0.3 - 225.0 + 0.4 * r_ca + 0.6 - 0.5 - 100.0)
    assert terms(collided=True)['crash'][0] == 0.0  # no crash penalty in the thesis reward
    assert terms(change=2.0)['action_rate'][0] == 0.0  # nor an action-rate term


def test_invalid_reward_config_is_rejected():
    with pytest.raises(ValueError, match='path_weight'):
        RewardConfig(path_weight=1.5)
    with pytest.raises(ValueError, match='end_radius'):
        EpisodeRules(end_radius=0.0)
    with pytest.raises(ValueError, match='safety_radius'):
        EpisodeRules(safety_radius=-1.0)
    with pytest.raises(ValueError, match='action_rate_coef'):
        RewardConfig(action_rate_coef=0.1)  # a reward for changing the action


def test_ape_series_averages_running_episodes_only():
    errors = np.array([[1.0, 3.0], [2.0, 10.0], [4.0, 0.0]])
    running = np.array([[True, True], [True, False], [True, False]])
    mean, std = metrics.ape_series(errors, running)
    assert mean == pytest.approx([2.0, 2.0, 4.0])
    assert std == pytest.approx([1.0, 0.0, 0.0])
    assert metrics.median_ape(errors, running) == pytest.approx(2.0)


def test_summary_rates():
    progress = np.array([1.0, 0.95, 0.5, 0.89])
    collided = np.array([False, True, True, False])
    running = np.ones((10, 4), dtype=bool)
    m = metrics.summarize(progress, collided, np.ones((10, 4)), running, 0.01)
    assert m['failure_rate'] == pytest.approx(0.5)
    assert m['collision_rate'] == pytest.approx(0.5)
    assert m['success_rate'] == pytest.approx(0.25)
    assert m['median_ape_m'] == pytest.approx(1.0)
    assert m['mean_episode_time_s'] == pytest.approx(0.1)
    assert m['episodes'] == 4
