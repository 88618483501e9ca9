"""QPMI geometry: interpolation, continuity, directions, closest point."""

import numpy as np
import pytest

from quad_sim.core.path import QPMI
from quad_sim.core.path import generate_waypoints


@pytest.fixture
def waypoints():
    return generate_waypoints(np.random.default_rng(7))


def knots(w):
    return np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(w, axis=0), axis=1))))


def test_generator_follows_spec_geometry():
    w = generate_waypoints(np.random.default_rng(0), n_waypoints=7, segment_length=50.0)
    assert w.shape == (7, 3)
    assert w[0] == pytest.approx([0.0, 0.0, 0.0])
    steps = np.diff(w, axis=0)
    assert np.linalg.norm(steps, axis=1) == pytest.approx(np.full(6, 50.0))
    elevation = np.degrees(np.arcsin(-steps[:, 2] / 50.0))
    assert np.all(np.abs(elevation) <= 45.0)


def test_straight_generator_is_a_line():
    w = generate_waypoints(np.random.default_rng(1), straight=True,
                           initial_azimuth_range=(-np.pi, np.pi))
    d = np.diff(w, axis=0)
    assert d == pytest.approx(np.broadcast_to(d[0], d.shape))


def test_passes_through_every_waypoint(waypoints):
    path = QPMI(waypoints)
    s = knots(waypoints)
    assert path.length[0] == pytest.approx(s[-1])
    assert path.position(s) == pytest.approx(waypoints, abs=1e-9)


def test_position_and_tangent_are_continuous_at_knots(waypoints):
    path = QPMI(waypoints)
    eps = 1e-7
    for k in knots(waypoints)[1:-1]:
        left, right = np.array([k - eps]), np.array([k + eps])
        assert path.position(left) == pytest.approx(path.position(right), abs=1e-5)
        assert path.tangent(left) == pytest.approx(path.tangent(right), abs=1e-5)


def test_tangent_matches_finite_difference(waypoints):
    path = QPMI(waypoints)
    s = np.linspace(1.0, path.length[0] - 1.0, 50)
    h = 1e-6
    fd = (path.position(s + h) - path.position(s - h)) / (2 * h)
    assert path.tangent(s) == pytest.approx(fd, abs=1e-6)


def test_first_segment_is_the_quadratic_through_first_three_waypoints():
    w = np.array([[0.0, 0, 0], [10.0, 0, 0], [20.0, 10.0, 0], [30.0, 10.0, -5.0]])
    path = QPMI(w)
    s = knots(w)
    # Lagrange quadratic through (s0, w0), (s1, w1), (s2, w2), evaluated at the middle of seg 0.
    t = 0.5 * s[1]
    lag = sum(
        w[i] * np.prod([(t - s[j]) / (s[i] - s[j]) for j in range(3) if j != i]) for i in range(3)
    )
    assert path.position(np.array([t]))[0] == pytest.approx(lag)


def test_straight_path_direction_is_constant():
    w = np.array([[0.0, 0, 0], [10.0, 10.0, -10.0], [20.0, 20.0, -20.0]])
    azimuth, elevation = QPMI(w).direction(np.linspace(0, 30, 7))
    assert azimuth == pytest.approx(np.full(7, np.pi / 4))
    assert elevation == pytest.approx(np.full(7, np.arctan2(10.0, np.hypot(10, 10))))


def test_closest_matches_brute_force(waypoints):
    path = QPMI(waypoints)
    rng = np.random.default_rng(5)
    s_true = rng.uniform(5.0, path.length[0] - 5.0, 40)
    points = path.position(s_true) + rng.normal(scale=1.5, size=(40, 3))
    fine = np.linspace(0.0, path.length[0], 300001)
    curve = path.position(fine)
    brute = np.array([fine[np.argmin(np.sum((curve - p) ** 2, axis=1))] for p in points])
    hint = s_true + rng.uniform(-3.0, 3.0, 40)
    found = path.closest(points, hint, iterations=8)
    assert found == pytest.approx(brute, abs=2e-3)
    searched = path.closest(points, s_true + 9.0, search_m=12.0, iterations=8)
    assert searched == pytest.approx(brute, abs=2e-3)


def test_closest_is_clamped_to_the_path_ends(waypoints):
    path = QPMI(waypoints)
    before = waypoints[:1] - 5 * (waypoints[1] - waypoints[0]) / 50
    after = waypoints[-1:] + 5 * (waypoints[-1] - waypoints[-2]) / 50
    s = path.closest(np.concatenate((before, after)), np.array([0.0, path.length[0]]))
    assert s == pytest.approx([0.0, path.length[0]])


def test_batch_of_paths_equals_each_path_alone():
    rng = np.random.default_rng(2)
    paths = [generate_waypoints(rng, n_waypoints=n) for n in (5, 7, 9)]
    batch = QPMI(paths)
    s = np.array([[10.0, 80.0], [120.0, 5.0], [300.0, 150.0]])
    for i, w in enumerate(paths):
        assert batch.position(s)[i] == pytest.approx(QPMI(w).position(s[i]))
    assert batch.take([2, 0]).position(s[[2, 0]]) == pytest.approx(batch.position(s)[[2, 0]])
    new = generate_waypoints(rng, n_waypoints=11)
    batch.replace([1], [new])
    assert batch.position(s)[1] == pytest.approx(QPMI(new).position(s[1]))
    assert batch.position(s)[0] == pytest.approx(QPMI(paths[0]).position(s[0]))


@pytest.mark.parametrize('bad', [np.zeros((2, 3)), np.zeros((4, 2)),
                                 np.array([[0, 0, 0], [0, 0, 0], [1, 0, 0.0]]),
                                 np.array([[0, 0, 0], [1, 0, 0], [np.nan, 0, 0]])])
def test_invalid_waypoints_are_rejected(bad):
    with pytest.raises(ValueError, match='path 0'):
        QPMI(bad)


def test_queries_must_match_the_batch():
    batch = QPMI([np.eye(3), 2 * np.eye(3)])
    with pytest.raises(ValueError, match='leading dimension of 2'):
        batch.position(np.zeros(3))
