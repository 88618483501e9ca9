#!/usr/bin/env python3
"""Environment throughput: the single Gymnasium env and the batched VecEnv, in the ideal world
and in the realistic one (every disturbance on: wind through drag, a randomised airframe,
rotor lag, the state estimate, LIDAR noise, latency), measured in one run.

For ``3d-obstacles`` every vehicle is put 6 m in front of the surface of its first sphere
(again every 100 steps, untimed), so every step casts all 225 rays against it. Vehicles
hover (hover-force actions), so nothing ends an episode during the timing. Prints a
markdown table: mode, scenario, N, steps, env-steps/s per world (best of 3 runs), their
ratio, the vehicles with an obstacle in range at the end, and the peak memory the stepping
allocated (tracemalloc, in a separate pass, realistic), then the process's peak RSS.

    python scripts/bench_env.py [--quick]
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import time
import tracemalloc

import numpy as np

from quad_sim.core.config import SimConfig
from quad_sim.core.world.dynamics import QuadParams
from quad_sim.core.world.episode import EpisodeRules
from quad_train.env import QuadPathColavEnv
from quad_train.vec_env import make_vec_env

HOVER = QuadParams().hover_force / 6.0
SEED = 0
# Hovering off course would end episodes by r_min: lift the limits so every step is timed
# on the placed vehicles.
ENDLESS = SimConfig(episode=EpisodeRules(min_total=None, max_steps=2**62))
WORLDS = {'ideal': ENDLESS, 'realistic': ENDLESS.with_profile('realistic')}
PLACED_STEPS = 100  # 1 s: a 5 m/s wind moves a vehicle 5 of its 6 m to the sphere


def place_near_obstacles(sim) -> None:
    """Move every vehicle 6 m in front of its first sphere (towards the path start)."""
    for k, sc in enumerate(sim.scenarios):
        if len(sc.radii):
            away = sc.start_position - sc.centers[0]
            away /= np.linalg.norm(away)
            sim.x[k, :3] = sc.centers[0] + (sc.radii[0] + 6.0) * away
    sim._sense(slice(None))  # refresh the observation at the new positions


def single_env(scenario: str, config: SimConfig):
    env = QuadPathColavEnv(scenario, config)
    env.reset(seed=SEED)
    action = np.full(4, HOVER, dtype=np.float32)

    def run(k):
        for _ in range(k):
            env.step(action)

    return run, 1, env.sim


def batched_env(scenario: str, n: int, config: SimConfig):
    env = make_vec_env(n, scenario, seed=SEED, config=config)
    env.reset()
    actions = np.full((n, 4), HOVER, dtype=np.float32)

    def run(k):
        for _ in range(k):
            env.step(actions)

    return run, n, env.sim


def measure(make, steps: int, repeats: int = 3) -> tuple[float, float, float]:
    """Best wall time of ``repeats`` runs (a shared VM is noisy), coverage and peak memory.
    The vehicles are put back in front of their spheres every ``PLACED_STEPS`` (untimed):
    hovering in the realistic world's wind, they would drift out of range."""
    run, n, sim = make()
    run(5)  # warm-up
    wall = np.inf
    for _ in range(repeats):
        total = 0.0
        for done in range(0, steps, PLACED_STEPS):
            place_near_obstacles(sim)
            start = time.perf_counter()
            run(min(PLACED_STEPS, steps - done))
            total += time.perf_counter() - start
        wall = min(wall, total)
    in_range = float((sim.ranges < sim.config.lidar.max_range).any(axis=(1, 2)).mean())
    run, _, sim = make()
    place_near_obstacles(sim)
    tracemalloc.start()
    run(3)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return wall, peak / 2**20, in_range


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='fewer steps (a smoke run)')
    args = parser.parse_args()
    budget = 20_000 if args.quick else 100_000  # vehicle-steps per row and run
    rows = []
    for scenario in ('3d', '3d-obstacles'):
        steps = budget // 20
        rows.append(('single', scenario, 1, steps,
                     lambda c, s=scenario: single_env(s, c)))
        for n in (1, 16, 256, 1024):
            steps = max(20, budget // max(n, 20))
            rows.append(('batched', scenario, n, steps,
                         lambda c, s=scenario, n=n: batched_env(s, n, c)))
    print(f'machine: {platform.processor() or platform.machine()}, '
          f'{os.cpu_count()} cores, numpy {np.__version__}\n')
    print('| env | scenario | N | steps | env-steps/s ideal | env-steps/s realistic | '
          'realistic / ideal | vehicles with obstacle in range | peak step memory MiB |')
    print('|---|---|---|---|---|---|---|---|---|')
    for mode, scenario, n, steps, make in rows:
        rates = {}
        for world, config in WORLDS.items():
            wall, peak, in_range = measure(lambda m=make, c=config: m(c), steps)
            rates[world] = n * steps / wall
        print(f'| {mode} | {scenario} | {n} | {steps} | {rates["ideal"]:,.0f} | '
              f'{rates["realistic"]:,.0f} | {rates["realistic"] / rates["ideal"]:.2f} | '
              f'{in_range:.0%} | {peak:.1f} |', flush=True)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f'\nprocess peak RSS: {rss:.0f} MiB')


if __name__ == '__main__':
    main()
