#!/usr/bin/env python3
"""Random-flight soak of the simulation core: many vehicle-steps of random flight, counted.

The batched VecEnv (``make_vec_env``) flies N vehicles on every built-in scenario (each
episode draws one, equal weights, so every vehicle meets them all) in every action space:
``rotor_forces``, ``rate_command``, ``velocity_command`` and ``velocity_command`` with
collision prevention (``stop_distance`` 1.5 m). Uniform random actions end every episode
within ~10 steps and cover nothing, so the actions are centred on hover and flying:

- ``rotor_forces``: the hover force plus small coloured noise (AR(1), ~1 s), its size drawn
  per episode (log-uniform), so some episodes hover for long and some tumble;
- ``rate_command``: collective near hover (a[0] ~ 0) and small body rates, coloured likewise;
- ``velocity_command``: a random speed and course, elevation and heading offsets, each held
  for a random 0.2-5 s (it flies the path's line of sight, so it reaches the spheres).

It counts vehicle-steps, episodes and their end reasons, the episodes that came within
``NEAR_M`` of a sphere's surface or collided, the longest episodes, the highest speed and body
rate, NaN/inf in observations, rewards and states, and exceptions (caught per batch: the first
traceback is printed, the env is reset and the count goes on). Prints a progress line every
~15 s and a markdown table at the end; exits 1 on any NaN/inf or exception.

    python scripts/soak_core.py [--steps 10000000] [--envs 256] [--seed 0] [--quick]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import sys
import time
import traceback
from collections.abc import Callable
from collections.abc import Sequence

import numpy as np

from quad_sim.core.config import SimConfig
from quad_sim.core.simulator import EndReason
from quad_sim.core.vehicle.actions import forces_to_action
from quad_sim.core.vehicle.collision_prevention import CollisionPrevention
from quad_sim.core.world import dynamics
from quad_sim.core.world.dynamics import QuadParams
from quad_sim.core.world.scenarios import BUILTIN
from quad_sim.core.world.scenarios import ScenarioMix
from quad_train.vec_env import make_vec_env

SPACES: dict[str, SimConfig] = {
    'rotor_forces': SimConfig(action='rotor_forces'),
    'rate_command': SimConfig(action='rate_command'),
    'velocity_command': SimConfig(action='velocity_command'),
    'velocity_command+cp': SimConfig(action='velocity_command',
                                     prevention=CollisionPrevention(stop_distance=1.5)),
}
"""The action spaces soaked, by the name the table gives them (``+cp``: collision
prevention)."""
SPACE_INDEX: dict[str, int] = {name: i for i, name in enumerate(SPACES)}
SCENARIOS: tuple[str, ...] = tuple(BUILTIN)
"""Every built-in scenario: the training ones, the unseen ones, ``3d-walls``, ``3d-offset``."""
REASONS: tuple[str, ...] = tuple(r.label for r in EndReason if r != EndReason.NONE)
NEAR_M = 3.0
"""An episode came near a sphere if its vehicle was ever within this of the surface, m (2 m
outside the collision's safety radius, 0.5 m inside collision prevention's stop distance)."""
LONG_STEPS = 500
"""Episodes longer than this count as long flights."""
HOVER_ACTION = float(forces_to_action(np.array([QuadParams().hover_force]))[0])
"""The ``rotor_forces`` action value that hovers level."""
PROGRESS_S = 15.0


def _ar1(rng: np.random.Generator, state: np.ndarray, rho: float) -> np.ndarray:
    """One step of unit-variance AR(1) noise (a discrete Ornstein-Uhlenbeck process)."""
    state *= rho
    state += np.sqrt(1.0 - rho * rho) * rng.standard_normal(state.shape)
    return state


class RandomFlight:
    """Random actions (N, 4) that fly: centred on hover, coloured, re-drawn per episode.

    Args:
        space: a key of :data:`SPACES`.
        n: vehicles.
        rng: all randomness.
    """

    RHO = 0.99
    """AR(1) coefficient per 10 ms step: a correlation time of ~1 s."""
    SIGMA = {'rotor_forces': (0.0005, 0.03), 'rate_command': (0.005, 0.3)}
    """Range of the per-episode noise size (log-uniform), in action units."""
    HOLD_STEPS = (20, 500)
    """Range of a ``velocity_command`` value's hold time, steps."""

    def __init__(self, space: str, n: int, rng: np.random.Generator) -> None:
        self.space = space
        self.kind = SPACES[space].action
        self.rng = rng
        self.noise = np.zeros((n, 4))
        self.sigma = np.zeros((n, 4))
        self.held = np.zeros((n, 4))
        self.hold = np.zeros((n, 4), dtype=np.int64)
        self.reset(np.arange(n))

    def reset(self, rows: np.ndarray) -> None:
        """New episodes on ``rows``: fresh noise sizes and held values."""
        if self.kind == 'velocity_command':
            self.hold[rows] = 0
            return
        lo, hi = np.log(self.SIGMA[self.kind])
        size = np.exp(self.rng.uniform(lo, hi, (len(rows), 1)))
        self.sigma[rows] = size
        if self.kind == 'rate_command':  # the collective wanders less than the rates
            self.sigma[rows, 0] *= 0.5
        self.noise[rows] = self.rng.standard_normal((len(rows), 4))

    def __call__(self) -> np.ndarray:
        if self.kind == 'velocity_command':
            return self._velocity()
        noise = self.sigma * _ar1(self.rng, self.noise, self.RHO)
        if self.kind == 'rotor_forces':
            return HOVER_ACTION + noise
        return noise  # rate_command: a[0] = 0 is hover, a[1:] = 0 holds the attitude

    def _velocity(self) -> np.ndarray:
        """Speed uniform over the band; offsets 0 half the time, else normal (0.3 of the
        largest) and clipped; each value held for its own random time."""
        due = self.hold <= 0
        rows, cols = np.nonzero(due)
        if rows.size:
            k = rows.size
            value = self.rng.normal(0.0, 0.3, k)
            value[self.rng.random(k) < 0.5] = 0.0
            speed = cols == 0
            value[speed] = self.rng.uniform(-1.0, 1.0, int(speed.sum()))
            self.held[rows, cols] = np.clip(value, -1.0, 1.0)
            self.hold[rows, cols] = self.rng.integers(*self.HOLD_STEPS, k, endpoint=True)
        self.hold -= 1
        return self.held.copy()


