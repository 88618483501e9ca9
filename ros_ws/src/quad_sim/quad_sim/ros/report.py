"""report: the episode metrics and figures of a recorded twin run, from the bag alone.

    report BAG [--out DIR]

Reads the layout (``path``, ``obstacles``), the true states (``ground_truth``; ``odom``, the
estimate, in a bag recorded before there was one), the per-step episode status
and the scans; prints the thesis's metrics per bag (FR, CR, median APE, success, progress,
episode time) over the episodes that ended (one the recording cut off before its end is counted
apart, ``episodes_cut``, not scored as a failure; a bag cut short is read to its last complete
chunk and said so) and writes ``report.json``, ``report.md``, ``trajectory.png`` (3D path,
spheres, trajectory and LIDAR hits) and ``ape.png`` into DIR (default: the bag folder).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from quad_sim.core import frames
from quad_sim.core.world import metrics
from quad_sim.core.world.scenarios import Scenario
from quad_sim.ros import bag
from quad_sim.ros import conversions as conv
from quad_sim.ros import topics


def episodes_of(records: list[bag.Record]) -> dict[str, object]:
    """Layout, trajectories, per-step status and LIDAR hits of the recorded episodes."""
    layout: dict[str, object] = {}
    states: dict[str, dict[tuple[int, int], np.ndarray]] = {topics.ODOM: {},
                                                             topics.GROUND_TRUTH: {}}
    status: dict[tuple[int, int], dict[str, str]] = {}
    hits = []
    for r in records:
        topic = r.topic.lstrip('/')
        if topic == topics.PATH and 'path' not in layout:
            layout['path'] = conv.path_to_waypoints(r.message())
        elif topic == topics.OBSTACLES and 'obstacles' not in layout:
            layout['obstacles'] = conv.markers_to_spheres(r.message())
        elif topic in states:
            m = r.message()
            states[topic][conv.stamp_key(m.header.stamp)] = conv.odometry_to_state(m)
        elif topic == topics.STATUS:
            values = conv.status_values(r.message())
            # Keyed by episode and step: re-sent states repeat a key with the same values.
            status[(int(values['episode']), int(values['step']))] = values
        elif topic == topics.SCAN and len(hits) < 400:
            cloud = np.frombuffer(bytes(r.message().data), '<f4').reshape(-1, 4)
            ok = np.isfinite(cloud[:, 3])
            hits.extend(frames.enu_to_ned(cloud[ok, :3].astype(float)))
    if 'path' not in layout or not status:
        raise ValueError('the bag holds no path or no episode status: is it a twin recording?')
    truth = states[topics.GROUND_TRUTH] or states[topics.ODOM]
    return {'layout': layout, 'truth': truth, 'status': status, 'hits': np.array(hits)}


def summarize(data: dict[str, object], step_size: float) -> dict[str, float | int]:
    """The metrics of the episodes that ended, and how many the recording cut off."""
    status: dict = data['status']
    everyone = sorted({e for e, _ in status})
    ended = {e for (e, _), v in status.items() if v.get('end_reason')}
    episodes = [e for e in everyone if e in ended]
    if not episodes:
        return {'episodes': 0, 'episodes_cut': len(everyone)}
    steps = max(s for _, s in status) + 1
    errors = np.zeros((steps, len(episodes)))
    running = np.zeros((steps, len(episodes)), dtype=bool)
    progress, collided = np.zeros(len(episodes)), np.zeros(len(episodes), dtype=bool)
    for j, e in enumerate(episodes):
        rows = sorted((s, v) for (ep, s), v in status.items() if ep == e and s > 0)
        for s, v in rows:
            errors[s - 1, j] = np.hypot(float(v['cross_track_error']),
                                        float(v['vertical_track_error']))
            running[s - 1, j] = True
        last = rows[-1][1] if rows else status[(e, 0)]
        progress[j] = float(last['progress'])
        collided[j] = last['collision'] == 'True'
    return {**metrics.summarize(progress, collided, errors, running, step_size),
            'episodes_cut': len(everyone) - len(episodes)}


def write(data: dict[str, object], summary: dict, out: Path, name: str,
          step_size: float = 0.01) -> list[Path]:
    from quad_sim import plots

    out.mkdir(parents=True, exist_ok=True)
    centers, radii = data['layout'].get('obstacles', (np.zeros((0, 3)), np.zeros(0)))
    waypoints = data['layout']['path']
    scenario = Scenario(name, waypoints, centers, radii, waypoints[0], 0.0)
    trajectory = np.array([x[:3] for _, x in sorted(data['truth'].items())])
    fig = plots.trajectory_figure([scenario], [trajectory], f'{name}: trajectory')
    if len(data['hits']):
        plots.add_points(fig, data['hits'], 'LIDAR hits')
    files = [plots.save(fig, out / 'trajectory.png')]
    status = data['status']
    errors = [np.hypot(float(v['cross_track_error']), float(v['vertical_track_error']))
              for _, v in sorted(status.items())]
    series = {name: (np.array(errors), np.zeros(len(errors)))}
    files.append(plots.save(plots.ape_figure(series, step_size), out / 'ape.png'))
    (out / 'report.json').write_text(json.dumps(summary, indent=2) + '\n')
    table = '\n'.join(['| metric | value |', '|---|---|'] +
                      [f'| {k} | {v:.3f} |' if isinstance(v, float) else f'| {k} | {v} |'
                       for k, v in summary.items()])
    (out / 'report.md').write_text(f'# Report: {name}\n\n{table}\n')
    print(table)
    return files + [out / 'report.json', out / 'report.md']


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='report', description=__doc__.splitlines()[0])
    parser.add_argument('bag', help='bag folder or .mcap file')
    parser.add_argument('--out', default=None, help='output folder (default: the bag folder)')
    parser.add_argument('--step-size', type=float, default=0.01, help='sim step, s')
    args = parser.parse_args(argv)
    try:
        contents = bag.read(args.bag)
        data = episodes_of(contents.records)
    except (FileNotFoundError, ValueError, conv.MessageError) as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    if not contents.complete:
        print(f'report: {args.bag} was cut short (no summary: its recorder was killed?); '
              'read to its last complete chunk', file=sys.stderr)
    folder = Path(args.bag) if Path(args.bag).is_dir() else Path(args.bag).parent
    summary = summarize(data, args.step_size)
    write(data, summary, Path(args.out) if args.out else folder, folder.name, args.step_size)
    return 0


if __name__ == '__main__':
    sys.exit(main())
