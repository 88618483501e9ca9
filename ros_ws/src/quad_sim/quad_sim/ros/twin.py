"""twin: start the digital twin, one OS process per node, supervise it, stop it cleanly.

    twin --scenario 3d-obstacles --seed 0 --controller default --mode lockstep \\
         --record runs/x --episodes 1

It starts the nodes of the twin's graph (:mod:`quad_sim.ros.graph`: path_node, sim_node,
lidar_node and policy_node, and recorder_node with ``--record``; a trained policy's flight
config goes to every node unless ``--config`` is given), watches ``episode/end``, asks
path_node for the next episode until ``--episodes`` have ended, then stops every node (SIGINT
to its process group, then SIGTERM, then SIGKILL). Ctrl-C or SIGTERM stop it the same way; a
node that dies stops the twin, which says which node and with what exit code. Exit code: 0 when
every episode ended, 1 otherwise, 2 for a bad option or a policy that is not there.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass

import rclpy
from rclpy.node import Node
from std_srvs.srv import Trigger

from quad_sim.ros import conversions as conv
from quad_sim.ros import graph
from quad_sim.ros import runtime
from quad_sim.ros import topics


@dataclass
class Child:
    name: str
    argv: list[str]
    process: subprocess.Popen | None = None

    def start(self) -> None:
        # Its own process group: a signal reaches the node and anything it started. And a
        # SIGKILL when the twin dies without stopping it (killed itself): no node outlives it.
        self.process = subprocess.Popen(self.argv, start_new_session=True,
                                        preexec_fn=_terminate_with_parent)

    def stop(self, timeout: float = 5.0) -> int | None:
        p = self.process
        if p is None or p.poll() is not None:
            return None if p is None else p.returncode
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            try:
                os.killpg(p.pid, sig)
            except ProcessLookupError:
                break
            try:
                return p.wait(timeout)
            except subprocess.TimeoutExpired:
                continue
        return p.poll()


def _terminate_with_parent() -> None:
    """In a child, before it runs: SIGKILL it when its parent dies (Linux's
    PR_SET_PDEATHSIG; elsewhere nothing).

    Not SIGTERM: a node told to stop as its peers vanish all at once can hang in rclpy's
    EventsExecutor (seen under load: every thread waiting on a lock, deaf to signals), and
    with its supervisor gone nothing would escalate. A twin that stops normally stops its
    nodes itself (SIGINT, then SIGTERM, then SIGKILL); a recording cut so is mended by
    ``reindex``."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def node_argv(module: str, params: dict[str, object]) -> list[str]:
    argv = [sys.executable, '-m', f'quad_sim.ros.{module}', '--ros-args']
    for key, value in params.items():
        argv += ['-p', f'{key}:={graph.text(value)}']
    return argv


def children(options: graph.Options) -> list[Child]:
    """The twin's nodes (:func:`graph.nodes`) as processes of this Python."""
    return [Child(n.executable, node_argv(n.executable, n.parameters))
            for n in graph.nodes(options)]


class Supervisor(Node):
    """Counts finished episodes and asks for the next one."""

    def __init__(self, episodes: int) -> None:
        super().__init__('twin')
        self.episodes = episodes
        self.ended: list[dict[str, str]] = []
        self.seen: set[str] = set()
        self.next_client = self.create_client(Trigger, topics.NEXT_EPISODE)
        # The end of each episode only: a per-step subscriber would be one more process to
        # wake every step (~10 % of the lockstep rate on 2 cores).
        runtime.subscribe(self, conv.DiagnosticStatus, topics.EPISODE_END, self._on_status,
                          topics.EVENTS)

    def _on_status(self, msg: conv.DiagnosticStatus) -> None:
        values = conv.status_values(msg)
        # Only the sim's: a status without its keys (a peer's) is none of ours.
        if not {'end_reason', 'episode', 'step', 'progress'} <= values.keys():
            return
        if not values['end_reason'] or values['episode'] in self.seen:
            return
        self.seen.add(values['episode'])
        self.ended.append(values)
        self.get_logger().info(
            f"episode {values['episode']} ended: {values['end_reason']} after "
            f"{values['step']} steps, progress {values['progress'][:5]}")
        if len(self.ended) < self.episodes:
            self.next_client.call_async(Trigger.Request())

    @property
    def done(self) -> bool:
        return len(self.ended) >= self.episodes


def parse_args(argv: Sequence[str] | None) -> tuple[graph.Options, argparse.Namespace]:
    """The graph's options (:func:`graph.arguments`) and the supervisor's own flags."""
    parser = argparse.ArgumentParser(prog='twin', description=__doc__.splitlines()[0])
    for name, default, description in graph.arguments():
        flag = '--' + name.replace('_', '-')
        if name in ('mode', 'command', 'use_sim_time'):
            choices = {'mode': topics.MODES, 'command': topics.COMMANDS,
                       'use_sim_time': graph.SIM_TIME}[name]
            parser.add_argument(flag, choices=choices, default=default, help=description)
        elif name == 'foxglove':
            parser.add_argument(flag, type=int, nargs='?', const=topics.FOXGLOVE_PORT,
                                default=default, metavar='PORT', help=description)
        else:
            parser.add_argument(flag, type=type(default), default=default,
                                help=f'{description} (default: %(default)r)')
    parser.add_argument('--episodes', type=int, default=1, help='episodes to fly')
    parser.add_argument('--timeout', type=float, default=0.0,
                        help='stop after this many wall seconds (0: no limit)')
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error('--episodes must be >= 1')
    try:
        options = graph.Options(**{name: getattr(args, name) for name, _, _ in graph.arguments()})
    except ValueError as err:
        parser.error(str(err))
    return options, args


def main(argv: Sequence[str] | None = None) -> int:
    options, args = parse_args(argv)
    try:
        nodes = children(options)
    except (ValueError, FileNotFoundError) as err:  # a policy that is not there
        print(f'twin: error: {err}', file=sys.stderr)
        return 2
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    rclpy.init(args=None)
    supervisor = Supervisor(args.episodes)
    stopping = {'why': ''}

    def on_signal(signum, frame):  # noqa: ARG001
        stopping['why'] = signal.Signals(signum).name

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    start = time.monotonic()
    code = 1
    try:
        for child in nodes:
            child.start()
        while not stopping['why']:
            rclpy.spin_once(supervisor, timeout_sec=0.1)
            if supervisor.done:
                code = 0
                stopping['why'] = f'{args.episodes} episode(s) done'
            for child in nodes:
                if child.process.poll() is not None:
                    stopping['why'] = (f'{child.name} exited with code '
                                       f'{child.process.returncode}')
            if args.timeout and time.monotonic() - start > args.timeout:
                stopping['why'] = f'timeout of {args.timeout} s'
    finally:
        print(f'twin: stopping ({stopping["why"]})', file=sys.stderr)
        # The sim first (nothing flies without its vehicle side), then the reverse of the
        # start, the recorder last, so that it sees everything the others sent.
        for child in sorted(reversed(nodes), key=lambda c: c.name != 'sim_node'):
            child.stop()
        supervisor.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
