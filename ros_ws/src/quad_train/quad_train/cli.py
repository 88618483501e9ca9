"""Command line: ``quad_train evaluate ...`` (also ``python -m quad_train``)."""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Sequence
from contextlib import contextmanager

from quad_sim.core.config import SimConfig
from quad_train.config import PRESET_DIR


@contextmanager
def runner(args: argparse.Namespace):
    """Where the episodes fly: here, or sharded on Ray (``--ray [ADDRESS]``, see
    :func:`add_ray_arguments`)."""
    from quad_train.evaluate import fly_here

    if args.ray is None:
        if args.workers is not None:
            raise ValueError('--workers sizes the local Ray of --ray: give --ray too')
        yield fly_here
        return
    from quad_train.cluster import connected
    from quad_train.cluster import ray_runner

    with connected(args.ray or None, args.workers) as ray:
        yield ray_runner(ray)


def _evaluate(args: argparse.Namespace) -> int:
    from quad_sim.controllers import load_controller
    from quad_train.evaluate import evaluate
    from quad_train.evaluate import resolve_scenarios
    from quad_train.evaluate import results_table

    # A policy flies its own flight config unless one is given (and checked against it).
    _, config = load_controller(
        args.controller, SimConfig.from_yaml(args.config) if args.config else None)
    if args.profile:
        config = config.with_profile(args.profile)
    scenarios = resolve_scenarios(args.scenario)  # a bad name fails before Ray starts
    start = time.perf_counter()
    with runner(args) as fly:
        results = evaluate(args.controller, scenarios, args.episodes, args.seed, config,
                           args.out, progress=not args.quiet, label=args.controller,
                           runner=fly)
    print(results_table(results, args.controller))
    print(f'\n{sum(r.metrics["episodes"] for r in results.values())} episodes in '
          f'{time.perf_counter() - start:.1f} s; results and figures in {args.out}')
    return 0


def _train(args: argparse.Namespace) -> int:
    from pathlib import Path

    from quad_train.config import TrainConfig
    from quad_train.train import train

    if args.resume and args.preset is None:
        resume = Path(args.resume).resolve()  # a run's model.zip or one of its checkpoints
        run_dir = next((f for f in (resume.parent, resume.parent.parent)
                        if (f / 'config.yaml').is_file()), resume.parent.parent)
        config = TrainConfig.load(run_dir / 'config.yaml')
        out = Path(args.out) if args.out else run_dir
    else:
        config = TrainConfig.load(args.preset or 'fast')
        out = None if args.out is None else Path(args.out)
    overrides = {k: v for k, v in (('seed', args.seed), ('n_envs', args.n_envs)) if v is not None}
    if overrides:
        config = dataclasses.replace(config, **overrides)
    if args.total_steps is not None:
        config = _truncated(config, args.total_steps)
    if out is None:
        scenario = config.stages[-1].scenarios[-1]
        stamp = time.strftime('%Y%m%d-%H%M%S')
        out = Path('runs') / f'{scenario}__{config.name}__{config.seed}__{stamp}'
    print(f'training {config.name}: {config.total_steps:,} steps in {len(config.stages)} '
          f'stage(s), {config.n_envs} envs; run folder {out}', file=sys.stderr)
    final = train(config, out, resume=args.resume, progress=not args.quiet)
    print(f'saved {final}')
    return 0


def _flight_config(args: argparse.Namespace) -> int:
    """Write the flight config of models of a run trained before 0.5.0 (which wrote none)."""
    from pathlib import Path

    import yaml

    from quad_policy import PolicyController
    from quad_policy.files import flight_config_beside
    from quad_sim.core.config import to_mapping
    from quad_train.config import TrainConfig

    for model in map(Path, args.models):
        run = next((f for f in (model.parent, model.parent.parent)
                    if (f / 'config.yaml').is_file()), None)
        if run is None:
            raise FileNotFoundError(f'no run config.yaml beside {model} or one folder up')
        steps = PolicyController(model).model.num_timesteps
        flight = TrainConfig.load(run / 'config.yaml').flight_config(steps)
        out = flight_config_beside(model)
        out.write_text(yaml.safe_dump(to_mapping(flight), sort_keys=False))
        print(f'{out}: the stage of step {steps:,} of {run / "config.yaml"}')
    return 0


def _robustness(args: argparse.Namespace) -> int:
    from pathlib import Path

    from quad_sim.controllers import flight_config_file
    from quad_sim.core.world.disturbances import load_profile
    from quad_sim.core.world.scenarios import get_scenario
    from quad_train.robustness import robustness
    from quad_train.robustness import table
    from quad_train.robustness import write

    for name in args.scenario:  # a bad name fails before Ray starts
        get_scenario(name)
    load_profile(args.profile)
    for name in args.controller:
        flight_config_file(name)
    start = time.perf_counter()
    with runner(args) as fly:
        points = robustness(args.controller, args.scenario, args.episodes, args.seed,
                            args.profile, args.winds, args.lidar_sigmas,
                            progress=not args.quiet, runner=fly)
    title = (f'{", ".join(args.scenario)}, {args.episodes} episodes per level, '
             f'{args.profile} world (seed {args.seed})')
    files = write(points, Path(args.out), title)
    print(table(points))
    print(f'\n{len(points)} levels in {time.perf_counter() - start:.0f} s; '
          f'{", ".join(str(f) for f in files)}')
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from pathlib import Path

    from quad_train.sweep import Sweep
    from quad_train.sweep import run_sweep

    sweep = Sweep.load(args.sweep)  # every error in the file before anything starts
    files = run_sweep(sweep, Path(args.sweep), Path(args.out), args.address,
                      progress=not args.quiet)
    print(files[0].read_text())
    print(f'trial table and figure: {", ".join(str(f) for f in files)}')
    return 0


