"""Ray: sharded evaluation equal to the local one to the last digit, sweeps of real training
runs on a two-node cluster on the loopback, and the errors that come before anything starts."""

import csv
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from quad_train.cli import main
from quad_train.cluster import shards
from quad_train.evaluate import BLOCK

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'scripts'))
import loopback_cluster  # noqa: E402

TINY = {
    'name': 'tiny', 'seed': 0, 'n_envs': 4,
    'stages': [{'scenarios': ['3d'], 'steps': 512}],
    'sim': {'action': 'velocity_command', 'decision_interval': 10,
            'episode': {'max_steps': 300}},
    'policy': {'extractor': 'flat', 'pi': [16], 'vf': [16]},
    'ppo': {'n_steps': 64, 'batch_size': 64, 'n_epochs': 1},
    'checkpoint_every': 256,
}
"""A preset that trains in seconds: two checkpoints of 256 steps."""


def short_default_config(tmp_path: Path) -> Path:
    """The shipped default's flight config with 250-step episodes."""
    config = yaml.safe_load((ROOT / 'policies' / 'default' / 'sim.yaml').read_text())
    config['episode']['max_steps'] = 250
    file = tmp_path / 'short.yaml'
    file.write_text(yaml.safe_dump(config))
    return file


def evaluate_args(config: Path, out: Path) -> list[str]:
    # 130 episodes: three blocks, so two shards on two CPUs (128 + 2 episodes).
    return ['evaluate', '--controller', 'default', '--scenario', '3d-obstacles', '3d',
            '--episodes', '130', '--seed', '5', '--profile', 'realistic', '--config',
            str(config), '--quiet', '--out', str(out)]


def test_shards_cut_at_block_edges():
    assert shards(130, 2) == [range(0, 128), range(128, 130)]
    assert shards(2000, 2) == [range(0, 1024), range(1024, 2000)]
    assert shards(50, 4) == [range(0, 50)]  # one block cannot be cut
    assert all(r.start % BLOCK == 0 for r in shards(1000, 7))
    assert sum(map(len, shards(1000, 7))) == 1000


@pytest.mark.expensive
def test_sharded_evaluation_on_a_local_ray_equals_the_local_one(tmp_path):
    config = short_default_config(tmp_path)
    assert main(evaluate_args(config, tmp_path / 'here')) == 0
    assert main([*evaluate_args(config, tmp_path / 'ray'), '--ray', '--workers', '2']) == 0
    for name in ('results.json', 'results.md'):
        assert (tmp_path / 'ray' / name).read_text() == (tmp_path / 'here' / name).read_text()
    assert (tmp_path / 'ray' / 'trajectories_3d-obstacles.png').stat().st_size > 10_000


def test_the_env_training_and_nodes_import_no_ray():
    code = ('import sys; import quad_train.env, quad_train.train, quad_train.evaluate, '
            'quad_train.robustness, quad_train.sweep, quad_sim.ros.sim_node, '
            'quad_sim.ros.policy_node, quad_sim.ros.twin; '
            'assert "ray" not in sys.modules, "ray imported"')
    subprocess.run([sys.executable, '-c', code], check=True, timeout=120)


def test_without_ray_the_error_names_the_extra(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, 'ray', None)  # import ray raises ImportError
    assert main(['evaluate', '--episodes', '1', '--out', str(tmp_path), '--ray']) == 2
    assert "pip install 'quad_train[ray]'" in capsys.readouterr().err


def test_an_unreachable_address_is_a_clear_error_at_once(tmp_path, capsys):
    with socket.socket() as s:  # a port that nothing listens on
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    assert main(['evaluate', '--episodes', '1', '--out', str(tmp_path),
                 '--ray', f'127.0.0.1:{port}']) == 2
    assert f'no Ray cluster at 127.0.0.1:{port}' in capsys.readouterr().err
    assert main(['evaluate', '--episodes', '1', '--out', str(tmp_path),
                 '--ray', 'no-port']) == 2
    assert 'a Ray address is HOST:PORT' in capsys.readouterr().err
    assert main(['evaluate', '--episodes', '1', '--out', str(tmp_path),
                 '--ray', 'ray://head:10001']) == 2
    assert 'Ray Client addresses (ray://) are not supported' in capsys.readouterr().err
    assert main(['evaluate', '--episodes', '1', '--out', str(tmp_path), '--workers', '2']) == 2
    assert '--workers sizes the local Ray of --ray' in capsys.readouterr().err


