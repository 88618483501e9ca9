"""Training sweeps on Ray Tune: many training runs of one preset, each with some of its fields
varied, judged by an evaluation at every checkpoint, so that a scheduler (ASHA) can stop the
poor ones early. A sweep is a YAML file (docs/cluster.md)::

    preset: fast                  # the base: a preset's name or a TrainConfig YAML file
    search: grid                  # grid: every combination of the lists; random: draws
    samples: 1                    # grid: repeats of the grid; random: trials drawn
    space:                        # TrainConfig fields by dotted path (stages.0.steps too)
      seed: [0, 1]
      sim.disturbances: [ideal, realistic]
      # ppo.learning_rate: {loguniform: [1.0e-4, 1.0e-3]}   # with search: random
    metric: {name: success_rate, scenarios: [3d-obstacles], episodes: 20}
    scheduler: {name: asha, grace_period: 2000000}

Every trial is an ordinary run folder ``OUT/<trial>`` (config, checkpoints, TensorBoard, and
``evaluations.jsonl``, the metric at each checkpoint), so any trial can be resumed, evaluated or
shipped with the other tools. The sweep writes ``sweep.md``, ``sweep.csv`` and ``sweep.png``
(the metric against steps per trial); run again on the same OUT, an interrupted sweep goes on
where it stopped, each unfinished trial from its last checkpoint.
"""

from __future__ import annotations

import copy
import csv
import json
import math
import sys
from dataclasses import dataclass
from dataclasses import field
from pathlib import Path
from typing import Any
from typing import Literal

from quad_sim.core.config import from_mapping
from quad_sim.core.config import load_yaml
from quad_sim.core.world.disturbances import Disturbances
from quad_sim.core.world.disturbances import load_profile
from quad_sim.core.world.scenarios import get_scenario
from quad_train.config import TrainConfig

METRICS = {'success_rate': 'max', 'mean_progress': 'max', 'failure_rate': 'min',
           'collision_rate': 'min', 'median_ape_m': 'min'}
"""What an evaluation measures, with the direction that is better."""
DISTRIBUTIONS = ('uniform', 'loguniform', 'randint', 'choice')
"""The random search's ways to draw a field: ``{uniform: [low, high]}`` and so on."""


@dataclass(frozen=True)
class Metric:
    """What judges a trial: an evaluation of each checkpoint, the mean of ``name`` over the
    scenarios."""

    name: str = 'success_rate'
    """One of :data:`METRICS`."""
    scenarios: tuple[str, ...] = ('3d-obstacles',)
    episodes: int = 20
    """Episodes per scenario (episode k seeded ``seed + k``)."""
    seed: int = 0
    profile: str | None = None
    """The world to evaluate in (default: the trial's own training world)."""
    mode: Literal['max', 'min'] | None = None
    """Better is ``max`` or ``min`` (default: the metric's own direction)."""

    def __post_init__(self) -> None:
        if self.name not in METRICS:
            raise ValueError(f'metric {self.name!r}: no evaluation produces it; an evaluation '
                             f'gives {sorted(METRICS)}')
        if self.episodes < 1 or not self.scenarios:
            raise ValueError('metric: episodes must be >= 1 and scenarios non-empty')
        for scenario in self.scenarios:
            get_scenario(scenario)
        if self.profile is not None:
            load_profile(self.profile)

    @property
    def better(self) -> str:
        return self.mode or METRICS[self.name]

    def measure(self, model: Path, world: Disturbances) -> dict[str, float]:
        """The metric of a model (and its value per scenario, ``<scenario>/<name>``)."""
        from quad_sim.controllers import flight_config_file
        from quad_sim.core.config import SimConfig
        from quad_train.evaluate import evaluate

        config = SimConfig.from_yaml(flight_config_file(model)).with_profile(world)
        results = evaluate(str(model), list(self.scenarios), self.episodes, self.seed, config)
        values = {f'{name}/{self.name}': float(r.metrics[self.name])
                  for name, r in results.items()}
        return {self.name: sum(values.values()) / len(values), **values}


