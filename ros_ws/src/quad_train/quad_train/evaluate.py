"""Evaluate a controller like the thesis (§3.8, §4): N seeded episodes per scenario, flown
together in one batched simulator, reported as FR, CR and median APE beside the thesis's
numbers, with APE_t and trajectory figures."""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from collections.abc import Iterator
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from gymnasium.utils import seeding

from quad_sim.controllers import Controller
from quad_sim.controllers import flight_config_file
from quad_sim.controllers import load_controller
from quad_sim.core.config import SimConfig
from quad_sim.core.simulator import BatchSimulator
from quad_sim.core.simulator import EndReason
from quad_sim.core.world import metrics
from quad_sim.core.world.scenarios import BUILTIN
from quad_sim.core.world.scenarios import TRAINING
from quad_sim.core.world.scenarios import UNSEEN
from quad_sim.core.world.scenarios import Scenario
from quad_sim.core.world.scenarios import ScenarioSpec
from quad_sim.core.world.scenarios import get_scenario

THESIS_RESULTS: dict[str, dict[str, float | None]] = {
    'simple-1d': {'failure_rate': 0.26, 'collision_rate': None, 'median_ape_m': 0.58},
    '1d': {'failure_rate': 0.00, 'collision_rate': None, 'median_ape_m': 0.68},
    '2d': {'failure_rate': 0.00, 'collision_rate': None, 'median_ape_m': 0.87},
    '3d': {'failure_rate': 0.26, 'collision_rate': None, 'median_ape_m': 5.78},
    '3d-obstacles': {'failure_rate': 0.65, 'collision_rate': 0.30, 'median_ape_m': 21.08},
    'sphere': {'failure_rate': 0.20, 'collision_rate': 0.10, 'median_ape_m': 0.58},
    'dead-end': {'failure_rate': 1.00, 'collision_rate': 1.00, 'median_ape_m': 5.48},
    'vertical': {'failure_rate': 0.00, 'collision_rate': 0.00, 'median_ape_m': 20.30},
    'horizontal': {'failure_rate': 1.00, 'collision_rate': 1.00, 'median_ape_m': 11.71},
}
"""docs/model.md §11: the thesis's Tables 4.1 and 4.2."""

DRAWN = 10
"""Episodes of a scenario whose trajectories an evaluation keeps, for its figure."""
BLOCK = 64
"""Episodes a controller decides for in one call: an evaluation's batch goes to it in blocks
of this many, so that an episode's actions do not depend on how many fly beside it (a matrix
product's rounding depends on its shape), and a sharded evaluation cuts at block edges."""


@dataclass
class ScenarioResult:
    """The outcome of N episodes of one scenario."""

    name: str
    metrics: dict[str, float | int]
    ape_mean: np.ndarray
    """(T,) APE_t, m."""
    ape_std: np.ndarray
    """(T,) its standard deviation over the running episodes, m."""
    layouts: list[Scenario]
    trajectories: list[np.ndarray]
    """(T_i + 1, 3) NED positions, m, of the first :data:`DRAWN` episodes (the figures')."""
    end_reasons: list[str]


def resolve_scenarios(names: Sequence[str | ScenarioSpec]) -> list[ScenarioSpec]:
    """Scenario names, YAML files or specs; ``all`` expands to the training and unseen ones."""
    out: list[ScenarioSpec] = []
    for name in names:
        if isinstance(name, str) and name == 'all':
            out += [BUILTIN[n] for n in TRAINING + UNSEEN]
        else:
            out.append(get_scenario(name))
    return out


@dataclass
class Flight:
    """Episodes as flown, before any metric: what a result is made of. Flights of consecutive
    episodes of one scenario join into the flight of them all (a sharded evaluation's), which
    gives the same result as flying them together."""

    layouts: list[Scenario]
    progress: np.ndarray
    """(N,) final s / L."""
    collided: np.ndarray
    """(N,) bool."""
    reasons: np.ndarray
    """(N,) :class:`EndReason` values."""
    errors: np.ndarray
    """(T, N) path error Err_t, m (0 once an episode has ended)."""
    running: np.ndarray
    """(T, N) bool: episode n was running at step t."""
    trajectories: list[np.ndarray]
    """(T_n + 1, 3) NED positions, m, of those of its episodes among the first
    :data:`DRAWN`."""

    @classmethod
    def join(cls, flights: Sequence[Flight]) -> Flight:
        """The flights one after another, as if flown together."""
        steps = max(f.errors.shape[0] for f in flights)

        def padded(array: np.ndarray) -> np.ndarray:
            return np.pad(array, ((0, steps - array.shape[0]), (0, 0)))

        return cls(
            [layout for f in flights for layout in f.layouts],
            np.concatenate([f.progress for f in flights]),
            np.concatenate([f.collided for f in flights]),
            np.concatenate([f.reasons for f in flights]),
            np.concatenate([padded(f.errors) for f in flights], axis=1),
            np.concatenate([padded(f.running) for f in flights], axis=1),
            [t for f in flights for t in f.trajectories],
        )

    def result(self, name: str, step_size: float) -> ScenarioResult:
        summary = metrics.summarize(self.progress, self.collided, self.errors, self.running,
                                    step_size)
        mean, std = metrics.ape_series(self.errors, self.running)
        return ScenarioResult(name, summary, mean, std, self.layouts, self.trajectories,
                              [EndReason(int(r)).label for r in self.reasons])