@dataclasses.dataclass
class Tally:
    """What one action space's soak counted, per scenario (arrays indexed as
    :data:`SCENARIOS`)."""

    space: str
    steps: np.ndarray
    """Vehicle-steps."""
    episodes: np.ndarray
    """Episodes that ended."""
    reasons: np.ndarray
    """(scenarios, len(REASONS)): end reasons."""
    near: np.ndarray
    """Episodes within NEAR_M of a sphere's surface, or collided."""
    long: np.ndarray
    """Episodes longer than LONG_STEPS."""
    longest: np.ndarray
    """Steps of the longest episode that ended."""
    max_speed: np.ndarray
    """m/s."""
    max_rate: np.ndarray
    """Largest |body rate| component, rad/s."""
    nonfinite: int = 0
    """Batches with NaN/inf in an observation, reward or state."""
    exceptions: int = 0
    wall: float = 0.0
    first_nonfinite: str | None = None
    """Where (the call that repeats it, the vehicles) the first NaN/inf was."""
    first_exception: str | None = None
    """Where the first exception was, and its traceback."""

    @classmethod
    def empty(cls, space: str) -> Tally:
        m = len(SCENARIOS)
        return cls(space, *(np.zeros(m, dtype=np.int64) for _ in range(2)),
                   np.zeros((m, len(REASONS)), dtype=np.int64),
                   *(np.zeros(m, dtype=np.int64) for _ in range(3)), np.zeros(m), np.zeros(m))

    @property
    def errors(self) -> list[str]:
        """The first NaN/inf and the first exception, where there were any."""
        return [e for e in (self.first_nonfinite, self.first_exception) if e]

    def reason(self, label: str) -> np.ndarray:
        return self.reasons[:, REASONS.index(label)]


class _Episodes:
    """Per-vehicle counters of the running episodes."""

    def __init__(self, n: int) -> None:
        self.length = np.zeros(n, dtype=np.int64)
        self.gap = np.full(n, np.inf)
        self.scenario = np.zeros(n, dtype=np.intp)

    def start(self, sim, rows: np.ndarray) -> None:
        self.length[rows] = 0
        self.gap[rows] = np.inf
        self.scenario[rows] = [SCENARIOS.index(sim.scenarios[k].name) for k in rows]


def surface_gap(sim) -> np.ndarray:
    """Each vehicle's distance to the nearest sphere surface (inf without spheres), m."""
    diff = sim.centers - sim.x[:, None, dynamics.POSITION]
    dist = np.sqrt(np.einsum('nkj,nkj->nk', diff, diff)) - sim.radii
    dist[sim.radii <= 0] = np.inf  # padding: no sphere
    return dist.min(axis=1, initial=np.inf)