@dataclass(frozen=True)
class Scheduler:
    """When a trial stops: ``fifo`` runs every trial to its end; ``asha`` (asynchronous
    successive halving) stops those whose metric trails the others' at the same step."""

    name: Literal['fifo', 'asha'] = 'fifo'
    grace_period: int | None = None
    """Steps every trial trains before ASHA may stop it (default: its first evaluation)."""
    reduction_factor: float = 3.0
    """ASHA keeps the best 1 / reduction_factor of the trials at each rung."""

    def __post_init__(self) -> None:
        if self.grace_period is not None and self.grace_period < 1:
            raise ValueError(f'scheduler: grace_period must be >= 1 step, got '
                             f'{self.grace_period}')
        if not self.reduction_factor > 1:
            raise ValueError(f'scheduler: reduction_factor must be > 1, got '
                             f'{self.reduction_factor}')


@dataclass(frozen=True)
class Sweep:
    preset: str
    """The base run: a preset's name or a TrainConfig YAML file (relative to the sweep file)."""
    space: dict[str, Any] = field(default_factory=dict)
    """Dotted TrainConfig field paths to a list of values (or, for ``random``, a
    distribution of :data:`DISTRIBUTIONS`)."""
    metric: Metric = Metric()
    search: Literal['grid', 'random'] = 'grid'
    samples: int = 1
    scheduler: Scheduler = Scheduler()
    cpus_per_trial: float = 1.0
    """Ray CPUs a trial holds (a training steps its vehicles and PPO on one core)."""
    max_concurrent: int | None = None
    """Trials at once (default: as many as the cluster's CPUs hold)."""

    @classmethod
    def load(cls, file: str | Path) -> Sweep:
        """A sweep file, checked: a field it varies that the preset lacks, an empty space or a
        metric no evaluation gives fails here, before any trial starts."""
        file = Path(file)
        data = load_yaml(file)

        def beside(name: Any) -> Any:  # a file named relative to the sweep file
            if isinstance(name, str) and Path(name).suffix:
                return str((file.parent / name).resolve())
            return name

        data['preset'] = beside(data.get('preset'))
        metric = data.get('metric')
        if isinstance(metric, dict):
            metric = {**metric, 'profile': beside(metric.get('profile'))}
            if isinstance(metric.get('scenarios'), list):
                metric['scenarios'] = [beside(s) for s in metric['scenarios']]
            data['metric'] = metric
        sweep = from_mapping(cls, data, str(file))
        sweep.check(str(file))
        return sweep

    def base(self) -> dict[str, Any]:
        return TrainConfig.load(self.preset).to_dict()

    def check(self, where: str) -> None:
        if not self.space:
            raise ValueError(f'{where}: the search space is empty: give the fields to vary, '
                             'e.g. space: {seed: [0, 1]}')
        if self.samples < 1 or self.cpus_per_trial <= 0:
            raise ValueError(f'{where}: samples must be >= 1 and cpus_per_trial > 0')
        base = self.base()
        for path, values in self.space.items():
            for value in self._extremes(path, values, where):
                trial_config(base, {path: value}, f'{where}: space {path} = {value!r}')

    def _extremes(self, path: str, values: Any, where: str) -> list[Any]:
        """The values of a field that the check builds a config with."""
        if isinstance(values, list):
            if not values:
                raise ValueError(f'{where}: space {path} has no values')
            return values
        if isinstance(values, dict) and len(values) == 1 and next(iter(values)) in DISTRIBUTIONS:
            if self.search == 'grid':
                raise ValueError(f'{where}: space {path}: a distribution {values} needs '
                                 'search: random (a grid takes lists of values)')
            kind, args = next(iter(values.items()))
            if kind == 'choice':
                if not (isinstance(args, list) and args):
                    raise ValueError(f'{where}: space {path}: choice takes a list of values')
                return list(args)
            if not (isinstance(args, list) and len(args) == 2 and args[0] < args[1]):
                raise ValueError(f'{where}: space {path}: {kind} takes [low, high], low < high')
            if kind == 'loguniform' and not args[0] > 0:
                raise ValueError(f'{where}: space {path}: loguniform needs low > 0')
            return [args[0], args[1] - 1] if kind == 'randint' else list(args)
        raise ValueError(f'{where}: space {path}: give a list of values or one of '
                         f'{{{", ".join(DISTRIBUTIONS)}: ...}}, got {values!r}')

    def param_space(self) -> dict[str, Any]:
        from ray import tune

        def domain(values: Any) -> Any:
            if isinstance(values, list):
                return tune.grid_search(values) if self.search == 'grid' else tune.choice(values)
            kind, args = next(iter(values.items()))
            return tune.choice(args) if kind == 'choice' else getattr(tune, kind)(*args)

        return {path: domain(values) for path, values in self.space.items()}


