"""Guidance signs and values against hand-derived geometry (docs/model.md §4)."""

import numpy as np
import pytest

from quad_sim.core.path import QPMI
from quad_sim.core.vehicle import guidance

# A straight path north along +x, level.
NORTH = QPMI(np.array([[0.0, 0, 0], [50.0, 0, 0], [100.0, 0, 0]]))


def track(position, velocity, hint=None):
    position = np.atleast_2d(position).astype(float)
    hint = np.full(len(position), 50.0) if hint is None else hint
    return guidance.track(NORTH, position, np.atleast_2d(velocity).astype(float), hint)


def test_errors_are_signed_right_and_below():
    tr = track([[50.0, 2.0, 3.0]], [[1.0, 0, 0]])
    assert tr.s == pytest.approx([50.0])
    assert tr.cross_track == pytest.approx([2.0])  # east of a north path: right of it
    assert tr.vertical_track == pytest.approx([3.0])  # +z is down: below
    assert tr.progress == pytest.approx([0.5])


def test_right_of_path_steers_left_and_below_climbs():
    tr = track([[50.0, 2.0, 3.0]], [[1.0, 0, 0]])
    # χ_d = 0 + atan2(-2, Δ) < 0 (left, towards west); the vehicle's course 0 is to the right
    # of it, so χ_e = ssa(χ - χ_d)/π > 0: the policy should reduce its course.
    for k, delta in enumerate(guidance.LOOKAHEADS_M):
        assert tr.course_error[0, k] == pytest.approx(np.arctan2(2.0, delta) / np.pi)
        climb = np.arctan2(3.0, np.hypot(2.0, delta))
        assert tr.elevation_error[0, k] == pytest.approx(-climb / np.pi)


def test_on_path_and_on_course_gives_zero_errors():
    tr = track([[30.0, 0.0, 0.0]], [[4.0, 0.0, 0.0]], np.array([30.0]))
    assert tr.cross_track == pytest.approx([0.0])
    assert tr.course_error == pytest.approx(np.zeros((1, 3)))
    assert tr.elevation_error == pytest.approx(np.zeros((1, 3)))


def test_serret_frenet_frame_of_a_climbing_path():
    # Tangent pointing north-east and 30° up.
    az, el = np.array([np.pi / 4]), np.array([np.pi / 6])
    tangent = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), -np.sin(el)]).T
    right = np.array([[-np.sin(az[0]), np.cos(az[0]), 0.0]])
    down = np.cross(tangent, right)
    offset = 2.0 * tangent + 3.0 * right - 1.5 * down
    eps = guidance.serret_frenet_errors(offset, np.zeros((1, 3)), az, el)
    assert eps[0] == pytest.approx([2.0, 3.0, -1.5])


def test_course_and_elevation_of_velocity():
    chi, ups = guidance.course_and_elevation(np.array([[0.0, 2.0, -2.0]]))
    assert chi == pytest.approx([np.pi / 2])
    assert ups == pytest.approx([np.pi / 4])


def test_course_blend_goes_from_the_heading_at_rest_to_the_velocity():
    yaw = np.full(4, 0.7)
    v = np.array([[0.0, 0.0, 0.0],  # at rest: the level heading
                  [0.0, 0.0, -1.0],  # climbing at 1 m/s: v + 1 m/s of heading, 45° up
                  [0.0, 0.0, -2.0],  # at the blend speed: the velocity's, straight up
                  [0.0, 3.0, 0.0]])  # above it: the velocity's, east
    chi, ups = guidance.course_and_elevation(v, yaw, blend_speed=2.0)
    assert chi == pytest.approx([0.7, 0.7, 0.0, np.pi / 2])
    assert ups == pytest.approx([0.0, np.pi / 4, np.pi / 2, 0.0])
    # Without a blend, the velocity's exactly (docs/model.md §4), whatever the yaw.
    rng = np.random.default_rng(3)
    v = rng.normal(0, 1, (20, 3))
    for got, want in zip(guidance.course_and_elevation(v, rng.normal(0, 1, 20)),
                         guidance.course_and_elevation(v)):
        np.testing.assert_array_equal(got, want)
    with pytest.raises(ValueError, match='needs the yaw'):
        guidance.course_and_elevation(v, blend_speed=1.0)
    with pytest.raises(ValueError, match='blend_speed must be >= 0'):
        guidance.course_and_elevation(v, np.zeros(20), blend_speed=-1.0)


