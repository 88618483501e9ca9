"""Evaluation: CLI outputs, determinism, errors."""

import json

import numpy as np
import pytest

from quad_sim.core.config import SimConfig
from quad_sim.core.world.episode import EpisodeRules
from quad_train.cli import main
from quad_train.evaluate import evaluate
from quad_train.evaluate import resolve_scenarios
from quad_train.evaluate import results_table

FAST = SimConfig(episode=EpisodeRules(max_steps=400))


def test_cli_writes_results_json_markdown_and_figures(tmp_path, capsys):
    config = tmp_path / 'sim.yaml'
    config.write_text('episode: {max_steps: 300}\n')
    code = main(['evaluate', '--controller', 'baseline', '--scenario', '3d', 'vertical',
                 '--episodes', '3', '--seed', '0', '--out', str(tmp_path / 'out'),
                 '--config', str(config), '--quiet'])
    assert code == 0
    results = json.loads((tmp_path / 'out' / 'results.json').read_text())
    assert set(results) == {'3d', 'vertical'}
    for value in results.values():
        assert {'failure_rate', 'collision_rate', 'median_ape_m', 'success_rate',
                'episodes'} <= set(value)
        assert value['episodes'] == 3
    md = (tmp_path / 'out' / 'results.md').read_text()
    assert '| 3d | 3 |' in md and '5.78 m' in md  # beside the thesis's 3d median APE
    for name in ('ape.png', 'trajectories_3d.png', 'trajectories_vertical.png'):
        assert (tmp_path / 'out' / name).stat().st_size > 10_000
    assert '| vertical |' in capsys.readouterr().out


def test_same_seed_same_table():
    a = evaluate('baseline', ['3d-obstacles'], episodes=4, seed=2, config=FAST)
    b = evaluate('baseline', ['3d-obstacles'], episodes=4, seed=2, config=FAST)
    assert results_table(a, 'x') == results_table(b, 'x')
    assert np.array_equal(a['3d-obstacles'].ape_mean, b['3d-obstacles'].ape_mean)


def test_all_expands_to_nine_scenarios():
    assert len(resolve_scenarios(['all'])) == 9


@pytest.mark.parametrize('args, message', [
    (['--scenario', '7d'], 'unknown scenario'),
    (['--controller', 'missing.zip'], 'policy file not found'),
    (['--controller', 'pid'], "no policy 'pid'"),
])
def test_cli_errors_are_clear(tmp_path, capsys, args, message):
    assert main(['evaluate', '--episodes', '1', '--out', str(tmp_path), *args]) == 2
    assert message in capsys.readouterr().err


def test_a_policy_flies_only_a_config_whose_actions_mean_what_it_learnt(tmp_path, capsys):
    import shutil
    from pathlib import Path

    policies = Path(__file__).resolve().parents[1] / 'policies'
    # The thesis policy sends rotor forces; the default's config makes them velocity commands.
    assert main(['evaluate', '--episodes', '1', '--out', str(tmp_path), '--controller',
                 str(policies / 'thesis'), '--config',
                 str(policies / 'default' / 'sim.yaml')]) == 2
    err = capsys.readouterr().err
    assert 'was trained with action' in err and 'give no config' in err
    # A model copied without its flight config says what is missing.
    shutil.copy(policies / 'thesis' / 'model.zip', tmp_path / 'model.zip')
    assert main(['evaluate', '--episodes', '1', '--out', str(tmp_path), '--controller',
                 str(tmp_path / 'model.zip')]) == 2
    assert 'has no flight config' in capsys.readouterr().err


def test_an_action_that_is_not_numbers_is_a_clear_error():
    from quad_sim.core.vehicle.actions import action_to_forces

    with pytest.raises(ValueError, match='actions must be numbers'):
        action_to_forces(np.array([['a', 'b', 'c', 'd']], dtype=object))


def test_a_policy_refuses_a_config_with_another_lidar_or_vehicle():
    from dataclasses import replace
    from pathlib import Path

    from quad_sim.controllers import load_controller
    from quad_sim.core.world.dynamics import QuadParams
    from quad_sim.core.world.lidar import LidarConfig

    policy = Path(__file__).resolve().parents[1] / 'policies' / 'default'
    _, own = load_controller(policy)
    for change, field in ((dict(lidar=LidarConfig(max_range=30.0)), 'lidar'),
                          (dict(params=QuadParams(mass=0.6)), 'params'),
                          (dict(lookaheads=(1.0, 3.0, 6.0)), 'lookaheads')):
        with pytest.raises(ValueError, match=f'was trained with {field}'):
            load_controller(policy, replace(own, **change))


def test_a_policy_flies_with_its_collision_prevention_changed_not_its_actions():
    # Collision prevention is the autopilot's layer under the actions: off, or with another
    # guide, the actions mean what they meant; another speed band they do not.
    from dataclasses import replace
    from pathlib import Path

    from quad_sim.controllers import load_controller

    policy = Path(__file__).resolve().parents[1] / 'policies' / 'default'
    _, own = load_controller(policy)
    command = own.velocity_command
    for other in (replace(own.prevention, stop_distance=None),
                  replace(own.prevention, guide_angle_deg=30.0, brake=2.0)):
        assert load_controller(policy, replace(own, prevention=other))[1].prevention == other
    with pytest.raises(ValueError, match=r'was trained with velocity_command.*'
                                         r'\(velocity_command.max_speed: 6.0 against 7.0\)'):
        load_controller(policy, replace(own, velocity_command=replace(command, max_speed=7.0)))
