#!/usr/bin/env python3
"""Ship a trained policy: copy it into policies/<name>, evaluate it like the thesis, and write
its model card (preset, steps, wall time, hardware, the evaluation table, the training curve).

    python scripts/ship_policy.py runs/fast/model.zip --name default [--runs runs/a runs/b]
        [--episodes-train 100 --episodes-unseen 50]

``--runs`` lists the run folders whose TensorBoard logs and metadata make up the training
(a run resumed into a new folder has two); by default the model's own run folder. Where
earlier runs of a lineage are no longer on disk, ``--prior-hours`` adds their wall time and
``--history`` says in the card what they were. ``--set FIELD=VALUE`` (SimConfig fields, YAML
values) ships a policy to fly with a setting its training did not have, e.g.
``--set course_blend_speed=2.0``: the shipped ``config.yaml`` and ``sim.yaml`` carry it, and
the card says so.
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

import matplotlib

matplotlib.use('Agg')

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import yaml  # noqa: E402

from quad_sim.core.config import to_mapping  # noqa: E402
from quad_sim.core.scenarios import TRAINING  # noqa: E402
from quad_sim.core.scenarios import UNSEEN  # noqa: E402
from quad_train.controllers import PolicyController  # noqa: E402
from quad_train.evaluate import evaluate  # noqa: E402
from quad_train.evaluate import results_table  # noqa: E402
from quad_train.evaluate import write_report  # noqa: E402


def scalars(run: Path, tag: str) -> list[tuple[int, float, float]]:
    """(step, value, wall time) of a TensorBoard scalar of one run, by step."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    points = []
    for events in sorted((run / 'tb').glob('*/events.*')):
        acc = EventAccumulator(str(events), size_guidance={'scalars': 0})
        acc.Reload()
        if tag in acc.Tags()['scalars']:
            points += [(e.step, e.value, e.wall_time) for e in acc.Scalars(tag)]
    return sorted(points)


def lineage(runs: list[Path], tag: str, shipped: int) -> list[list[tuple[int, float, float]]]:
    """A scalar of each run, cut where the next run of the lineage starts (it was resumed
    from a checkpoint of this one: this run's later steps are a branch off the lineage), and
    the last run at the ``shipped`` step."""
    per_run = [scalars(run, tag) for run in runs]
    kept = []
    for i, points in enumerate(per_run):
        end = min([p[0][0] for p in per_run[i + 1:] if p] + [shipped + 1])
        kept.append([pt for pt in points if pt[0] < end])
    return kept


def curve(runs: list[Path], tag: str, shipped: int) -> tuple[np.ndarray, np.ndarray]:
    """A TensorBoard scalar over the lineage of runs, up to the shipped step."""
    points = sorted(pt for run in lineage(runs, tag, shipped) for pt in run)
    steps, values = zip(*[p[:2] for p in points]) if points else ((), ())
    return np.array(steps), np.array(values)


def lineage_wall_time(runs: list[Path], metadata: list[dict], shipped: int) -> float:
    """Seconds of training along the lineage up to the shipped step: each run's wall time,
    cut in the proportion of its TensorBoard event times where the next run branched off it
    (a run that went on past that point trained a branch, not the shipped policy)."""
    total = 0.0
    tag = 'rollout/success_rate'
    cut = lineage(runs, tag, shipped)
    for meta, full, kept in zip(metadata, (scalars(r, tag) for r in runs), cut):
        span = full[-1][2] - full[0][2] if len(full) > 1 else 0.0
        share = (kept[-1][2] - full[0][2]) / span if span and kept else 1.0
        total += meta['wall_time_s'] * (share if len(kept) < len(full) else 1.0)
    return total


