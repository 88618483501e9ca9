"""Scenario geometry (docs/model.md §6) and YAML scenarios."""

import numpy as np
import pytest

from quad_sim.core.path import QPMI
from quad_sim.core.world.scenarios import BUILTIN
from quad_sim.core.world.scenarios import TRAINING
from quad_sim.core.world.scenarios import UNSEEN
from quad_sim.core.world.scenarios import get_scenario


def draws(name, n=20):
    spec = get_scenario(name)
    return [spec.sample(np.random.default_rng(i)) for i in range(n)]


def test_all_scenarios_are_registered():
    assert set(TRAINING + UNSEEN) | {'3d-walls', '3d-offset'} == set(BUILTIN)


@pytest.mark.parametrize('name', TRAINING + UNSEEN + ('3d-walls', '3d-offset'))
def test_every_scenario_starts_near_the_origin_heading_along_the_path(name):
    for sc in draws(name, 5):
        assert np.linalg.norm(sc.start_position - sc.waypoints[0]) <= 5.0 + 1e-9
        assert sc.waypoints[0] == pytest.approx([0.0, 0.0, 0.0])
        az, _ = QPMI(sc.waypoints).direction(np.zeros(1))
        assert sc.start_yaw == pytest.approx(az[0])


def test_simple_1d_runs_along_x_only():
    for sc in draws('simple-1d'):
        assert sc.waypoints[:, 1:] == pytest.approx(np.zeros((7, 2)))
        assert np.all(np.diff(sc.waypoints[:, 0]) == pytest.approx(50.0))


def test_1d_is_a_straight_line_in_a_random_direction():
    headings = []
    for sc in draws('1d'):
        d = np.diff(sc.waypoints, axis=0)
        assert d == pytest.approx(np.broadcast_to(d[0], d.shape))
        headings.append(np.arctan2(d[0, 1], d[0, 0]))
    assert np.ptp(headings) > np.pi  # directions spread all round


def test_2d_stays_in_the_horizontal_plane():
    for sc in draws('2d'):
        assert sc.waypoints[:, 2] == pytest.approx(np.zeros(7))
        assert np.linalg.norm(np.diff(sc.waypoints, axis=0), axis=1) == pytest.approx(
            np.full(6, 50.0))


def test_3d_climbs_and_descends_within_45_degrees():
    for sc in draws('3d'):
        d = np.diff(sc.waypoints, axis=0)
        elev = np.degrees(np.arcsin(-d[:, 2] / 50.0))
        assert np.all(np.abs(elev) <= 45.0 + 1e-9)
    assert any(np.ptp(sc.waypoints[:, 2]) > 10 for sc in draws('3d'))


def test_3d_obstacles_places_two_spheres_on_the_middle_third():
    for sc in draws('3d-obstacles'):
        path = QPMI(sc.waypoints)
        assert sc.radii.shape == (2,)
        assert np.all((sc.radii >= 4.0) & (sc.radii <= 10.0))
        s = path.closest(sc.centers, np.full(2, path.length[0] / 2), search_m=path.length[0])
        assert np.linalg.norm(path.position(s) - sc.centers, axis=1) == pytest.approx(
            [0.0, 0.0], abs=1e-6)
        assert np.all((s >= path.length[0] / 3 - 1e-6) & (s <= 2 * path.length[0] / 3 + 1e-6))
        gap = np.linalg.norm(sc.centers[0] - sc.centers[1])
        assert gap > sc.radii.sum()
        assert np.all(np.linalg.norm(sc.centers - sc.waypoints[-1], axis=1) > sc.radii)


def test_offset_spheres_lie_off_the_path_by_up_to_1_3_radii():
    offsets = []
    for sc in draws('3d-offset', 40):
        path = QPMI(sc.waypoints)
        grid = np.arange(0.0, path.length[0], 0.01)
        points = path.position(grid)
        for c, r in zip(sc.centers, sc.radii):
            # The centre is beside a point of the path, square to the path there.
            offsets.append(np.min(np.linalg.norm(points - c, axis=1)) / r)
    offsets = np.array(offsets)
    assert offsets.max() <= 1.3 + 1e-3 and offsets.min() < 0.2 and offsets.max() > 1.0
    assert (offsets > 1.0).mean() == pytest.approx(0.3 / 1.3, abs=0.12)


def test_walls_are_rows_of_touching_spheres_across_the_path():
    walls = 0
    for sc in draws('3d-walls', 40):
        path = QPMI(sc.waypoints)
        for r in np.unique(sc.radii):
            row = sc.centers[sc.radii == r]
            assert 4.0 <= r <= 8.0 and 1 <= len(row) <= 7
            if len(row) == 1:
                continue
            walls += 1
            gaps = np.linalg.norm(np.diff(row, axis=0), axis=1)
            assert gaps == pytest.approx(np.full(len(row) - 1, 2 * r))  # touching, no slit
            axis = (row[-1] - row[0]) / np.linalg.norm(row[-1] - row[0])
            # The path crosses the row between its end centres, at right angles to it.
            grid = np.arange(0.0, path.length[0], 0.005)
            points = path.position(grid)
            rel = points - row[0]
            off_line = rel - np.outer(rel @ axis, axis)
            k = np.argmin(np.linalg.norm(off_line, axis=1))
            assert np.linalg.norm(off_line[k]) < 0.01
            _, tangent, _, _ = path.point_and_direction(grid[k:k + 1])
            assert abs(np.dot(tangent[0] / np.linalg.norm(tangent[0]), axis)) < 1e-3
            assert -0.01 <= rel[k] @ axis <= (row[-1] - row[0]) @ axis + 0.01
    assert walls > 20


