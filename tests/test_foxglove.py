"""The live view: a real client of the Foxglove WebSocket protocol against a lockstep twin."""

import asyncio
import sys
import threading
import time

import numpy as np
import pytest
from foxglove_client import BAG_SERIES
from foxglove_client import bag_series
from foxglove_client import collect
from foxglove_client import connect
from foxglove_client import free_port
from rclpy.qos import HistoryPolicy
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy

from quad_sim.core import frames
from quad_sim.core.config import SimConfig
from quad_sim.core.world import lidar
from quad_sim.ros import conversions as conv
from quad_sim.ros import topics
from quad_sim.ros import wire
from quad_sim.ros.foxglove_view import TOPICS


def _vec(v) -> np.ndarray:
    return np.array([v.x, v.y, v.z])


def _quat(q) -> np.ndarray:
    return np.array([q.w, q.x, q.y, q.z])


def _same_rotation(a: np.ndarray, b: np.ndarray) -> bool:
    return abs(abs(float(np.dot(a, b))) - 1.0) < 1e-9


@pytest.mark.expensive
def test_a_client_sees_the_lockstep_twin_in_foxglove_schemas(procs, watcher):
    port = free_port()
    raw, layout = [], {}
    # Every state, as bytes (a cheap callback) into a queue deeper than an episode: this
    # process must not drop one while the twin runs ahead of it on a loaded machine.
    every = QoSProfile(depth=20000, reliability=ReliabilityPolicy.RELIABLE,
                       history=HistoryPolicy.KEEP_LAST)
    watcher.node.create_subscription(conv.Odometry, topics.GROUND_TRUTH, raw.append, every,
                                     raw=True)
    watcher.node.create_subscription(
        conv.MarkerArray, topics.OBSTACLES,
        lambda m: layout.__setitem__('spheres', conv.markers_to_spheres(m)), topics.LATCHED)
    # The sim waits for two odom subscribers: the policy node and this test, which subscribes
    # once the clients have: no step flies unseen.
    twin = procs.start([sys.executable, '-m', 'quad_sim.ros.twin', '--scenario', '3d-obstacles',
                        '--seed', '0', '--controller', 'baseline', '--foxglove', str(port),
                        '--observers', '1', '--timeout', '150'])
    ready, result = threading.Event(), {}

    def enough(messages) -> bool:
        return all(len(messages.get(t, ())) >= 3 for t in TOPICS)

    async def clients() -> None:
        rude = await connect(port, 90)
        await rude.recv()  # the server's info: then gone without a close handshake
        rude.transport.abort()
        first, second = await connect(port, 30), await connect(port, 30)
        # Until the twin stops (and its server with it): the whole episode.
        result['first'], result['second'] = await asyncio.gather(
            collect(first, lambda m: False, 150, ready.set), collect(second, enough, 150))
        await first.close()
        await second.close()

    thread = threading.Thread(target=lambda: asyncio.run(clients()), daemon=True)
    thread.start()
    watcher.spin_until(ready.is_set, 120, 'the clients to subscribe')
    watcher.node.create_subscription(conv.Odometry, topics.ODOM, lambda m: None, topics.DEEP)
    watcher.spin_until(lambda: twin.poll() is not None, 170, 'the twin to finish')
    thread.join(30)
    count = -1
    while count != len(raw):  # what is still queued: until a second brings nothing more
        count = len(raw)
        end = time.monotonic() + 1.0
        while time.monotonic() < end and len(raw) == count:
            watcher.executor.spin_once(timeout_sec=0.05)
    truth = dict(wire.read_odometry(data) for data in raw)
    output = twin.stdout.read()
    assert twin.returncode == 0, output
    assert 'episode 0 ended' in output
    for name in ('first', 'second'):  # both clients, beside the one that vanished
        assert enough(result[name]), {t: len(m) for t, m in result[name].items()}
    messages = result['first']

    # The scene: the episode's spheres where the twin put them, and its path.
    centers, radii = layout['spheres']
    entities = {e.id: e for _, update in messages['/scene'] for e in update.entities}
    shown = sorted((tuple(_vec(s.pose.position)), s.size.x / 2)
                   for s in entities['obstacles'].spheres)
    expected = sorted((tuple(frames.ned_to_enu(c)), r) for c, r in zip(centers, radii))
    assert len(shown) == len(expected) > 0
    for (p, r), (q, s) in zip(shown, expected):
        assert np.allclose(p, q, atol=1e-9) and r == pytest.approx(s)
    assert len(entities['path'].lines[0].points) > 100

    # map -> base_link: the true pose of its stamp.
    for log_time, msg in messages['/tf']:
        (to_body,) = msg.transforms
        assert (to_body.parent_frame_id, to_body.child_frame_id) == ('map', 'base_link')
        x = truth[divmod(log_time, 1_000_000_000)]
        assert np.allclose(_vec(to_body.translation), frames.ned_to_enu(x[:3]), atol=1e-9)
        assert _same_rotation(_quat(to_body.rotation), frames.quat_ned_frd_to_enu_flu(x[3:7]))

    # The cloud: the scan's returns of the true pose, in base_link, with their ranges.
    config = SimConfig()
    seen = 0
    for log_time, cloud in messages['/lidar']:
        assert cloud.frame_id == 'base_link'
        points = np.frombuffer(cloud.data, dtype='<f4').reshape(-1, 4)
        x = truth[divmod(log_time, 1_000_000_000)]
        ranges, euler = lidar.scan_states(x[None], centers[None], radii[None], config.lidar)
        ranges = ranges.reshape(-1)
        hit = ranges < config.lidar.max_range
        # Where the core's rays end, in map, ray by ray; the cloud's points taken back from
        # base_link by the true pose must land there.
        directions = lidar.ray_directions(euler[:, 2], euler[:, 1], config.lidar)[0]
        ends = frames.ned_to_enu(x[:3] + directions[hit] * ranges[hit, None])
        attitude = frames.quat_ned_frd_to_enu_flu(x[3:7])
        back = frames.rotate(np.broadcast_to(attitude, (len(points), 4)),
                             points[:, :3].astype(float)) + frames.ned_to_enu(x[:3])
        assert np.allclose(points[:, 3], ranges[hit], atol=1e-4)
        assert np.allclose(back, ends, atol=1e-3)
        seen += len(points)
    assert seen > 0  # it flew past a sphere

    # The plots: path errors, progress, speed, the action; the reward terms at the end.
    metrics = [m for _, m in messages['/metrics']]
    running = [m for m in metrics if 'progress' in m]
    assert {'progress', 'cross_track_error', 'vertical_track_error', 'speed', 'action'} <= set(
        running[-1])
    assert 0 < running[-1]['progress'] <= 1 and running[-1]['speed'] > 1
    assert any({'reward', 'reward_path', 'reward_collision', 'reward_crash'} <= set(m)
               for m in metrics)
    _, status = messages['/status'][-1]
    assert status['running'] is False and status['end_reason'] and status['episode'] == '0'


