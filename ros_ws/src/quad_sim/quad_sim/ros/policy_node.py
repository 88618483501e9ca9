"""policy_node: the observation from the messages, a controller, the command.

For every state (``odom``) it builds exactly the observation the Gymnasium env gives
(:mod:`quad_sim.core.vehicle.observation`, the same closest-point tracking), asks the controller
(``baseline``, ``default`` = the shipped policy, or a policy ``.zip``) on the first step of
every decision (``decision_interval`` steps, on the sim's grid:
:class:`~quad_sim.core.vehicle.clock.DecisionClock`; the action is held in between, as in the env;
a config with ``observe_action`` shows the controller the previous decision's action, zeros on
an episode's first, as the env does), and publishes the command, stamped like the state it
answers. ``command`` says which: ``action`` publishes the action once per decision on
``cmd/action`` (the sim node flies it through the action space's inner loops until the next
decision, so in lockstep the loop goes round once per decision); ``rotor_forces`` publishes on
``cmd/rotor_forces`` the forces of the held action at every state, for a simulator that takes
rotor forces only: the node then hosts the vehicle's
:class:`~quad_sim.core.vehicle.flight_controller.FlightController` itself (the autopilot, collision
prevention from the scans, the config's latency), as the sim node does for actions; ``auto``
(the default) sends actions where the sim shares this node's config (the ``config``
parameter, which the twin and the launch file give every node) and rotor forces where the
node flies a trained policy's own config, which the sim does not know. It waits for the scan
with the state's stamp only where something reads one: a trained policy's decisions (and the
first state it sees, if it joined mid-episode), and collision prevention's in rotor-forces
mode. The held action in between is flown from the state alone (with the decision's scan held),
and so is the baseline sending actions, which never looks at the LIDAR and does not subscribe to
it: in lockstep the LIDAR node is off the loop's critical path there. A stamp
it has answered before gets the same command again (the sim re-sends states in lockstep); a
stamp that does not follow the previous one by one step starts a new episode (tracking restarts
at s = 0). ``busy_poll`` > 0 (the twin sets it in lockstep) keeps it polling for the next state
that long after each answer, instead of sleeping (:func:`runtime.spin`). Inference latency is
logged every ``report_every`` commands and at shutdown.
"""

from __future__ import annotations

import sys
import time
from collections import deque

import numpy as np
import rclpy
from rclpy.node import Node

from quad_sim.controllers import BASELINE
from quad_sim.controllers import load_controller
from quad_sim.core.config import SimConfig
from quad_sim.core.path import QPMI
from quad_sim.core.vehicle.actions import held_action
from quad_sim.core.vehicle.actions import no_action
from quad_sim.core.vehicle.baseline import BaselineController
from quad_sim.core.vehicle.clock import DecisionClock
from quad_sim.core.vehicle.flight_controller import FlightController
from quad_sim.core.vehicle.observation import lidar_grid
from quad_sim.core.vehicle.observation import observation_dict
from quad_sim.core.vehicle.observation import observe_navigation
from quad_sim.core.vehicle.sensing import Sensing
from quad_sim.core.vehicle.sensing import no_returns
from quad_sim.core.vehicle.sensing import scan_returns
from quad_sim.ros import conversions as conv
from quad_sim.ros import runtime
from quad_sim.ros import topics
from quad_sim.ros import wire

LATENCY_WINDOW = 10_000
"""Commands whose inference latency the reports cover."""


def _drop_before(store: dict, key) -> None:
    """Forget the entries of ``store`` stamped before ``key``: unpaired leftovers."""
    for old in [k for k in store if k < key]:
        del store[old]


