#!/usr/bin/env python3
"""Collision prevention's cost per vehicle-step: the cap alone and the guide (30°), on real
LIDAR scans of ``3d-obstacles``, measured in one run.

Each of N vehicles is put 2-6 m in front of the surface of its first sphere and flies its
speed (4-6 m/s) straight at the sphere's centre, so the cap acts on nearly every call and the
guide then tries all its 16 directions; the scans are cast once, untimed. Prints a markdown
table: the calls, the returns hit in a scan (median), the share of commands the cap slows,
microseconds a call (best of 5) for the cap alone and the guide, and their ratio.

    python scripts/bench_guide.py [--vehicles 200] [--repeats 50]
"""

from __future__ import annotations

import argparse
import math
import platform
import time

import numpy as np
from gymnasium.utils import seeding

from quad_sim.core.config import SimConfig
from quad_sim.core.simulator import BatchSimulator
from quad_sim.core.vehicle.collision_prevention import CollisionPrevention
from quad_sim.core.vehicle.collision_prevention import guide_velocity
from quad_sim.core.world.scenarios import get_scenario

SAFETY_RADIUS, STOP_DISTANCE, BRAKE, GUIDE = 1.0, 1.5, 3.0, math.radians(30.0)


def scans(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Positions (N, 3), commanded velocities (N, 3), returns (N, R, 3) and hits (N, R)."""
    spec = get_scenario('3d-obstacles')
    # Collision prevention on: the simulator keeps the scan's returns only then.
    config = SimConfig(action='velocity_command',
                       prevention=CollisionPrevention(stop_distance=STOP_DISTANCE))
    sim = BatchSimulator(n, config)
    sim.reset(range(n), [spec.sample(seeding.np_random(k)[0]) for k in range(n)])
    rng = np.random.default_rng(0)
    wanted = np.empty((n, 3))
    for k, sc in enumerate(sim.scenarios):
        away = sc.start_position - sc.centers[0]
        away /= np.linalg.norm(away)
        sim.x[k, :3] = sc.centers[0] + (sc.radii[0] + rng.uniform(2.0, 6.0)) * away
        wanted[k] = -rng.uniform(4.0, 6.0) * away
    sim._sense(slice(None))  # cast the scans at the new positions
    sensing = sim.sensing()
    return (sim.x[:, :3].copy(), wanted, sensing.returns.copy(), sensing.hit.copy())


def per_call(positions, wanted, returns, hit, angle: float, repeats: int) -> float:
    """Best of 5 timings, microseconds a call, of guide_velocity over every vehicle."""
    out = np.empty(3)
    best = math.inf
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(repeats):
            for k in range(len(positions)):
                out[:] = wanted[k]
                guide_velocity(positions[k], out, returns[k], hit[k], SAFETY_RADIUS,
                               STOP_DISTANCE, BRAKE, angle)
        best = min(best, time.perf_counter() - start)
    return 1e6 * best / (repeats * len(positions))


def _slows(position, wanted, returns, hit) -> bool:
    out = wanted.copy()
    guide_velocity(position, out, returns, hit, SAFETY_RADIUS, STOP_DISTANCE, BRAKE, 0.0)
    return bool(np.linalg.norm(out) < np.linalg.norm(wanted))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--vehicles', type=int, default=200)
    parser.add_argument('--repeats', type=int, default=50)
    args = parser.parse_args()
    positions, wanted, returns, hit = scans(args.vehicles)
    per_call(positions[:1], wanted[:1], returns[:1], hit[:1], GUIDE, 1)  # compile
    cap = per_call(positions, wanted, returns, hit, 0.0, args.repeats)
    guide = per_call(positions, wanted, returns, hit, GUIDE, args.repeats)
    # The Python loop's own cost, to take off both: a call that returns at once (no hit).
    empty = per_call(positions, wanted, returns, np.zeros_like(hit), 0.0, args.repeats)
    print(f'machine: {platform.processor() or platform.machine()}')
    capped = np.mean([_slows(positions[k], wanted[k], returns[k], hit[k])
                      for k in range(len(positions))])
    print('| calls | returns hit (median) | commands capped | cap alone µs | guide µs | '
          'guide / cap |')
    print('|---|---|---|---|---|---|')
    print(f'| {args.vehicles * args.repeats:,} | {np.median(hit.sum(axis=1)):.0f} of '
          f'{hit.shape[1]} | {capped:.0%} | {cap - empty:.2f} | {guide - empty:.2f} | '
          f'{(guide - empty) / (cap - empty):.1f} |')
    print(f'(a call from Python costs {empty:.2f} µs of its own, taken off both)')


if __name__ == '__main__':
    main()
