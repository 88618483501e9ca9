"""Reward terms and metrics against hand-computed values (SPEC §7, §10)."""

import numpy as np
import pytest

from quad_sim.core import metrics
from quad_sim.core.lidar import LidarConfig
from quad_sim.core.reward import RewardConfig
from quad_sim.core.reward import ray_weights
from quad_sim.core.reward import reward_terms

CFG = RewardConfig()
BETA = ray_weights(LidarConfig())


def terms(chi=0.0, ups=0.0, rates=(0, 0, 0), closeness=None, ds=0.0, speed=0.0,
          collided=False, config=CFG):
    c = np.zeros((1, 15, 15)) if closeness is None else closeness[None]
    velocity = np.array([[0.6 * speed, 0.0, -0.8 * speed]])  # |v| = speed
    return reward_terms(np.array([chi]), np.array([ups]), np.array([rates], float), c,
                        np.array([ds]), velocity, np.array([collided]), config, BETA,
                        np.zeros(1))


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
    t = terms(chi=0.2, ups=0.1, rates=(15.0, 0, 0), closeness=c, ds=0.3,
              config=RewardConfig(progress_coef=2.0))
    assert t['progress'][0] == pytest.approx(0.6)
    expected = 0.6 * t['path'][0] + t['smooth'][0] + 0.4 * t['collision'][0] + 0.6
    assert t['total'][0] == pytest.approx(expected)


def test_speed_term_penalises_the_squared_excess_over_the_limit():
    cfg = RewardConfig(speed_coef=0.5, speed_limit=8.0)
    assert terms(speed=7.9, config=cfg)['speed'][0] == 0.0
    fast = terms(speed=11.0, config=cfg)
    assert fast['speed'][0] == pytest.approx(-0.5 * 3.0**2)
    assert fast['total'][0] == pytest.approx(terms(config=cfg)['total'][0] - 4.5)
    assert terms(speed=30.0)['speed'][0] == 0.0  # off by default (the thesis reward)


def test_path_easing_scales_the_path_term_by_the_nearest_obstacle():
    c = np.zeros((15, 15))
    c[3, 11] = 0.75
    free = terms(chi=0.5, config=RewardConfig(path_easing=0.8))
    near = terms(chi=0.5, closeness=c, config=RewardConfig(path_easing=0.8))
    assert free['total'][0] == pytest.approx(0.6 * free['path'][0] + free['collision'][0] * 0.4)
    eased = 0.6 * (1 - 0.8 * 0.75) * near['path'][0]
    assert near['total'][0] == pytest.approx(eased + 0.4 * near['collision'][0])


def test_force_rate_term_weighs_the_squared_change_of_the_rotor_forces():
    config = RewardConfig(force_rate_coef=0.5)
    velocity = np.zeros((1, 3))
    t = reward_terms(np.zeros(1), np.zeros(1), np.zeros((1, 3)), np.zeros((1, 15, 15)),
                     np.zeros(1), velocity, np.zeros(1, bool), config, BETA, np.array([3.0]))
    assert t['force_rate'][0] == pytest.approx(-1.5)
    assert t['total'][0] == pytest.approx(0.4 * t['collision'][0] - 1.5)
    thesis = reward_terms(np.zeros(1), np.zeros(1), np.zeros((1, 3)), np.zeros((1, 15, 15)),
                          np.zeros(1), velocity, np.zeros(1, bool), CFG, BETA, np.array([3.0]))
    assert thesis['force_rate'][0] == 0.0  # coefficient 0: the thesis reward


def test_simulator_scores_the_force_change_from_the_last_step_and_from_hover_after_reset():
    from quad_sim.core.config import SimConfig
    from quad_sim.core.scenarios import BUILTIN
    from quad_sim.core.simulator import BatchSimulator

    config = SimConfig(reward=RewardConfig(force_rate_coef=0.5))
    sim = BatchSimulator(1, config)
    sim.reset([0], [BUILTIN['3d'].sample(np.random.default_rng(0))])
    hover = np.full((1, 4), config.params.hover_force)
    assert sim.step(hover).terms['force_rate'][0] == 0.0  # the start at rest is hover
    pushed = hover + np.array([[1.0, 0.0, 0.0, -2.0]])
    assert sim.step(pushed).terms['force_rate'][0] == pytest.approx(-0.5 * 5.0)
    assert sim.step(pushed).terms['force_rate'][0] == 0.0
    sim.reset([0], [BUILTIN['3d'].sample(np.random.default_rng(1))])
    assert sim.step(pushed).terms['force_rate'][0] == pytest.approx(-0.5 * 5.0)


def test_invalid_reward_config_is_rejected():
    with pytest.raises(ValueError, match='path_weight'):
        RewardConfig(path_weight=1.5)
    with pytest.raises(ValueError, match='speed_coef'):
        RewardConfig(speed_coef=-1.0)
    with pytest.raises(ValueError, match='force_rate_coef'):
        RewardConfig(force_rate_coef=-0.1)
    with pytest.raises(ValueError, match='speed_limit'):
        RewardConfig(speed_limit=0.0)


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
