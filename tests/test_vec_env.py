"""The batched VecEnv follows SB3's contract and equals DummyVecEnv over single envs."""

from dataclasses import replace

import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv
from stable_baselines3.common.vec_env import VecNormalize

from quad_sim.core.config import SimConfig
from quad_sim.core.world.episode import EpisodeRules
from quad_sim.core.world.reward import RewardConfig
from quad_train.env import QuadPathColavEnv
from quad_train.vec_env import make_vec_env

# Short episodes, so auto-resets happen within the test.
SHORT = SimConfig(episode=EpisodeRules(max_steps=60, min_total=-120.0))


def random_actions(n, steps, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-0.45, 0.05, size=(steps, n, 4)).astype(np.float32)


@pytest.mark.parametrize('scenario, interval, observe', [
    ('3d', 1, False), ('3d-obstacles', 1, False), ('3d-obstacles', 7, False),
    ('3d-obstacles', 7, True)])
def test_batched_env_equals_dummy_vec_env_of_single_envs(scenario, interval, observe):
    # With 7 steps a decision, the 60-step time limit and r_min end episodes mid-decision.
    config = replace(SHORT, decision_interval=interval, observe_action=observe)
    n, steps, seed = 4, 200 // interval, 3
    batched = make_vec_env(n, scenario, seed=seed, config=config)
    dummy = DummyVecEnv([lambda: QuadPathColavEnv(scenario, config) for _ in range(n)])
    dummy.seed(seed)
    ob, od = batched.reset(), dummy.reset()
    for key in ob:
        assert ob[key] == pytest.approx(od[key], abs=1e-6)
    resets = 0
    for actions in random_actions(n, steps):
        ob, rb, db, ib = batched.step(actions)
        od, rd, dd, id_ = dummy.step(actions)
        for key in ob:
            assert ob[key] == pytest.approx(od[key], abs=1e-6)
        assert rb == pytest.approx(rd, abs=1e-6)
        assert np.array_equal(db, dd)
        for a, b in zip(ib, id_):
            assert a['end_reason'] == b['end_reason']
            assert a.get('TimeLimit.truncated') == b.get('TimeLimit.truncated')
            if 'terminal_observation' in b:
                for key in b['terminal_observation']:
                    assert a['terminal_observation'][key] == pytest.approx(
                        b['terminal_observation'][key], abs=1e-6)
        resets += db.sum()
        if observe:  # the held action, and none in the first observation of a new episode
            held = np.where(db[:, None], 0.0, actions)
            np.testing.assert_array_equal(ob['action'], held)
            for k in np.flatnonzero(db):
                np.testing.assert_array_equal(ib[k]['terminal_observation']['action'],
                                              actions[k])
    assert resets >= n  # every vehicle went through at least one auto-reset
    assert ('action' in ob) == observe


def test_terminal_observation_is_the_row_and_time_limit_flag_is_set():
    env = make_vec_env(3, '3d', seed=0, config=SimConfig(episode=EpisodeRules(max_steps=5)))
    env.reset()
    hover = np.full((3, 4), -0.204, dtype=np.float32)
    for _ in range(4):
        _, _, dones, _ = env.step(hover)
        assert not dones.any()
    obs, _, dones, infos = env.step(hover)
    assert dones.all()
    for k, info in enumerate(infos):
        assert info['TimeLimit.truncated'] is True
        assert info['terminal_observation']['navigation'].shape == (17,)
        # The returned observation is already the first of the next episode.
        assert not np.array_equal(info['terminal_observation']['navigation'],
                                  obs['navigation'][k])


def test_a_decision_holds_the_action_and_sums_the_reward_to_the_episode_end():
    from quad_sim.core.simulator import BatchSimulator

    config = SimConfig(episode=EpisodeRules(max_steps=5), decision_interval=3)
    env = make_vec_env(2, '3d', seed=0, config=config)
    env.reset()
    reference = BatchSimulator(2, config)
    reference.reset([0, 1], [env.sim.scenarios[0], env.sim.scenarios[1]])
    actions = np.array([[-0.1, 0.2, 0.0, -0.3], [-0.3, -0.1, 0.1, 0.0]], dtype=np.float32)
    rewards = [reference.step_actions(actions).reward for _ in range(5)]
    # Steps 1-3: one decision, the state and observation of step 3, the reward of all three.
    obs, reward, dones, infos = env.step(actions)
    assert not dones.any()
    assert reward == pytest.approx(sum(rewards[:3]), rel=1e-6)
    # Steps 4-5, and the time limit at step 5: the decision stops there.
    obs, reward, dones, infos = env.step(actions)
    assert dones.all()
    assert reward == pytest.approx(sum(rewards[3:]), rel=1e-6)
    for k, info in enumerate(infos):
        assert info['end_reason'] == 'time_limit' and info['TimeLimit.truncated'] is True
        assert np.array_equal(info['terminal_observation']['navigation'],
                              reference.navigation[k])
        assert info['progress'] == pytest.approx(reference.tracking.progress[k])
    with pytest.raises(ValueError, match='decision_interval'):
        SimConfig(decision_interval=0)


def test_seeds_are_seed_plus_index_and_used_once():
    a = make_vec_env(3, '3d', seed=10)
    b = make_vec_env(1, '3d', seed=12)
    assert a.reset()['navigation'][2] == pytest.approx(b.reset()['navigation'][0])
    first = a.reset()['navigation']
    assert not np.allclose(first, a.reset()['navigation'])  # no seed: new episodes


def test_attributes_and_methods_follow_vec_env_api():
    env = make_vec_env(4, '3d', seed=0)
    assert env.get_attr('scenario') == ['3d'] * 4
    env.set_attr('scenario', '2d')
    assert env.get_attr('scenario', [1]) == ['2d']
    with pytest.raises(ValueError, match='shared'):
        env.set_attr('scenario', '1d', indices=[0])
    assert env.env_is_wrapped(VecNormalize) == [False] * 4
    with pytest.raises(ValueError, match='shape'):
        env.step(np.zeros((3, 4)))


def test_a_new_reward_applies_from_the_next_step():
    same, changed = make_vec_env(2, '3d', seed=0), make_vec_env(2, '3d', seed=0)
    same.reset(), changed.reset()
    hover = np.zeros((2, 4))
    assert np.array_equal(same.step(hover)[1], changed.step(hover)[1])
    changed.set_attr('reward', RewardConfig(path_coef=-12.0))
    assert changed.get_attr('reward')[0].path_coef == -12.0
    _, r_same, _, i_same = same.step(hover)
    _, r_changed, _, i_changed = changed.step(hover)
    path = np.array([i['reward_path'] for i in i_same])
    assert [i['reward_path'] for i in i_changed] == pytest.approx(2 * path)
    assert r_changed - r_same == pytest.approx(0.6 * path)


def test_works_under_vec_normalize():
    env = VecNormalize(make_vec_env(8, '3d-obstacles', seed=0), norm_obs_keys=['navigation'])
    env.reset()
    for actions in random_actions(8, 20):
        obs, rewards, _, _ = env.step(actions)
    assert np.all(np.isfinite(obs['navigation'])) and np.all(np.isfinite(rewards))
