"""sim_node: owns the vehicle state and steps the core dynamics.

It waits for a complete layout (``path``, ``obstacles`` and ``start_pose`` with one stamp),
starts an episode from it, and then steps :class:`BatchSimulator` (one vehicle): the same
dynamics, disturbances (its ``profile``), collision and episode-end rules as the Gymnasium env.
Each step publishes the new state, as the vehicle's estimate (``odom``) and as the truth
(``ground_truth``; the same message in the ideal world), and ``/clock`` first, and scores it
(reward, collision, episode end; then the status) after, so that the LIDAR and policy nodes
work on it meanwhile. ``/clock`` and the per-step
status go out only while something subscribes to them; the episode's end always does.

It flies either command it is sent, stamped with the stamp of the state it answers: rotor
forces (``cmd/rotor_forces``, applied as they are) or a policy's action (``cmd/action``, of
its config's action space), which its simulator's
:class:`~quad_sim.core.vehicle.flight_controller.FlightController` holds until the next
decision and flies through that action space's inner loops (the autopilot's velocity,
attitude and rate loops for ``velocity_command``) at every step, as the Gymnasium env does:
an autopilot on board runs the fast loops, and the policy node only decides, every
``decision_interval`` steps. The flight controller is handed only the vehicle side's
``Sensing`` (the estimate, and the returns of its LIDAR model's latest scan: the LIDAR node's
scan, drawn with the same keys, docs/model.md §13.7), with the config's latency.

- ``lockstep``: step k runs only when the command stamped with step k's time arrives (with a
  held action: at the decisions' steps only; the steps in between follow at once); the
  node publishes ``/clock``, so the others run on sim time. Until that command comes, the
  state is re-sent every ``resend_period`` s of wall time (a late subscriber or a lost match
  cannot stall the loop; nodes answer a repeated stamp with the same command), and so is the
  final state of an ended episode. The first state of an episode waits for ``odom_subscribers``
  subscribers of ``odom`` and ``truth_subscribers`` of ``ground_truth`` and goes out twice
  before the loop starts, so a recorder or monitor that the sim already sees has half a
  second to see the sim too: none misses a step. Each episode's
  clock starts at a whole second at least one second after the previous one ended, so a
  stamp that does not follow the previous one by one step marks a new episode; and on a multiple
  of the decision interval, so the LIDAR and policy nodes tell the decisions' steps from the
  stamp alone (:class:`~quad_sim.core.vehicle.clock.DecisionClock`).
  With ``busy_poll`` > 0 (the twin sets it) the node polls for the command that long after
  each step instead of sleeping (:func:`runtime.spin`).
- ``realtime``: a 100 Hz wall-clock timer steps with the latest command, from the first
  command of the episode on (until then the first state is re-sent every ``resend_period``
  s: the vehicle side is not ready yet, and nothing flies). A command older than
  ``command_timeout`` s triggers the failsafe: every rotor at hover force (-m g / 4), with a
  throttled warning, until a fresh command arrives (an action stays fresh a decision
  period, ``decision_interval`` steps, longer: the next comes only then). Only a command
  stamped with one of the episode's states that is still that fresh is flown: one for a
  state this sim did not send (a peer's) is ignored, with a throttled warning; one for a
  state of an ended episode (the vehicle side's answer to its last state), without one. The
  latency from a state's publication to the arrival of the command that answers it (what
  DDS and the vehicle side take: the realtime twin's counterpart of a profile's
  ``latency``) is logged at each episode's end, median and p99, and carried in its final
  status (``latency_median_ms``, ``latency_p99_ms``).

Service ``reset`` (std_srvs/Trigger) restarts the episode from the current layout; a new
layout (path_node's ``next_episode``) starts a new one by itself.
"""

from __future__ import annotations

import math
import sys
import time
from collections import OrderedDict
from collections import deque

import numpy as np
from rclpy.clock import Clock
from rclpy.clock import ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from std_srvs.srv import Trigger

from quad_sim.core.path import QPMI
from quad_sim.core.simulator import BatchSimulator
from quad_sim.core.simulator import EndReason
from quad_sim.core.vehicle.actions import held_action
from quad_sim.core.vehicle.clock import DecisionClock
from quad_sim.core.world.scenarios import Scenario
from quad_sim.ros import conversions as conv
from quad_sim.ros import runtime
from quad_sim.ros import topics
from quad_sim.ros import wire
from quad_sim.ros.layout import LayoutParts