def trial_config(base: dict[str, Any], params: dict[str, Any], where: str) -> TrainConfig:
    """The base run's config with the trial's fields set."""
    data = copy.deepcopy(base)
    for path, value in params.items():
        node, parts = data, path.split('.')
        for part in parts[:-1]:
            try:
                node = node[int(part)] if isinstance(node, list) else node[part]
            except (KeyError, IndexError, ValueError, TypeError):
                known = (f'0 to {len(node) - 1}' if isinstance(node, list)
                         else sorted(node) if isinstance(node, dict) else 'none')
                raise ValueError(f'{where}: no field {path!r}: {part!r} is not one of '
                                 f'{known}') from None
        if isinstance(node, list):
            raise ValueError(f'{where}: {path!r} names an item of a list, not a field')
        if not isinstance(node, dict):
            raise ValueError(f'{where}: no field {path!r}: {parts[-2]!r} has no fields')
        node[parts[-1]] = value
    return from_mapping(TrainConfig, data, where)


def checkpoint_steps(file: Path) -> int:
    """The steps of a checkpoint ``step_N.zip``."""
    return int(file.stem.removeprefix('step_'))


def latest_checkpoint(run: Path) -> Path | None:
    files = sorted((run / 'checkpoints').glob('step_*.zip'), key=checkpoint_steps)
    return files[-1] if files else None


def read_evaluations(run: Path) -> list[dict[str, Any]]:
    file = run / 'evaluations.jsonl'
    if not file.is_file():
        return []
    return [json.loads(line) for line in file.read_text().splitlines() if line.strip()]


def _trial(params: dict[str, Any], sweep: Sweep, base: dict[str, Any], out: Path) -> None:
    """One trial, in a Tune worker: a run folder trained (or resumed from its last
    checkpoint) with the metric measured and reported at every checkpoint. ``base`` is the
    base run's config as the driver read it."""
    from ray import tune

    from quad_train.train import train

    config = trial_config(base, params, 'trial')
    run = out / tune.get_context().get_trial_name()
    run.mkdir(parents=True, exist_ok=True)
    world = (config.sim.disturbances if sweep.metric.profile is None
             else load_profile(sweep.metric.profile))
    done = {r['steps'] for r in read_evaluations(run)}

    def on_checkpoint(model: Path, steps: int) -> None:
        record = {'steps': int(steps), **sweep.metric.measure(model, world)}
        with (run / 'evaluations.jsonl').open('a') as f:
            f.write(json.dumps(record) + '\n')
        done.add(record['steps'])
        tune.report(record)

    resume = latest_checkpoint(run)
    if resume is not None and checkpoint_steps(resume) not in done:
        on_checkpoint(resume, checkpoint_steps(resume))  # stopped before it was evaluated
    final = run / 'model.zip'
    if not final.is_file():
        final = train(config, run, resume, progress=False, on_checkpoint=on_checkpoint)
    steps = json.loads((run / 'metadata.json').read_text())['steps']
    if steps not in done:
        on_checkpoint(final, steps)


def run_sweep(sweep: Sweep, source: Path, out: Path, address: str | None = None,
              progress: bool = True) -> list[Path]:
    """Run (or go on with) the sweep into ``out``; returns the table and figure files."""
    out = out.resolve()
    copy_of = out / 'sweep.yaml'
    if copy_of.is_file() and load_yaml(copy_of) != load_yaml(source):
        raise ValueError(f'{out} holds another sweep ({copy_of} differs from {source}): give '
                         'a new --out, or the same sweep file to go on with it')
    from quad_train.cluster import connected

    base = sweep.base()  # read once, here: the trials and the table get its values
    with connected(address):
        from ray import tune

        out.mkdir(parents=True, exist_ok=True)
        copy_of.write_text(source.read_text())
        trainable = tune.with_resources(
            tune.with_parameters(_trial, sweep=sweep, base=base, out=out),
            {'cpu': sweep.cpus_per_trial})
        state = out / 'tune'
        if tune.Tuner.can_restore(state):
            print(f'going on with the sweep in {out}', file=sys.stderr)
            tuner = tune.Tuner.restore(str(state), trainable, resume_unfinished=True,
                                       resume_errored=True)
        else:
            tuner = tune.Tuner(trainable, param_space=sweep.param_space(),
                               tune_config=_tune_config(sweep, tune),
                               run_config=tune.RunConfig(name='tune', storage_path=str(out),
                                                         verbose=1 if progress else 0))
        grid = tuner.fit()
        rows = [_row(sweep, base, out, result) for result in grid]
    return write(sweep, rows, out)


