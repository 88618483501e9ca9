"""Evaluate a controller like the thesis (§3.8, §4): N seeded episodes per scenario, flown
together in one batched simulator, reported as FR, CR and median APE beside the thesis's
numbers, with APE_t and trajectory figures."""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from gymnasium.utils import seeding

from quad_sim.controllers import Controller
from quad_sim.core import metrics
from quad_sim.core.clock import DecisionClock
from quad_sim.core.config import SimConfig
from quad_sim.core.scenarios import BUILTIN
from quad_sim.core.scenarios import TRAINING
from quad_sim.core.scenarios import UNSEEN
from quad_sim.core.scenarios import Scenario
from quad_sim.core.scenarios import ScenarioSpec
from quad_sim.core.scenarios import get_scenario
from quad_sim.core.simulator import BatchSimulator
from quad_sim.core.simulator import EndReason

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
    """Per episode (T_i + 1, 3) NED positions, m."""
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


def run_episodes(
    controller: Controller,
    scenario: str | ScenarioSpec,
    episodes: int = 50,
    seed: int = 0,
    config: SimConfig | None = None,
    progress: bool = False,
) -> ScenarioResult:
    """Fly ``episodes`` episodes at once; episode k is drawn from a generator seeded
    ``seed + k`` (as vehicle k of ``make_vec_env(seed=seed)``), and ends as in the env."""
    spec = get_scenario(scenario)
    config = config if config is not None else SimConfig()
    sim = BatchSimulator(episodes, config)
    layouts = [spec.sample(seeding.np_random(seed + k)[0]) for k in range(episodes)]
    sim.reset(range(episodes), layouts)
    max_steps = config.reward.max_steps
    errors = np.zeros((max_steps, episodes))
    running_log = np.zeros((max_steps, episodes), dtype=bool)
    positions = np.zeros((max_steps + 1, episodes, 3))
    positions[0] = sim.x[:, :3]
    running = np.ones(episodes, dtype=bool)
    final_progress = np.zeros(episodes)
    collided = np.zeros(episodes, dtype=bool)
    reasons = np.zeros(episodes, dtype=np.int8)
    lengths = np.zeros(episodes, dtype=np.int64)
    start = time.perf_counter()
    tty = sys.stderr.isatty()
    lead, tail = ('\r', '') if tty else ('', '\n')
    t = 0
    clock = DecisionClock.for_config(config)
    for t in range(max_steps):
        if clock.decides(t):  # the env's decisions: the action is held in between
            actions, _ = controller.predict(sim.observation(slice(None)), deterministic=True)
        result = sim.step_actions(actions)
        positions[t + 1] = sim.x[:, :3]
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
            print(f'{lead}  {spec.name}: step {t + 1}, {running.sum()} of {episodes} '
                  f'episodes running, {time.perf_counter() - start:.0f} s', end=tail,
                  file=sys.stderr)
        if not running.any():
            break
    if progress and tty:
        print(file=sys.stderr)
    errors, running_log = errors[: t + 1], running_log[: t + 1]
    summary = metrics.summarize(final_progress, collided, errors, running_log,
                                config.params.step_size)
    mean, std = metrics.ape_series(errors, running_log)
    return ScenarioResult(
        spec.name,
        summary,
        mean,
        std,
        layouts,
        [positions[: lengths[k] + 1, k].copy() for k in range(episodes)],
        [EndReason(int(r)).label for r in reasons],
    )


def evaluate(
    controller: Controller,
    scenarios: Sequence[str | ScenarioSpec],
    episodes: int = 50,
    seed: int = 0,
    config: SimConfig | None = None,
    out_dir: str | Path | None = None,
    progress: bool = False,
    label: str = 'controller',
) -> dict[str, ScenarioResult]:
    """Run every scenario and, with ``out_dir``, write ``results.json``, ``results.md``,
    ``ape.png`` and one ``trajectories_<scenario>.png`` per scenario.

    Returns:
        ``{scenario name: ScenarioResult}``.
    """
    results = {}
    for spec in resolve_scenarios(scenarios):
        results[spec.name] = run_episodes(controller, spec, episodes, seed, config, progress)
    if out_dir is not None:
        write_report(results, Path(out_dir), label, config or SimConfig())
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
        shown = slice(0, 10)
        fig = plots.trajectory_figure(res.layouts[shown], res.trajectories[shown],
                                      f'{label} on {name} ({min(10, len(res.layouts))} episodes)')
        files.append(plots.save(fig, out_dir / f'trajectories_{name}.png'))
    return files