def fly(
    controller: Controller,
    scenario: str | ScenarioSpec,
    episodes: range,
    seed: int = 0,
    config: SimConfig | None = None,
    progress: bool = False,
) -> Flight:
    """Fly episodes ``episodes`` at once; episode k is drawn from a generator seeded
    ``seed + k`` (as vehicle k of ``make_vec_env(seed=seed)``), and ends as in the env. An
    episode's noise is keyed by its layout (:mod:`quad_sim.core.world.noise`), so it flies the same
    whatever other episodes fly beside it, and its controller sees it in the same block of
    :data:`BLOCK` where ``episodes`` starts at a multiple of it."""
    spec = get_scenario(scenario)
    config = config if config is not None else SimConfig()
    n = len(episodes)
    sim = BatchSimulator(n, config)
    layouts = [spec.sample(seeding.np_random(seed + k)[0]) for k in episodes]
    sim.reset(range(n), layouts)
    max_steps = config.episode.max_steps
    errors = np.zeros((max_steps, n))
    running_log = np.zeros((max_steps, n), dtype=bool)
    drawn = len(range(episodes.start, min(episodes.stop, DRAWN)))  # the first rows, if any
    positions = np.zeros((max_steps + 1, drawn, 3))
    positions[0] = sim.x[:drawn, :3]
    running = np.ones(n, dtype=bool)
    final_progress = np.zeros(n)
    collided = np.zeros(n, dtype=bool)
    reasons = np.zeros(n, dtype=np.int8)
    lengths = np.zeros(n, dtype=np.int64)
    start = time.perf_counter()
    tty = sys.stderr.isatty()
    lead, tail = ('\r', '') if tty else ('', '\n')
    t = 0
    for t in range(max_steps):
        # Every episode started together, so all decide at once (the flight controller holds
        # the action in between).
        deciding = sim.controller.due()[0]
        result = sim.step_actions(decide(controller, sim.observation(slice(None)))
                                  if deciding else None)
        positions[t + 1] = sim.x[:drawn, :3]
        errors[t] = np.hypot(sim.tracking.cross_track, sim.tracking.vertical_track)
        running_log[t] = running
        ended = running & (result.terminated | result.truncated)
        final_progress[ended] = sim.tracking.progress[ended]
        collided[ended] = sim.collided[ended]
        reasons[ended] = result.reason[ended]
        lengths[ended] = t + 1
        running &= ~ended
        if progress and (t % (500 if tty else 2000) == 0 or not running.any()):
            # One updating line on a terminal, a line per report in a log file.
            print(f'{lead}  {spec.name}: step {t + 1}, {running.sum()} of {n} '
                  f'episodes running, {time.perf_counter() - start:.0f} s', end=tail,
                  file=sys.stderr)
        if not running.any():
            break
    if progress and tty:
        print(file=sys.stderr)
    return Flight(layouts, final_progress, collided, reasons,
                  np.where(running_log, errors, 0.0)[: t + 1], running_log[: t + 1],
                  [positions[: lengths[k] + 1, k].copy() for k in range(drawn)])


def decide(controller: Controller, observation: dict[str, np.ndarray]) -> np.ndarray:
    """The controller's actions for a batch, decided in blocks of :data:`BLOCK`."""
    n = len(next(iter(observation.values())))
    return np.concatenate([
        controller.predict({k: v[a: a + BLOCK] for k, v in observation.items()},
                           deterministic=True)[0]
        for a in range(0, n, BLOCK)])


def run_episodes(
    controller: Controller,
    scenario: str | ScenarioSpec,
    episodes: int = 50,
    seed: int = 0,
    config: SimConfig | None = None,
    progress: bool = False,
) -> ScenarioResult:
    """Fly ``episodes`` episodes at once (:func:`fly`: episode k seeded ``seed + k``)."""
    spec = get_scenario(scenario)
    config = config if config is not None else SimConfig()
    flight = fly(controller, spec, range(episodes), seed, config, progress)
    return flight.result(spec.name, config.params.step_size)