def _tune_config(sweep: Sweep, tune) -> Any:
    from ray.tune.schedulers import ASHAScheduler
    from ray.tune.schedulers import FIFOScheduler

    metric = sweep.metric
    if sweep.scheduler.name == 'asha':
        # max_t only places the rungs: beyond the base run's length, so that ASHA stops no
        # trial for its length alone (a sweep may vary the stages' steps).
        total = 4 * TrainConfig.load(sweep.preset).total_steps
        scheduler = ASHAScheduler(time_attr='steps', max_t=total,
                                  grace_period=sweep.scheduler.grace_period or 1,
                                  reduction_factor=sweep.scheduler.reduction_factor)
    else:
        scheduler = FIFOScheduler()
    return tune.TuneConfig(
        metric=metric.name, mode=metric.better, scheduler=scheduler,
        num_samples=sweep.samples, max_concurrent_trials=sweep.max_concurrent,
        trial_name_creator=_trial_name, trial_dirname_creator=_trial_name)


def _trial_name(trial) -> str:
    return f'trial_{trial.trial_id.rsplit("_", 1)[-1]}'


def _row(sweep: Sweep, base: dict[str, Any], out: Path, result) -> dict[str, Any]:
    run = Path(result.path).name
    params = {path: result.config.get(path) for path in sweep.space}
    evaluations = read_evaluations(out / run)
    total = trial_config(base, params, run).total_steps
    steps = evaluations[-1]['steps'] if evaluations else 0
    name = sweep.metric.name
    values = [e[name] for e in evaluations if e.get(name) is not None
              and not math.isnan(e[name])]
    best = (max if sweep.metric.better == 'max' else min)(values) if values else None
    status = ('error: ' + str(result.error).splitlines()[0] if result.error
              else 'done' if steps >= total else 'stopped early')
    return {'trial': run, **params, 'status': status, 'steps': steps,
            f'{name} (last)': values[-1] if values else None, f'{name} (best)': best,
            'run folder': str(out / run)}


def write(sweep: Sweep, rows: list[dict[str, Any]], out: Path) -> list[Path]:
    """``sweep.md``, ``sweep.csv`` and ``sweep.png``."""
    from quad_sim import plots

    rows = sorted(rows, key=lambda r: r['trial'])
    files = [out / 'sweep.md', out / 'sweep.csv', out / 'sweep.png']
    with files[1].open('w', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)

    def cell(value: Any) -> str:
        return '–' if value is None else f'{value:.3g}' if isinstance(value, float) else str(value)

    header = [k for k in rows[0] if k != 'run folder']
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    lines += ['| ' + ' | '.join(cell(r[k]) for k in header) + ' |' for r in rows]
    m = sweep.metric
    files[0].write_text(
        f'# Sweep of {Path(sweep.preset).stem}: {m.name} on {", ".join(m.scenarios)} '
        f'({m.episodes} episodes each, {m.better} is better)\n\n' + '\n'.join(lines) + '\n')
    fig, ax = plots.plt.subplots(figsize=(8, 4.5))
    for r in rows:
        evaluations = read_evaluations(Path(r['run folder']))
        ax.plot([e['steps'] for e in evaluations], [e[m.name] for e in evaluations],
                marker='o', label=f"{r['trial']} ({r['status']})")
    ax.set_xlabel('training steps')
    ax.set_ylabel(f'{m.name} ({", ".join(m.scenarios)})')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    plots.save(fig, files[2])
    return files

