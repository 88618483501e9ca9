"""lidar_node: casts the 15 x 15 scan of the states a policy decides on, as PointCloud2.

It scans once per decision (every ``decision_interval``-th step of the config, as the env's
policy sees the LIDAR; every state with the thesis's config) and any state the sim sends
again (in lockstep something waits on it: a policy that joined mid-episode), while anything
subscribes to the scan (the baseline does not: unrecorded, it flies without a LIDAR's work).
The scan carries the state's stamp, so the policy pairs them exactly.
"""

from __future__ import annotations

import sys

import numpy as np
from rclpy.node import Node

from quad_sim.core import lidar
from quad_sim.core.clock import DecisionClock
from quad_sim.ros import conversions as conv
from quad_sim.ros import runtime
from quad_sim.ros import topics
from quad_sim.ros import wire


class LidarNode(Node):
    NAME = 'lidar_node'
    PARAMETERS = {'config': runtime.CONFIG}

    def __init__(self) -> None:
        super().__init__(self.NAME)
        config = runtime.sim_config(runtime.declare_parameters(self, self.PARAMETERS).config)
        self.config = config.lidar
        self.clock = DecisionClock.for_config(config)
        self.last: tuple[int, int] | None = None  # the stamp of the latest state received
        self.spheres: tuple[np.ndarray, np.ndarray] | None = None
        # The ray loop compiles on its first call (or loads from Numba's cache): now, rather
        # than on the first state of a realtime run.
        lidar.scan(np.zeros((1, 3)), np.zeros(1), np.zeros(1), np.zeros((1, 0, 3)),
                   np.zeros((1, 0)), self.config)
        self.pub = self.create_publisher(conv.PointCloud2, topics.SCAN, topics.STREAM)
        runtime.subscribe(self, conv.MarkerArray, topics.OBSTACLES, self._on_obstacles,
                          topics.LATCHED)
        self.codec = wire.CloudCodec(self.config.shape)
        self.create_subscription(conv.Odometry, topics.ODOM, self._on_odom, topics.STREAM,
                                 raw=True)

    def _on_obstacles(self, msg: conv.MarkerArray) -> None:
        try:
            self.spheres = conv.markers_to_spheres(msg)
        except conv.MessageError as err:
            self.get_logger().error(f'rejected obstacles: {err}', throttle_duration_sec=1.0)

    def _on_odom(self, data: bytes) -> None:
        if self.spheres is None:
            self.get_logger().warn('no obstacles received yet: not scanning',
                                   throttle_duration_sec=2.0)
            return
        if not self.pub.get_subscription_count():
            return
        try:
            # The stamp alone first: between decisions (in a burst of states, when the sim
            # flies a held action) that is all this node reads.
            stamp = wire.read_stamp(data)
            again, self.last = stamp == self.last, stamp
            if not again and not self.clock.decides(self.clock.tick(stamp)):
                return
            stamp, x = wire.read_odometry(data)
        except conv.MessageError as err:
            self.get_logger().error(f'rejected odometry: {err}', throttle_duration_sec=1.0)
            return
        self.pub.publish(self.scan(x, stamp))

    def scan(self, x: np.ndarray, stamp: tuple[int, int]) -> bytes:
        """The serialised scan cloud of state ``x`` (13,), stamped (sec, nanosec)."""
        centers, radii = self.spheres
        ranges, euler = lidar.scan_states(x[None], centers[None], radii[None], self.config)
        dirs = lidar.ray_directions(euler[:, 2], euler[:, 1], self.config)[0]
        return self.codec.cloud(ranges[0], dirs, x[:3], self.config.max_range, stamp)


def main(args: list[str] | None = None) -> int:
    return runtime.run(LidarNode, args)


if __name__ == '__main__':
    sys.exit(main())
