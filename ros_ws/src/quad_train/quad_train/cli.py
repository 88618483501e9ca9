"""Command line: ``quad_train evaluate ...`` (also ``python -m quad_train``)."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

from quad_sim.core.config import SimConfig


def _evaluate(args: argparse.Namespace) -> int:
    from quad_train.controllers import load_controller
    from quad_train.evaluate import evaluate
    from quad_train.evaluate import results_table

    config = SimConfig.from_yaml(args.config) if args.config else SimConfig()
    controller = load_controller(args.controller, config)
    start = time.perf_counter()
    results = evaluate(controller, args.scenario, args.episodes, args.seed, config, args.out,
                       progress=not args.quiet, label=args.controller)
    print(results_table(results, args.controller))
    print(f'\n{sum(r.metrics["episodes"] for r in results.values())} episodes in '
          f'{time.perf_counter() - start:.1f} s; results and figures in {args.out}')
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='quad_train', description=__doc__)
    sub = parser.add_subparsers(dest='command', required=True)
    ev = sub.add_parser('evaluate', help='fly N seeded episodes per scenario and report')
    ev.add_argument('--controller', default='baseline',
                    help="'baseline', 'default' (the shipped policy) or a policy .zip")
    ev.add_argument('--scenario', nargs='+', default=['3d'],
                    help="scenario names or YAML files, or 'all' (default: 3d)")
    ev.add_argument('--episodes', type=int, default=50, help='episodes per scenario')
    ev.add_argument('--seed', type=int, default=0, help='episode k uses seed + k')
    ev.add_argument('--config', default=None, help='simulator config YAML (SimConfig fields)')
    ev.add_argument('--out', default='runs/evaluate', help='output folder')
    ev.add_argument('--quiet', action='store_true', help='no progress output')
    ev.set_defaults(func=_evaluate)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if getattr(args, 'episodes', 1) < 1:
        print('error: --episodes must be >= 1', file=sys.stderr)
        return 2
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError) as err:
        print(f'error: {err}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
