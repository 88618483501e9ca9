"""Hostile traffic over DDS: random and mutated messages on every topic the twin's nodes
subscribe to, while the twin flies. Every node stays up, the sim keeps stepping and the
vehicle side keeps answering the real states."""

import sys
import time

import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from rclpy.serialization import serialize_message

from quad_sim.core.world.dynamics import QuadState
from quad_sim.ros import conversions as conv
from quad_sim.ros import topics

# Every topic a node subscribes to, with a valid message to mutate. The layout topics get
# random bytes only: a mutation that still parses is a new layout, which a peer may send.
VALID = {
    topics.ODOM: conv.state_to_odometry(QuadState.at_rest(np.zeros((1, 3))).x[0],
                                        conv.to_time(0.0)),
    topics.COMMAND: conv.forces_to_command(np.full(4, -1.2), conv.to_time(0.0)),
    topics.ACTION: conv.action_to_message(np.zeros(4), 'rotor_forces', conv.to_time(0.0)),
    topics.SCAN: conv.scan_to_cloud(np.full((15, 15), 25.0, np.float32),
                                    np.tile([1.0, 0.0, 0.0], (225, 1)), np.zeros(3), 25.0,
                                    conv.to_time(0.0)),
    topics.PATH: None, topics.OBSTACLES: None, topics.START: None,
}
TYPES = {topics.ODOM: conv.Odometry, topics.COMMAND: conv.JointState,
         topics.ACTION: conv.JointState, topics.SCAN: conv.PointCloud2, topics.PATH: conv.Path,
         topics.OBSTACLES: conv.MarkerArray, topics.START: conv.PoseStamped}


def hostile(rng: np.random.Generator, topic: str) -> bytes:
    """Random bytes, or a valid message of the topic with bytes flipped, cut or added."""
    valid = VALID[topic]
    if valid is None or rng.random() < 0.3:
        return bytes(rng.integers(0, 256, int(rng.integers(0, 400)), dtype=np.uint8))
    data = bytearray(serialize_message(valid))
    for i in rng.integers(4, len(data), int(rng.integers(1, 6))):
        data[i] = int(rng.integers(0, 256))
    cut = int(rng.integers(len(data) // 2, len(data) + 40))
    return bytes(data[:cut]) + bytes(rng.integers(0, 256, max(0, cut - len(data)),
                                                  dtype=np.uint8))


@pytest.mark.expensive
def test_every_node_survives_hostile_traffic_and_answers_the_good(procs, watcher):
    statuses, actions = [], []
    watcher.node.create_subscription(conv.DiagnosticStatus, topics.STATUS,
                                     lambda m: statuses.append(conv.status_values(m)),
                                     topics.DEEP)
    watcher.node.create_subscription(conv.JointState, topics.ACTION, actions.append,
                                     topics.DEEP, raw=True)
    latched = {topics.PATH, topics.OBSTACLES, topics.START}
    publishers = {t: watcher.node.create_publisher(
        TYPES[t], t, topics.LATCHED if t in latched else topics.STREAM) for t in TYPES}
    twin = procs.start([sys.executable, '-m', 'quad_sim.ros.twin', '--scenario', '3d',
                        '--controller', 'baseline', '--mode', 'realtime', '--timeout', '200'])
    watcher.spin_until(lambda: len(actions) > 5 and statuses, 120, 'the twin to fly')
    rng = np.random.default_rng(0)
    steps_before, answered_before = int(statuses[-1]['step']), len(actions)
    start = last = time.monotonic()
    sent = 0

    def flood() -> bool:  # 8 s of ~160 hostile messages/s, spread over every topic
        nonlocal last, sent
        if time.monotonic() - last > 0.05:
            last = time.monotonic()
            for topic in rng.choice(list(TYPES), 8):
                publishers[topic].publish(hostile(rng, topic))
                sent += 1
        return time.monotonic() - start > 8.0

    watcher.spin_until(flood, 120, 'the flood')
    assert sent > 600
    # This node's queue lags behind under the flood: let it catch up on the statuses.
    quiet = time.monotonic()
    watcher.spin_until(lambda: time.monotonic() - quiet > 3.0, 10, 'the statuses')
    assert twin.poll() is None, twin.stdout.read()  # every node up: the twin stops if one dies
    steps = int(statuses[-1]['step']) - steps_before
    assert steps > 500  # the sim kept stepping (100 Hz realtime, 8 s of flood and 3 after)
    # The policy node kept answering the real states, one action a step (the thesis config
    # decides every step). Hostile states that parse it answers too: their stamps lie
    # outside the episode's steps.
    low, high = steps_before * 0.01, int(statuses[-1]['step']) * 0.01
    real = set()
    for data in actions[answered_before:]:  # the flood's own actions are among them
        try:
            t = conv.from_time(deserialize_message(data, conv.JointState).header.stamp)
        except RuntimeError:
            continue
        if low <= t <= high:
            real.add(round(t * 100))
    assert len(real) > steps // 2
    # The real states kept their commands, and no hostile one flew: a command for a state
    # the sim did not send is ignored, so the vehicle flies on along the path.
    assert int(statuses[-1]['missed_commands']) < steps // 4
    assert statuses[-1]['end_reason'] == '' and float(statuses[-1]['cross_track_error']) < 2
