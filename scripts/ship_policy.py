#!/usr/bin/env python3
"""Ship a trained policy: copy it into policies/<name>, evaluate it like the thesis, and write
its model card, ``README.md`` in the Hugging Face format for SB3 models (front matter with
``library_name``, tags and a model-index of the evaluation; what it is, how to fly it, how to
train it again, provenance, training, evaluation, limits, the training curve).

    python scripts/ship_policy.py runs/fast/model.zip --name default [--runs runs/a runs/b]
        [--episodes-train 100 --episodes-unseen 50] [--preset fast.yaml]

``--runs`` lists the run folders whose TensorBoard logs and metadata make up the training
(a run resumed into a new folder has two); by default the model's own run folder. Where
earlier runs of a lineage are no longer on disk, ``--prior-hours`` adds their wall time and
``--history`` says in the card's provenance paragraph what they were. ``--preset`` names the
preset file (under ``ros_ws/src/quad_train/quad_train/presets/``) that trains the policy again
in one run; by default ``<run config name>.yaml`` where that file exists. ``--about`` replaces
the card's generated first paragraph and ``--limit`` (repeatable) adds a line to its limits.
``--set FIELD=VALUE`` (SimConfig fields, YAML values) ships a policy to fly with a setting its
training did not have, e.g. ``--set course_blend_speed=2.0``: the shipped ``config.yaml`` and
``sim.yaml`` carry it, and the card says so. ``--profiles`` names the worlds of the evaluation
(default ``ideal realistic``; the first writes ``evaluation/``, each other one
``evaluation/<profile>/``); ``--robustness`` adds the wind and LIDAR-noise curves of the policy
and the baseline (``quad_train robustness``, ``evaluation/robustness/``).

What the card says of the training (the runs, their wall time, seed, commits and machine) and
how it was shipped (its ``--set`` settings, history, limits, worlds) is kept in the policy
folder as ``provenance.json``, so a shipped policy can be shipped again once its run folders
are gone:

    python scripts/ship_policy.py policies/default/model.zip --name default [--set ...]

keeps its training record and curve, the recorded settings with any new ``--set`` over them,
and evaluates it anew.
"""

from __future__ import annotations

import argparse
import json
import shlex
import shutil
import time
from pathlib import Path

import matplotlib

matplotlib.use('Agg')

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import yaml  # noqa: E402

from quad_policy import PolicyController  # noqa: E402
from quad_policy.files import normalization_beside  # noqa: E402
from quad_sim.core.config import SimConfig  # noqa: E402
from quad_sim.core.config import from_mapping  # noqa: E402
from quad_sim.core.config import to_mapping  # noqa: E402
from quad_sim.core.world.scenarios import TRAINING  # noqa: E402
from quad_sim.core.world.scenarios import UNSEEN  # noqa: E402
from quad_train.cli import add_ray_arguments  # noqa: E402
from quad_train.cli import runner  # noqa: E402
from quad_train.config import TrainConfig  # noqa: E402
from quad_train.evaluate import evaluate  # noqa: E402
from quad_train.evaluate import results_table  # noqa: E402
from quad_train.evaluate import write_report  # noqa: E402
from quad_train.robustness import robustness  # noqa: E402
from quad_train.robustness import table as robustness_table  # noqa: E402
from quad_train.robustness import write as write_robustness  # noqa: E402

# The preset files, relative to the repository root (where this script runs: it writes
# policies/<name>), as the card names them.
PRESETS = Path('ros_ws/src/quad_train/quad_train/presets')
PROVENANCE = 'provenance.json'  # the record of a shipped policy's training, in its folder
TAGS = ('reinforcement-learning', 'stable-baselines3', 'deep-reinforcement-learning',
        'quadcopter', 'path-following', 'collision-avoidance', 'ros2')
# (results.json key, the metric's name on the card, digits kept)
CARD_METRICS = (('failure_rate', 'failure rate', 4), ('collision_rate', 'collision rate', 4),
                ('median_ape_m', 'median APE (m)', 2), ('success_rate', 'success rate', 4))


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