def nonfinite_rows(obs: dict, reward: np.ndarray, x: np.ndarray, infos: list) -> np.ndarray:
    """Vehicles with NaN/inf in their observation (also a terminal one), reward or state."""
    bad = ~np.isfinite(reward) | ~np.isfinite(x).all(axis=1)
    for value in obs.values():
        bad |= ~np.isfinite(value.reshape(len(value), -1)).all(axis=1)
    for k, info in enumerate(infos):
        terminal = info.get('terminal_observation')
        if terminal is not None and not all(np.isfinite(v).all() for v in terminal.values()):
            bad[k] = True
    return np.flatnonzero(bad)


def soak_space(  # noqa: C901 (one loop that counts everything)
    space: str, steps: int, n: int, seed: int, scenarios: Sequence[str] = SCENARIOS,
    report: Callable[[str], None] | None = print,
) -> Tally:
    """Fly ``n`` vehicles in action space ``space`` for ``steps`` vehicle-steps (rounded up
    to whole batches) over ``scenarios`` (each episode draws one) and count. Env seed ``seed``
    (vehicle k: seed + k), actions from ``default_rng([seed, n])``. ``report`` gets the
    progress lines and the first traceback (None: silent)."""
    say = report or (lambda _: None)
    mix = ScenarioMix('soak', tuple(BUILTIN[s] for s in scenarios), (1.0,) * len(scenarios))
    env = make_vec_env(n, mix, seed=seed, config=SPACES[space])
    sim = env.sim
    flight = RandomFlight(space, n, np.random.default_rng([seed, n]))
    tally = Tally.empty(space)
    ep = _Episodes(n)
    env.reset()
    ep.start(sim, np.arange(n))
    batches = -(-steps // n)
    start = last = time.perf_counter()
    for batch in range(batches):
        try:
            actions = flight()
            tally.steps += np.bincount(ep.scenario, minlength=len(SCENARIOS))
            obs, reward, dones, infos = env.step(actions)
            bad = nonfinite_rows(obs, reward, sim.x, infos)
            if bad.size:
                tally.nonfinite += 1
                if tally.first_nonfinite is None:
                    where = ', '.join(f'{k} ({SCENARIOS[ep.scenario[k]]}, episode step '
                                      f'{ep.length[k] + 1})' for k in bad.tolist())
                    tally.first_nonfinite = (f'{space}: NaN/inf at batch {batch} of '
                                            f'soak_space({space!r}, {(batch + 1) * n}, '
                                            f'{n}, {seed}, {tuple(scenarios)}), vehicles '
                                            f'{where}')
                    say(tally.first_nonfinite)
            ep.length += 1
            ended = np.flatnonzero(dones)
            for k in ended.tolist():
                s = ep.scenario[k]
                tally.episodes[s] += 1
                tally.reasons[s, REASONS.index(infos[k]['end_reason'])] += 1
                collided = infos[k]['end_reason'] == 'collision'
                tally.near[s] += bool(collided or ep.gap[k] <= NEAR_M)
                tally.long[s] += bool(ep.length[k] > LONG_STEPS)
                tally.longest[s] = max(tally.longest[s], ep.length[k])
            if ended.size:
                flight.reset(ended)
                ep.start(sim, ended)
            np.minimum(ep.gap, surface_gap(sim), out=ep.gap)
            np.maximum.at(tally.max_speed, ep.scenario,
                          np.linalg.norm(sim.x[:, dynamics.VELOCITY], axis=1))
            np.maximum.at(tally.max_rate, ep.scenario,
                          np.abs(sim.x[:, dynamics.ANGULAR_VELOCITY]).max(axis=1))
        except Exception:  # count it, show the first, fly on
            tally.exceptions += 1
            if tally.first_exception is None:
                flying = ', '.join(f'{k}: {SCENARIOS[s]} step {length + 1}' for k, (s, length)
                                   in enumerate(zip(ep.scenario, ep.length)))
                tally.first_exception = (f'{space}: exception at batch {batch} of '
                                         f'soak_space({space!r}, {(batch + 1) * n}, {n}, '
                                         f'{seed}, {tuple(scenarios)}); vehicles: {flying}\n'
                                         f'{traceback.format_exc()}')
                say(tally.first_exception)
            env.reset()
            flight.reset(np.arange(n))
            ep.start(sim, np.arange(n))
        now = time.perf_counter()
        if now - last >= PROGRESS_S:
            last = now
            done = (batch + 1) * n
            say(f'  {space}: {done:,}/{batches * n:,} vehicle-steps, {done / (now - start):,.0f}'
                f'/s, {tally.episodes.sum():,} episodes, NaN/inf {tally.nonfinite}, '
                f'exceptions {tally.exceptions}')
    tally.wall = time.perf_counter() - start
    return tally


def soak(
    steps: int, n: int, seed: int, spaces: Sequence[str] = tuple(SPACES),
    scenarios: Sequence[str] = SCENARIOS, report: Callable[[str], None] | None = print,
) -> list[Tally]:
    """:func:`soak_space` for each action space, ``steps`` vehicle-steps in all (split
    evenly); action space i runs on seed ``seed + 100_000 i``."""
    per_space = -(-steps // len(spaces))
    return [soak_space(space, per_space, n, seed + 100_000 * SPACE_INDEX[space], scenarios,
                       report) for space in spaces]


def table(tallies: Sequence[Tally]) -> str:
    """The markdown table: one row per action space and scenario, then the space's total."""
    head = ('| action | scenario | vehicle-steps | episodes | '
            + ' | '.join(REASONS) + f' | near sphere or collided | > {LONG_STEPS} steps | '
            'longest | max speed m/s | max body rate rad/s | NaN/inf | exceptions | steps/s |')
    lines = [head, '|' + '---|' * (head.count('|') - 1)]
    for t in tallies:
        rows = [(SCENARIOS[i], i) for i in np.flatnonzero(t.steps)]
        for name, i in [*rows, ('**all**', slice(None))]:
            total = isinstance(i, slice)
            episodes = int(np.sum(t.episodes[i]))
            spheres = [j for j in np.flatnonzero(t.steps) if len(BUILTIN[SCENARIOS[j]]
                       .sphere_radii) or BUILTIN[SCENARIOS[j]].random_spheres is not None]
            near_of = int(np.sum(t.episodes[spheres])) if total else episodes
            near = int(np.sum(t.near[i]))
            share = f'{near:,} ({near / near_of:.0%})' if near_of else '-'
            reasons = ' | '.join(f'{int(np.sum(t.reason(r)[i])):,}' for r in REASONS)
            lines.append(
                f'| {t.space} | {name} | {int(np.sum(t.steps[i])):,} | {episodes:,} | '
                f'{reasons} | {share} | {int(np.sum(t.long[i])):,} | {int(np.max(t.longest[i])):,}'
                f' | {np.max(t.max_speed[i]):.1f} | {np.max(t.max_rate[i]):.1f} | '
                + (f'{t.nonfinite} | {t.exceptions} | {np.sum(t.steps) / t.wall:,.0f} |'
                   if total else '| | |'))
    return '\n'.join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--steps', type=int, default=10_000_000,
                        help='vehicle-steps in all, split evenly over the action spaces')
    parser.add_argument('--envs', type=int, default=256, help='vehicles per batch (N)')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--quick', action='store_true', help='100,000 steps (a smoke run)')
    args = parser.parse_args()
    steps = 100_000 if args.quick else args.steps
    print(f'machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, '
          f'numpy {np.__version__}; {steps:,} vehicle-steps, N {args.envs}, seed {args.seed}; '
          f'{len(SCENARIOS)} scenarios x {len(SPACES)} action spaces', flush=True)
    start = time.perf_counter()
    tallies = soak(steps, args.envs, args.seed,
                   report=lambda line: print(line, flush=True))
    wall = time.perf_counter() - start
    total = sum(int(t.steps.sum()) for t in tallies)
    print('\n' + table(tallies))
    print(f'\nnear sphere or collided: came within {NEAR_M:g} m of a sphere surface, or '
          'collided (in the **all** rows, of the episodes on scenarios with spheres). Episodes '
          'still flying at the end are not counted.')
    bad = sum(t.nonfinite + t.exceptions for t in tallies)
    print(f'\n{total:,} vehicle-steps, {sum(int(t.episodes.sum()) for t in tallies):,} '
          f'episodes in {wall:,.0f} s ({total / wall:,.0f} vehicle-steps/s); NaN/inf batches '
          f'{sum(t.nonfinite for t in tallies)}, exceptions {sum(t.exceptions for t in tallies)}')
    for t in tallies:
        for error in t.errors:
            print(f'first error: {error}')
    sys.exit(1 if bad else 0)


if __name__ == '__main__':
    main()
