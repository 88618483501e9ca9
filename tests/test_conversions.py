"""Message <-> NumPy conversions of the twin, without a running graph."""

import numpy as np
import pytest

from quad_sim.core.world import dynamics
from quad_sim.core.world import lidar
from quad_sim.core.world.dynamics import QuadState
from quad_sim.ros import conversions as conv

STAMP = conv.to_time(12.34)


def random_state(seed=0):
    rng = np.random.default_rng(seed)
    x = QuadState.at_rest(rng.normal(size=(1, 3)), rng.uniform(-1, 1, size=(1, 3))).x[0]
    x[dynamics.VELOCITY.start:] = rng.normal(size=6)
    return x


def test_odometry_round_trip_and_enu_flu_frames():
    x = random_state()
    msg = conv.state_to_odometry(x, STAMP)
    assert msg.header.frame_id == 'map' and msg.child_frame_id == 'base_link'
    # ENU position is (east, north, up) of the NED one.
    assert [msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z] == \
        pytest.approx([x[1], x[0], -x[2]])
    assert msg.twist.twist.linear.y == pytest.approx(-x[8])  # FLU y is left
    back = conv.odometry_to_state(msg)
    assert back[:3] == pytest.approx(x[:3], abs=0)  # swaps and sign flips are exact
    assert np.abs(np.dot(back[3:7], x[3:7])) == pytest.approx(1.0, abs=1e-15)
    assert back[7:] == pytest.approx(x[7:], abs=0)


def test_bad_odometry_is_rejected():
    msg = conv.state_to_odometry(random_state(), STAMP)
    msg.pose.pose.orientation.w = 3.0
    with pytest.raises(conv.MessageError, match='unit quaternion'):
        conv.odometry_to_state(msg)
    msg.pose.pose.position.x = float('nan')
    with pytest.raises(conv.MessageError, match='NaN'):
        conv.odometry_to_state(msg)


def test_command_round_trip_and_bad_commands():
    forces = np.array([-1.0, -1.2, -1.3, -0.9])
    msg = conv.forces_to_command(forces, STAMP)
    assert msg.name == ['rotor_1', 'rotor_2', 'rotor_3', 'rotor_4']
    assert conv.command_to_forces(msg) == pytest.approx(forces)
    msg.effort = [1.0, 2.0, 3.0]
    with pytest.raises(conv.MessageError, match='4 rotor forces'):
        conv.command_to_forces(msg)
    msg.effort = [1.0, float('inf'), 3.0, 4.0]
    with pytest.raises(conv.MessageError, match='NaN or inf'):
        conv.command_to_forces(msg)


def test_scan_cloud_round_trip_follows_rep_117():
    cfg = lidar.LidarConfig()
    pos = np.array([[1.0, 2.0, -3.0]])
    ranges = lidar.scan(pos, np.zeros(1), np.zeros(1), np.array([[[11.0, 2.0, -3.0]]]),
                        np.array([[3.0]]), cfg)[0]
    dirs = lidar.ray_directions(np.zeros(1), np.zeros(1), cfg)[0]
    msg = conv.scan_to_cloud(ranges, dirs, pos[0], cfg.max_range, STAMP)
    assert (msg.height, msg.width, msg.point_step) == (15, 15, 16)
    assert [f.name for f in msg.fields] == ['x', 'y', 'z', 'range']
    assert not msg.is_dense
    cloud = np.frombuffer(bytes(msg.data), dtype='<f4').reshape(15, 15, 4)
    assert cloud[7, 7, 3] == pytest.approx(7.0)
    assert cloud[7, 7, :3] == pytest.approx([2.0, 8.0, 3.0])  # hit at NED (8, 2, -3), in ENU
    assert np.isinf(cloud[0, 0, 3]) and np.all(np.isnan(cloud[0, 0, :3]))  # no return
    assert np.array_equal(conv.cloud_to_ranges(msg, cfg.shape, cfg.max_range), ranges)


def test_malformed_clouds_are_rejected():
    cfg = lidar.LidarConfig()
    ranges = np.full((15, 15), 25.0, np.float32)
    good = conv.scan_to_cloud(ranges, cfg.directions, np.zeros(3), 25.0, STAMP)
    short = conv.scan_to_cloud(ranges, cfg.directions, np.zeros(3), 25.0, STAMP)
    short.data = bytes(short.data)[:-16]
    with pytest.raises(conv.MessageError, match='does not match'):
        conv.cloud_to_ranges(short, cfg.shape, 25.0)
    with pytest.raises(conv.MessageError, match='organised'):
        conv.cloud_to_ranges(good, (10, 10), 25.0)
    good.fields = good.fields[:3]
    with pytest.raises(conv.MessageError, match='no range field'):
        conv.cloud_to_ranges(good, cfg.shape, 25.0)


def test_layout_round_trips():
    wp = np.array([[0.0, 0, 0], [10.0, 5.0, -2.0], [20.0, 0.0, -4.0]])
    assert conv.path_to_waypoints(conv.waypoints_to_path(wp, STAMP)) == pytest.approx(wp)
    centers, radii = np.array([[5.0, 1.0, -2.0], [9.0, 0.0, 0.0]]), np.array([3.0, 4.5])
    markers = conv.spheres_to_markers(centers, radii, STAMP)
    assert conv.layout_stamp(markers) == conv.stamp_key(STAMP)
    c, r = conv.markers_to_spheres(markers)
    assert c == pytest.approx(centers) and r == pytest.approx(radii)
    start, yaw = conv.pose_to_start(conv.start_to_pose(np.array([1.0, 2.0, 3.0]), 0.7, STAMP))
    assert start == pytest.approx([1.0, 2.0, 3.0]) and yaw == pytest.approx(0.7)
    with pytest.raises(conv.MessageError, match='at least 3'):
        conv.path_to_waypoints(conv.waypoints_to_path(wp[:2], STAMP))


def test_layouts_the_core_would_refuse_are_bad_messages():
    wp = np.array([[0.0, 0, 0], [10.0, 5.0, -2.0], [20.0, 0.0, -4.0]])
    with pytest.raises(conv.MessageError, match='coincide'):
        conv.path_to_waypoints(conv.waypoints_to_path(wp[[0, 1, 1, 2]], STAMP))
    # Finite is not enough: a coordinate of 1e300 m overflows the path length.
    with pytest.raises(conv.MessageError, match='beyond 1e\\+06 m'):
        conv.path_to_waypoints(conv.waypoints_to_path(wp * 1e300, STAMP))
    with pytest.raises(conv.MessageError, match='obstacle radii.*beyond'):
        conv.markers_to_spheres(conv.spheres_to_markers(wp[:1], np.array([1e300]), STAMP))
    for w in (0.0, 1e-300, 2.0):  # a start pose needs a unit quaternion, as odometry does
        pose = conv.start_to_pose(np.zeros(3), 0.0, STAMP)
        o = pose.pose.orientation
        o.w, o.x, o.y, o.z = w, 0.0, 0.0, 0.0
        with pytest.raises(conv.MessageError, match='start pose orientation is not a unit'):
            conv.pose_to_start(pose)


def test_time_conversion_is_exact_per_step():
    for k in (0, 1, 99, 12345):
        stamp = conv.to_time(k * 0.01)
        assert round(conv.from_time(stamp) / 0.01) == k
