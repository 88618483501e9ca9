"""replay: republish a bag with its original timing, and /clock.

    replay BAG [--rate 2] [--loop] [--topics /odom /scan] [--start 5.0] [--foxglove [PORT]]

Each topic is published with the QoS it was recorded with (latched topics stay latched),
the recorded serialised bytes as they are. /clock follows the bag's log time (the bag's own
/clock records are not republished). With ``--start`` the latest latched messages before the
start still go out first, so late joiners get the layout. With ``--foxglove`` the bag also
plays into the live view (:mod:`quad_sim.ros.foxglove_view`, ``ws://127.0.0.1:8765`` by
default), as the twin shows it.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from collections.abc import Sequence

import rclpy
import yaml
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg

from quad_sim.ros import bag
from quad_sim.ros import conversions as conv
from quad_sim.ros import topics


def recorded_qos(channel_metadata: dict[str, str]) -> QoSProfile:
    """The first offered QoS profile of a recorded channel (rosbag2 YAML), or STREAM."""
    try:
        profile = yaml.safe_load(channel_metadata.get('offered_qos_profiles', '') or '[]')[0]
        return QoSProfile(
            depth=max(1, int(profile['depth'])),
            reliability=ReliabilityPolicy[profile['reliability'].upper()],
            durability=DurabilityPolicy[profile['durability'].upper()],
        )
    except (IndexError, KeyError, TypeError, yaml.YAMLError):
        return topics.STREAM


class Replayer(Node):
    def __init__(self, records: list[bag.Record], qos: dict[str, QoSProfile],
                 feed: Callable[[str, bytes], None] | None = None) -> None:
        super().__init__('replay')
        self.records = records
        self.feed = feed
        self.publishers_ = {
            topic: self.create_publisher(bag.message_class(records_type), topic,
                                         qos.get(topic, topics.STREAM))
            for topic, records_type in {r.topic: r.type_name for r in records}.items()
        }
        self.clock = self.create_publisher(ClockMsg, '/clock', topics.STREAM)

    def play(self, rate: float, start_s: float, wait: int) -> int:
        t0 = self.records[0].log_time_ns if self.records else 0
        begin = t0 + int(start_s * 1e9)
        latched = {}
        for r in self.records:
            if r.log_time_ns < begin and self.publishers_[r.topic].qos_profile.durability == \
                    DurabilityPolicy.TRANSIENT_LOCAL:
                latched[r.topic] = r
        for r in latched.values():
            self.publishers_[r.topic].publish(r.data)
            if self.feed is not None:
                self.feed(r.topic, r.data)
        self._wait_for(wait)
        wall0 = time.monotonic()
        sent = 0
        for r in self.records:
            if r.log_time_ns < begin:
                continue
            delay = (r.log_time_ns - begin) / 1e9 / rate - (time.monotonic() - wall0)
            if delay > 0:
                time.sleep(delay)
            self.clock.publish(ClockMsg(clock=conv.to_time(r.log_time_ns / 1e9)))
            publisher = self.publishers_[r.topic]
            publisher.publish(r.data)
            if self.feed is not None:
                self.feed(r.topic, r.data)
            if sent == 0 and wait:
                # The subscriber may not have matched us yet even though we see it: once it
                # has acknowledged the first message, nothing after it can be missed.
                publisher.wait_for_all_acked(Duration(seconds=30))
            sent += 1
        # The last messages may still be in flight: leaving now would drop them.
        for publisher in (self.clock, *self.publishers_.values()):
            publisher.wait_for_all_acked(Duration(seconds=10))
        return sent

    def _wait_for(self, count: int) -> None:
        """Until some streamed topic has ``count`` subscribers (0: do not wait)."""
        streams = [p for p in self.publishers_.values()
                   if p.qos_profile.durability != DurabilityPolicy.TRANSIENT_LOCAL]
        while count and rclpy.ok() and max(
                (p.get_subscription_count() for p in streams), default=count) < count:
            rclpy.spin_once(self, timeout_sec=0.05)


def _importable(type_name: str) -> bool:
    try:
        bag.message_class(type_name)
    except (ImportError, AttributeError, ValueError):
        return False
    return True


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='replay', description=__doc__.splitlines()[0])
    parser.add_argument('bag', help='bag folder or .mcap file')
    parser.add_argument('--rate', type=float, default=1.0, help='playback speed factor')
    parser.add_argument('--loop', action='store_true', help='play again and again')
    parser.add_argument('--topics', nargs='+', default=None, help='only these topics')
    parser.add_argument('--start', type=float, default=0.0, help='skip the first S seconds')
    parser.add_argument('--wait-for-subscribers', type=int, default=0,
                        help='wait until a streamed topic has this many subscribers')
    parser.add_argument('--foxglove', type=int, nargs='?', const=topics.FOXGLOVE_PORT,
                        default=0, metavar='PORT',
                        help='also play into a live Foxglove view on this port of 127.0.0.1 '
                             f'(bare: {topics.FOXGLOVE_PORT})')
    args, ros_args = parser.parse_known_args(argv)
    if not args.rate > 0:
        parser.error('--rate must be > 0')
    if not 0 <= args.foxglove <= 65535:
        parser.error('--foxglove must be a port in [0, 65535]')
    try:
        contents = bag.read(args.bag, set(args.topics) if args.topics else None)
    except (FileNotFoundError, ValueError) as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    if not contents.complete:
        print(f'replay: {args.bag} was cut short (no summary: its recorder was killed?); '
              f'replaying the {len(contents.records)} messages of its complete chunks '
              '(`reindex` rewrites it for every reader)', file=sys.stderr)
    records = [r for r in contents.records if r.topic != '/clock']
    missing = sorted({r.type_name for r in records if not _importable(r.type_name)})
    if missing:  # the pip install has no tf2_msgs: /tf and /tf_static stay in the bag
        print(f'replay: no Python messages of {", ".join(missing)} here (a ROS install has '
              'them); not republishing their topics', file=sys.stderr)
        records = [r for r in records if r.type_name not in missing]
    qos = {topic: recorded_qos(metadata) for topic, metadata in contents.channels.items()}
    if not records:
        print(f'error: no messages to replay in {args.bag}', file=sys.stderr)
        return 2
    view = None
    if args.foxglove:
        from quad_sim.ros.foxglove_view import Feed
        from quad_sim.ros.foxglove_view import View

        view = View(port=args.foxglove)
        print(f'replay: Foxglove live view on ws://127.0.0.1:{view.port}', file=sys.stderr)
    rclpy.init(args=ros_args)
    node = Replayer(records, qos, None if view is None else Feed(view))
    try:
        while True:
            sent = node.play(args.rate, args.start, args.wait_for_subscribers)
            print(f'replay: published {sent} messages', file=sys.stderr)
            if not args.loop:
                break
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        if view is not None:
            view.close()
    return 0


if __name__ == '__main__':
    sys.exit(main())