def test_unseen_geometry():
    sphere = draws('sphere', 1)[0]
    assert sphere.radii == pytest.approx([12.0])  # larger than any training sphere (10 m)
    dist = np.linalg.norm(QPMI(sphere.waypoints).position(np.linspace(0, 150, 500))
                          - sphere.centers[0], axis=1)
    assert dist.min() > 12.0 + 1.0  # the helix itself clears the sphere and safety radius
    dead = draws('dead-end', 1)[0]
    assert dead.centers.shape == (100, 3)
    assert np.linalg.norm(dead.centers - [30.0, 0, 0], axis=1) == pytest.approx(np.full(100, 25))
    assert np.all(dead.centers[:, 0] > 30.0)
    assert dead.waypoints[-1] == pytest.approx([100.0, 0, 0])
    vertical, horizontal = draws('vertical', 1)[0], draws('horizontal', 1)[0]
    assert vertical.centers[:, 2] == pytest.approx(np.arange(-30.0, 31.0, 10.0))
    assert horizontal.centers[:, 1] == pytest.approx(np.arange(-30.0, 31.0, 10.0))
    for sc in (vertical, horizontal):
        assert sc.radii == pytest.approx(np.full(7, 5.0))
        assert np.all(sc.centers[:, 0] == 50.0)


def test_same_seed_same_layout():
    a, b = draws('3d-obstacles', 3), draws('3d-obstacles', 3)
    for x, y in zip(a, b):
        assert np.array_equal(x.waypoints, y.waypoints)
        assert np.array_equal(x.centers, y.centers)
        assert np.array_equal(x.start_position, y.start_position)


def test_yaml_scenario_with_explicit_geometry(tmp_path):
    file = tmp_path / 'zigzag.yaml'
    file.write_text(
        'waypoints: [[0, 0, 0], [40, 20, 0], [80, -20, -10], [120, 0, 0]]\n'
        'spheres: [{center: [60, 0, -5], radius: 6}]\n'
        'start_offset_m: [0, 0]\n'
    )
    sc = get_scenario(str(file)).sample(np.random.default_rng(0))
    assert sc.name == 'zigzag'
    assert sc.waypoints[1] == pytest.approx([40.0, 20.0, 0.0])
    assert sc.centers == pytest.approx(np.array([[60.0, 0.0, -5.0]]))
    assert sc.start_position == pytest.approx([0.0, 0.0, 0.0])


def test_yaml_scenario_with_generator_and_seed_fixes_the_layout(tmp_path):
    file = tmp_path / 'fixed.yaml'
    file.write_text(
        'name: fixed\npath: {n_waypoints: 5, segment_length: 30, elevation_deg: [0, 0]}\n'
        'random_spheres: {count: 1, radius: [3, 4]}\nseed: 11\n'
    )
    spec = get_scenario(file)
    a, b = spec.sample(np.random.default_rng(1)), spec.sample(np.random.default_rng(2))
    assert np.array_equal(a.waypoints, b.waypoints) and np.array_equal(a.centers, b.centers)
    assert not np.array_equal(a.start_position, b.start_position)
    assert a.waypoints.shape == (5, 3)


def test_yaml_scenario_with_walls(tmp_path):
    file = tmp_path / 'walls.yaml'
    file.write_text('name: walls\npath: {}\nrandom_spheres: {count: 1, radius: [3, 3], '
                    'wall: [5, 5]}\n')
    sc = get_scenario(file).sample(np.random.default_rng(0))
    assert sc.radii == pytest.approx(np.full(5, 3.0))


@pytest.mark.parametrize('text, message', [
    ('waypoints: [[0, 0, 0], [1, 0, 0]]\n', 'n >= 3'),
    ('path: {n_waypoint: 5}\n', 'unknown key'),
    ('path: {n_waypoints: five}\n', 'n_waypoints: expected an integer'),
    ('waypoints: [[0,0,0],[1,0,0],[2,0,0]]\nspheres: [{center: [1, 2], radius: 1}]\n', 'spheres'),
    ('waypoints: [[0,0,0],[1,0,0],[2,0,0]]\nstart_offset_m: [5, 1]\n', 'start_offset_m'),
    ('- just a list\n', 'mapping'),
    ('{}\n', 'exactly one of path and waypoints'),
    ('path: {}\nrandom_spheres: {wall: [0, 2]}\n', 'random_spheres.wall'),
    ('waypoints: hello\n', 'waypoints: expected numbers'),
    # 40 spheres of 10 m on the middle third of a 300 m path can never be placed.
    ('path: {}\nrandom_spheres: {count: 40, radius: [10, 10]}\n', 'random_spheres.*count=40'),
    # The hint names the key a file gives spheres with.
    ('waypoints: [[0,0,0],[1,0,0],[2,0,0]]\nsphere: []\n', r"unknown key\(s\) \['sphere'\]; "
     r"expected some of \[.*'spheres'"),
])
def test_invalid_yaml_scenarios_name_file_and_field(tmp_path, text, message):
    file = tmp_path / 'bad.yaml'
    file.write_text(text)
    with pytest.raises(ValueError, match=message) as err:
        get_scenario(str(file))
    assert 'bad.yaml' in str(err.value)


def test_a_scenario_file_that_is_not_utf8_names_the_file(tmp_path):
    file = tmp_path / 'latin1.yaml'
    file.write_bytes('name: caf\xe9\nwaypoints: [[0,0,0],[1,0,0],[2,0,0]]\n'.encode('latin-1'))
    with pytest.raises(ValueError, match=r'latin1.yaml: not UTF-8 text'):
        get_scenario(str(file))


def test_unknown_scenario_and_missing_file():
    with pytest.raises(ValueError, match='unknown scenario'):
        get_scenario('4d')
    with pytest.raises(FileNotFoundError, match='nope.yaml'):
        get_scenario('nope.yaml')