def flow(value) -> str:
    """A YAML value on one line, in flow style."""
    return yaml.safe_dump(value, default_flow_style=True, width=1000).removesuffix('...\n').strip()


def reshipped(args: argparse.Namespace, parser: argparse.ArgumentParser,
              changes: dict) -> tuple[dict, dict]:
    """For a shipped policy shipped again: what its record says it was shipped with, where the
    command line does not say otherwise (``args`` filled in), and the flight settings its
    training did not have, those of the record with ``changes`` over them; and the record."""
    record = json.loads((args.model.parent / PROVENANCE).read_text())
    if args.prior_hours:
        parser.error(f'--prior-hours: {args.model.parent} keeps the record of its training '
                     f'({PROVENANCE})')
    steps = PolicyController(args.model, normalization_beside(args.model)).model.num_timesteps
    if record.get('steps', steps) != steps:
        parser.error(f'{args.model} has {steps:,} steps, but {PROVENANCE} beside it records '
                     f"{record['steps']:,}: ship a new model from its run folder (--runs)")
    args.history = args.history or record.get('history', '')
    args.limit = args.limit or record.get('limits', [])
    args.profiles = args.profiles or record.get('profiles')
    args.robustness = args.robustness or record.get('robustness', False)
    return merged(record.get('flown', {}), changes), record


def training_record(runs: list[Path], shipped: int, prior_hours: float) -> dict:
    """What the card says of the training, from the runs' metadata and TensorBoard logs (the
    wall time along the lineage up to the ``shipped`` step)."""
    metadata = [json.loads((r / 'metadata.json').read_text()) for r in runs]
    return {
        'runs': [str(r) for r in runs],
        'prior_hours': prior_hours,
        'seed': metadata[-1]['seed'],
        'wall_time_s': lineage_wall_time(runs, metadata, shipped) + 3600 * prior_hours,
        'runs_wall_time_s': sum(m['wall_time_s'] for m in metadata) + 3600 * prior_hours,
        'machine': metadata[-1]['machine'],
        'git_commit_at_start': metadata[0].get('git_commit_at_start'),
        'git_commit': metadata[-1]['git_commit'],
        'resumed_from': metadata[0].get('resumed_from'),
    }


def copy_policy(model: Path, out: Path, curve: Path | None) -> None:
    """The model, its normalisation and (``curve``: a shipped policy shipped again) its
    training curve into ``out``, where they are not there already."""
    for source, name in ((model, 'model.zip'),
                         (normalization_beside(model), 'model_vecnormalize.pkl'),
                         *([(curve, 'training_curve.png')] if curve else [])):
        if not (out / name).exists() or not (out / name).samefile(source):
            shutil.copy(source, out / name)


def read_training(runs: list[Path], shipped: dict | None, steps: int, prior_hours: float,
                  out: Path, interval: int) -> dict:
    """The training record: a shipped policy's own (``shipped``), else the runs' (their
    training curve drawn into ``out``)."""
    if shipped is not None:
        return shipped
    plot_curve(runs, out / 'training_curve.png', steps,
               'environment steps' if interval == 1 else f'decisions ({interval} steps each)')
    return training_record(runs, steps, prior_hours)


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


def front_matter(name: str, metrics: dict[str, dict]) -> str:
    """The Hugging Face card's YAML header: the library, tags and a model-index with one result
    per evaluated scenario and world (``metrics`` by the dataset's name, as
    ``evaluation/results.json`` has them, the APE to the centimetre as in the table), in flow
    style to keep the card short."""

    def metric(m: dict, key: str, label: str, digits: int) -> str:
        value = float(m[key])
        shown = '.nan' if np.isnan(value) else round(value, digits)
        return f'{{type: {key}, value: {shown}, name: {label}}}'

    lines = ['---', 'library_name: stable-baselines3', f'tags: [{", ".join(TAGS)}]',
             'model-index:', f'- name: ppo-quadcopter-{name}', '  results:']
    for dataset, m in metrics.items():
        shown = [metric(m, *spec) for spec in CARD_METRICS]
        lines += ['  - task: {type: reinforcement-learning, name: reinforcement-learning}',
                  f'    dataset: {{name: {dataset}, type: {dataset.split()[0]}}}',
                  f'    metrics: [{", ".join(shown[:2])},',
                  f'      {", ".join(shown[2:])}]']
    return '\n'.join(lines + ['---'])


