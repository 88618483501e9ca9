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


def test_the_shipped_policies_fly_by_name_from_any_directory(tmp_path, monkeypatch):
    # quad_policy installs them (share/quad_policy/policies): outside the checkout, every
    # entry point's default still resolves, to the same files.
    from quad_policy.files import find_policy

    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv('QUAD_POLICY_DIR', raising=False)
    files = find_policy('default')
    assert files.model.parent.parent.match('share/quad_policy/policies')
    assert files.model.read_bytes() == (DEFAULT / 'model.zip').read_bytes()
    assert files.flight_config.read_text() == (DEFAULT / 'sim.yaml').read_text()
    controller, config = load_controller('default')
    assert config.action == 'velocity_command' and config.prevents_collisions