def test_errors_at_rest_are_measured_from_the_heading_with_a_blend():
    # At rest on the path, facing 0.3 rad right of it: with the blend the course error is the
    # heading's, 0.3 / π; without it the course of a zero velocity is atan2(0, 0) = 0, so it
    # reads 0 whichever way the vehicle faces.
    position, rest = np.array([[50.0, 0.0, 0.0]]), np.zeros((1, 3))
    blended = guidance.track(NORTH, position, rest, np.array([50.0]), yaw=np.array([0.3]),
                             blend_speed=2.0)
    assert blended.course_error[0] == pytest.approx(np.full(3, 0.3 / np.pi))
    assert track(position, rest).course_error[0] == pytest.approx(np.zeros(3))


def test_course_error_wraps_across_pi():
    # Flying south on a north path: |χ_e| is 1 minus the small look-ahead correction.
    tr = track([[50.0, 0.0, 0.0]], [[-1.0, 1e-9, 0.0]])
    assert np.abs(tr.course_error[0]) == pytest.approx(np.ones(3), abs=1e-6)


def test_tracking_per_path_shared_path_and_seeded_step_agree():
    rng = np.random.default_rng(5)
    paths = [np.cumsum(rng.normal(0, 20, (5, 3)), axis=0) for _ in range(3)]
    batch = QPMI(paths)
    s_hint = np.array([10.0, 25.0, 40.0])
    pos = batch.position(s_hint) + rng.normal(0, 2, (3, 3))
    vel = rng.normal(0, 3, (3, 3))
    first = guidance.track(batch, pos, vel, s_hint)
    # Each row of a batch of paths is that path on its own.
    for i, w in enumerate(paths):
        alone = guidance.track(QPMI(w), pos[i:i + 1], vel[i:i + 1], s_hint[i:i + 1])
        for name in ('s', 'cross_track', 'vertical_track', 'course_error', 'path_point'):
            np.testing.assert_array_equal(getattr(alone, name)[0], getattr(first, name)[i])
    # The next step, seeded with this one's path point and tangent, gives what evaluating
    # them afresh gives; and one Gauss-Newton step lands near the converged closest point
    # (the one-iteration lag of track(): ~0.1 m of s a few metres off these tight bends).
    moved = pos + 0.2 * vel / np.linalg.norm(vel, axis=1, keepdims=True)
    seeded = guidance.track(batch, moved, vel, first.s, previous=first)
    fresh = guidance.track(batch, moved, vel, first.s)
    for name in ('s', 'progress', 'along_track', 'cross_track', 'course_error',
                 'elevation_error', 'path_tangent'):
        np.testing.assert_array_equal(getattr(seeded, name), getattr(fresh, name))
    closest = batch.closest(moved, first.s, iterations=20)
    assert seeded.s == pytest.approx(closest, abs=0.2)
    # A shared path tracks any number of vehicles.
    shared = guidance.track(QPMI(paths[0]), moved, vel, first.s)
    assert shared.s.shape == (3,) and np.all(np.isfinite(shared.course_error))


def test_navigation_vector_puts_each_value_where_its_name_says():
    from quad_sim.core.vehicle.guidance import Tracking
    from quad_sim.core.vehicle.observation import NAVIGATION_INDEX
    from quad_sim.core.vehicle.observation import navigation

    n, k = 2, 3
    nu = np.arange(12.0).reshape(n, 6)
    euler = 100 + np.arange(6.0).reshape(n, 3)
    course, elevation = 0.1 * np.arange(6.0).reshape(n, k), -0.1 * np.arange(6.0).reshape(n, k)
    tr = Tracking(np.zeros(n), np.zeros(n), np.zeros(n), np.array([7.0, 8.0]),
                  np.array([-7.0, -8.0]), course, elevation, np.zeros(n), np.zeros(n),
                  np.zeros((n, 3)), np.zeros((n, 3)))
    nav = navigation(nu, euler, tr)
    assert nav.dtype == np.float32 and nav.shape == (n, len(NAVIGATION_INDEX))
    i = NAVIGATION_INDEX
    assert np.array_equal(nav[:, [i['u'], i['r']]], nu[:, [0, 5]].astype(np.float32))
    assert np.array_equal(nav[:, i['yaw']], euler[:, 2].astype(np.float32))
    assert np.array_equal(nav[:, i['chi_e_3']], course[:, 1].astype(np.float32))
    assert np.array_equal(nav[:, i['upsilon_e_5']], elevation[:, 2].astype(np.float32))
    assert nav[:, i['cross_track_error']].tolist() == [7.0, 8.0]
    assert nav[:, i['vertical_track_error']].tolist() == [-7.0, -8.0]
