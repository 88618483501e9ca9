"""recorder_node: record topics to a rosbag2-compatible MCAP bag (see :mod:`quad_sim.ros.bag`).

Records the twin's topics by default (``topics`` parameter), subscribing reliably (latched
topics transient local) and writing the QoS each publisher offers into the bag, storing rclpy's
serialised bytes as they arrive. Where it records both ``ground_truth`` and ``odom`` it also
writes ``/tf`` (``map -> odom -> base_link``, REP 105, at every odometry stamp: the estimate
and what carries it onto the truth) and ``/tf_static`` (the LIDAR's mount), so that a viewer
opening the bag has the vehicle and the cloud in place. The bag is finalised on SIGINT and
SIGTERM; after a SIGKILL every complete chunk is still readable (``reindex`` rewrites it for
every reader). ``max_bag_duration`` and ``max_bag_size`` split it into files as rosbag2 does;
a long recording should be split: the writer holds each file's chunk index until it closes.
"""

from __future__ import annotations

import sys

from rclpy.node import Node

from quad_sim.ros import bag
from quad_sim.ros import conversions as conv
from quad_sim.ros import runtime
from quad_sim.ros import topics
from quad_sim.ros import wire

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
TF, TF_STATIC = '/tf', '/tf_static'


class RecorderNode(Node):
    NAME = 'recorder_node'
    PARAMETERS = {
        'output': runtime.Parameter('', 'bag folder to create (must not exist); required',
                                    bool, 'a folder name'),
        'topics': runtime.Parameter(list(TWIN_TOPICS), 'topics to record (the types of topics '
                                    'the twin does not publish come from the graph)'),
        'max_bag_duration': runtime.non_negative(
            'split the bag into a new file once the current one spans this many seconds of '
            "log time, as ros2 bag record's --max-bag-duration (0: never)", 0.0),
        'max_bag_size': runtime.non_negative(
            'split the bag into a new file once the current one holds this many bytes, as '
            "ros2 bag record's --max-bag-size (0: never)", 0),
    }

    def __init__(self) -> None:
        super().__init__(self.NAME)
        p = runtime.declare_parameters(self, self.PARAMETERS)
        self.writer = bag.BagWriter(p.output, round(p.max_bag_duration * 1e9), p.max_bag_size)
        self.pending = {self.resolve_topic_name(t): t for t in p.topics}
        # /tf from the two odometries of each stamp: (sec, nanosec) -> state, until paired.
        self.odometry = {self.resolve_topic_name(t): {} for t in (topics.GROUND_TRUTH,
                                                                  topics.ODOM)}
        self.tf = set(self.odometry) <= set(self.pending)
        if self.tf:
            self.writer.add_topic(TF, bag.TF_MESSAGE, [topics.STREAM])
            self.writer.add_topic(TF_STATIC, bag.TF_MESSAGE, [topics.LATCHED])
        self.static_written = False
        self.create_timer(0.2, self._subscribe_new)
        self._subscribe_new()
        self.get_logger().info(f'recording {len(p.topics)} topics to {self.writer.folder}')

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
        if self.writer.closed:
            return
        now = self.get_clock().now().nanoseconds
        self.writer.write(topic, data, now)
        if self.tf and topic in self.odometry:
            self._transforms(topic, data, now)

    def _transforms(self, topic: str, data: bytes, now: int) -> None:
        try:
            stamp, x = wire.read_odometry(data)
        except conv.MessageError:
            return  # recorded as it came; no transform of it
        truth_name, odom_name = self.odometry
        self.odometry[topic][stamp] = x
        truth, odom = self.odometry[truth_name], self.odometry[odom_name]
        if stamp not in truth or stamp not in odom:
            for store in (truth, odom):  # a partner that never comes: keep a few steps
                while len(store) > 100:
                    del store[next(iter(store))]
            return
        if not self.static_written:
            self.writer.write(TF_STATIC, wire.lidar_mount(stamp), now)
            self.static_written = True
        self.writer.write(TF, wire.transforms(stamp, truth.pop(stamp), odom.pop(stamp)), now)

    def close(self) -> None:
        self.writer.close()
        files = self.writer.files
        print(f'[recorder_node] wrote {self.writer.folder} '
              f'({sum(f.count for f in files)} messages in {len(files)} '
              f'file{"s" if len(files) > 1 else ""})', file=sys.stderr)


def main(args: list[str] | None = None) -> int:
    return runtime.run(RecorderNode, args)


if __name__ == '__main__':
    sys.exit(main())
