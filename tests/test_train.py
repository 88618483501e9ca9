"""Training: the thesis network exactly, and a tiny run that saves, resumes and loads."""

import dataclasses
import json
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO

from quad_policy import PolicyController
from quad_policy.extractors import EXTRACTORS
from quad_sim.controllers import load_controller
from quad_sim.core.config import SimConfig
from quad_sim.core.vehicle.actions import VelocityCommand
from quad_sim.core.vehicle.collision_prevention import CollisionPrevention
from quad_sim.core.world.episode import EpisodeRules
from quad_sim.core.world.reward import RewardConfig
from quad_train.config import PPOConfig
from quad_train.config import Stage
from quad_train.config import TrainConfig
from quad_train.run_folder import save_policy
from quad_train.spaces import observation_space
from quad_train.train import build_model
from quad_train.train import train

SHIPPED = Path(__file__).resolve().parents[1] / 'policies' / 'default'


def test_thesis_preset_is_spec_section_9():
    config = TrainConfig.load('thesis')
    assert config == TrainConfig()  # the dataclass defaults are the thesis's too
    assert config.total_steps == 150_000_000
    assert [s.scenarios for s in config.stages] == [
        ('simple-1d',), ('1d',), ('2d',), ('3d',), ('3d-obstacles',)]
    assert config.ppo == PPOConfig(n_steps=1024, learning_rate=2.5e-4, batch_size=64,
                                   gae_lambda=0.95, gamma=0.99, n_epochs=4, clip_range=0.2,
                                   ent_coef=0.001)
    assert config.n_envs == 16 and config.sim.action == 'rotor_forces'


def test_thesis_preset_builds_the_thesis_network(tmp_path):
    config = dataclasses.replace(TrainConfig.load('thesis'), n_envs=2)
    model = build_model(config, tmp_path, None)
    policy = model.policy
    convs = [m for m in policy.features_extractor.cnn if isinstance(m, torch.nn.Conv2d)]
    assert [tuple(c.weight.shape) for c in convs] == [(3, 1, 5, 5), (3, 3, 5, 5), (1, 3, 5, 5)]
    assert [c.stride for c in convs] == [(1, 1), (2, 2), (2, 2)]
    assert all(c.padding == (2, 2) and c.padding_mode == 'circular' for c in convs)
    assert policy.features_extractor.features_dim == 17 + 16

    def linears(net):
        return [tuple(m.weight.shape) for m in net if isinstance(m, torch.nn.Linear)]

    assert linears(policy.mlp_extractor.policy_net) == [(128, 33), (64, 128), (32, 64)]
    assert linears(policy.mlp_extractor.value_net) == [(128, 33), (64, 128), (32, 64)]
    assert tuple(policy.action_net.weight.shape) == (4, 32)
    # Hand count: CNN 78 + 228 + 76 + 272 = 654; each head 4352 + 8256 + 2080 = 14688;
    # action 132, value 33, log-std 4.
    assert sum(p.numel() for p in policy.parameters()) == 654 + 2 * 14688 + 132 + 33 + 4
    # Circular padding: a grid rolled by whole columns gives rolled CNN features.
    grid = torch.rand(1, 1, 15, 15)
    out = policy.features_extractor.cnn[:1](grid)
    rolled = policy.features_extractor.cnn[:1](torch.roll(grid, 3, dims=3))
    assert torch.allclose(torch.roll(out, 3, dims=3), rolled, atol=1e-6)
    # Loaded for flying (in float64), one observation and a batch give SB3's actions.
    controller = PolicyController(save_policy(model, tmp_path / 'thesis', config.sim))
    rng = np.random.default_rng(1)
    for n in (1, 32):
        obs = {'navigation': rng.normal(0, 1, (n, 17)).astype(np.float32),
               'lidar': rng.uniform(0, 1, (n, 1, 15, 15)).astype(np.float32)}
        expected, _ = model.predict(controller.normalize(obs), deterministic=True)
        np.testing.assert_allclose(controller.predict(obs)[0], expected, atol=1e-6)


