"""The per-step messages as bytes are rclpy's serialisation of the Python messages, both ways.

Bytes are compared through rclpy's deserialisation (and their size): rclpy leaves CDR's padding
bytes uninitialised, so two serialisations of one message differ there."""

import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from rclpy.serialization import serialize_message
from std_msgs.msg import Header
from test_conversions import random_state

from quad_sim.core.vehicle.actions import ACTION_FIELDS
from quad_sim.core.world import lidar
from quad_sim.ros import conversions as conv
from quad_sim.ros import wire

STAMP = (12, 340_000_000)
TIME = conv.Time(sec=STAMP[0], nanosec=STAMP[1])


def assert_same(data: bytes, msg) -> None:
    """``data`` is a serialisation of ``msg``."""
    assert len(data) == len(serialize_message(msg))
    assert deserialize_message(data, type(msg)) == msg


@pytest.mark.parametrize('seed', range(5))
def test_odometry_bytes_are_rclpy_serialisation_and_read_back(seed):
    x = random_state(seed)
    data = wire.odometry(x, STAMP)
    assert_same(data, conv.state_to_odometry(x, TIME))
    stamp, back = wire.read_odometry(data)
    assert stamp == STAMP
    assert np.array_equal(back, conv.odometry_to_state(deserialize_message(data, conv.Odometry)))


def test_stamp_reads_from_every_stamped_message_alone():
    cfg = lidar.LidarConfig()
    cloud = wire.CloudCodec(cfg.shape).cloud(np.ones(cfg.shape, np.float32), np.zeros((225, 3)),
                                            np.zeros(3), 25.0, STAMP)
    for data in (wire.odometry(random_state(), STAMP), wire.command(np.zeros(4), STAMP),
                 wire.action(np.zeros(4), 'velocity_command', STAMP), cloud):
        assert wire.read_stamp(data) == STAMP
    with pytest.raises(conv.MessageError, match='ends early'):
        wire.read_stamp(wire.odometry(random_state(), STAMP)[:6])


def test_odometry_of_another_publisher_reads_whatever_its_frame_names():
    # Other string lengths move every later field (CDR aligns doubles to 8).
    for frame, child in (('', ''), ('w', 'odom_frame_of_a_robot'), ('world_enu', 'b')):
        msg = conv.state_to_odometry(random_state(1), TIME)
        msg.header.frame_id, msg.child_frame_id = frame, child
        stamp, x = wire.read_odometry(serialize_message(msg))
        assert stamp == STAMP and np.array_equal(x, conv.odometry_to_state(msg))


def test_command_bytes_are_rclpy_serialisation_and_read_back():
    forces = np.array([-1.2, -1.3, 0.5, -6.0])
    data = wire.command(forces, STAMP)
    assert_same(data, conv.forces_to_command(forces, TIME))
    assert wire.read_command(data) == (STAMP, pytest.approx(forces))
    other = conv.JointState(header=Header(stamp=TIME), position=[1.0],
                            effort=forces.tolist())  # no names, a position
    assert wire.read_command(serialize_message(other))[1] == pytest.approx(forces)


@pytest.mark.parametrize('space', ['rotor_forces', 'rate_command', 'velocity_command'])
def test_action_bytes_are_rclpy_serialisation_and_read_back(space):
    action = np.array([0.25, -1.0, 0.5, 1.0])
    data = wire.action(action, space, STAMP)
    msg = conv.action_to_message(action, space, TIME)
    assert_same(data, msg)
    assert msg.name[0] == f'{space}/' + ACTION_FIELDS[space][0]
    assert wire.read_action(data, space) == (STAMP, pytest.approx(action))
    assert conv.message_to_action(msg, space) == pytest.approx(action)
    # An action of another space is refused by name, whatever its values.
    other = 'velocity_command' if space != 'velocity_command' else 'rate_command'
    with pytest.raises(conv.MessageError, match=f'not those of {other}'):
        wire.read_action(data, other)


def test_cloud_bytes_are_rclpy_serialisation_and_read_back():
    cfg = lidar.LidarConfig()
    rng = np.random.default_rng(0)
    ranges = rng.uniform(1.0, 30.0, cfg.shape).astype(np.float32)
    dirs = lidar.ray_directions(np.array([0.3]), np.array([-0.1]), cfg)[0]
    origin = np.array([1.0, -2.0, -3.0])
    codec = wire.CloudCodec(cfg.shape)
    for r in (ranges, np.minimum(ranges, 20.0)):  # with no-return rays, and all dense
        data = codec.cloud(r, dirs, origin, cfg.max_range, STAMP)
        msg = conv.scan_to_cloud(r, dirs, origin, cfg.max_range, TIME)
        assert_same(data, msg)
        stamp, back = codec.ranges(data, cfg.max_range)
        assert stamp == STAMP
        assert np.array_equal(back, conv.cloud_to_ranges(msg, cfg.shape, cfg.max_range))