class PolicyNode(Node):
    NAME = 'policy_node'
    PARAMETERS = {
        'controller': runtime.Parameter(
            'default', "'baseline', a shipped policy's name ('default', the shipped one), a "
            'policy folder or a .zip'),
        'config': runtime.CONFIG,
        'command': runtime.choice(
            "'action' (once per decision, on cmd/action), 'rotor_forces' (every step, on "
            "cmd/rotor_forces) or 'auto' (actions where the config parameter is set or the "
            'controller is the baseline)', 'auto', topics.COMMANDS),
        'busy_poll': runtime.BUSY_POLL,
        'report_every': runtime.positive('log latency statistics every N commands', 1000),
        # One observation gains nothing from more threads, and on a busy machine they stall
        # (twin on 2 cores, shipped policy: p99 latency 3.7-8.0 ms with 2, 0.9-1.2 ms with 1).
        'torch_threads': runtime.positive("a trained policy's torch threads", 1),
    }

    def __init__(self) -> None:
        super().__init__(self.NAME)
        p = runtime.declare_parameters(self, self.PARAMETERS)
        name, config_file, command, threads = p.controller, p.config, p.command, p.torch_threads
        self.busy_poll = p.busy_poll
        self.poll_until = 0.0  # runtime.spin polls until then
        self.report_every = p.report_every
        # A policy flies its own flight config unless one is given (and checked against it).
        self.controller, self.config = load_controller(
            name, SimConfig.from_yaml(config_file) if config_file else None, threads)
        self.policy_reads_scan = not isinstance(self.controller, BaselineController)
        # Where the sim does not share this node's config, it cannot know the action space.
        own_config = not config_file and name != BASELINE
        self.clock = DecisionClock.for_config(self.config)
        self.path: QPMI | None = None
        # (x, nav, step of the episode) of each stamp
        self.states: dict[tuple[int, int], tuple[np.ndarray, np.ndarray, int]] = {}
        self.scans: dict[tuple[int, int], np.ndarray] = {}
        self.last: tuple[tuple[int, int], bytes] | None = None  # the latest command sent
        self.last_tick: int | None = None  # of the latest state prepared
        self.first_tick = 0  # of the current episode
        self.prepared: tuple[tuple[int, int], tuple[np.ndarray, np.ndarray, int]] | None = None
        self.tracking = None  # at the previous step, None at the start of an episode
        self.action: np.ndarray | None = None  # of the current decision
        self.decided: tuple[int, int] | None = None  # the stamp of the latest decision
        # The latest latencies (a bounded window: a long run must not grow the node).
        self.latency_ms: deque[float] = deque(maxlen=LATENCY_WINDOW)
        self.commands = 0  # decisions timed, in all
        self.codec = wire.CloudCodec(self.config.lidar.shape)
        self.sends_actions = command == 'action' or (command == 'auto' and not own_config)
        # Rotor forces: the vehicle's flight controller runs here, on the latest decision's
        # scan (collision prevention's returns), held between decisions as in the sim.
        self.flight = None if self.sends_actions else FlightController(1, self.config)
        self.returns, self.hit = no_returns(1, self.config.lidar)
        self.reads_scan = self.policy_reads_scan or (not self.sends_actions
                                                     and self.config.prevents_collisions)
        self.pub = self.create_publisher(
            conv.JointState, topics.ACTION if self.sends_actions else topics.COMMAND,
            topics.STREAM)
        runtime.subscribe(self, conv.Path, topics.PATH, self._on_path, topics.LATCHED)
        # Deep: with actions, the sim sends the states between two decisions in a burst, and
        # the tracking must see every one of them.
        self.create_subscription(conv.Odometry, topics.ODOM, self._on_odom, topics.DEEP,
                                 raw=True)
        if self.reads_scan:
            self.create_subscription(conv.PointCloud2, topics.SCAN, self._on_scan,
                                     topics.STREAM, raw=True)
        self.get_logger().info(
            f'flying {name}: ' + (f'{self.config.action} actions on {topics.ACTION}'
                                  if self.sends_actions else f'rotor forces on {topics.COMMAND}'))

    def _on_path(self, msg: conv.Path) -> None:
        try:
            self.path = QPMI(conv.path_to_waypoints(msg))
        except (conv.MessageError, ValueError) as err:
            self.get_logger().error(f'rejected path: {err}', throttle_duration_sec=1.0)
            return
        # A state that came before its episode's path was tracked on the old one: the re-send
        # of that stamp gets a fresh answer.
        self.prepared = self.last = self.action = self.decided = None

    def _on_odom(self, data: bytes) -> None:
        try:
            key, x = wire.read_odometry(data)
        except conv.MessageError as err:
            self.get_logger().error(f'rejected odometry: {err}', throttle_duration_sec=1.0)
            return
        if self.path is None:
            self.get_logger().warn('no path received yet: no command', throttle_duration_sec=2.0)
            return
        prepared = self.prepare(key, x)
        if self.reads_scan and (self.decides(key) or self.action is None):
            # Pairings of earlier decisions are moot: the sim moved on to this one. (A state
            # re-sent while its first copy was answered, left unpaired, would otherwise pair
            # with the re-sent state's late scan and decide that step a second time.) The
            # states in between do not drop them: in realtime a decision's scan may come
            # after the next state, and its decision must still be made.
            _drop_before(self.states, key)
            self._pair(key, self.states, prepared)
        else:
            self.answer(key, prepared, None)

    def prepare(self, key, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """The state, its navigation vector and its step in the episode; the tracking moves
        on once per stamp (a re-sent state gets what it got before)."""
        if self.prepared is not None and self.prepared[0] == key:
            return self.prepared[1]
        tick = self.clock.tick(key)
        if self.clock.starts_episode(self.last_tick, tick):
            self.tracking = None  # a new episode: tracking restarts at s = 0
            self.decided = None
            if self.flight is not None:
                self.flight.reset([0])
            self.first_tick = tick
        self.last_tick = tick
        self.tracking, nav = observe_navigation(self.path, x[None], self.config.lookaheads,
                                                self.tracking,
                                                course_blend_speed=self.config.course_blend_speed)
        self.prepared = (key, (x, nav, tick - self.first_tick))
        return self.prepared[1]

    def decides(self, key) -> bool:
        """Whether the state stamped ``key`` starts a decision (the env's step 0, N, 2N...)."""
        return self.clock.decides(self.clock.tick(key))

    def _on_scan(self, data: bytes) -> None:
        try:
            key, ranges = self.codec.ranges(data, self.config.lidar.max_range)
        except conv.MessageError as err:
            self.get_logger().error(f'rejected scan: {err}', throttle_duration_sec=1.0)
            return
        _drop_before(self.scans, key)  # unpaired scans of earlier steps
        self._pair(key, self.scans, ranges)

    def _pair(self, key, store: dict, value: np.ndarray) -> None:
        store[key] = value
        if key in self.states and key in self.scans:
            state, ranges = self.states.pop(key), self.scans.pop(key)
            passed = self.clock.tick(key) < self.last_tick  # a later state has come
            if self.decided is not None and key <= self.decided and passed:
                return  # decided already, and the sim moved on: its command went out
            self.answer(key, state, ranges)

    def answer(self, key, prepared: tuple[np.ndarray, np.ndarray, int],
               ranges: np.ndarray | None) -> None:
        """Publish the command for a state; ``ranges``: its scan, None where the controller
        does not read one."""
        if self.last is not None and self.last[0] == key:
            self.pub.publish(self.last[1])
            return
        x, nav, step = prepared
        deciding = self.decides(key) or self.action is None
        if deciding:
            held = no_action(1) if self.action is None or step == 0 else held_action(
                self.action)
            self.action = self.decide(nav, ranges, held)
            self.decided = key
        if self.sends_actions:
            if not deciding:
                return  # the sim flies the held action
            msg = wire.action(self.action[0], self.config.action, key)
        else:
            if ranges is not None:  # the decision's scan, as the sim's flight controller
                self.returns, self.hit = scan_returns(ranges[None], x[None], self.config.lidar)
            forces = self.flight.act(Sensing(x[None], nav, self.returns, self.hit),
                                     self.action if deciding else None)
            msg = wire.command(forces[0], key)
        self.last = (key, msg)
        self.pub.publish(msg)
        if self.busy_poll:
            self.poll_until = time.monotonic() + self.busy_poll

    def decide(self, nav: np.ndarray, ranges: np.ndarray | None,
               held: np.ndarray) -> np.ndarray:
        """The controller's action (1, 4) for one observation (``held``: the action (1, 4)
        of the last decision; ``ranges`` None: the baseline, which reads the navigation
        only), timed."""
        if ranges is None or not self.policy_reads_scan:
            obs = {'navigation': nav}
        else:
            grid = lidar_grid(ranges[None], self.config.lidar.max_range)
            obs = observation_dict(nav, grid, held, self.config.observe_action)
        start = time.perf_counter()
        action, _ = self.controller.predict(obs, deterministic=True)
        self.latency_ms.append(1e3 * (time.perf_counter() - start))
        self.commands += 1
        if self.commands % self.report_every == 0:
            self.report()
        return np.asarray(action).reshape(1, 4)

    def report(self) -> None:
        if self.latency_ms:
            lat = np.array(self.latency_ms)
            text = (f'inference latency over the last {lat.size} of {self.commands} commands: '
                    f'median {np.median(lat):.3f} ms, p99 {np.percentile(lat, 99):.3f} ms')
            if rclpy.ok():
                self.get_logger().info(text)
            else:  # at shutdown the logger's context is gone
                print(f'[policy_node] {text}', file=sys.stderr)

    def close(self) -> None:
        self.report()


def main(args: list[str] | None = None) -> int:
    return runtime.run(PolicyNode, args)


if __name__ == '__main__':
    sys.exit(main())
