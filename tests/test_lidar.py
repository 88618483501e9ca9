"""LIDAR ranges against analytic ray-sphere geometry (docs/model.md §5)."""

import numpy as np
import pytest

from quad_sim.core.world import lidar
from quad_sim.core.world.lidar import LidarConfig

CFG = LidarConfig()
AHEAD = (7, 7)  # level row, middle column


def scan(position, centers, radii, yaw=0.0, pitch=0.0):
    return lidar.scan(np.atleast_2d(position).astype(float), np.array([yaw]), np.array([pitch]),
                      np.asarray(centers, float)[None], np.asarray(radii, float)[None], CFG)[0]


def test_grid_angles_follow_spec():
    assert np.degrees(CFG.azimuth) == pytest.approx(np.arange(-168.0, 169.0, 24.0))
    assert np.degrees(CFG.elevation) == pytest.approx(np.linspace(-90.0, 90.0, 15))
    dirs = CFG.directions.reshape(15, 15, 3)
    assert dirs[AHEAD] == pytest.approx([1.0, 0.0, 0.0])
    assert dirs[0, 3] == pytest.approx([0.0, 0.0, 1.0], abs=1e-12)  # row 0 looks down (NED +z)
    assert dirs[14, 3] == pytest.approx([0.0, 0.0, -1.0], abs=1e-12)


def test_no_sphere_reads_max_range():
    assert scan([0, 0, 0], np.zeros((1, 3)), [0.0]) == pytest.approx(np.full((15, 15), 25.0))


def test_sphere_ahead_gives_exact_range():
    ranges = scan([0, 0, 0], [[10.0, 0, 0]], [3.0])
    assert ranges[AHEAD] == pytest.approx(7.0)
    # A ray at azimuth a hits at t = 10 cos a - sqrt(9 - 100 sin² a), if it hits at all.
    a = np.radians(24.0)
    assert 100 * np.sin(a) ** 2 > 9  # the 24° ray misses
    assert ranges[7, 8] == pytest.approx(25.0)


def test_offset_ray_hits_at_analytic_distance():
    a = np.radians(24.0)
    center = 10.0 * np.array([np.cos(a), np.sin(a), 0.0]) + np.array([0.0, 0.0, 0.0])
    ranges = scan([0, 0, 0], [center + [0, 0, 1.0]], [2.0])
    # Ray (7, 8) is along a; its closest approach to the centre is 1 m (the z offset).
    assert ranges[7, 8] == pytest.approx(10.0 - np.sqrt(4.0 - 1.0))


def test_yaw_and_pitch_turn_the_grid():
    # Sphere to the east; yawing 90° right puts it straight ahead.
    ranges = scan([0, 0, 0], [[0.0, 10.0, 0]], [3.0], yaw=np.pi / 2)
    assert ranges[AHEAD] == pytest.approx(7.0)
    # Sphere above (NED -z); pitching nose up 90° puts it ahead.
    ranges = scan([0, 0, 0], [[0.0, 0.0, -10.0]], [3.0], pitch=np.pi / 2)
    assert ranges[AHEAD] == pytest.approx(7.0)


def test_sphere_behind_is_not_seen_ahead_and_far_sphere_is_ignored():
    ranges = scan([0, 0, 0], [[-10.0, 0, 0], [100.0, 0, 0]], [3.0, 5.0])
    assert ranges[AHEAD] == pytest.approx(25.0)
    # Column 0 and 14 look at ±168°, 12° off the tail: 10 cos12° - sqrt(9 - 100 sin²12°).
    a = np.radians(12.0)
    assert ranges[7, 0] == pytest.approx(10 * np.cos(a) - np.sqrt(9 - 100 * np.sin(a) ** 2))


def test_nearest_of_two_spheres_wins():
    ranges = scan([0, 0, 0], [[20.0, 0, 0], [8.0, 0, 0]], [3.0, 2.0])
    assert ranges[AHEAD] == pytest.approx(6.0)


def test_inside_a_sphere_reads_zero():
    assert scan([0, 0, 0], [[1.0, 0, 0]], [3.0]) == pytest.approx(np.zeros((15, 15)))


def test_closeness_transform():
    c = lidar.closeness(np.array([0.0, 5.0, 25.0, 30.0]), 25.0)
    assert c == pytest.approx([1.0, 0.8, 0.0, 0.0])


def test_batch_rows_are_independent():
    pos = np.zeros((2, 3))
    centers = np.array([[[10.0, 0, 0]], [[0.0, 0, 0]]])
    radii = np.array([[3.0], [0.0]])
    out = lidar.scan(pos, np.zeros(2), np.zeros(2), centers, radii, CFG)
    assert out[0][AHEAD] == pytest.approx(7.0)
    assert out[1] == pytest.approx(np.full((15, 15), 25.0))