@dataclass(frozen=True)
class Job:
    """Episodes to fly: a controller by name (loaded where it flies, :mod:`quad_sim.controllers`),
    a scenario and the config that sets its world."""

    controller: str
    scenario: ScenarioSpec
    episodes: int
    seed: int
    config: SimConfig


Runner = Callable[[Sequence[Job], bool], Iterator[Flight]]
"""Flies jobs and yields their flights in order (progress output or not): :func:`fly_here`
in this process, :func:`quad_train.cluster.ray_runner` sharded across a Ray cluster."""


def fly_here(jobs: Sequence[Job], progress: bool = False) -> Iterator[Flight]:
    """Fly each job in this process, its episodes all at once."""
    for job in jobs:
        controller, config = load_controller(job.controller, job.config, threads=1)
        yield fly(controller, job.scenario, range(job.episodes), job.seed, config, progress)


def evaluate(
    controller: str,
    scenarios: Sequence[str | ScenarioSpec],
    episodes: int = 50,
    seed: int = 0,
    config: SimConfig | None = None,
    out_dir: str | Path | None = None,
    progress: bool = False,
    label: str | None = None,
    runner: Runner = fly_here,
) -> dict[str, ScenarioResult]:
    """Fly controller ``controller`` (a name, :func:`quad_sim.controllers.load_controller`) on
    every scenario with ``config`` (default: a policy's flight config, the thesis's for the
    baseline) and, with ``out_dir``, write ``results.json``, ``results.md``, ``ape.png`` and
    one ``trajectories_<scenario>.png`` per scenario.

    Returns:
        ``{scenario name: ScenarioResult}``.
    """
    if config is None:
        file = flight_config_file(controller)
        config = SimConfig.from_yaml(file) if file else SimConfig()
    jobs = [Job(str(controller), spec, episodes, seed, config)
            for spec in resolve_scenarios(scenarios)]
    flights = runner(jobs, progress)
    results = {job.scenario.name: flight.result(job.scenario.name, config.params.step_size)
               for job, flight in zip(jobs, flights)}
    if out_dir is not None:
        write_report(results, Path(out_dir), label or str(controller), config)
    return results


def results_table(results: dict[str, ScenarioResult], label: str) -> str:
    """Markdown table of the metrics beside the thesis paper's (docs/model.md §11), "(paper)"."""

    def fmt(value: float | None, unit: str = '') -> str:
        return '–' if value is None or np.isnan(value) else f'{value:.2f}{unit}'

    lines = [
        f'| scenario | episodes | FR ({label}) | FR (paper) | CR ({label}) | CR (paper) '
        f'| median APE ({label}) | median APE (paper) | success | mean progress '
        '| mean episode time |',
        '|---|---|---|---|---|---|---|---|---|---|---|',
    ]
    for name, res in results.items():
        m, th = res.metrics, THESIS_RESULTS.get(name, {})
        lines.append(
            f"| {name} | {m['episodes']} | {fmt(m['failure_rate'])} "
            f"| {fmt(th.get('failure_rate'))} | {fmt(m['collision_rate'])} "
            f"| {fmt(th.get('collision_rate'))} | {fmt(m['median_ape_m'], ' m')} "
            f"| {fmt(th.get('median_ape_m'), ' m')} | {fmt(m['success_rate'])} "
            f"| {fmt(m['mean_progress'])} | {fmt(m['mean_episode_time_s'], ' s')} |"
        )
    return '\n'.join(lines)


def write_report(
    results: dict[str, ScenarioResult], out_dir: Path, label: str, config: SimConfig
) -> list[Path]:
    """Write the JSON, markdown and figures; returns the files written."""
    from quad_sim import plots

    out_dir.mkdir(parents=True, exist_ok=True)
    files = [out_dir / 'results.json', out_dir / 'results.md']
    profile = config.disturbances.label
    files[0].write_text(json.dumps({n: {**r.metrics, 'profile': profile}
                                    for n, r in results.items()}, indent=2) + '\n')
    files[1].write_text(f'# Evaluation: {label}, profile {profile}\n\n'
                        f'{results_table(results, label)}\n')
    series = {n: (r.ape_mean, r.ape_std) for n, r in results.items()}
    files.append(plots.save(plots.ape_figure(series, config.params.step_size),
                            out_dir / 'ape.png'))
    for name, res in results.items():
        drawn = len(res.trajectories)
        fig = plots.trajectory_figure(res.layouts[:drawn], res.trajectories,
                                      f'{label} on {name} ({drawn} episodes)')
        files.append(plots.save(fig, out_dir / f'trajectories_{name}.png'))
    return files