@pytest.mark.parametrize('name', sorted(EXTRACTORS))
def test_extractors_take_the_held_action_right_after_the_navigation_vector(name):
    space = observation_space(SimConfig(observe_action=True))
    extractor = EXTRACTORS[name](space)
    without = EXTRACTORS[name](observation_space(SimConfig()))
    assert extractor.features_dim == without.features_dim + 4
    obs = {k: torch.as_tensor(np.stack([v.sample() for _ in range(3)])) for k, v in space.items()}
    features = extractor(obs)
    assert torch.equal(features[:, :21], torch.cat((obs['navigation'], obs['action']), dim=1))


@pytest.mark.expensive
def test_tiny_run_saves_resumes_and_loads(tmp_path, tiny_config):
    config = tiny_config
    final = train(config, tmp_path / 'run', progress=False)
    run = tmp_path / 'run'
    assert final == run / 'model.zip' and (run / 'model_vecnormalize.pkl').is_file()
    assert (run / 'checkpoints' / 'step_000000256.zip').is_file()
    assert (run / 'checkpoints' / 'step_000000256_vecnormalize.pkl').is_file()
    meta = json.loads((run / 'metadata.json').read_text())
    assert meta['steps'] == 512 and meta['seed'] == 0 and meta['machine']['cpus'] >= 1
    # The commit the code came from, marked when tracked files had changed (None outside git).
    assert meta['git_commit'] is None or re.fullmatch(r'[0-9a-f]{40}(-dirty)?', meta['git_commit'])
    assert TrainConfig.load(run / 'config.yaml') == config  # the saved config round-trips
    # Resume from the first checkpoint and finish the curriculum.
    again = train(config, tmp_path / 'resumed', resume=run / 'checkpoints' / 'step_000000256.zip',
                  progress=False)
    assert json.loads((tmp_path / 'resumed' / 'metadata.json').read_text())['steps'] == 512
    # Resumed in its own folder, a run keeps its wall time and the commit it started from.
    # (metadata written before it kept that commit had only the last one)
    started = {k: v for k, v in meta.items() if k != 'git_commit_at_start'}
    started['git_commit'] = 'f' * 40
    (run / 'metadata.json').write_text(json.dumps(started))
    train(config, run, resume=run / 'checkpoints' / 'step_000000256.zip', progress=False)
    resumed = json.loads((run / 'metadata.json').read_text())
    assert resumed['git_commit_at_start'] == 'f' * 40
    assert resumed['wall_time_before_s'] == meta['wall_time_s'] < resumed['wall_time_s']
    controller, flight = load_controller(again)
    assert controller.obs_rms is not None
    assert flight.observe_action  # as the fast preset has it
    obs = {'navigation': np.zeros((3, 17), np.float32),
           'lidar': np.zeros((3, 1, 15, 15), np.float32)}
    with pytest.raises(ValueError, match=r"observation lacks \['action'\]"):
        controller.predict(obs)
    obs['action'] = np.zeros((3, 4), np.float32)
    actions, _ = controller.predict(obs)
    assert actions.shape == (3, 4) and np.all(np.abs(actions) <= 1.0)
    # Its fast path gives SB3's own predict (float32: to its rounding), batched and single,
    # and an observation's action does not depend on its batch, bit for bit (in float32 a
    # batch of one sums in another order than a batch of five).
    rng = np.random.default_rng(0)
    obs = {'navigation': rng.normal(0, 3, (5, 17)).astype(np.float32),
           'lidar': rng.uniform(0, 1, (5, 1, 15, 15)).astype(np.float32),
           'action': rng.uniform(-1, 1, (5, 4)).astype(np.float32)}
    sb3 = PPO.load(again, device='cpu')
    batch = controller.predict(obs)[0]
    expected, _ = sb3.predict(controller.normalize(obs), deterministic=True)
    np.testing.assert_allclose(batch, expected, atol=1e-6)
    for k in range(5):
        single = {key: v[k] for key, v in obs.items()}
        one = controller.predict(single)[0]
        assert one.shape == (4,) and one.dtype == np.float32
        np.testing.assert_array_equal(one, batch[k])
    np.testing.assert_array_equal(controller.predict({k: v[1:4] for k, v in obs.items()})[0],
                                  batch[1:4])


