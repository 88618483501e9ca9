"""The shipped default policy loads with the pinned versions and flies."""

from pathlib import Path

import pytest

from quad_sim.controllers import load_controller
from quad_train.evaluate import run_episodes

DEFAULT = Path(__file__).resolve().parents[1] / 'policies' / 'default'


def test_shipped_policy_is_small_and_complete():
    for name in ('model.zip', 'model_vecnormalize.pkl', 'sim.yaml', 'config.yaml', 'README.md'):
        assert (DEFAULT / name).is_file(), name
    assert (DEFAULT / 'model.zip').stat().st_size < 5 * 2**20


@pytest.mark.expensive
def test_shipped_policy_flies_an_episode_of_3d(monkeypatch):
    monkeypatch.chdir(DEFAULT.parents[1])  # 'default' is looked up in ./policies
    controller, config = load_controller('default')
    assert config.action == 'velocity_command'
    result = run_episodes(controller, '3d', episodes=1, seed=0, config=config)
    assert result.end_reasons == ['reached_end']
    assert result.metrics['failure_rate'] == 0.0
    assert result.metrics['median_ape_m'] < 1.0
