"""Robustness curves: FR, CR and median APE of controllers against the mean wind speed and
the LIDAR's range noise, each level a world of its own (docs/training.md).

Every level is the base profile (``realistic`` by default) with one figure set: the steady
wind's speed fixed at the level (its turbulence follows it, as the profile's relation says),
or the LIDAR's σ. The rates carry Wilson 95 % intervals: with 50 episodes, 0 failures still
allows a rate up to 7 %.
"""

from __future__ import annotations

import csv
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from dataclasses import replace
from pathlib import Path

from quad_sim.controllers import load_controller
from quad_sim.core.world.disturbances import Disturbances
from quad_sim.core.world.disturbances import load_profile
from quad_sim.core.world.scenarios import get_scenario
from quad_train.evaluate import Job
from quad_train.evaluate import Runner
from quad_train.evaluate import fly_here

WINDS = (0.0, 2.0, 4.0, 6.0, 8.0)
"""Mean wind speeds of the wind curve, m/s."""
LIDAR_SIGMAS = (0.0, 0.03, 0.1, 0.3)
"""LIDAR range σ of the noise curve, m."""
Z95 = 1.959963984540054


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a rate of ``successes`` in ``n`` trials."""
    if n <= 0:
        raise ValueError(f'n must be >= 1, got {n}')
    p = successes / n
    denominator = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denominator
    # At p = 0 (or 1) the bound is p itself, but for rounding: keep p inside its interval.
    return max(0.0, min(p, centre - half)), min(1.0, max(p, centre + half))


@dataclass(frozen=True)
class Point:
    """One controller at one level."""

    controller: str
    scenario: str
    axis: str
    """``wind`` (m/s) or ``lidar_sigma`` (m)."""
    level: float
    episodes: int
    failures: int
    collisions: int
    median_ape_m: float | None

    @property
    def failure_rate(self) -> float:
        return self.failures / self.episodes

    @property
    def collision_rate(self) -> float:
        return self.collisions / self.episodes

    def row(self) -> dict:
        fr, cr = wilson(self.failures, self.episodes), wilson(self.collisions, self.episodes)
        return {'controller': self.controller, 'scenario': self.scenario, 'axis': self.axis,
                'level': self.level,
                'episodes': self.episodes, 'failure_rate': self.failure_rate,
                'failure_rate_low': fr[0], 'failure_rate_high': fr[1],
                'collision_rate': self.collision_rate, 'collision_rate_low': cr[0],
                'collision_rate_high': cr[1], 'median_ape_m': self.median_ape_m}


def level_world(base: Disturbances, axis: str, level: float) -> Disturbances:
    """The base world with one figure set to ``level``."""
    if axis == 'wind':
        return replace(base, wind=replace(base.wind, mean_speed=(level, level)),
                       name=f'{base.name}, wind {level:g} m/s')
    if axis == 'lidar_sigma':
        return replace(base, lidar=replace(base.lidar, range_sigma=level),
                       name=f'{base.name}, LIDAR sigma {level:g} m')
    raise ValueError(f"axis must be 'wind' or 'lidar_sigma', got {axis!r}")


def robustness(
    controllers: Sequence[str],
    scenarios: Sequence[str] = ('3d-obstacles',),
    episodes: int = 50,
    seed: int = 0,
    profile: str | Path = 'realistic',
    winds: Sequence[float] = WINDS,
    lidar_sigmas: Sequence[float] = LIDAR_SIGMAS,
    progress: bool = True,
    runner: Runner = fly_here,
) -> list[Point]:
    """Fly every controller on every scenario at every level, the same seeds at every level:
    one job per controller, scenario and level, flown by ``runner`` (here, or sharded on
    Ray)."""
    base = load_profile(profile)
    for name, levels in (('winds', winds), ('lidar_sigmas', lidar_sigmas)):
        if any(not (v >= 0 and math.isfinite(v)) for v in levels):
            raise ValueError(f'{name} must be finite and >= 0, got {list(levels)}')
    if not winds and not lidar_sigmas:
        raise ValueError('no levels: give winds, LIDAR sigmas or both')
    # Every world and controller first: a bad level or name fails before anything flies.
    specs = [get_scenario(s) for s in ([scenarios] if isinstance(scenarios, str)
                                       else scenarios)]
    flown = {name: load_controller(name, None)[1] for name in controllers}
    grid = [(axis, float(level), name, spec)
            for axis, values in (('wind', winds), ('lidar_sigma', lidar_sigmas))
            for level in values for name in flown for spec in specs]
    jobs = [Job(name, spec, episodes, seed,
                flown[name].with_profile(level_world(base, axis, level)))
            for axis, level, name, spec in grid]
    points = []
    for (axis, level, name, spec), job, flight in zip(grid, jobs, runner(jobs, False)):
        m = flight.result(spec.name, job.config.params.step_size).metrics
        n = int(m['episodes'])
        points.append(Point(name, spec.name, axis, level, n, round(m['failure_rate'] * n),
                            round(m['collision_rate'] * n), m['median_ape_m']))
        if progress:
            p = points[-1]
            print(f'  {name} on {spec.name} at {axis} {level:g}: FR {p.failure_rate:.2f}, '
                  f'CR {p.collision_rate:.2f}', file=sys.stderr)
    return points


def table(points: Sequence[Point]) -> str:
    """A markdown table of the points, rates with their 95 % intervals."""
    lines = ['| controller | scenario | axis | level | episodes | FR [95 % CI] | CR [95 % CI] '
             '| median APE |', '|---|---|---|---|---|---|---|---|']
    for p in points:
        r = p.row()
        ape = '–' if p.median_ape_m is None else f'{p.median_ape_m:.2f} m'
        unit = 'm/s' if p.axis == 'wind' else 'm'
        lines.append(f'| {p.controller} | {p.scenario} | {p.axis} | {p.level:g} {unit} | '
                     f'{p.episodes} | '
                     f'{p.failure_rate:.2f} [{r["failure_rate_low"]:.2f}, '
                     f'{r["failure_rate_high"]:.2f}] | {p.collision_rate:.2f} '
                     f'[{r["collision_rate_low"]:.2f}, {r["collision_rate_high"]:.2f}] | '
                     f'{ape} |')
    return '\n'.join(lines)


def figure(points: Sequence[Point], title: str):
    """FR, CR and median APE against each axis, per controller, with the rates' intervals."""
    from quad_sim import plots

    plt = plots.plt
    axes_names = [a for a in ('wind', 'lidar_sigma') if any(p.axis == a for p in points)]
    fig, axes = plt.subplots(len(axes_names), 3, figsize=(13, 3.6 * len(axes_names)),
                             squeeze=False)
    labels = {'wind': 'mean wind speed [m/s]', 'lidar_sigma': 'LIDAR range sigma [m]'}
    for row, axis in zip(axes, axes_names):
        several = len({p.scenario for p in points}) > 1
        for controller, scenario in dict.fromkeys((p.controller, p.scenario) for p in points):
            mine = [p for p in points if p.axis == axis and p.controller == controller
                    and p.scenario == scenario]
            name = f'{controller} on {scenario}' if several else controller
            x = [p.level for p in mine]
            for ax, key in zip(row[:2], ('failure_rate', 'collision_rate')):
                rows = [p.row() for p in mine]
                y = [r[key] for r in rows]
                err = [[r[key] - r[f'{key}_low'] for r in rows],
                       [r[f'{key}_high'] - r[key] for r in rows]]
                ax.errorbar(x, y, yerr=err, marker='o', capsize=3, label=name)
            row[2].plot(x, [p.median_ape_m for p in mine], marker='o', label=name)
        for ax, what in zip(row, ('failure rate (95 % CI)', 'collision rate (95 % CI)',
                                  'median APE [m]')):
            ax.set_xlabel(labels[axis])
            ax.set_ylabel(what)
            ax.grid(alpha=0.3)
        row[0].set_ylim(-0.02, 1.02)
        row[1].set_ylim(-0.02, 1.02)
        row[0].legend()
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def write(points: Sequence[Point], out_dir: Path, title: str) -> list[Path]:
    """``robustness.json``, ``robustness.csv``, ``robustness.md`` and ``robustness.png``."""
    from quad_sim import plots

    out_dir.mkdir(parents=True, exist_ok=True)
    rows = [p.row() for p in points]
    files = [out_dir / f'robustness.{ext}' for ext in ('json', 'csv', 'md', 'png')]
    files[0].write_text(json.dumps(rows, indent=2) + '\n')
    with files[1].open('w', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    files[2].write_text(f'# Robustness: {title}\n\n{table(points)}\n')
    plots.save(figure(points, title), files[3])
    return files