def test_stage_lookup_and_bad_configs(tiny_config):
    config = tiny_config
    assert [config.stage_at(s) for s in (0, 255, 256, 511, 10_000)] == [0, 0, 1, 1, 1]
    with pytest.raises(ValueError, match='multiple of batch_size'):
        dataclasses.replace(config, ppo=dataclasses.replace(config.ppo, batch_size=100))
    with pytest.raises(ValueError, match='unknown preset'):
        TrainConfig.load('fastest')


def test_corrupt_policy_file_is_a_clear_error(tmp_path):
    bad = tmp_path / 'model.zip'
    bad.write_bytes(b'not a zip')
    with pytest.raises(ValueError, match='cannot load policy'):
        PolicyController(bad)


def test_stages_change_the_reward_and_a_checkpoint_flies_with_its_stages(tmp_path, tiny_config):
    fast = TrainConfig.load('fast_rate')
    assert [fast.sim_at(k).reward.crash_penalty for k in range(4)] == [-50, -50, -500, -2000]
    assert fast.sim_at(3).reward.progress_coef == 1.0  # the run's own, not overridden
    assert fast.sim_at(2) == fast.sim and fast.ppo_at(2) == fast.ppo  # back to the run's
    assert fast.ppo_at(0) == fast.ppo
    with pytest.raises(ValueError, match=r"ppo \['n_steps'\] cannot change"):
        Stage(('3d',), 1, ppo={'n_steps': 8})
    with pytest.raises(ValueError, match=r'stages\[1\].reward: unknown key'):
        dataclasses.replace(tiny_config, stages=(Stage(('3d',), 1),
                                                   Stage(('3d',), 1, reward={'crash': 1.0})))
    with pytest.raises(ValueError, match=r'stages\[0\].reward: path_weight'):
        dataclasses.replace(tiny_config, stages=(Stage(('3d',), 1, reward={'path_weight': 2}),))
    config = dataclasses.replace(tiny_config, stages=(
        Stage(('3d',), 256), Stage(('3d',), 256, reward={'crash_penalty': -7.0},
                                   episode={'safety_radius': 2.5},
                                   ppo={'gamma': 0.9, 'learning_rate': 1e-5})))
    assert config.sim_at(1).episode.safety_radius == 2.5
    train(config, tmp_path, progress=False)
    assert PPO.load(tmp_path / 'checkpoints' / 'step_000000256.zip').gamma == config.ppo.gamma
    last_model = PPO.load(tmp_path / 'model.zip')
    assert last_model.gamma == 0.9 and last_model.learning_rate == 1e-5
    assert last_model.lr_schedule(1.0) == pytest.approx(1e-5)
    _, first = load_controller(tmp_path / 'checkpoints' / 'step_000000256.zip')
    assert first.reward.crash_penalty == config.sim.reward.crash_penalty
    last = load_controller(tmp_path / 'model.zip')[1]
    assert last.reward.crash_penalty == -7.0
    # A training margin; collisions are judged as the task's.
    assert last.episode.safety_radius == 1.0


def test_a_stage_changes_what_a_velocity_command_means(tmp_path, tiny_config):
    base = dataclasses.replace(tiny_config, sim=dataclasses.replace(
        tiny_config.sim, action='velocity_command'))
    config = dataclasses.replace(base, stages=(
        Stage(('3d',), 256), Stage(('3d',), 256, velocity_command={'lookahead': 20.0})))
    assert config.sim_at(0).velocity_command.lookahead is None
    assert config.sim_at(1).velocity_command.lookahead == 20.0
    assert config.sim_at(1).velocity_command.max_speed == base.sim.velocity_command.max_speed
    with pytest.raises(ValueError, match=r'stages\[0\].velocity_command: unknown key'):
        dataclasses.replace(base, stages=(Stage(('3d',), 1, velocity_command={'look': 1.0}),))
    train(config, tmp_path, progress=False)
    # A policy flies with the stage its last step was in: the last with it, the first not.
    assert load_controller(tmp_path / 'model.zip')[1].velocity_command.lookahead == 20
    first = load_controller(tmp_path / 'checkpoints' / 'step_000000256.zip')[1]
    assert first.velocity_command.lookahead is None


