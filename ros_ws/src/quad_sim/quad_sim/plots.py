"""Figures: 3D trajectories among the spheres, and APE over time (thesis Fig. 4.1-4.4).

Plots are drawn in a north-east-up view (NED z flipped) so "up" is up on the page.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use('Agg')

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from quad_sim.core import frames  # noqa: E402
from quad_sim.core.path import QPMI  # noqa: E402
from quad_sim.core.world.scenarios import Scenario  # noqa: E402


def _draw_scene(ax, scenario: Scenario, label_path: bool = True) -> None:
    path = QPMI(scenario.waypoints)
    curve = frames.ned_to_neu(path.position(np.linspace(0.0, path.length[0], 400)))
    ax.plot(*curve.T, color='tab:red', lw=1.5, label='path' if label_path else None)
    u, v = np.mgrid[0 : 2 * np.pi : 16j, 0 : np.pi : 9j]
    unit = np.stack((np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)), axis=-1)
    for c, r in zip(frames.ned_to_neu(scenario.centers), scenario.radii):
        x, y, z = np.moveaxis(c + r * unit, -1, 0)
        ax.plot_surface(x, y, z, color='tab:gray', alpha=0.25, linewidth=0)


def _equal_axes(ax, points: np.ndarray) -> None:
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2, 1.0)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_xlabel('north [m]')
    ax.set_ylabel('east [m]')
    ax.set_zlabel('up [m]')


def trajectory_figure(
    scenarios: Sequence[Scenario], trajectories: Sequence[np.ndarray], title: str
) -> plt.Figure:
    """3D view of episodes: the first scenario's path and spheres (all, if they differ) and
    each trajectory (T_i, 3) NED."""
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection='3d')
    same = all(np.array_equal(s.waypoints, scenarios[0].waypoints) for s in scenarios)
    for i, scenario in enumerate(scenarios[:1] if same else scenarios):
        _draw_scene(ax, scenario, label_path=i == 0)
    for i, traj in enumerate(trajectories):
        ax.plot(*frames.ned_to_neu(traj).T, lw=0.8, alpha=0.8, color='tab:blue',
                label='trajectory' if i == 0 else None)
    everything = np.concatenate([frames.ned_to_neu(t) for t in trajectories]
                                + [frames.ned_to_neu(s.waypoints) for s in scenarios])
    _equal_axes(ax, everything)
    ax.set_title(title)
    ax.legend(loc='upper left')
    fig.tight_layout()
    return fig


def add_points(fig: plt.Figure, points: np.ndarray, label: str) -> None:
    """Scatter NED points (M, 3) into a :func:`trajectory_figure`'s first panel."""
    fig.axes[0].scatter(*frames.ned_to_neu(points).T, s=2, color='tab:orange', alpha=0.5,
                        label=label)
    fig.axes[0].legend(loc='upper left')


def ape_figure(series: dict[str, tuple[np.ndarray, np.ndarray]], step_size: float) -> plt.Figure:
    """APE_t with a ±1 std band for each scenario: ``{name: (mean (T,), std (T,))}``."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for name, (mean, std) in series.items():
        t = np.arange(len(mean)) * step_size
        (line,) = ax.plot(t, mean, lw=1.2, label=name)
        ax.fill_between(t, np.maximum(mean - std, 0.0), mean + std, alpha=0.2,
                        color=line.get_color())
    ax.set_xlabel('time [s]')
    ax.set_ylabel('APE [m]')
    ax.set_title('Average path error over the running episodes (±1 std)')
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    return fig


def save(fig: plt.Figure, file: str | Path) -> Path:
    file = Path(file)
    file.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(file, dpi=110)
    plt.close(fig)
    return file


def render_episode(scenario: Scenario, trajectory: np.ndarray) -> np.ndarray:
    """RGB image (H, W, 3) uint8 of one episode so far (for ``env.render()``)."""
    fig = trajectory_figure([scenario], [trajectory], scenario.name)
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return image
