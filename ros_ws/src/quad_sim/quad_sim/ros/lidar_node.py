"""lidar_node: casts the 15 x 15 scan of the states a policy decides on, as PointCloud2.

It scans the true state (``ground_truth``: the sensor is where the vehicle is) with the
rangefinder's noise of its ``profile`` (docs/model.md §13.5), drawn with the keys of the
episode (a hash of its ``path`` and ``start_pose``) and its step, as the env draws them. It
scans once per decision (every ``decision_interval``-th step of the config, as the env's
policy sees the LIDAR; every state with the thesis's config) and any state the sim sends
again (in lockstep something waits on it: a policy that joined mid-episode), while anything
subscribes to the scan (the baseline does not: unrecorded, it flies without a LIDAR's work).
The scan carries the state's stamp, so the policy pairs them exactly.
"""

from __future__ import annotations

import sys

import numpy as np
from rclpy.node import Node

from quad_sim.core.vehicle.clock import DecisionClock
from quad_sim.core.world import lidar
from quad_sim.core.world.disturbances import noisy_ranges
from quad_sim.core.world.noise import episode_key
from quad_sim.ros import conversions as conv
from quad_sim.ros import runtime
from quad_sim.ros import topics
from quad_sim.ros import wire
from quad_sim.ros.layout import LayoutParts


class LidarNode(Node):
    NAME = 'lidar_node'
    PARAMETERS = {'config': runtime.CONFIG, 'profile': runtime.PROFILE}

    def __init__(self) -> None:
        super().__init__(self.NAME)
        p = runtime.declare_parameters(self, self.PARAMETERS)
        config = runtime.sim_config(p.config, p.profile)
        self.config = config.lidar
        self.noise = config.disturbances.lidar
        self.clock = DecisionClock.for_config(config)
        self.last: tuple[int, int] | None = None  # the stamp of the latest state received
        self.spheres: tuple[np.ndarray, np.ndarray] | None = None
        # The episode's key (from its layout) and where its step 0 is: what the noise is
        # drawn with.
        self.layout = LayoutParts(self, ('path', 'start'))
        self.key: np.uint64 | None = None
        self.first_tick = self.last_tick = None
        self.start: np.ndarray | None = None  # the episode's first position, once seen
        # The ray loop compiles on its first call (or loads from Numba's cache): now, rather
        # than on the first state of a realtime run.
        lidar.scan(np.zeros((1, 3)), np.zeros(1), np.zeros(1), np.zeros((1, 0, 3)),
                   np.zeros((1, 0)), self.config)
        self.pub = self.create_publisher(conv.PointCloud2, topics.SCAN, topics.STREAM)
        runtime.subscribe(self, conv.MarkerArray, topics.OBSTACLES, self._on_obstacles,
                          topics.LATCHED)
        if self.noise.active:
            runtime.subscribe(self, conv.Path, topics.PATH, self._on_path, topics.LATCHED)
            runtime.subscribe(self, conv.PoseStamped, topics.START, self._on_start,
                              topics.LATCHED)
        self.codec = wire.CloudCodec(self.config.shape)
        # Deep: every state counts the episode's steps, and with a held action the steps
        # between two decisions go out in a burst.
        self.create_subscription(conv.Odometry, topics.GROUND_TRUTH, self._on_state,
                                 topics.DEEP, raw=True)

    def _on_obstacles(self, msg: conv.MarkerArray) -> None:
        try:
            self.spheres = conv.markers_to_spheres(msg)
        except conv.MessageError as err:
            self.get_logger().error(f'rejected obstacles: {err}', throttle_duration_sec=1.0)

    def _on_path(self, msg: conv.Path) -> None:
        self._layout_part('path', msg, conv.path_to_waypoints)

    def _on_start(self, msg: conv.PoseStamped) -> None:
        self._layout_part('start', msg, lambda m: conv.pose_to_start(m)[0])

    def _layout_part(self, name: str, msg, parse) -> None:
        if self.layout.add(name, msg, parse):
            self.key = episode_key(self.layout['start'], self.layout['path'])

    def _on_state(self, data: bytes) -> None:
        try:
            # The stamp alone first: between decisions (in a burst of states, when the sim
            # flies a held action) that is all this node reads.
            stamp = wire.read_stamp(data)
        except conv.MessageError as err:
            self.get_logger().error(f'rejected odometry: {err}', throttle_duration_sec=1.0)
            return
        again, self.last = stamp == self.last, stamp
        tick = self.clock.tick(stamp)
        if not again:  # every state counts the episode's steps, scanned or not
            if self.clock.starts_episode(self.last_tick, tick):
                self.first_tick, self.start = tick, None
            self.last_tick = tick
        if self.spheres is None:
            self.get_logger().warn('no obstacles received yet: not scanning',
                                   throttle_duration_sec=2.0)
            return
        if not self.pub.get_subscription_count():
            return
        if not again and not self.clock.decides(tick):
            return
        try:
            stamp, x = wire.read_odometry(data)
        except conv.MessageError as err:
            self.get_logger().error(f'rejected odometry: {err}', throttle_duration_sec=1.0)
            return
        if tick == self.first_tick:
            self.start = x[:3].copy()  # where the episode starts: its layout's start pose
        if self.noise.active and not self.knows_layout():
            self.get_logger().warn("this episode's layout (path, start_pose) not received "
                                   'yet: not scanning', throttle_duration_sec=2.0)
            return
        self.pub.publish(self.scan(x, stamp, tick - self.first_tick))

    def knows_layout(self) -> bool:
        """Whether the latest layout is the running episode's (its start pose is where the
        episode's first state was): its key draws the noise. A layout comes on topics of its
        own, so an episode's first state can come before it."""
        return (self.key is not None and self.start is not None
                and np.array_equal(self.layout['start'], self.start))

    def scan(self, x: np.ndarray, stamp: tuple[int, int], step: int = 0) -> bytes:
        """The serialised scan cloud of state ``x`` (13,) at step ``step`` of the episode,
        stamped (sec, nanosec)."""
        centers, radii = self.spheres
        ranges, euler = lidar.scan_states(x[None], centers[None], radii[None], self.config)
        if self.noise.active:
            ranges = noisy_ranges(ranges, np.array([self.key]), np.array([step]), self.noise,
                                  self.config.max_range)
        dirs = lidar.ray_directions(euler[:, 2], euler[:, 1], self.config)[0]
        return self.codec.cloud(ranges[0], dirs, x[:3], self.config.max_range, stamp)


def main(args: list[str] | None = None) -> int:
    return runtime.run(LidarNode, args)


if __name__ == '__main__':
    sys.exit(main())