@pytest.mark.expensive
def test_a_local_ray_listens_on_the_loopback_only(monkeypatch):
    from quad_train.cluster import connected

    monkeypatch.setenv('RAY_ADDRESS', '127.0.0.1:1')  # a local Ray never joins what it names
    with connected(None, 1) as ray:
        assert ray.cluster_resources()['CPU'] == 1
        sockets = subprocess.run(['ss', '-Hltnp'], capture_output=True, text=True).stdout
    ray_sockets = [line.split()[3] for line in sockets.splitlines()
                   if any(name in line for name in ('gcs_server', 'raylet', 'ray::'))]
    assert ray_sockets, sockets
    assert all(a.startswith(('127.0.0.1:', '[::ffff:127.0.0.1]:')) for a in ray_sockets), \
        ray_sockets


@pytest.mark.parametrize('change, message', [
    ({'space': {'ppo.learnig_rate': [1e-4]}}, "unknown key(s) ['learnig_rate']"),
    ({'space': {'ppoo.learning_rate': [1e-4]}}, "no field 'ppoo.learning_rate'"),
    ({'space': {'stages.3.steps': [100]}}, "'3' is not one of 0 to 0"),
    ({'space': {'seed.low': [1]}}, "no field 'seed.low'"),
    ({'space': {'ppo.n_steps': [0]}}, 'ppo sizes must be >= 1'),
    ({'space': {}}, 'the search space is empty'),
    ({'space': {'seed': []}}, 'space seed has no values'),
    ({'space': {'seed': {'uniform': [0, 1]}}}, 'needs search: random'),
    ({'metric': {'name': 'reward'}}, "metric 'reward': no evaluation produces it"),
    ({'metric': {'scenarios': ['7d']}}, 'unknown scenario'),
    ({'scheduler': {'name': 'hyperband'}}, 'hyperband'),
    ({'scheduler': {'name': 'asha', 'reduction_factor': 1}}, 'reduction_factor must be > 1'),
    ({'search': 'random', 'space': {'ppo.learning_rate': {'loguniform': [0, 1e-3]}}},
     'loguniform needs low > 0'),
    ({'search': 'random', 'space': {'seed': {'choice': []}}}, 'choice takes a list'),
    ({'colour': 'red'}, "unknown key(s) ['colour']"),
])
def test_a_bad_sweep_fails_before_any_trial(tmp_path, capsys, change, message):
    (tmp_path / 'tiny.yaml').write_text(yaml.safe_dump(TINY))
    sweep = {'preset': 'tiny.yaml', 'space': {'seed': [0, 1]},
             'metric': {'scenarios': ['3d'], 'episodes': 2}, **change}
    (tmp_path / 'sweep.yaml').write_text(yaml.safe_dump(sweep))
    assert main(['sweep', str(tmp_path / 'sweep.yaml'), '--out', str(tmp_path / 'out')]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / 'out').exists()


def test_a_random_search_draws_each_field_from_its_distribution(tmp_path):
    import random

    from quad_train.sweep import Sweep
    from quad_train.sweep import trial_config

    (tmp_path / 'tiny.yaml').write_text(yaml.safe_dump(TINY))
    (tmp_path / 'sweep.yaml').write_text(yaml.safe_dump({
        'preset': 'tiny.yaml', 'search': 'random', 'samples': 4,
        'space': {'ppo.learning_rate': {'loguniform': [1e-4, 1e-3]},
                  'sim.disturbances': ['ideal', 'realistic'], 'stages.0.steps': [256, 512]},
        'metric': {'name': 'failure_rate', 'scenarios': ['3d']}}))
    sweep = Sweep.load(tmp_path / 'sweep.yaml')
    assert sweep.metric.better == 'min'
    space = sweep.param_space()
    random.seed(0)
    for _ in range(20):
        params = {k: v.sample() for k, v in space.items()}
        config = trial_config(sweep.base(), params, 'draw')
        assert 1e-4 <= config.ppo.learning_rate <= 1e-3
        assert config.sim.disturbances.name in ('ideal', 'realistic')
        assert config.total_steps in (256, 512)


@pytest.mark.expensive
def test_asha_stops_the_trials_that_trail(tmp_path):
    longer = {**TINY, 'stages': [{'scenarios': ['3d'], 'steps': 1024}]}
    (tmp_path / 'tiny.yaml').write_text(yaml.safe_dump(longer))
    # One trial at a time: the order the trials reach a rung in, and so what ASHA stops, is
    # then the same on every run.
    (tmp_path / 'sweep.yaml').write_text(yaml.safe_dump({
        'preset': 'tiny.yaml', 'space': {'seed': [0, 1, 2, 3]}, 'max_concurrent': 1,
        'metric': {'name': 'mean_progress', 'scenarios': ['3d'], 'episodes': 3},
        'scheduler': {'name': 'asha', 'grace_period': 256, 'reduction_factor': 2}}))
    assert main(['sweep', str(tmp_path / 'sweep.yaml'), '--out', str(tmp_path / 'out'),
                 '--quiet']) == 0
    with (tmp_path / 'out' / 'sweep.csv').open() as f:
        rows = list(csv.DictReader(f))
    assert sorted((r['status'], r['steps']) for r in rows) == [
        ('done', '1024'), ('done', '1024'), ('stopped early', '256'), ('stopped early', '256')]
    for row in rows:  # a stopped trial keeps its run folder: it can be resumed
        assert list((Path(row['run folder']) / 'checkpoints').glob('step_*.zip'))


