#!/usr/bin/env python3
"""Scaling of the sharded evaluation: the same evaluation (the shipped default policy, 2,000
episodes of ``3d`` by default) flown in one process, on a local Ray with 1 and with 2
workers, and on a two-node cluster on the loopback (scripts/loopback_cluster.py: two
``ray start`` nodes of one CPU each), in one run. Prints episodes/s for each, the speed-up
over one worker, Ray's overhead against the one process, whether every variant gave the same
numbers, and the time Ray took to start (not in the episodes/s). As a control, the machine's
own ceiling: the same shards flown by two plain processes at once (no Ray; each loads its
controller, then both fly together), against one such process flying them all.

    python scripts/bench_scale.py [--episodes 2000] [--scenario 3d] [--controller default]

Targets (docs/cluster.md): 2 workers >= 1.7x one worker; Ray's overhead on one worker <= 10 %.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import platform
import queue
import subprocess
import sys
import time
from pathlib import Path

from quad_sim.controllers import load_controller
from quad_sim.core.world.scenarios import get_scenario
from quad_train.cluster import connected
from quad_train.cluster import ray_runner
from quad_train.cluster import shards
from quad_train.evaluate import evaluate
from quad_train.evaluate import fly
from quad_train.evaluate import fly_here

HERE = Path(__file__).resolve().parent


def timed(args: argparse.Namespace, runner=fly_here) -> tuple[float, dict]:
    start = time.perf_counter()
    results = evaluate(args.controller, [args.scenario], args.episodes, args.seed,
                       runner=runner)
    return time.perf_counter() - start, results[args.scenario].metrics


def on_ray(args: argparse.Namespace, address: str | None, workers: int | None) -> dict:
    start = time.perf_counter()
    with connected(address, workers) as ray:
        started = time.perf_counter() - start
        cpus = int(ray.cluster_resources().get('CPU', 0))
        nodes = len([n for n in ray.nodes() if n['Alive']])
        seconds, metrics = timed(args, ray_runner(ray))
    return {'seconds': seconds, 'metrics': metrics, 'start_s': started, 'cpus': cpus,
            'nodes': nodes}


def fly_together(args: argparse.Namespace, episodes: range, barrier, seconds) -> None:
    """One plain process's shard, flown once every process has loaded its controller."""
    try:
        controller, config = load_controller(args.controller, None, threads=1)
        scenario = get_scenario(args.scenario)
        barrier.wait(timeout=600)
        start = time.perf_counter()
        fly(controller, scenario, episodes, args.seed, config)
        seconds.put(time.perf_counter() - start)
    except BaseException:
        barrier.abort()  # the others stop waiting for this one
        raise


def plain_processes(args: argparse.Namespace, count: int) -> float:
    """Seconds for ``count`` processes to fly the shards a Ray of ``count`` CPUs would, all at
    once (the slowest one's flight, their start and loading left out): what the machine gives
    without Ray."""
    spawn = multiprocessing.get_context('spawn')
    parts = shards(args.episodes, count)
    barrier, seconds = spawn.Barrier(len(parts)), spawn.Queue()
    workers = [spawn.Process(target=fly_together, args=(args, part, barrier, seconds))
               for part in parts]
    for worker in workers:
        worker.start()
    times = []
    while len(times) < len(workers):
        try:
            times.append(seconds.get(timeout=1.0))
        except queue.Empty:
            if any(worker.exitcode not in (None, 0) for worker in workers):
                for worker in workers:
                    worker.terminate()
                raise RuntimeError('a plain process failed (its traceback is above)') from None
    for worker in workers:
        worker.join()
    return max(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--episodes', type=int, default=2000)
    parser.add_argument('--scenario', default='3d')
    parser.add_argument('--controller', default='default')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--cluster', default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.cluster:  # the cluster's part, run inside scripts/loopback_cluster.py
        print(json.dumps(on_ray(args, args.cluster, None)))
        return
    print(f'{args.episodes} episodes of {args.scenario}, controller {args.controller}, '
          f'{platform.processor() or platform.machine()}, Python {platform.python_version()}',
          file=sys.stderr)
    rows = {}
    seconds, metrics = timed(args)
    rows['one process'] = {'seconds': seconds, 'metrics': metrics, 'start_s': 0.0, 'cpus': 1,
                           'nodes': 1}
    for workers in (1, 2):
        row = rows[f'local Ray, {workers} worker(s)'] = on_ray(args, None, workers)
        print(f'  local Ray, {workers} worker(s): {row["seconds"]:.1f} s', file=sys.stderr)
    job = [sys.executable, str(HERE / 'loopback_cluster.py'), '--nodes', '2', '--',
           sys.executable, __file__, '--episodes', str(args.episodes), '--scenario',
           args.scenario, '--controller', args.controller, '--seed', str(args.seed),
           '--cluster', '127.0.0.1:6379']
    done = subprocess.run(job, capture_output=True, text=True)
    if done.returncode == 0 and done.stdout.strip():
        rows['two-node loopback cluster'] = json.loads(done.stdout.strip().splitlines()[-1])
    else:
        print(f'the loopback cluster did not run: {done.stderr.strip()[-500:]}', file=sys.stderr)

    alone, together = plain_processes(args, 1), plain_processes(args, 2)
    print(f'  plain processes ({len(shards(args.episodes, 2))} shards): one {alone:.1f} s, '
          f'all together {together:.1f} s', file=sys.stderr)

    base = rows['one process']['seconds']
    one = rows['local Ray, 1 worker(s)']['seconds']
    print('| where | nodes | CPUs | episodes/s | vs 1 worker | vs one process | Ray start |')
    print('|---|---|---|---|---|---|---|')
    for name, row in rows.items():
        start = f"{row['start_s']:.1f} s" if row['start_s'] else '–'
        print(f"| {name} | {row['nodes']} | {row['cpus']} | "
              f"{args.episodes / row['seconds']:.1f} | {one / row['seconds']:.2f}x | "
              f"{(row['seconds'] - base) / base * 100:+.1f} % | {start} |")
    same = all(row['metrics'] == rows['one process']['metrics'] for row in rows.values())
    print(f'\nsame numbers everywhere: {"yes" if same else "NO"}; Ray overhead on one worker '
          f'{(one - base) / base * 100:+.1f} % (target <= 10 %); 2 workers '
          f"{one / rows['local Ray, 2 worker(s)']['seconds']:.2f}x one (target >= 1.7x); "
          f'the machine without Ray: the plain processes fly {alone / together:.2f}x one '
          '(their start and loading left out)')


if __name__ == '__main__':
    main()