def test_vec_env_flies_the_velocity_command_it_is_given():
    from quad_sim.core.vehicle.actions import VelocityCommand
    from quad_train.vec_env import QuadVecEnv

    env = QuadVecEnv(1, '3d', SimConfig(action='velocity_command'), seed=3)
    env.reset()
    env.sim.navigation[0, 15] = 6.0  # seen 6 m off the path: the look-ahead turns the LOS
    x, nav = env.sim.x.copy(), env.sim.navigation.copy()
    states = []
    for command in (VelocityCommand(), VelocityCommand(lookahead=20.0)):
        env.sim.x[:], env.sim.navigation[:] = x, nav
        env.set_attr('velocity_command', command)
        assert env.sim.config.velocity_command == command == env.get_attr('velocity_command')[0]
        env.step_async(np.zeros((1, 4)))
        env.step_wait()
        states.append(env.sim.x.copy())
    assert not np.allclose(states[0], states[1])  # other forces flew it elsewhere


def test_a_stage_changes_the_autopilot_a_policy_is_trained_and_flown_with(tmp_path,
                                                                          tiny_config):
    base = dataclasses.replace(tiny_config, sim=dataclasses.replace(
        tiny_config.sim, action='velocity_command'))
    config = dataclasses.replace(base, stages=(
        Stage(('3d',), 256), Stage(('3d',), 256, autopilot={'max_accel': 12.0})))
    assert config.sim_at(0).autopilot == base.sim.autopilot
    assert config.sim_at(1).autopilot == dataclasses.replace(base.sim.autopilot,
                                                             max_accel=12.0)
    with pytest.raises(ValueError, match=r'stages\[0\].autopilot: unknown key'):
        dataclasses.replace(base, stages=(Stage(('3d',), 1, autopilot={'accel': 1.0}),))
    with pytest.raises(ValueError, match='autopilot must be a mapping'):
        Stage(('3d',), 1, autopilot=12.0)
    train(config, tmp_path, progress=False)
    assert load_controller(tmp_path / 'model.zip')[1].autopilot.max_accel == 12.0
    first = load_controller(tmp_path / 'checkpoints' / 'step_000000256.zip')[1]
    assert first.autopilot == base.sim.autopilot


def test_vec_env_flies_the_autopilot_it_is_given():
    from quad_sim.core.vehicle.autopilot import AutopilotGains
    from quad_train.vec_env import QuadVecEnv

    env = QuadVecEnv(1, 'simple-1d', SimConfig(action='velocity_command'), seed=3)
    env.reset()
    x, nav = env.sim.x.copy(), env.sim.navigation.copy()
    level_speed = []
    for tilt in (40.0, 0.0):
        env.sim.x[:], env.sim.navigation[:] = x, nav
        env.set_attr('autopilot', AutopilotGains(max_tilt_deg=tilt))
        assert env.sim.config.autopilot.max_tilt_deg == tilt
        for _ in range(50):  # half a second at top speed along the path
            env.step_async(np.array([[1.0, 0.0, 0.0, 0.0]]))
            env.step_wait()
        level_speed.append(np.hypot(*env.sim.x[0, 7:9]))
    # From rest and level, a thrust held vertical (no tilt allowed) cannot push it forward.
    assert level_speed[0] > 1.0 and level_speed[1] < 1e-9


def test_a_stage_sim_config_round_trips_through_yaml(tmp_path):
    import yaml

    from quad_sim.core.config import SimConfig
    from quad_sim.core.config import to_mapping

    sim = TrainConfig.load('fast_rate').sim_at(3)
    file = tmp_path / 'sim.yaml'
    file.write_text(yaml.safe_dump(to_mapping(sim)))
    assert SimConfig.from_yaml(file) == sim


