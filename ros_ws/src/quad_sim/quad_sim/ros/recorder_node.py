"""recorder_node: record topics to a rosbag2-compatible MCAP bag (see :mod:`quad_sim.ros.bag`).

Records the twin's topics by default (``topics`` parameter), subscribing reliably (latched
topics transient local) and writing the QoS each publisher offers into the bag, storing rclpy's
serialised bytes as they arrive. The bag is finalised on SIGINT and SIGTERM; after a SIGKILL
every complete chunk is still readable (``reindex`` rewrites it for every reader).
"""

from __future__ import annotations

import sys

from rclpy.node import Node

from quad_sim.ros import bag
from quad_sim.ros import runtime
from quad_sim.ros import topics

TWIN_TOPICS = {
    topics.PATH: 'nav_msgs/msg/Path',
    topics.OBSTACLES: 'visualization_msgs/msg/MarkerArray',
    topics.START: 'geometry_msgs/msg/PoseStamped',
    topics.ODOM: 'nav_msgs/msg/Odometry',
    topics.GROUND_TRUTH: 'nav_msgs/msg/Odometry',
    topics.SCAN: 'sensor_msgs/msg/PointCloud2',
    topics.COMMAND: 'sensor_msgs/msg/JointState',
    topics.ACTION: 'sensor_msgs/msg/JointState',
    topics.STATUS: 'diagnostic_msgs/msg/DiagnosticStatus',
    '/clock': 'rosgraph_msgs/msg/Clock',
}
LATCHED_TOPICS = {topics.PATH, topics.OBSTACLES, topics.START}


class RecorderNode(Node):
    NAME = 'recorder_node'
    PARAMETERS = {
        'output': runtime.Parameter('', 'bag folder to create (must not exist); required',
                                    bool, 'a folder name'),
        'topics': runtime.Parameter(list(TWIN_TOPICS), 'topics to record (the types of topics '
                                    'the twin does not publish come from the graph)'),
    }

    def __init__(self) -> None:
        super().__init__(self.NAME)
        p = runtime.declare_parameters(self, self.PARAMETERS)
        self.writer = bag.BagWriter(p.output)
        self.pending = {self.resolve_topic_name(t): t for t in p.topics}
        self.create_timer(0.2, self._subscribe_new)
        self._subscribe_new()
        self.get_logger().info(f'recording {len(p.topics)} topics to {self.writer.file}')

    def _subscribe_new(self) -> None:
        """Subscribe to every pending topic whose type and publisher QoS are known."""
        graph = dict(self.get_topic_names_and_types())
        for name, short in list(self.pending.items()):
            type_name = TWIN_TOPICS.get(short) or (graph.get(name) or [None])[0]
            publishers = self.get_publishers_info_by_topic(name)
            if type_name is None or (short not in TWIN_TOPICS and not publishers):
                continue
            offered = [p.qos_profile for p in publishers]
            qos = topics.LATCHED if short in LATCHED_TOPICS else topics.DEEP
            default = topics.LATCHED if short in LATCHED_TOPICS else topics.STREAM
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
    return runtime.run(RecorderNode, args)


if __name__ == '__main__':
    sys.exit(main())
