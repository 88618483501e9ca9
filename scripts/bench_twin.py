#!/usr/bin/env python3
"""Twin throughput and timing over real DDS (this machine only: LOCALHOST discovery).

Prints a markdown table of:
- DDS round trip between two processes (the floor everything stands on);
- lockstep: the full four-node loop (sim, LIDAR, policy) over one episode on ``3d``, flown by
  the baseline and by the shipped policy (with its config), with the twin's defaults and
  without busy polling (``--busy-poll 0``), and the shipped policy sending rotor forces every
  step instead of its action every decision (``--command rotor_forces``; not where it flies
  with collision prevention, which only the sim node can run), and each with the live
  Foxglove view streaming to a client subscribed to every channel (``--foxglove``): steps/s
  and real-time factor (timed by the sim, from its first step to the last);
- realtime: ``--realtime-seconds`` at 100 Hz, the period's median and p99 deviation from
  10 ms (as the odometry arrives) and the count of steps flown on the failsafe;
- inference latency of the baseline and of a PPO policy with the thesis network (median, p99
  per call, as the policy node calls it);
- what bounds lockstep: each part of the nodes' per-step callbacks (conversions, core,
  publishing to no subscriber) timed in this one process, and the rate their sum allows with
  free delivery, all in series or with the parts that overlap the LIDAR scan on another core.

    python scripts/bench_twin.py [--realtime-seconds 60] [--quick]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(60 + os.getpid() % 30))

import rclpy  # noqa: E402
from rclpy.node import Node  # noqa: E402
from std_msgs.msg import Header  # noqa: E402

from quad_sim.core.config import SimConfig  # noqa: E402
from quad_sim.ros import conversions as conv  # noqa: E402
from quad_sim.ros import topics  # noqa: E402


def start(*argv: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, *argv], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def stop(p: subprocess.Popen) -> None:
    if p.poll() is None:
        os.killpg(p.pid, signal.SIGINT)
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)


def echo_main() -> None:
    rclpy.init()
    node = Node('echo')
    pub = node.create_publisher(Header, 'pong', topics.STREAM)
    node.create_subscription(Header, 'ping', pub.publish, topics.STREAM)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    rclpy.try_shutdown()


def spin_until(node: Node, done, timeout: float) -> None:
    end = time.monotonic() + timeout
    while not done():
        if time.monotonic() > end:
            raise TimeoutError('benchmark timed out')
        rclpy.spin_once(node, timeout_sec=0.05)


def round_trip(node: Node, count: int) -> np.ndarray:
    echo = start(__file__, '--echo')
    got: list[float] = []
    pub = node.create_publisher(Header, 'ping', topics.STREAM)
    node.create_subscription(Header, 'pong', lambda m: got.append(time.perf_counter()),
                             topics.STREAM)
    try:
        spin_until(node, lambda: pub.get_subscription_count() > 0, 60)
        pub.publish(Header())
        spin_until(node, lambda: len(got) > 0, 60)  # warm, and both sides matched
        times = []
        for _ in range(count):
            n, t0 = len(got), time.perf_counter()
            pub.publish(Header())
            spin_until(node, lambda n=n: len(got) > n, 10)
            times.append(got[-1] - t0)
        return 1e3 * np.array(times)
    finally:
        stop(echo)


def lockstep(node: Node, ends: list[dict], *twin_args: str) -> tuple[int, float]:
    """Steps and steps/s of one twin episode on ``3d`` (``ends``: filled by a subscriber to
    ``episode/end``), from the sim's own clock of it in the episode's end message: a per-step
    subscriber here would slow the loop it measures. With ``--foxglove PORT`` a client in
    another process subscribes to every channel of the live view and reads until it closes;
    the twin waits for it (``--observers``: it subscribes to odom once it has subscribed)."""
    ends.clear()
    viewer = None
    if '--foxglove' in twin_args:
        port = twin_args[twin_args.index('--foxglove') + 1]
        viewer = start(__file__, '--view-client', port)
        twin_args = (*twin_args, '--observers', '1')
    twin = start('-m', 'quad_sim.ros.twin', '--scenario', '3d', '--seed', '0', *twin_args)
    try:
        spin_until(node, lambda: twin.poll() is not None and ends, 600)
    finally:
        stop(twin)
        if viewer is not None:
            stop(viewer)
    steps = int(ends[-1]['step'])
    return steps, steps / float(ends[-1]['wall_time_s'])


def lockstep_loops() -> list[tuple[str, list[str]]]:
    """The loops to time: the baseline (thesis config: a decision every step, nothing reads
    the LIDAR) and the shipped policy with its config (it reads the LIDAR at its decisions,
    every 10 steps), with the twin's defaults (actions, which the sim flies between the
    decisions; busy polling); then without busy polling (``--busy-poll 0``), and the shipped
    policy sending rotor forces every step (``--command rotor_forces``)."""
    loops = [('baseline', ['--controller', 'baseline'])]
    shipped = Path(__file__).resolve().parents[1] / 'policies' / 'default'
    if (shipped / 'model.zip').is_file():
        loops.append(('shipped policy', ['--controller', str(shipped / 'model.zip'),
                                         '--config', str(shipped / 'sim.yaml')]))
    variants = [('', []), (', --busy-poll 0', ['--busy-poll', '0'])]
    out = [(f'{name}{label}', args + extra) for label, extra in variants
           for name, args in loops]
    out += [(f'{name}, live view with a client', args + ['--foxglove', str(free_port())])
            for name, args in loops]
    if len(loops) > 1:
        if not SimConfig.from_yaml(shipped / 'sim.yaml').prevents_collisions:
            out.append(('shipped policy, --command rotor_forces',
                        loops[1][1] + ['--command', 'rotor_forces']))
        else:
            print('shipped policy, --command rotor_forces: not timed, its collision prevention '
                  'runs in the sim node (the policy node refuses rotor forces)', file=sys.stderr)
    return out


def realtime(node: Node, seconds: float) -> tuple[np.ndarray, int]:
    arrivals: list[float] = []
    missed = {'n': 0}

    def on_status(m):
        missed['n'] = int(conv.status_values(m)['missed_commands'])

    node.create_subscription(conv.Odometry, topics.ODOM,
                             lambda m: arrivals.append(time.perf_counter()), topics.DEEP)
    node.create_subscription(conv.DiagnosticStatus, topics.STATUS, on_status, topics.DEEP)
    procs = [start('-m', f'quad_sim.ros.{n}', '--ros-args', *p) for n, p in (
        ('path_node', ['-p', 'scenario:=3d', '-p', 'seed:=0']),
        ('lidar_node', []), ('policy_node', ['-p', 'controller:=baseline']),
        ('sim_node', ['-p', 'mode:=realtime']))]
    try:
        spin_until(node, lambda: len(arrivals) > 200, 60)  # running, discovery settled
        n0, miss0 = len(arrivals), missed['n']
        end = time.monotonic() + seconds
        spin_until(node, lambda: time.monotonic() > end, seconds + 30)
        period = np.diff(np.array(arrivals[n0:])) * 1e3
        return period, missed['n'] - miss0
    finally:
        for p in procs:
            stop(p)


def inference() -> dict[str, np.ndarray]:
    import tempfile
    from pathlib import Path

    from quad_policy import PolicyController
    from quad_sim.core.vehicle.baseline import BaselineController
    from quad_train.config import TrainConfig
    from quad_train.run_folder import save_policy
    from quad_train.train import build_model

    obs = {'navigation': np.zeros((1, 17), np.float32),
           'lidar': np.zeros((1, 1, 15, 15), np.float32)}
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        model = build_model(dataclasses.replace(TrainConfig.load('thesis'), n_envs=1),
                            Path(tmp), None)
        config = TrainConfig.load('thesis')
        policy = PolicyController(save_policy(model, Path(tmp) / 'thesis', config.sim))
        for name, ctl in (('baseline', BaselineController()), ('thesis CNN PPO', policy)):
            for _ in range(50):
                ctl.predict(obs)
            times = []
            for _ in range(2000):
                t0 = time.perf_counter()
                ctl.predict(obs)
                times.append(time.perf_counter() - t0)
            out[name] = 1e3 * np.array(times)
    return out


def callback_costs(steps: int = 2000) -> dict[str, float]:
    """Median ms of each part of the lockstep nodes' per-step callbacks, called directly in
    this process (conversions, core, publishing to no subscriber; baseline controller; the
    vehicle hovers 10 m before a sphere, so every ray is cast against it). In the loop the
    parts run in this order, those marked 'overlapped' beside the others on another core: the
    sim integrating and publishing the state, then scoring it (overlapped); the LIDAR node's
    scan of it (overlapped: the baseline reads none); the policy node answering the state."""
    from quad_sim.core.world.scenarios import BUILTIN
    from quad_sim.ros import wire
    from quad_sim.ros.lidar_node import LidarNode
    from quad_sim.ros.policy_node import PolicyNode
    from quad_sim.ros.sim_node import SimNode

    layout = BUILTIN['vertical'].sample(np.random.default_rng(0))
    layout = dataclasses.replace(layout, centers=np.array([[15.0, 0.0, 0.0]]),
                                 radii=np.array([4.0]), start_position=np.zeros(3))
    stamp = conv.to_time(0.0)
    sim, lidar, policy = SimNode(), LidarNode(), PolicyNode()
    sim._on_path(conv.waypoints_to_path(layout.waypoints, stamp))
    sim._on_obstacles(conv.spheres_to_markers(layout.centers, layout.radii, stamp))
    sim._on_start(conv.start_to_pose(layout.start_position, layout.start_yaw, stamp))
    lidar._on_obstacles(conv.spheres_to_markers(layout.centers, layout.radii, stamp))
    policy._on_path(conv.waypoints_to_path(layout.waypoints, stamp))
    sent: list[tuple[bytes, float]] = []
    publish = sim.odom_pub.publish

    def publish_and_keep(msg):  # the next nodes answer the very message the sim sent
        publish(msg)
        sent.append((msg, time.perf_counter()))
    sim.odom_pub.publish = publish_and_keep
    names = ('sim_node to odom', 'sim_node scoring (overlapped)',
             'lidar_node scan (overlapped)', 'policy_node answering the state')
    times: dict[str, list[float]] = {name: [] for name in names}
    hover = conv.forces_to_command(np.full(4, sim.config.params.hover_force), stamp)
    for _ in range(steps):
        t0 = time.perf_counter()
        sim.step(conv.command_to_forces(hover))
        t2 = time.perf_counter()
        odom, t1 = sent.pop()
        lidar.scan(*wire.read_odometry(odom)[::-1])
        t3 = time.perf_counter()
        policy._on_odom(odom)
        t4 = time.perf_counter()
        for name, dt in zip(names, (t1 - t0, t2 - t1, t3 - t2, t4 - t3)):
            times[name].append(dt)
    for node in (sim, lidar, policy):
        node.destroy_node()
    return {name: 1e3 * float(np.median(t[100:])) for name, t in times.items()}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def view_client_main(port: int) -> None:
    """A client of the live view: subscribes to every channel, reads until the server goes;
    once subscribed, it subscribes to odom, which the twin waits for (``--observers``)."""
    import asyncio
    import json

    import websockets

    rclpy.init()
    node = Node('bench_view_client')

    async def run() -> None:
        while True:
            try:
                ws = await websockets.connect(f'ws://127.0.0.1:{port}',
                                              subprotocols=['foxglove.sdk.v1'])
                break
            except OSError:
                await asyncio.sleep(0.2)
        watching = None
        async for frame in ws:
            if isinstance(frame, str) and json.loads(frame)['op'] == 'advertise':
                channels = json.loads(frame)['channels']
                await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                    {'id': c['id'], 'channelId': c['id']} for c in channels]}))
                # Never read (nothing spins this node): it only tells the twin to start.
                watching = watching or node.create_subscription(
                    conv.Odometry, topics.ODOM, lambda m: None, topics.STREAM)

    try:
        asyncio.run(run())
    except Exception:  # noqa: BLE001 (the server went: the twin stopped)
        pass
    node.destroy_node()
    rclpy.try_shutdown()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--realtime-seconds', type=float, default=60.0)
    parser.add_argument('--quick', action='store_true', help='10 s realtime, 200 round trips')
    parser.add_argument('--echo', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('--view-client', type=int, default=0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.echo:
        return echo_main()
    if args.view_client:
        return view_client_main(args.view_client)
    seconds = 10.0 if args.quick else args.realtime_seconds
    # The callbacks' policy node flies the baseline (not every entry point's default).
    rclpy.init(args=['--ros-args', '-p', 'policy_node:controller:=baseline'])
    node = Node('bench_twin')
    rtt = round_trip(node, 200 if args.quick else 1000)
    ends: list[dict] = []
    node.create_subscription(conv.DiagnosticStatus, topics.EPISODE_END,
                             lambda m: ends.append(conv.status_values(m)), topics.EVENTS)
    loops = [(name, *lockstep(node, ends, *args)) for name, args in lockstep_loops()]
    period, missed = realtime(node, seconds)
    costs = callback_costs()
    node.destroy_node()
    rclpy.try_shutdown()
    latency = inference()
    dev = np.abs(period - 10.0)
    rmw = os.environ.get('RMW_IMPLEMENTATION', 'default RMW (Fast DDS)')
    print(f'machine: {os.cpu_count()} cores; {rmw}, EventsExecutor nodes\n')
    print('| measurement | value |\n|---|---|')
    print(f'| DDS round trip, 2 processes | median {np.median(rtt):.3f} ms, '
          f'p99 {np.percentile(rtt, 99):.3f} ms |')
    for name, steps, rate in loops:
        print(f'| lockstep loop (sim, LIDAR, policy), {name} on 3d | {steps} steps at '
              f'{rate:,.0f} steps/s = {rate * 0.01:.1f}x real time |')
    print(f'| realtime 100 Hz over {seconds:.0f} s | period median {np.median(period):.2f} ms,'
          f' |deviation| p99 {np.percentile(dev, 99):.2f} ms, {missed} failsafe steps |')
    for name, lat in latency.items():
        print(f'| inference, {name} | median {np.median(lat):.3f} ms, '
              f'p99 {np.percentile(lat, 99):.3f} ms |')
    for name, ms in costs.items():
        print(f'| per-step callback of {name}, in one process | median {ms:.3f} ms |')
    total = sum(costs.values())
    critical = sum(ms for name, ms in costs.items() if 'overlapped' not in name)
    print(f'| lockstep bound by the callbacks alone (free DDS), all in series | {total:.3f} ms '
          f'per step = {1e3 / total:,.0f} steps/s |')
    print(f'| the same, the overlapped parts on another core | {critical:.3f} ms per step = '
          f'{1e3 / critical:,.0f} steps/s |')


if __name__ == '__main__':
    main()
