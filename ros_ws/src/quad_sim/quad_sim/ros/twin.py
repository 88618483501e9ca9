"""twin: start the digital twin, one OS process per node, supervise it, stop it cleanly.

    twin --scenario 3d-obstacles --seed 0 --controller baseline --mode lockstep \\
         --record runs/x --episodes 1

It starts path_node, sim_node, lidar_node and policy_node (and recorder_node with
``--record``), watches ``episode/end``, asks path_node for the next episode until
``--episodes`` have ended, then stops every node (SIGINT to its process group, then SIGTERM,
then SIGKILL). Ctrl-C or SIGTERM stop it the same way; a node that dies stops the twin, which
says which node and with what exit code. Exit code: 0 when every episode ended, 1 otherwise.
"""

from __future__ import annotations

import argparse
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

from quad_sim.ros import common
from quad_sim.ros import conversions as conv


@dataclass
class Child:
    name: str
    argv: list[str]
    process: subprocess.Popen | None = None

    def start(self) -> None:
        # Its own process group: a signal reaches the node and anything it started.
        self.process = subprocess.Popen(self.argv, start_new_session=True)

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


def node_argv(module: str, params: dict[str, object]) -> list[str]:
    argv = [sys.executable, '-m', f'quad_sim.ros.{module}', '--ros-args']
    for key, value in params.items():
        text = str(value).lower() if isinstance(value, bool) else str(value)
        argv += ['-p', f'{key}:={text}']
    return argv


def children(args: argparse.Namespace) -> list[Child]:
    # Only the recorder reads the clock (its log time); the LIDAR and policy nodes stamp what
    # they send with the stamp of what they answer, and a /clock subscription would cost each
    # of them a callback per step on the lockstep loop's critical path.
    sim_time = {'use_sim_time': args.mode == 'lockstep'}
    # The two nodes of every lockstep step poll for its next message instead of sleeping.
    poll = {'busy_poll': args.busy_poll} if args.mode == 'lockstep' else {}
    config = {'config': args.config} if args.config else {}
    out = []
    if args.record:
        out.append(Child('recorder_node', node_argv('recorder_node', {'output': args.record,
                                                                       **sim_time})))
    out += [
        Child('path_node', node_argv('path_node', {'scenario': args.scenario,
                                                   'seed': args.seed})),
        Child('sim_node', node_argv('sim_node', {
            'mode': args.mode, 'odom_subscribers': 2 + bool(args.record) + args.observers,
            **poll, **config})),
        Child('lidar_node', node_argv('lidar_node', config)),
        Child('policy_node', node_argv('policy_node', {'controller': args.controller,
                                                       'command': args.command,
                                                       **poll, **config})),
    ]
    return out


class Supervisor(Node):
    """Counts finished episodes and asks for the next one."""

    def __init__(self, episodes: int) -> None:
        super().__init__('twin')
        self.episodes = episodes
        self.ended: list[dict[str, str]] = []
        self.seen: set[str] = set()
        self.next_client = self.create_client(Trigger, common.NEXT_EPISODE)
        # The end of each episode only: a per-step subscriber would be one more process to
        # wake every step (~10 % of the lockstep rate on 2 cores).
        self.create_subscription(conv.DiagnosticStatus, common.EPISODE_END, self._on_status,
                                 common.EVENTS)

    def _on_status(self, msg: conv.DiagnosticStatus) -> None:
        values = conv.status_values(msg)
        if not values.get('end_reason') or values['episode'] in self.seen:
            return
        self.seen.add(values['episode'])
        self.ended.append(values)
        self.get_logger().info(
            f"episode {values['episode']} ended: {values['end_reason']} after "
            f"{values['step']} steps, progress {float(values['progress']):.3f}")
        if len(self.ended) < self.episodes:
            self.next_client.call_async(Trigger.Request())

    @property
    def done(self) -> bool:
        return len(self.ended) >= self.episodes


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog='twin', description=__doc__.splitlines()[0])
    parser.add_argument('--scenario', default='3d-obstacles', help='scenario name or YAML')
    parser.add_argument('--seed', type=int, default=0, help='seed of the first episode')
    parser.add_argument('--controller', default='baseline',
                        help="'baseline', 'default' or a policy .zip")
    parser.add_argument('--mode', choices=common.MODES, default='lockstep')
    parser.add_argument('--config', default='', help='SimConfig YAML (default: thesis)')
    parser.add_argument('--command', choices=common.COMMANDS,
                        default='auto',
                        help="what the policy node sends: 'action' once per decision (the "
                             "sim flies it), 'rotor_forces' every step, 'auto' actions "
                             'unless a trained policy flies its own config (no --config)')
    parser.add_argument('--record', default='', help='record the run to this bag folder')
    parser.add_argument('--episodes', type=int, default=1, help='episodes to fly')
    parser.add_argument('--observers', type=int, default=0,
                        help='lockstep: extra odom subscribers to wait for (monitors, tests)')
    parser.add_argument('--busy-poll', type=float, default=0.005,
                        help='lockstep: seconds the sim and policy nodes poll for the next '
                             'message without sleeping (0: never; default %(default)s)')
    parser.add_argument('--timeout', type=float, default=0.0,
                        help='stop after this many wall seconds (0: no limit)')
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error('--episodes must be >= 1')
    if args.busy_poll < 0:
        parser.error('--busy-poll must be >= 0')
    return args


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    rclpy.init(args=None)
    supervisor = Supervisor(args.episodes)
    nodes = children(args)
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
        # The recorder last, so it sees everything the others sent.
        for child in reversed(nodes):
            child.stop()
        supervisor.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