LATENCY_WINDOW = 10_000
"""Latencies kept for the realtime latency figures."""
START_YAW_TOLERANCE = 1e-9
"""rad: a start pose's yaw this close to the path's heading is that heading."""


class _Bounded(OrderedDict):
    """A mapping that forgets its oldest entries beyond ``size``."""

    def __init__(self, size: int) -> None:
        super().__init__()
        self.size = size

    def __setitem__(self, key, value) -> None:
        super().__setitem__(key, value)
        if len(self) > self.size:
            self.popitem(last=False)


class SimNode(Node):
    NAME = 'sim_node'
    PARAMETERS = {
        'mode': runtime.choice('lockstep or realtime', 'lockstep', topics.MODES),
        'config': runtime.CONFIG,
        'profile': runtime.PROFILE,
        'command_timeout': runtime.positive(
            'realtime: age (s) of the latest command after which the failsafe acts', 0.1),
        'resend_period': runtime.positive(
            'wall seconds between re-sends of a state that waits for its command (lockstep: '
            "every state; realtime: an episode's first)", 0.5),
        'odom_subscribers': runtime.non_negative(
            'lockstep: subscribers of odom (policy, recorder...) to wait for before the first '
            'state, so none misses a step', 1),
        'truth_subscribers': runtime.non_negative(
            'lockstep: subscribers of ground_truth (lidar, recorder...) to wait for before the '
            'first state', 1),
        'busy_poll': runtime.BUSY_POLL,
    }

    def __init__(self) -> None:
        super().__init__(self.NAME)
        p = runtime.declare_parameters(self, self.PARAMETERS)
        self.mode = p.mode
        self.config = runtime.sim_config(p.config, p.profile)
        self.command_timeout = p.command_timeout
        self.resend_period = p.resend_period
        self.odom_subscribers = p.odom_subscribers
        self.truth_subscribers = p.truth_subscribers
        self.busy_poll = p.busy_poll
        self.poll_until = 0.0  # runtime.spin polls until then
        self.dt = self.config.params.step_size
        self.sim = BatchSimulator(1, self.config)
        self.clock = DecisionClock.for_config(self.config)
        self.layout = LayoutParts(self, ('path', 'obstacles', 'start'))
        self.episode = -1
        self.tick = 0  # sim time in steps; time = tick * dt
        self.first_tick = 0  # of the current episode
        self.running = False
        self.end_reason = ''
        self.last_reward = 0.0
        self.last_terms: dict[str, np.ndarray] = {}
        self.sends = 0  # of the current state
        self.first_step_wall: float | None = None  # monotonic time of the episode's first step
        self.missed = 0  # failsafe steps
        self.acting = False  # the latest command is an action (else rotor forces)
        # Deep: with a held action the steps between two decisions go out in a burst.
        self.odom_pub = self.create_publisher(conv.Odometry, topics.ODOM, topics.DEEP)
        self.truth_pub = self.create_publisher(conv.Odometry, topics.GROUND_TRUTH, topics.DEEP)
        self.status_pub = self.create_publisher(conv.DiagnosticStatus, topics.STATUS,
                                                topics.DEEP)
        self.end_pub = self.create_publisher(conv.DiagnosticStatus, topics.EPISODE_END,
                                             topics.EVENTS)
        self.clock_pub = self.create_publisher(ClockMsg, '/clock', topics.STREAM)
        self.tf_pub, self.tf_static_pub = self._transform_publishers()
        runtime.subscribe(self, conv.Path, topics.PATH, self._on_path, topics.LATCHED)
        runtime.subscribe(self, conv.MarkerArray, topics.OBSTACLES, self._on_obstacles,
                          topics.LATCHED)
        runtime.subscribe(self, conv.PoseStamped, topics.START, self._on_start, topics.LATCHED)
        self.create_subscription(conv.JointState, topics.COMMAND, self._on_command,
                                 topics.STREAM, raw=True)
        self.create_subscription(conv.JointState, topics.ACTION, self._on_action,
                                 topics.STREAM, raw=True)
        self.create_service(Trigger, topics.RESET, self._on_reset)
        self.loop = Realtime(self) if self.mode == 'realtime' else Lockstep(self)
        self.create_timer(self.loop.period, self.loop.on_timer,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    # --- layout and episodes ------------------------------------------------------------

    def _on_path(self, msg: conv.Path) -> None:
        if self.layout.add('path', msg, conv.path_to_waypoints):
            self.start_episode()

    def _on_obstacles(self, msg: conv.MarkerArray) -> None:
        if self.layout.add('obstacles', msg, conv.markers_to_spheres):
            self.start_episode()

    def _on_start(self, msg: conv.PoseStamped) -> None:
        if self.layout.add('start', msg, conv.pose_to_start):
            self.start_episode()

    def scenario(self) -> Scenario:
        waypoints, (centers, radii), (start, yaw) = (
            self.layout['path'], self.layout['obstacles'], self.layout['start'])
        # A scenario starts on the path's heading; its trip through an ENU quaternion moves
        # the start pose's yaw by an ulp or two, which after a few thousand steps is another
        # episode. Taken as the path's own, the episode starts on the env's state to the bit.
        heading = float(QPMI(waypoints).direction(np.zeros(1))[0][0])
        if abs(math.remainder(yaw - heading, 2.0 * math.pi)) < START_YAW_TOLERANCE:
            yaw = heading
        return Scenario('ros', waypoints, centers, radii, start, yaw)

    def start_episode(self) -> None:
        self.sim.reset([0], [self.scenario()])
        self.episode += 1
        # A whole second at least one second later (every node sees the episode boundary),
        # on the decisions' grid.
        self.tick = self.clock.episode_start(self.tick) if self.episode else 0
        self.first_tick = self.tick
        self.running = True
        self.acting = False  # the episode's first decision is still to come
        self.sends = 0
        self.first_step_wall = None
        self.end_reason = ''
        self.last_reward = 0.0
        self.last_terms = {}
        self.loop.start_episode()
        self.get_logger().info(f'episode {self.episode} starts at t = {self.tick * self.dt:g} s')
        self.publish_state()

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response):
        if not self.layout.whole():
            response.success, response.message = False, 'no whole layout received yet'
            return response
        self.start_episode()
        response.success, response.message = True, f'episode {self.episode}'
        return response

    # --- stepping ----------------------------------------------------------------------

    @property
    def stamp(self) -> conv.Time:
        return conv.to_time(self.tick * self.dt)

    def publish_state(self) -> None:
        if not self.loop.may_publish_first_state():
            return  # the re-send timer tries again
        self.publish_odometry()
        self.publish_status()

    def _transform_publishers(self):
        """/tf (``map -> odom -> base_link`` of each state, while anything subscribes) and
        /tf_static (the LIDAR's mount, latched), where tf2_msgs is installed (a ROS
        install); the pip wheels have none: said once (the recorder writes both into every
        bag)."""
        try:
            from tf2_msgs.msg import TFMessage
        except ImportError:
            self.get_logger().info('tf2_msgs is not installed (the pip wheels): no /tf; '
                                   'recorded bags carry it')
            return None, None
        static = self.create_publisher(TFMessage, '/tf_static', topics.LATCHED)
        static.publish(wire.lidar_mount((0, 0)))
        return self.create_publisher(TFMessage, '/tf', topics.STREAM), static

    def publish_odometry(self) -> None:
        stamp = self.stamp
        # /clock and the status only where someone listens (the recorder, a monitor): built
        # and sent each step for nobody, they cost the lockstep loop ~15 % of the sim's time.
        if self.loop.publishes_clock and self.clock_pub.get_subscription_count():
            self.clock_pub.publish(ClockMsg(clock=stamp))
        key = conv.stamp_key(stamp)
        truth = wire.odometry(self.sim.x[0], key)
        estimate = self.sim.estimate
        self.truth_pub.publish(truth)
        self.odom_pub.publish(truth if estimate is self.sim.x else
                              wire.odometry(estimate[0], key))
        if self.tf_pub is not None and self.tf_pub.get_subscription_count():
            self.tf_pub.publish(wire.transforms(key, self.sim.x[0], estimate[0]))
        self.loop.published(key)
        self.sends += 1

    def publish_status(self, ended: bool = False) -> None:
        if not ended and not self.status_pub.get_subscription_count():
            return
        tr = self.sim.tracking
        status = conv.status_message({
            'episode': self.episode, 'step': int(self.sim.steps[0]),
            'progress': float(tr.progress[0]), 'cross_track_error': float(tr.cross_track[0]),
            'vertical_track_error': float(tr.vertical_track[0]),
            'collision': bool(self.sim.collided[0]), 'reward': self.last_reward,
            'end_reason': self.end_reason, 'missed_commands': self.missed,
            'wall_time_s': (0.0 if self.first_step_wall is None
                            else round(time.monotonic() - self.first_step_wall, 6)),
            **{f'reward_{k}': float(v[0]) for k, v in self.last_terms.items()},
            **(self.loop.latency() if self.end_reason else {}),  # the final state's, re-sent too
        })
        self.status_pub.publish(status)
        if ended:
            self.end_pub.publish(status)

    def step(self, forces: np.ndarray | None = None, action: np.ndarray | None = None) -> None:
        """One step with rotor forces (4,), or else through the flight controller: with
        ``action`` (1, 4), a decision given now; None, the held action."""
        if self.sim.steps[0] == 0:
            self.first_step_wall = time.monotonic()
        if forces is None:
            self.sim.integrate(self.sim.forces(action))
        else:  # its clock and latency queue still move on (a failsafe step between actions)
            self.sim.skip()
            self.sim.integrate(forces[None, :])
        self.tick += 1
        self.sends = 0
        # The new state goes out before the sim scores it: the LIDAR and policy nodes work
        # on it meanwhile (in lockstep their answer cannot come before this callback ends).
        self.publish_odometry()
        result = self.sim.evaluate()
        self.last_reward = float(result.reward[0])
        self.last_terms = result.terms
        reason = EndReason(int(result.reason[0]))
        if reason:
            self.running = False
            self.end_reason = reason.label
            lat = self.loop.latency()
            self.get_logger().info(
                f'episode {self.episode} ended: {reason.label} after {self.sim.steps[0]} '
                f'steps, progress {self.sim.tracking.progress[0]:.3f}'
                + (f'; state-to-command latency median {lat["latency_median_ms"]} ms, p99 '
                   f'{lat["latency_p99_ms"]} ms' if lat else ''))
        self.publish_status(ended=bool(reason))
        if self.busy_poll and self.running:
            self.poll_until = time.monotonic() + self.busy_poll

    def _on_command(self, data: bytes) -> None:
        try:
            stamp, forces = wire.read_command(data)
        except conv.MessageError as err:
            self.get_logger().error(f'rejected command: {err}; keeping the last valid one',
                                    throttle_duration_sec=1.0)
            return
        self._take(stamp, forces, None)

    def _on_action(self, data: bytes) -> None:
        try:
            stamp, action = wire.read_action(data, self.config.action)
        except conv.MessageError as err:
            self.get_logger().error(f'rejected action: {err}; keeping the last valid command',
                                    throttle_duration_sec=1.0)
            return
        self._take(stamp, None, held_action(action[None]))

    def _take(self, stamp, forces: np.ndarray | None, action: np.ndarray | None) -> None:
        """A valid command: rotor forces, or else an action to hold."""
        if not self.running or self.clock.tick(stamp) < self.first_tick:
            return  # an answer to a state of an ended episode (it comes after the end)
        self.loop.take(stamp, forces, action)

    def resend(self) -> None:
        """The current state again (also after the end: a watcher that missed the final
        status still learns of it)."""
        if self.running or self.end_reason:
            self.publish_state()