def plot_curve(runs: list[Path], file: Path, shipped: int, unit: str) -> None:
    """Success rate and path progress over the runs, the shipped checkpoint marked."""
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for tag, label in (('rollout/success_rate', 'success rate'),
                       ('rollout/path_progress', 'path progress')):
        x, y = curve(runs, tag, shipped)
        ax.plot(x / 1e6, y, label=label)
    ax.axvline(shipped / 1e6, color='k', lw=0.8, ls='--', label='shipped')
    ax.set_xlabel(f'{unit} [M]')
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title('Training episodes (last 200, all scenarios of the stage)')
    fig.tight_layout()
    fig.savefig(file, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('model', type=Path)
    parser.add_argument('--name', default='default')
    parser.add_argument('--runs', type=Path, nargs='+', default=None)
    parser.add_argument('--episodes-train', type=int, default=100)
    parser.add_argument('--episodes-unseen', type=int, default=50)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--prior-hours', type=float, default=0.0,
                        help='wall time of earlier runs of the lineage not in --runs')
    parser.add_argument('--history', default='',
                        help='a sentence for the card on how the training went (earlier runs)')
    parser.add_argument('--set', nargs='+', default=[], metavar='FIELD=VALUE',
                        help='SimConfig fields to fly with that the training did not have')
    args = parser.parse_args()
    changes = {}
    for item in args.set:
        field, sep, value = item.partition('=')
        if not sep:
            parser.error(f'--set takes FIELD=VALUE, got {item!r}')
        changes[field] = yaml.safe_load(value)
    runs = args.runs or [args.model.parent if (args.model.parent / 'config.yaml').is_file()
                         else args.model.parent.parent]
    out = Path('policies') / args.name
    out.mkdir(parents=True, exist_ok=True)
    stats = Path(str(args.model.with_suffix('')) + '_vecnormalize.pkl')
    shutil.copy(args.model, out / 'model.zip')
    shutil.copy(stats, out / 'model_vecnormalize.pkl')
    run_config = yaml.safe_load((runs[-1] / 'config.yaml').read_text())
    run_config['sim'] = {**run_config.get('sim', {}), **changes}
    (out / 'config.yaml').write_text(yaml.safe_dump(run_config, sort_keys=False))
    controller = PolicyController(out / 'model.zip')
    config = controller.sim_config
    # The simulator config of the policy's last curriculum stage, for the twin's nodes (their
    # `config` parameter).
    (out / 'sim.yaml').write_text(yaml.safe_dump(to_mapping(config), sort_keys=False))
    start = time.perf_counter()
    results = evaluate(controller, list(TRAINING), args.episodes_train, args.seed, config,
                       progress=True)
    results |= evaluate(controller, list(UNSEEN), args.episodes_unseen, args.seed, config,
                        progress=True)
    eval_s = time.perf_counter() - start
    write_report(results, out / 'evaluation', args.name, config)
    (out / 'evaluation' / 'results.md').write_text(results_table(results, args.name) + '\n')
    metadata = [json.loads((r / 'metadata.json').read_text()) for r in runs]
    steps = controller.model.num_timesteps  # env steps: decisions of decision_interval steps
    interval = config.decision_interval
    trained = (f'{steps:,} environment steps' if interval == 1 else
               f'{steps:,} decisions of {interval} steps ({steps * interval:,} simulator steps)')
    wall = lineage_wall_time(runs, metadata, steps) + 3600 * args.prior_hours
    everything = sum(m['wall_time_s'] for m in metadata) + 3600 * args.prior_hours
    history = f'\n  {args.history}' if args.history else ''
    if changes:
        history += ('\n- flies with, unlike its training (`config.yaml` has it under `sim`): '
                    + ', '.join(f'`{k}: {v}`' for k, v in changes.items()))
    plot_curve(runs, out / 'training_curve.png', steps,
               'environment steps' if interval == 1 else f'decisions ({interval} steps each)')
    machine = metadata[-1]['machine']
    fly = 'default' if args.name == 'default' else f'policies/{args.name}/model.zip'
    card = f"""# Policy `{args.name}`

- preset: `{metadata[-1]['preset']}` (config: `config.yaml`), seed {metadata[-1]['seed']}
- training: {trained} in {wall / 3600:.2f} h wall time along the lineage
  ({', '.join(str(r) for r in runs)}, each cut where the next branched off it and the last
  at the shipped step; the runs in full: {everything / 3600:.2f} h; git
  {metadata[-1]['git_commit']}){history}
- hardware: {machine['cpus']} CPU cores ({machine['processor']}), torch {machine['torch']},
  no GPU
- files: `model.zip` (SB3 PPO), `model_vecnormalize.pkl` (observation statistics),
  `config.yaml` (the training run's TrainConfig), `sim.yaml` (the SimConfig it flies with,
  for the twin: `twin --controller {fly} --config policies/{args.name}/sim.yaml`)

## Evaluation ({args.episodes_train} episodes per training scenario, {args.episodes_unseen}
per unseen one, seed {args.seed}; {eval_s:.0f} s)

{results_table(results, args.name)}

Figures: `evaluation/ape.png`, `evaluation/trajectories_<scenario>.png`.

## Training curve

![training curve](training_curve.png)
"""
    (out / 'MODEL_CARD.md').write_text(card)
    print(card)


if __name__ == '__main__':
    main()
