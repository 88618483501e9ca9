"""The Gymnasium environment: checkers, determinism, episode ends, bad input, render."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import quad_train  # noqa: F401  (registers the env)
from quad_sim.core.config import SimConfig
from quad_sim.core.vehicle.baseline import BaselineController
from quad_sim.core.world.dynamics import QuadParams
from quad_sim.core.world.episode import EpisodeRules
from quad_sim.core.world.scenarios import Scenario
from quad_train.env import QuadPathColavEnv

HOVER_ACTION = np.full(4, QuadParams().hover_force / 6.0, dtype=np.float32)


# Expected: the navigation Box is unbounded by design, and the closeness grid is not an image
# for SB3's default CNN (the project's own extractor takes it).
@pytest.mark.filterwarnings('ignore:.*Box observation space m.*infinity')
@pytest.mark.filterwarnings('ignore:It seems that your observation.* lidar is an image')
@pytest.mark.filterwarnings('ignore:The minimal resolution for an image')
@pytest.mark.parametrize('scenario', ['3d', '3d-obstacles', 'dead-end'])
def test_passes_gymnasium_and_sb3_checkers(scenario):
    gym_check_env(QuadPathColavEnv(scenario), skip_render_check=True)
    sb3_check_env(QuadPathColavEnv(scenario), warn=True)


def test_made_by_id_with_spaces_of_the_spec():
    env = gym.make('QuadPathColav-v0', scenario='3d')
    assert env.observation_space['navigation'].shape == (17,)
    assert env.observation_space['lidar'].shape == (1, 15, 15)
    assert env.action_space.shape == (4,)
    assert env.action_space.low.min() == -1.0 and env.action_space.high.max() == 1.0
    obs, info = env.reset(seed=0)
    assert obs['navigation'].dtype == np.float32 and obs['lidar'].dtype == np.float32
    assert {'progress', 'cross_track_error', 'vertical_track_error', 'collision'} <= set(info)


def run(env, seed, steps=300):
    obs, _ = env.reset(seed=seed)
    ctl = BaselineController()
    out = [obs['navigation']]
    for _ in range(steps):
        obs, reward, term, trunc, info = env.step(ctl.predict(obs)[0])
        out.append(np.append(obs['navigation'], reward))
        if term or trunc:
            break
    return out


def test_same_seed_same_episode():
    a = run(QuadPathColavEnv('3d-obstacles'), 4)
    b = run(QuadPathColavEnv('3d-obstacles'), 4)
    c = run(QuadPathColavEnv('3d-obstacles'), 5)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not np.array_equal(a[0], c[0])


def test_step_info_carries_reward_terms_and_end_reason():
    # One hover step at rest on the start of a straight path north, facing it, no sphere:
    # by hand, every term is 0 but the collision term of an empty grid, -Σ (β / 12.5)² / Σ β
    # (docs/model.md §7), weighted 1 - λ = 0.4. (The course is measured from the heading at
    # rest, course_blend_speed: the velocity of a hover is a rounding error's.)
    from quad_sim.core.world.lidar import LidarConfig
    from quad_sim.core.world.reward import ray_weights

    env = QuadPathColavEnv('3d', SimConfig(course_blend_speed=2.0))
    env.reset(seed=0, options={'scenario': straight_layout()})
    _, reward, term, trunc, info = env.step(HOVER_ACTION)
    beta = ray_weights(LidarConfig())
    empty = -np.sum((beta / 12.5) ** 2) / beta.sum()
    assert info['reward_collision'] == pytest.approx(empty)
    for key in ('reward_path', 'reward_smooth', 'reward_progress', 'reward_crash'):
        assert info[key] == pytest.approx(0.0, abs=1e-9), key
    assert reward == pytest.approx(0.4 * empty, abs=1e-9)
    assert info['end_reason'] is None and not term and not trunc


def straight_layout(spheres=()):
    wp = np.stack((np.linspace(0, 60, 4), np.zeros(4), np.zeros(4)), axis=-1)
    centers = np.array([c for c, _ in spheres], float).reshape(-1, 3)
    radii = np.array([r for _, r in spheres], float)
    return Scenario('line', wp, centers, radii, np.zeros(3), 0.0)


def test_flying_into_a_sphere_terminates_with_collision():
    env = QuadPathColavEnv('3d')
    env.reset(seed=0, options={'scenario': straight_layout([([10.0, 0, 0], 3.0)])})
    ctl = BaselineController()
    obs = env.reset(seed=0, options={'scenario': straight_layout([([10.0, 0, 0], 3.0)])})[0]
    for _ in range(2000):
        obs, _, term, trunc, info = env.step(ctl.predict(obs)[0])
        if term or trunc:
            break
    assert term and not trunc
    assert info['end_reason'] == 'collision' and info['collision']
    assert info['is_success'] is False
    # The centre is 10 m ahead, radius 3 + safety 1: the episode ends at x ≈ 6 m.
    assert env.sim.x[0, 0] == pytest.approx(6.0, abs=0.2)


def test_reaching_the_end_terminates_with_success():
    env = QuadPathColavEnv('3d')
    obs, _ = env.reset(seed=0, options={'scenario': straight_layout()})
    ctl = BaselineController()
    for _ in range(3000):
        obs, _, term, trunc, info = env.step(ctl.predict(obs)[0])
        if term or trunc:
            break
    assert term and info['end_reason'] == 'reached_end' and info['is_success']
    assert info['progress'] > 0.98


def test_free_fall_ends_by_reward_below_min_and_time_limit_truncates():
    from quad_sim.core.world.reward import RewardConfig

    env = QuadPathColavEnv('3d')
    env.reset(seed=0)
    for _ in range(10000):
        _, _, term, trunc, info = env.step(np.ones(4, dtype=np.float32))  # all rotors push down
        if term or trunc:
            break
    assert term and info['end_reason'] == 'reward_below_min' and info['reward_floor'] == 0.0
    # The same fall with a floor penalty: paid once, on the step that ends it.
    penalised = QuadPathColavEnv('3d', SimConfig(reward=RewardConfig(floor_penalty=-300.0)))
    penalised.reset(seed=0)
    plain = QuadPathColavEnv('3d')
    plain.reset(seed=0)
    while True:
        _, r_pen, term, _, info_pen = penalised.step(np.ones(4, dtype=np.float32))
        _, r_plain, _, _, _ = plain.step(np.ones(4, dtype=np.float32))
        if term:
            break
        assert r_pen == r_plain and info_pen['reward_floor'] == 0.0
    assert info_pen['end_reason'] == 'reward_below_min' and info_pen['reward_floor'] == -300.0
    assert r_pen == pytest.approx(r_plain - 300.0)
    endless = QuadPathColavEnv('3d', SimConfig(episode=EpisodeRules(min_total=None)))
    endless.reset(seed=0)
    for _ in range(3000):  # ~3 s falling, well below -2000: no r_min now
        _, reward, term, trunc, info = endless.step(np.ones(4, dtype=np.float32))
        assert not (term or trunc)
    short = QuadPathColavEnv('3d', SimConfig(episode=EpisodeRules(max_steps=5)))
    short.reset(seed=0)
    for _ in range(5):
        _, _, term, trunc, info = short.step(HOVER_ACTION)
    assert trunc and not term and info['end_reason'] == 'time_limit'


@pytest.mark.parametrize('action, message', [
    (np.zeros(3), 'shape'),
    (np.array([0.0, np.nan, 0.0, 0.0]), 'NaN'),
    (np.array([0.0, np.inf, 0.0, 0.0]), 'NaN or inf'),
])
def test_bad_actions_raise_clear_errors_and_leave_the_state_alone(action, message):
    env = QuadPathColavEnv('3d')
    env.reset(seed=0)
    before = env.sim.x.copy()
    with pytest.raises(ValueError, match=message):
        env.step(action)
    assert np.array_equal(env.sim.x, before)


def test_out_of_range_actions_are_clipped():
    a, b = QuadPathColavEnv('3d'), QuadPathColavEnv('3d')
    a.reset(seed=1)
    b.reset(seed=1)
    oa = a.step(np.full(4, 5.0, dtype=np.float32))[0]
    ob = b.step(np.full(4, 1.0, dtype=np.float32))[0]
    assert np.array_equal(oa['navigation'], ob['navigation'])


def test_observed_action_is_the_held_one_clipped_and_none_after_reset():
    config = SimConfig(action='velocity_command', decision_interval=5, observe_action=True)
    env = QuadPathColavEnv('3d', config)
    assert env.observation_space['action'] == env.action_space
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs['action'], np.zeros(4))
    action = np.array([0.5, -2.0, 0.25, 3.0], dtype=np.float32)
    obs, *_ = env.step(action)
    np.testing.assert_array_equal(obs['action'], [0.5, -1.0, 0.25, 1.0])
    assert env.observation_space.contains(obs)
    obs, _ = env.reset(seed=1)
    np.testing.assert_array_equal(obs['action'], np.zeros(4))
    assert 'action' not in QuadPathColavEnv('3d').reset(seed=0)[0]  # the thesis's has none


def test_action_rate_term_prices_each_decisions_change_once():
    # Held for 5 steps, a decision's action changes at its first step only: the term is
    # c_a |a_k - a_(k-1)|² (of the clipped actions) once per decision, and nothing for the
    # first decision of an episode, whose zeros before it never flew.
    from quad_sim.core.world.reward import RewardConfig

    config = SimConfig(action='velocity_command', decision_interval=5,
                       reward=RewardConfig(action_rate_coef=-0.25))
    env = QuadPathColavEnv('3d', config)
    env.reset(seed=0)
    first = np.array([0.5, -2.0, 0.25, 3.0], dtype=np.float32)  # held as [.5, -1, .25, 1]
    assert env.step(first)[4]['reward_action_rate'] == 0.0
    second = np.array([-0.5, 1.0, 0.25, 1.0], dtype=np.float32)
    info = env.step(second)[4]
    assert info['reward_action_rate'] == pytest.approx(-0.25 * (1.0 + 4.0))
    assert env.step(second)[4]['reward_action_rate'] == 0.0  # the same action again
    env.reset(seed=1)
    assert env.step(second)[4]['reward_action_rate'] == 0.0


def test_step_before_reset_and_bad_arguments():
    with pytest.raises(RuntimeError, match='reset'):
        QuadPathColavEnv('3d').step(HOVER_ACTION)
    with pytest.raises(ValueError, match='unknown scenario'):
        QuadPathColavEnv('5d')
    with pytest.raises(ValueError, match='render_mode'):
        QuadPathColavEnv('3d', render_mode='human')


def test_render_returns_an_rgb_image():
    env = QuadPathColavEnv('3d-obstacles', render_mode='rgb_array')
    env.reset(seed=0)
    for _ in range(10):
        env.step(HOVER_ACTION)
    image = env.render()
    assert image.ndim == 3 and image.shape[2] == 3 and image.dtype == np.uint8
    assert image.std() > 0  # not blank


def test_integrate_then_evaluate_is_one_step():
    # The sim node publishes the state between the two halves; together they must be step().
    whole, split = QuadPathColavEnv('3d-obstacles'), QuadPathColavEnv('3d-obstacles')
    whole.reset(seed=4)
    split.reset(seed=4)
    forces = np.array([[-3.0, -4.0, -3.5, -4.5]])  # tilts and turns: every state term moves
    for _ in range(150):
        expected = whole.sim.step(forces)
        x_before = split.sim.x.copy()
        steps_before = split.sim.steps.copy()
        split.sim.integrate(forces)
        assert not np.array_equal(split.sim.x, x_before)
        np.testing.assert_array_equal(split.sim.steps, steps_before)  # not yet scored
        got = split.sim.evaluate()
        np.testing.assert_array_equal(split.sim.x, whole.sim.x)
        np.testing.assert_array_equal(got.reward, expected.reward)
        np.testing.assert_array_equal(got.reason, expected.reason)
        np.testing.assert_array_equal(split.sim.navigation, whole.sim.navigation)
    with pytest.raises(RuntimeError, match='exactly once'):
        split.sim.evaluate()