class Lockstep:
    """Step k runs only when the command stamped with step k's time arrives; the steps of a
    held action between decisions follow at once. The state waiting for its command goes out
    again every resend period."""

    publishes_clock = True

    def __init__(self, node: SimNode) -> None:
        self.node = node
        self.period = node.resend_period

    def start_episode(self) -> None:
        """Nothing to arm: the loop runs when the first state's command comes."""

    def may_publish_first_state(self) -> bool:
        """The first state waits for its subscribers (the policy, the LIDAR, a recorder)."""
        n = self.node
        return not (n.sim.steps[0] == 0
                    and (n.odom_pub.get_subscription_count() < n.odom_subscribers
                         or n.truth_pub.get_subscription_count() < n.truth_subscribers))

    def published(self, key: tuple[int, int]) -> None:
        """Nothing to time."""

    def latency(self) -> dict[str, float]:
        return {}

    def take(self, stamp, forces: np.ndarray | None, action: np.ndarray | None) -> None:
        n = self.node
        if stamp != conv.stamp_key(n.stamp):
            return  # an answer to an earlier state, already flown
        # The first state goes out twice, a re-send period apart, before the loop runs: a
        # subscriber we already see may not see us yet, and gets that time to match.
        if n.sim.steps[0] == 0 and n.sends < 2:
            return
        n.acting = action is not None
        n.step(forces, action)
        # The held action flies on, without waiting, up to the next decision's state.
        while n.running and n.acting and not n.sim.controller.due()[0]:
            n.step()

    def on_timer(self) -> None:
        self.node.resend()