def _truncated(config, total: int):
    """The curriculum cut (or the last stage stretched) to ``total`` steps."""
    stages, left = [], total
    for stage in config.stages:
        if left <= 0:
            break
        stages.append(dataclasses.replace(stage, steps=min(stage.steps, left)))
        left -= stages[-1].steps
    if left > 0:
        stages[-1] = dataclasses.replace(stages[-1], steps=stages[-1].steps + left)
    return dataclasses.replace(config, stages=tuple(stages))


def add_ray_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--ray', nargs='?', const='', default=None, metavar='ADDRESS',
                        help="shard the episodes across Ray workers: the cluster whose head is "
                             "at ADDRESS (HOST:PORT), or without one a local Ray on this "
                             "machine (needs the extra: pip install 'quad_train[ray]')")
    parser.add_argument('--workers', type=int, default=None,
                        help='CPUs of the local Ray (default: all; ignored with an ADDRESS)')


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='quad_train', description=__doc__)
    sub = parser.add_subparsers(dest='command', required=True)
    ev = sub.add_parser('evaluate', help='fly N seeded episodes per scenario and report')
    ev.add_argument('--controller', default='default',
                    help="'baseline', a shipped policy's name ('default', the shipped one and "
                         'the default), a policy folder or a .zip')
    ev.add_argument('--scenario', nargs='+', default=['3d'],
                    help="scenario names or YAML files, or 'all' (default: 3d)")
    ev.add_argument('--episodes', type=int, default=50, help='episodes per scenario')
    ev.add_argument('--seed', type=int, default=0, help='episode k uses seed + k')
    ev.add_argument('--config', default=None,
                    help="simulator config YAML (default: a policy's own flight config, the "
                         "thesis's for the baseline)")
    ev.add_argument('--profile', default=None,
                    help="the world to fly in: 'ideal', 'realistic', 'harsh' or a profile "
                         'YAML file (wind, drag, model error, sensor noise, latency; default: '
                         "the config's own, ideal for every policy's flight config)")
    ev.add_argument('--out', default='runs/evaluate', help='output folder')
    ev.add_argument('--quiet', action='store_true', help='no progress output')
    add_ray_arguments(ev)
    ev.set_defaults(func=_evaluate)
    tr = sub.add_parser('train', help='train PPO through a curriculum (checkpoints, resume)')
    presets = ', '.join(repr(p.stem) for p in sorted(PRESET_DIR.glob('*.yaml')))
    tr.add_argument('--preset', default=None,
                    help=f"a preset ({presets}; default 'fast') or a TrainConfig YAML file")
    tr.add_argument('--out', default=None,
                    help='run folder (default runs/<last scenario>__<preset>__<seed>__<time>)')
    tr.add_argument('--resume', default=None, help='a checkpoint .zip of a run to continue')
    tr.add_argument('--total-steps', type=int, default=None,
                    help='cut the curriculum to this many steps (a short run)')
    tr.add_argument('--seed', type=int, default=None, help='override the preset seed')
    tr.add_argument('--n-envs', type=int, default=None, help='override the vehicles per step')
    tr.add_argument('--quiet', action='store_true', help='no progress lines')
    tr.set_defaults(func=_train)
    ro = sub.add_parser('robustness', help='FR, CR and APE against the wind and the LIDAR '
                        'noise, with 95 % intervals (a table and a figure)')
    ro.add_argument('--controller', nargs='+', default=['baseline', 'default'],
                    help='controllers to compare (default: baseline default)')
    ro.add_argument('--scenario', nargs='+', default=['3d-obstacles'],
                    help='scenarios (default 3d-obstacles)')
    ro.add_argument('--episodes', type=int, default=50, help='episodes per level')
    ro.add_argument('--seed', type=int, default=0, help='episode k uses seed + k')
    ro.add_argument('--profile', default='realistic',
                    help='the world every level starts from (default: realistic)')
    ro.add_argument('--winds', type=float, nargs='*', default=[0.0, 2.0, 4.0, 6.0, 8.0],
                    help='mean wind speeds, m/s (default 0 2 4 6 8; none: no wind curve)')
    ro.add_argument('--lidar-sigmas', type=float, nargs='*', default=[0.0, 0.03, 0.1, 0.3],
                    help='LIDAR range sigmas, m (default 0 0.03 0.1 0.3; none: no curve)')
    ro.add_argument('--out', default='runs/robustness', help='output folder')
    ro.add_argument('--quiet', action='store_true', help='no progress output')
    add_ray_arguments(ro)
    ro.set_defaults(func=_robustness)
    sw = sub.add_parser('sweep', help='training runs of a preset with fields varied, on Ray '
                        'Tune, judged at every checkpoint (a table and a figure)')
    sw.add_argument('sweep', help='the sweep file (YAML: preset, space, metric, scheduler)')
    sw.add_argument('--out', required=True,
                    help='the sweep folder: a run folder per trial; the same folder again '
                         'goes on with an interrupted sweep')
    sw.add_argument('--address', default=None,
                    help="HOST:PORT of a Ray cluster's head (default: a local Ray on this "
                         'machine)')
    sw.add_argument('--quiet', action='store_true', help='no Tune status output')
    sw.set_defaults(func=_sweep)
    fc = sub.add_parser('flight-config', help="write a model's flight config from its run "
                        '(runs trained before 0.5.0 wrote none)')
    fc.add_argument('models', nargs='+', help='model .zip files of a run folder')
    fc.set_defaults(func=_flight_config)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if getattr(args, 'episodes', 1) < 1:
        print('error: --episodes must be >= 1', file=sys.stderr)
        return 2
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError, ConnectionError, ModuleNotFoundError) as err:
        print(f'error: {err}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
