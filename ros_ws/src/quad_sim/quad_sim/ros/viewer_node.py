"""viewer_node: the twin live in Foxglove (:mod:`quad_sim.ros.foxglove_view`).

It subscribes to the layout, the true state, the scan, the action and the episodes' ends,
the streams best effort with shallow queues, so that it never holds back the lockstep loop,
and serves them over the Foxglove WebSocket protocol on ``host:port``
(``ws://127.0.0.1:8765`` by default): open it in Foxglove (Open connection → Foxglove
WebSocket) with the shipped layout ``docs/foxglove/twin_layout.json``.
"""

from __future__ import annotations

import functools
import sys

from rclpy.node import Node
from rclpy.qos import HistoryPolicy
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy

from quad_sim.ros import conversions as conv
from quad_sim.ros import runtime
from quad_sim.ros import topics
from quad_sim.ros.foxglove_view import Feed
from quad_sim.ros.foxglove_view import View

# Best effort: a view that falls behind loses frames, never the loop a step.
LOSSY = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT,
                   history=HistoryPolicy.KEEP_LAST)
SUBSCRIBED = {
    topics.PATH: (conv.Path, topics.LATCHED), topics.OBSTACLES: (conv.MarkerArray, topics.LATCHED),
    topics.GROUND_TRUTH: (conv.Odometry, LOSSY), topics.SCAN: (conv.PointCloud2, LOSSY),
    topics.EPISODE_END: (conv.DiagnosticStatus, topics.EVENTS),
    topics.ACTION: (conv.JointState, LOSSY),
}


class ViewerNode(Node):
    NAME = 'viewer_node'
    PARAMETERS = {
        'host': runtime.Parameter('127.0.0.1', 'address the Foxglove WebSocket server binds to',
                                  bool, 'an address'),
        'port': runtime.Parameter(topics.FOXGLOVE_PORT, 'its port (0: any free one, logged)',
                                  lambda v: 0 <= v <= 65535, 'in [0, 65535]'),
        'rate': runtime.positive('frames a second of the transform, vehicle, cloud and '
                                 'metrics', 30.0),
    }

    def __init__(self) -> None:
        super().__init__(self.NAME)
        p = runtime.declare_parameters(self, self.PARAMETERS)
        self.view = View(p.host, p.port, p.rate)
        self.feed = Feed(self.view)
        for topic, (msg_type, qos) in SUBSCRIBED.items():
            self.create_subscription(msg_type, topic, functools.partial(self._on, topic), qos,
                                     raw=True)
        self.get_logger().info(f'Foxglove live view on ws://{p.host}:{self.view.port}')

    def _on(self, topic: str, data: bytes) -> None:
        if not self.feed(topic, data):
            self.get_logger().error(f'rejected {self.feed.last_error} ({self.feed.dropped} '
                                    'so far)', throttle_duration_sec=1.0)

    def close(self) -> None:
        self.view.close()


def main(args: list[str] | None = None) -> int:
    return runtime.run(ViewerNode, args)


if __name__ == '__main__':
    sys.exit(main())
