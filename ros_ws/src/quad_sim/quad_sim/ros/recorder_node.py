"""recorder_node: record topics to a rosbag2-compatible MCAP bag (see :mod:`quad_sim.ros.bag`).

Records the twin's topics by default (``topics`` parameter), subscribing with the QoS each
publisher offers (latched topics stay latched) and storing rclpy's serialised bytes as they
arrive. The bag is finalised on SIGINT and SIGTERM; after a SIGKILL every complete chunk is
still readable.
"""

from __future__ import annotations

import sys

from rclpy.node import Node

from quad_sim.ros import bag
from quad_sim.ros import common

TWIN_TOPICS = {
    common.PATH: 'nav_msgs/msg/Path',
    common.OBSTACLES: 'visualization_msgs/msg/MarkerArray',
    common.START: 'geometry_msgs/msg/PoseStamped',
    common.ODOM: 'nav_msgs/msg/Odometry',
    common.SCAN: 'sensor_msgs/msg/PointCloud2',
    common.COMMAND: 'sensor_msgs/msg/JointState',
    common.ACTION: 'sensor_msgs/msg/JointState',
    common.STATUS: 'diagnostic_msgs/msg/DiagnosticStatus',
    '/clock': 'rosgraph_msgs/msg/Clock',
}
LATCHED_TOPICS = {common.PATH, common.OBSTACLES, common.START}


class RecorderNode(Node):
    def __init__(self) -> None:
        super().__init__('recorder_node')
        output = common.declare(self, 'output', '', 'bag folder to create (must not exist)')
        topics = common.declare(self, 'topics', list(TWIN_TOPICS),
                                'topics to record (types of other topics come from the graph)')
        if not output:
            raise ValueError('parameter output (the bag folder) is required')
        self.writer = bag.BagWriter(output)
        self.pending = {self.resolve_topic_name(t): t for t in topics}
        self.create_timer(0.2, self._subscribe_new)
        self._subscribe_new()
        self.get_logger().info(f'recording {len(topics)} topics to {self.writer.file}')

    def _subscribe_new(self) -> None:
        """Subscribe to every pending topic whose type and publisher QoS are known."""
        graph = dict(self.get_topic_names_and_types())
        for name, short in list(self.pending.items()):
            type_name = TWIN_TOPICS.get(short) or (graph.get(name) or [None])[0]
            publishers = self.get_publishers_info_by_topic(name)
            if type_name is None or (short not in TWIN_TOPICS and not publishers):
                continue
            offered = [p.qos_profile for p in publishers]
            qos = common.LATCHED if short in LATCHED_TOPICS else common.DEEP
            default = common.LATCHED if short in LATCHED_TOPICS else common.STREAM
            self.writer.add_topic(name, type_name, offered or [default])
            self.create_subscription(bag.message_class(type_name), name,
                                     lambda data, n=name: self._record(n, data), qos, raw=True)
            del self.pending[name]

    def _record(self, topic: str, data: bytes) -> None:
        if not self.writer.closed:
            self.writer.write(topic, data, self.get_clock().now().nanoseconds)

    def close(self) -> None:
        self.writer.close()
        print(f'[recorder_node] wrote {self.writer.file} '
              f'({sum(t.count for t in self.writer.topics.values())} messages)', file=sys.stderr)


def main(args: list[str] | None = None) -> int:
    return common.run(RecorderNode, args)


if __name__ == '__main__':
    sys.exit(main())