class Realtime:
    """A wall-clock timer steps at 100 Hz with the latest command, from the episode's first
    command on; a command older than its freshness makes a failsafe step."""

    publishes_clock = False

    def __init__(self, node: SimNode) -> None:
        self.node = node
        self.period = node.dt
        self.command: np.ndarray | None = None  # the latest rotor forces
        self.new_action: np.ndarray | None = None  # arrived, not flown yet (1, 4)
        self.command_wall = -math.inf
        self.armed = False
        self.armed_after = -math.inf  # a command after this arms the episode
        self.waiting = 0  # timer ticks spent waiting for it
        # When each recent state went out, and the latencies of the commands that answered
        # them (bounded windows: a long run must not grow the node). Only the states a
        # command may still answer need their time: a window of 10,000 took 2.1 MB, filled
        # over the first 100 s at 100 Hz.
        self.sent: OrderedDict[tuple[int, int], float] = _Bounded(self.fresh_steps() + 1)
        self.latency_ms: deque[float] = deque(maxlen=LATENCY_WINDOW)

    def start_episode(self) -> None:
        # The episode's clock starts with the vehicle side's first command; until then the
        # first state goes out again every resend period, so a controller that is still
        # loading (a trained policy takes seconds) costs no failsafe steps.
        self.armed = False
        self.armed_after = time.monotonic()
        self.waiting = 0
        self.new_action = None
        self.sent.clear()
        self.latency_ms.clear()

    def may_publish_first_state(self) -> bool:
        return True

    def published(self, key: tuple[int, int]) -> None:
        self.sent[key] = time.monotonic()

    def latency(self) -> dict[str, float]:
        """Median and p99 of the episode's state-to-command latencies, ms."""
        if not self.latency_ms:
            return {}
        values = np.asarray(self.latency_ms)
        return {'latency_median_ms': round(float(np.median(values)), 3),
                'latency_p99_ms': round(float(np.percentile(values, 99)), 3)}

    def fresh_steps(self) -> int:
        """How many steps old a state may be for a command that answers it to be flown."""
        n = self.node
        return round((n.command_timeout + n.clock.period) / n.dt)

    def answers_recent_state(self, stamp: tuple[int, int]) -> bool:
        """Whether ``stamp`` is that of a state of this episode that this sim published no
        longer ago than a command stays fresh: a command for any other (a peer's forged state,
        a state of another episode) is not flown."""
        n = self.node
        tick = n.clock.tick(stamp)
        exact = stamp == conv.stamp_key(conv.to_time(tick * n.dt))
        return exact and n.first_tick <= tick <= n.tick <= tick + self.fresh_steps()

    def take(self, stamp, forces: np.ndarray | None, action: np.ndarray | None) -> None:
        if not self.answers_recent_state(stamp):
            self.node.get_logger().warn(
                f'ignored a command stamped {stamp}: not one of the states of this episode '
                'published within its freshness', throttle_duration_sec=1.0)
            return
        self.command, self.new_action, self.command_wall = forces, action, time.monotonic()
        self.node.acting = action is not None
        sent = self.sent.get(stamp)
        if sent is not None:
            self.latency_ms.append(1e3 * (self.command_wall - sent))

    def on_timer(self) -> None:
        n = self.node
        if not n.running:
            return
        if not self.armed:
            if self.command_wall > self.armed_after:
                self.armed = True
                n.get_logger().info(f'episode {n.episode}: the first command came, flying')
            else:
                self.waiting += 1
                if self.waiting % max(1, round(n.resend_period / n.dt)) == 0:
                    n.publish_state()
                return
        # An action stays fresh a decision period longer: the next comes only then.
        limit = n.command_timeout + (n.clock.period if n.acting else 0.0)
        fresh = time.monotonic() - self.command_wall <= limit
        if not fresh:
            n.missed += 1
            n.get_logger().warn(
                f'no command for {limit:g} s: failsafe hover forces '
                f'({n.missed} steps so far)', throttle_duration_sec=1.0)
        if fresh and n.acting:
            n.step(action=self.new_action)  # None once flown: the held one flies on
            self.new_action = None
        else:
            hover = np.full(4, n.config.params.hover_force)
            n.step(self.command if fresh and self.command is not None else hover)


def main(args: list[str] | None = None) -> int:
    return runtime.run(SimNode, args)


if __name__ == '__main__':
    sys.exit(main())