def test_the_shipped_layout_shows_what_the_view_and_the_bags_carry():
    import json
    from pathlib import Path

    from quad_sim.core.world.reward import RewardConfig
    from quad_sim.core.world.reward import ray_weights
    from quad_sim.core.world.reward import reward_terms
    from quad_sim.ros.recorder_node import TF
    from quad_sim.ros.recorder_node import TWIN_TOPICS

    layout = json.loads((Path(__file__).parents[1] / 'docs/foxglove/twin_layout.json')
                        .read_text())
    panels = layout['configById']

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node['first']) + leaves(
            node['second'])

    assert sorted(leaves(layout['layout'])) == sorted(panels)
    shown = set(TOPICS) | {'/' + t.lstrip('/') for t in TWIN_TOPICS} | {TF}
    assert set(panels['3D!twin']['topics']) <= shown
    config = SimConfig()
    terms = reward_terms(np.zeros(1), np.zeros(1), np.zeros((1, 3)),
                         np.zeros((1, 15, 15), np.float32), np.zeros(1), np.zeros(1),
                         np.zeros(1, bool),
                         RewardConfig(), ray_weights(config.lidar))
    fields = {'progress', 'cross_track_error', 'vertical_track_error', 'speed', 'reward'} | {
        f'reward_{name}' for name in terms if name != 'total'}
    plotted = [p['value'] for name, panel in panels.items() if name.startswith('Plot!')
               for p in panel['paths']]
    live = [v.removeprefix('/metrics.') for v in plotted if v.startswith('/metrics.')]
    # A bag opened as a file has no /metrics: its series read the sim's status by key.
    assert BAG_SERIES.pattern.startswith(f'/{topics.STATUS}\\.')
    in_bag = bag_series(layout)
    assert live and set(live) <= fields
    assert len(in_bag) == len(plotted) - len(live)  # every series is of one or the other
    assert set(in_bag) == set(live) - {'speed'}  # a bag has no speed to plot
    for topic in ('/lidar', '/scan'):  # colours by range over the LIDAR's, not to +inf
        cloud = panels['3D!twin']['topics'][topic]
        assert (cloud['minValue'], cloud['maxValue']) == (0, config.lidar.max_range)
    assert panels['RawMessages!status']['topicPath'] in TOPICS


def _serialised(msg) -> bytes:
    from rclpy.serialization import serialize_message

    return serialize_message(msg)


def test_the_feed_drops_what_it_cannot_read_and_goes_on():
    from quad_sim.ros.foxglove_view import Feed
    from quad_sim.ros.foxglove_view import View

    view = View(port=0)
    try:
        feed = Feed(view)
        good = wire.odometry(np.r_[0.0, 0, -10, 1, 0, 0, 0, np.zeros(6)], (0, 0))
        action = conv.action_to_message(np.full(4, np.nan), 'velocity_command',
                                        conv.to_time(0.0))
        topics_ = (topics.PATH, topics.OBSTACLES, topics.GROUND_TRUTH, topics.SCAN,
                   topics.ACTION, topics.EPISODE_END, topics.STATUS)
        bad = [b'', b'\x00\x01\x00\x00' + b'\xff' * 7, good[:20]]
        for topic in topics_:
            for data in bad:
                view._last.clear()  # everything due: every handler reads
                feed(topic, data)
        feed(topics.ACTION, _serialised(action))  # NaN: no number for the JSON
        assert feed.dropped == len(topics_) * len(bad) + 1, feed.last_error  # + the NaN
        assert feed(topics.GROUND_TRUTH, good)  # and it goes on
    finally:
        view.close()


def test_a_port_in_use_is_a_clear_error():
    from quad_sim.ros.foxglove_view import View

    view = View(port=0)
    try:
        with pytest.raises(ValueError, match='cannot serve the Foxglove view'):
            View(port=view.port)
    finally:
        view.close()