def test_stage_changes_accumulate_until_a_later_stage_changes_them_again(tiny_config):
    config = dataclasses.replace(tiny_config, stages=(
        Stage(('3d',), 1, reward={'crash_penalty': -7.0}, ppo={'gamma': 0.9}),
        Stage(('3d',), 1, reward={'progress_coef': 2.0}),
        Stage(('3d',), 1, reward={'crash_penalty': -1.0}, ppo={'learning_rate': 1e-5})))
    base = tiny_config.sim.reward
    assert config.sim_at(0).reward == dataclasses.replace(base, crash_penalty=-7.0)
    assert config.sim_at(1).reward == dataclasses.replace(base, crash_penalty=-7.0,
                                                          progress_coef=2.0)
    assert config.sim_at(2).reward == dataclasses.replace(base, crash_penalty=-1.0,
                                                          progress_coef=2.0)
    assert (config.ppo_at(1).gamma, config.ppo_at(1).learning_rate) == (
        0.9, tiny_config.ppo.learning_rate)
    assert (config.ppo_at(2).gamma, config.ppo_at(2).learning_rate) == (0.9, 1e-5)
    # The fast preset states each change once: its last stage flies with all of them.
    fast = TrainConfig.load('fast')
    last = fast.sim_at(len(fast.stages) - 1)
    assert last.reward.progress_coef == 5.0
    assert (last.velocity_command.lookahead, last.velocity_command.max_course_offset,
            last.prevention.stop_distance) == (20.0, np.pi, 1.5)
    assert fast.ppo_at(len(fast.stages) - 1).learning_rate == 5e-5


def test_flight_config_of_a_run_that_wrote_none_is_rebuilt_from_its_run(tiny_policy):
    from quad_train.cli import main

    flight = tiny_policy.with_name('model_sim.yaml')
    written = flight.read_text()
    flight.unlink()  # as a run trained before 0.5.0 left it
    try:
        with pytest.raises(FileNotFoundError, match='quad_train flight-config'):
            load_controller(tiny_policy)
        assert main(['flight-config', str(tiny_policy)]) == 0
        assert flight.read_text() == written
    finally:
        flight.write_text(written)


def test_a_config_written_before_the_unused_reward_terms_went_still_loads(tmp_path):
    old = tmp_path / 'sim.yaml'
    old.write_text('reward: {path_easing: 0.0, speed_coef: 0.0, speed_limit: 10.0, '
                   'force_rate_coef: 0.0, progress_coef: 5.0}\n')
    assert SimConfig.from_yaml(old).reward.progress_coef == 5.0
    old.write_text('reward: {speed_coef: 0.5}\n')  # a term that was on: refused, saying why
    with pytest.raises(ValueError, match='speed_coef was removed in 0.5.0'):
        SimConfig.from_yaml(old)


def test_a_config_written_before_prevention_and_the_episode_had_sections_still_loads(
        tmp_path):
    # Before 0.6.0 prevention's settings sat in the action space's section and the episode's
    # end rules in the reward's: read from there, with a warning that names where each went,
    # in a flight config and in a stage.
    old = tmp_path / 'sim.yaml'
    old.write_text('action: velocity_command\n'
                   'velocity_command: {max_speed: 6.0, stop_distance: 1.5, guide_angle_deg: 45}\n'
                   'reward: {progress_coef: 5.0, max_steps: 300, min_total: null}\n')
    with pytest.warns(FutureWarning) as caught:
        config = SimConfig.from_yaml(old)
    said = ' '.join(str(w.message) for w in caught)
    assert 'velocity_command.stop_distance to prevention.stop_distance' in said
    assert 'reward.max_steps to episode.max_steps' in said
    assert config.prevention == CollisionPrevention(stop_distance=1.5, guide_angle_deg=45.0)
    assert config.velocity_command == VelocityCommand(max_speed=6.0)
    assert config.prevents_collisions
    assert config.episode == EpisodeRules(max_steps=300, min_total=None)
    assert config.reward == RewardConfig(progress_coef=5.0)
    old.write_text('velocity_command: {stop_distance: 1.5}\nprevention: {stop_distance: 2.0}\n')
    with pytest.raises(ValueError, match='moved to prevention.stop_distance, which says 2.0'):
        SimConfig.from_yaml(old)
    with pytest.warns(FutureWarning, match='velocity_command.brake to prevention.brake'):
        stage = Stage(('3d',), 10, velocity_command={'lookahead': 20.0, 'brake': 2.0})
    assert (stage.velocity_command, stage.prevention) == ({'lookahead': 20.0}, {'brake': 2.0})
    # The shipped files are written in the new layout: they load without a warning.
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        TrainConfig.load('robust')
        for name in ('sim.yaml', 'config.yaml'):
            (SimConfig.from_yaml if name == 'sim.yaml' else TrainConfig.load)(SHIPPED / name)