def merged(base: dict, changes: dict) -> dict:
    """``base`` with ``changes``, nested mappings merged rather than replaced (``--set
    prevention={stop_distance: 1.5}`` keeps the rest of the prevention section)."""
    out = dict(base)
    for key, value in changes.items():
        out[key] = (merged(out[key], value) if isinstance(value, dict)
                    and isinstance(out.get(key), dict) else value)
    return out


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
                        help="the card's provenance: what the lineage's runs were")
    parser.add_argument('--preset', default=None,
                        help=f'the preset file under {PRESETS} that trains it again '
                             "(default: <the run config's name>.yaml, where it exists)")
    parser.add_argument('--about', default='',
                        help="the card's first paragraph (default: one made from the config)")
    parser.add_argument('--limit', action='append', default=[],
                        help='a line for the limits section of the card (repeatable)')
    parser.add_argument('--set', nargs='+', action='extend', default=[],
                        metavar='FIELD=VALUE',
                        help='SimConfig fields to fly with that the training did not have')
    parser.add_argument('--profiles', nargs='+', default=None,
                        help='the worlds to evaluate in (default: ideal realistic)')
    parser.add_argument('--robustness', action='store_true',
                        help='add the robustness curves (policy and baseline, 3d-obstacles, '
                             '--episodes-unseen per level)')
    add_ray_arguments(parser)
    args = parser.parse_args()
    if args.preset is not None and not (PRESETS / args.preset).is_file():
        parser.error(f'--preset: no file {PRESETS / args.preset}')
    changes = {}
    for item in args.set:
        field, sep, value = item.partition('=')
        if not sep:
            parser.error(f'--set takes FIELD=VALUE, got {item!r}')
        changes[field] = yaml.safe_load(value)
    # A shipped policy again (its folder has the record of its training), or a run's model.
    shipped_record = None
    if args.runs is None and (args.model.parent / PROVENANCE).is_file():
        changes, shipped_record = reshipped(args, parser, changes)
    args.profiles = args.profiles or ['ideal', 'realistic']
    runs = args.runs or [args.model.parent if (args.model.parent / 'config.yaml').is_file()
                         else args.model.parent.parent]
    out = Path('policies') / args.name
    out.mkdir(parents=True, exist_ok=True)
    shutil.rmtree(out / 'evaluation', ignore_errors=True)  # all of it is measured again
    copy_policy(args.model, out,
                runs[-1] / 'training_curve.png' if shipped_record is not None else None)
    run_config = yaml.safe_load((runs[-1] / 'config.yaml').read_text())
    run_config['sim'] = merged(run_config.get('sim', {}), changes)
    (out / 'config.yaml').write_text(yaml.safe_dump(run_config, sort_keys=False))
    controller = PolicyController(out / 'model.zip', out / 'model_vecnormalize.pkl')
    # Its flight config: that of the curriculum stage it stopped in, with the --set changes.
    flight = TrainConfig.load(runs[-1] / 'config.yaml').flight_config(
        controller.model.num_timesteps)
    config = from_mapping(SimConfig, merged(to_mapping(flight), changes), '--set')
    (out / 'sim.yaml').write_text(yaml.safe_dump(to_mapping(config), sort_keys=False))
    start = time.perf_counter()
    per_world, metrics = {}, {}
    with runner(args) as fly:  # here, or sharded on Ray with --ray
        for k, profile in enumerate(args.profiles):
            world = config.with_profile(profile)
            print(f'evaluating in the {profile} world', flush=True)
            results = evaluate(str(out), list(TRAINING), args.episodes_train, args.seed, world,
                               progress=True, runner=fly)
            results |= evaluate(str(out), list(UNSEEN), args.episodes_unseen, args.seed,
                                world, progress=True, runner=fly)
            folder = out / 'evaluation' / ('' if k == 0 else profile)
            write_report(results, folder, args.name, world)
            per_world[profile] = results
            metrics |= {(n if k == 0 else f'{n} ({profile})'): r.metrics
                        for n, r in results.items()}
        eval_s = time.perf_counter() - start
        points = None
        if args.robustness:
            print('robustness curves', flush=True)
            points = robustness(['baseline', str(out)], ['3d-obstacles'], args.episodes_unseen,
                                args.seed, runner=fly)
    curves = ''
    if points is not None:
        write_robustness(points, out / 'evaluation' / 'robustness',
                         f'3d-obstacles, {args.episodes_unseen} episodes per level, realistic '
                         f'world (seed {args.seed})')
        curves = f"""
### Robustness (`evaluation/robustness/`)

3d-obstacles, {args.episodes_unseen} episodes per level, seed {args.seed}: the realistic world
with its mean wind fixed at each speed (turbulence following it), or its LIDAR σ set; 95 %
Wilson intervals on the rates. `quad_train robustness --controller baseline {out}` again.

![robustness](evaluation/robustness/robustness.png)

{robustness_table(points)}
"""
    steps = controller.model.num_timesteps  # env steps: decisions of decision_interval steps
    interval = config.decision_interval
    trained = (f'{steps:,} environment steps' if interval == 1 else
               f'{steps:,} decisions of {interval} steps ({steps * interval:,} simulator steps)')
    record = read_training(runs, shipped_record, steps, args.prior_hours, out, interval)
    record |= {'steps': steps, 'flown': changes, 'history': args.history,
               'limits': args.limit, 'profiles': args.profiles, 'robustness': args.robustness}
    (out / PROVENANCE).write_text(json.dumps(record, indent=2, ensure_ascii=False) + '\n')
    runs, prior_hours = record['runs'], record['prior_hours']
    wall, everything = record['wall_time_s'], record['runs_wall_time_s']
    machine = record['machine']
    fly = 'default' if args.name == 'default' else f'policies/{args.name}'
    unit = 'steps' if interval == 1 else 'decisions'
    flown = ', '.join(f'`{k}: {flow(v)}`' for k, v in changes.items())
    preset = args.preset or f"{run_config['name']}.yaml"
    has_preset = (PRESETS / preset).is_file()
    # the curriculum that trains it again: the preset file's, else the run's own
    plan = yaml.safe_load((PRESETS / preset).read_text()) if has_preset else run_config
    total = sum(stage['steps'] for stage in plan['stages'])
    seed = record['seed']
    if has_preset:
        other_seed = f' --seed {seed}' if seed != plan.get('seed', 0) else ''
        retrain = (f'```\nquad_train train --preset {Path(preset).stem}{other_seed}\n```\n\n'
                   f'trains it from the preset file `{PRESETS / preset}` ({total:,} {unit} in '
                   f'{len(plan["stages"])} stage(s), seed {seed}).')
    else:
        retrain = (f'```\nquad_train train --preset policies/{args.name}/config.yaml\n```\n\n'
                   f"trains its run's own TrainConfig: no preset file under `{PRESETS}` has "
                   f'it (the run\'s config is named `{run_config["name"]}`)'
                   + ('; its `sim` has the flight settings added at shipping, so this trains '
                      'with them.' if changes else '.'))
    if changes:
        retrain += (f' The shipped policy flies with {flown}, which its training did not '
                    'have: ship a retrained one with `python scripts/ship_policy.py '
                    f'<run>/model.zip --name {args.name} '
                    + (f'--preset {preset} ' if has_preset else '')
                    + ' '.join(f'--set {shlex.quote(f"{k}={flow(v)}")}'
                               for k, v in changes.items()) + '`.')
    source = 'the preset' if has_preset else 'its config'
    if len(runs) > 1 or prior_hours:
        chain = ' → '.join(f'`{r}`' for r in runs)
        provenance = (f'The shipped weights are the {steps:,}-{unit[:-1]} checkpoint of a lineage'
                      ' of runs, each resumed from a checkpoint of the one before, not of one'
                      f' run of {source}: {chain}'
                      + (f', after earlier runs no longer on disk ({prior_hours:.2f} h)'
                         if prior_hours else '') + '.')
    else:
        resumed = record['resumed_from']
        provenance = (f'One run of {source} (`{runs[0]}`), shipped at {steps:,} {unit}'
                      + (f' of its {total:,}' if steps < total else '')
                      + (f', resumed once, from its checkpoint `{Path(resumed).name}`'
                         if resumed else '') + '.')
    if len(runs) > 1 or prior_hours:
        wall_time = (f'{wall / 3600:.2f} h wall time along the lineage (each run cut where the '
                     'next branched off it, the last at the shipped step; the runs in full: '
                     f'{everything / 3600:.2f} h)')
    else:
        wall_time = f'{wall / 3600:.2f} h wall time'
    first, last = record['git_commit_at_start'], record['git_commit']
    commits = f'{first} (resumed at {last})' if first and first != last else str(last)
    if args.history:
        provenance += f' {args.history}'
    if changes:
        provenance += (f' It flies with {flown}, which its training did not have '
                       '(`config.yaml` has it under `sim`, `sim.yaml` too).')
    policy = run_config.get('policy', {})
    edges = np.cumsum([stage['steps'] for stage in run_config['stages']])
    at = int(np.searchsorted(edges, max(steps - 1, 0), side='right'))
    last = run_config['stages'][min(at, len(edges) - 1)]  # the stage of its last step
    about = args.about or (
        f'A Stable-Baselines3 PPO policy for the quadcopter of this digital twin: it follows a '
        f'3D path and avoids spheres with `{config.action}` actions, '
        + ('one every simulator step' if interval == 1 else
           f'each held for {interval} simulator steps') + ', observing its path errors and a '
        f'LIDAR closeness grid ({policy.get("extractor", "?")} extractor, heads '
        f'{policy.get("pi", "?")}). The training stage it stopped in flew '
        f'{", ".join(last["scenarios"])}.')
    failing = [f'{n} (FR {m["failure_rate"]:.2f}, CR {m["collision_rate"]:.2f})'
               for n, m in metrics.items() if m['failure_rate'] >= 0.1]
    limits = ([f'- It fails at least a tenth of the episodes of: {", ".join(failing)}.']
              if failing else [])
    if steps < total:
        limits.append(f"- Trained {steps:,} of its preset's {total:,} {unit}.")
    limits += [f'- {line}' for line in args.limit]
    limits.append(f'- Flown in simulation only (the `{config.model}` model).')
    limits_text = '\n'.join(limits)
    tables = ''.join(f'\n### The {profile} world\n\n{results_table(results, args.name)}\n'
                     for profile, results in per_world.items())
    card = f"""{front_matter(args.name, metrics)}

# PPO quadcopter policy `{args.name}`

{about}

## How to fly it

The folder carries `model.zip` (SB3 PPO), `model_vecnormalize.pkl`, the run's `config.yaml`
and its flight config `sim.yaml`; the controller is all a tool needs:

```
quad_train evaluate --controller {fly} --scenario all --episodes 50 --seed 0
twin --controller {fly}
```

## How to train it again

{retrain}

**Provenance.** {provenance}

**Training.** {trained}, seed {seed}; {wall_time}; git {commits}, on {machine['cpus']} CPU
cores ({machine['processor']}), torch {machine['torch']}, no GPU.

## Evaluation

{args.episodes_train} episodes per training scenario, {args.episodes_unseen} per unseen one,
seed {args.seed}, in each world ({eval_s:.0f} s in all); "paper" is the thesis's PPO agent
(measured in the ideal world). Collision prevention works from the LIDAR's returns. Figures:
`evaluation/[<profile>/]ape.png`, `evaluation/[<profile>/]trajectories_<scenario>.png`.
{tables}{curves}
## Limits

{limits_text}

## Training curve

![training curve](training_curve.png)
"""
    (out / 'README.md').write_text(card)
    print(card)


if __name__ == '__main__':
    main()