CLUSTER_JOB = """
set -e
quad="{python} -m quad_train"
$quad evaluate {evaluate} --out {out}/here
$quad evaluate {evaluate} --out {out}/cluster --ray $RAY_ADDRESS
$quad sweep {out}/sweep.yaml --out {out}/sweep --address $RAY_ADDRESS --quiet
"""


@pytest.mark.expensive
def test_a_two_node_cluster_on_the_loopback_shards_and_sweeps(tmp_path):
    why = loopback_cluster.usable()
    if why is not None:
        pytest.skip(f'a loopback cluster {why}')
    (tmp_path / 'tiny.yaml').write_text(yaml.safe_dump(TINY))
    (tmp_path / 'sweep.yaml').write_text(yaml.safe_dump({
        'preset': 'tiny.yaml', 'space': {'seed': [0, 1]},
        'metric': {'name': 'success_rate', 'scenarios': ['3d'], 'episodes': 2}}))
    args = ' '.join(evaluate_args(short_default_config(tmp_path), tmp_path)[1:-2])
    job = CLUSTER_JOB.format(python=sys.executable, evaluate=args, out=tmp_path)
    # Its own sessions and PID namespace: every process of the cluster ends with it.
    process = subprocess.Popen(
        [sys.executable, str(ROOT / 'scripts' / 'loopback_cluster.py'), '--nodes', '2', '--',
         'bash', '-c', job], start_new_session=True, stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True, cwd=ROOT, env=os.environ.copy())
    try:
        out, _ = process.communicate(timeout=600)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
    assert process.returncode == 0, out[-4000:]
    assert 'loopback cluster: 2 nodes' in out
    for name in ('results.json', 'results.md'):
        assert (tmp_path / 'cluster' / name).read_text() == \
            (tmp_path / 'here' / name).read_text()
    assert json.loads((tmp_path / 'cluster' / 'results.json').read_text())['3d']['episodes'] \
        == 130
    sweep = tmp_path / 'sweep'
    with (sweep / 'sweep.csv').open() as f:
        rows = list(csv.DictReader(f))
    assert sorted(r['seed'] for r in rows) == ['0', '1']
    assert all(r['status'] == 'done' and r['steps'] == '512' for r in rows)
    for row in rows:  # each trial an ordinary run folder
        run = Path(row['run folder'])
        assert yaml.safe_load((run / 'config.yaml').read_text())['seed'] == int(row['seed'])
        assert (run / 'model.zip').is_file() and list((run / 'tb').iterdir())
        assert [e['steps'] for e in map(json.loads, (run / 'evaluations.jsonl').open())] \
            == [256, 512]
    assert '| trial_00000 | 0 | done | 512 |' in (sweep / 'sweep.md').read_text()
    assert (sweep / 'sweep.png').stat().st_size > 10_000


@pytest.mark.expensive
def test_an_interrupted_sweep_goes_on_from_each_trials_last_checkpoint(tmp_path):
    longer = {**TINY, 'stages': [{'scenarios': ['3d'], 'steps': 2048}]}
    (tmp_path / 'tiny.yaml').write_text(yaml.safe_dump(longer))
    (tmp_path / 'sweep.yaml').write_text(yaml.safe_dump({
        'preset': 'tiny.yaml', 'space': {'seed': [3]}, 'max_concurrent': 1,
        'metric': {'scenarios': ['3d'], 'episodes': 2}}))
    argv = ['sweep', str(tmp_path / 'sweep.yaml'), '--out', str(tmp_path / 'out'), '--quiet']
    process = subprocess.Popen([sys.executable, '-m', 'quad_train', *argv], cwd=ROOT,
                               start_new_session=True, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    evaluations = tmp_path / 'out' / 'trial_00000' / 'evaluations.jsonl'
    try:
        deadline = time.monotonic() + 300
        while not (evaluations.is_file() and evaluations.read_text().count('\n') >= 2):
            assert process.poll() is None and time.monotonic() < deadline
            time.sleep(0.2)
    finally:
        os.killpg(process.pid, signal.SIGKILL)  # the driver and its local Ray, mid-trial
        process.wait()
    assert main(argv) == 0
    run = tmp_path / 'out' / 'trial_00000'
    steps = [e['steps'] for e in map(json.loads, evaluations.open())]
    assert steps == sorted(set(steps)) and steps[-1] == 2048  # each checkpoint once
    assert json.loads((run / 'metadata.json').read_text())['resumed_from'] is not None
    assert '| trial_00000 | 3 | done | 2048 |' in (tmp_path / 'out' / 'sweep.md').read_text()