def test_cloud_of_another_layout_reads_by_its_range_field():
    cfg = lidar.LidarConfig()
    h, w = cfg.shape
    points = np.zeros((h * w, 2), np.float32)
    points[:, 0] = 7.0  # intensity first, then range
    points[:, 1] = np.linspace(1.0, 24.0, h * w)
    msg = conv.PointCloud2(header=Header(stamp=TIME, frame_id='lidar_link'),
                           height=h, width=w, point_step=8, row_step=8 * w, is_dense=True,
                           data=points.tobytes())
    msg.fields = [conv.PointField(name=n, offset=4 * i, datatype=conv.PointField.FLOAT32,
                                  count=1) for i, n in enumerate(('intensity', 'range'))]
    _, ranges = wire.CloudCodec(cfg.shape).ranges(serialize_message(msg), cfg.max_range)
    assert np.array_equal(ranges.reshape(-1), points[:, 1])


def test_malformed_bytes_are_message_errors():
    good = wire.odometry(random_state(), STAMP)
    for data, message in ((good[:100], 'ends early'), (b'\x01' + good[1:], 'little-endian'),
                          (b'', 'little-endian')):
        with pytest.raises(conv.MessageError, match=message):
            wire.read_odometry(data)
    nan = random_state()
    nan[0] = np.nan
    with pytest.raises(conv.MessageError, match='NaN'):
        wire.read_odometry(wire.odometry(nan, STAMP))
    with pytest.raises(conv.MessageError, match='4 rotor forces'):
        wire.read_command(serialize_message(conv.JointState(effort=[1.0, 2.0])))
    with pytest.raises(conv.MessageError, match='NaN'):
        wire.read_command(wire.command(np.array([0.0, np.inf, 0.0, 0.0]), STAMP))
    with pytest.raises(conv.MessageError, match='NaN'):
        wire.read_action(wire.action(np.array([0.0, np.nan, 0.0, 0.0]), 'rate_command', STAMP),
                         'rate_command')
    short = conv.action_to_message(np.zeros(4), 'rate_command', TIME)
    short.effort = [0.0, 0.0]
    with pytest.raises(conv.MessageError, match='4 values'):
        wire.read_action(serialize_message(short), 'rate_command')
    cfg = lidar.LidarConfig()
    codec = wire.CloudCodec(cfg.shape)
    cloud = codec.cloud(np.ones(cfg.shape, np.float32), np.zeros((225, 3)), np.zeros(3), 25.0,
                        STAMP)
    with pytest.raises(conv.MessageError, match='ends early'):
        codec.ranges(cloud[:-200], 25.0)
    with pytest.raises(conv.MessageError, match='organised'):
        wire.CloudCodec((10, 10)).ranges(cloud, 25.0)
    negative = np.frombuffer(cloud, np.uint8).copy()
    negative[codec.data + 12:codec.data + 16] = np.frombuffer(np.float32(-1.0).tobytes(),
                                                             np.uint8)
    with pytest.raises(conv.MessageError, match='>= 0'):
        codec.ranges(negative.tobytes(), 25.0)


@pytest.mark.parametrize('seed', range(3))
def test_transforms_are_tf2_msgs_bytes_and_compose_to_the_truth(seed):
    # tf2_msgs is not among the wheels: rosbags (its own CDR and Jazzy's types) is the judge.
    from rosbags.typesys import Stores
    from rosbags.typesys import get_typestore

    from quad_sim.core import frames

    typestore = get_typestore(Stores.ROS2_JAZZY)
    rng = np.random.default_rng(seed)
    truth = random_state(rng)
    estimate = truth.copy()
    estimate[:3] += rng.normal(size=3)
    turn = rng.normal(size=3) * 0.1
    estimate[3:7] = frames.quat_multiply(
        truth[3:7], np.r_[np.cos(np.linalg.norm(turn) / 2), np.sin(np.linalg.norm(turn) / 2)
                          * turn / np.linalg.norm(turn)])
    data = wire.transforms((12, 345), truth, estimate)
    msg = typestore.deserialize_cdr(data, 'tf2_msgs/msg/TFMessage')
    assert typestore.serialize_cdr(msg, 'tf2_msgs/msg/TFMessage') == data
    to_odom, to_body = msg.transforms
    assert (to_odom.header.frame_id, to_odom.child_frame_id, to_body.header.frame_id,
            to_body.child_frame_id) == ('map', 'odom', 'odom', 'base_link')
    assert (to_body.header.stamp.sec, to_body.header.stamp.nanosec) == (12, 345)

    def pose(t):
        r = t.transform.rotation
        return (np.array([t.transform.translation.x, t.transform.translation.y,
                          t.transform.translation.z]), np.array([r.w, r.x, r.y, r.z]))

    (p1, q1), (p2, q2) = pose(to_odom), pose(to_body)
    assert np.allclose(p2, frames.ned_to_enu(estimate[:3]))  # odom -> base_link: the estimate
    assert np.allclose(p1 + frames.quat_to_matrix(q1) @ p2, frames.ned_to_enu(truth[:3]))
    q = frames.quat_multiply(q1, q2)
    assert abs(abs(q @ frames.quat_ned_frd_to_enu_flu(truth[3:7])) - 1) < 1e-12
