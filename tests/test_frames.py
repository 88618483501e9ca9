"""Rotations and the NED/FRD <-> ENU/FLU conversions."""

import numpy as np
import pytest

from quad_sim.core import frames


@pytest.fixture
def euler():
    rng = np.random.default_rng(1)
    return rng.uniform([-np.pi, -1.5, -np.pi], [np.pi, 1.5, np.pi], size=(50, 3))


def test_euler_quaternion_round_trip(euler):
    assert frames.quat_to_euler(frames.euler_to_quat(euler)) == pytest.approx(euler)
    # Small batches go row by row (50 > ROWS_MAX goes through NumPy): the same bits, also at
    # pitch ±90° (the sine clipped).
    q = frames.euler_to_quat(euler)
    q[-1] = [np.sqrt(0.5), 0.0, np.sqrt(0.5), 0.0]
    for n in (1, 2, frames.ROWS_MAX):
        assert np.array_equal(frames.quat_to_euler(q[-n:]), frames.quat_to_euler(q)[-n:])


def test_quaternion_matrix_is_rz_ry_rx(euler):
    phi, theta, psi = euler[0]
    rx = np.array([[1, 0, 0], [0, np.cos(phi), -np.sin(phi)], [0, np.sin(phi), np.cos(phi)]])
    ry = np.array([[np.cos(theta), 0, np.sin(theta)], [0, 1, 0],
                   [-np.sin(theta), 0, np.cos(theta)]])
    rz = np.array([[np.cos(psi), -np.sin(psi), 0], [np.sin(psi), np.cos(psi), 0], [0, 0, 1]])
    assert frames.euler_to_matrix(euler[0]) == pytest.approx(rz @ ry @ rx)


def test_rotate_matches_matrix(euler):
    v = np.random.default_rng(2).normal(size=(50, 3))
    q = frames.euler_to_quat(euler)
    by_matrix = np.einsum('nij,nj->ni', frames.quat_to_matrix(q), v)
    assert frames.rotate(q, v) == pytest.approx(by_matrix)
    # Small batches go row by row in floats (50 > ROWS_MAX goes through NumPy): the same bits.
    for n in (1, 3, frames.ROWS_MAX):
        assert np.array_equal(frames.rotate(q[:n], v[:n]), frames.rotate(q, v)[:n])


def test_ned_enu_round_trip():
    v = np.array([[1.0, 2.0, 3.0]])
    assert frames.ned_to_enu(v) == pytest.approx(np.array([[2.0, 1.0, -3.0]]))
    assert frames.enu_to_ned(frames.ned_to_enu(v)) == pytest.approx(v)
    assert frames.frd_to_flu(v) == pytest.approx(np.array([[1.0, -2.0, -3.0]]))


def test_attitude_conversion_maps_body_axes(euler):
    q_ned = frames.euler_to_quat(euler)
    q_enu = frames.quat_ned_frd_to_enu_flu(q_ned)
    v_frd = np.random.default_rng(4).normal(size=(50, 3))
    # Rotating a body vector then converting equals converting then rotating.
    expected = frames.ned_to_enu(frames.rotate(q_ned, v_frd))
    assert frames.rotate(q_enu, frames.frd_to_flu(v_frd)) == pytest.approx(expected)
    back = frames.quat_enu_flu_to_ned_frd(q_enu)
    assert np.abs(np.sum(back * q_ned, axis=1)) == pytest.approx(np.ones(50))


def test_packed_state_conversion_is_the_per_part_conversions(euler):
    rng = np.random.default_rng(5)
    x = np.concatenate((rng.normal(size=(50, 3)), frames.euler_to_quat(euler),
                        rng.normal(size=(50, 6))), axis=1)
    y = frames.state_ned_frd_to_enu_flu(x)
    assert y[:, 0:3] == pytest.approx(frames.ned_to_enu(x[:, 0:3]))
    assert y[:, 3:7] == pytest.approx(frames.quat_ned_frd_to_enu_flu(x[:, 3:7]))
    assert y[:, 7:10] == pytest.approx(frames.frd_to_flu(x[:, 7:10]))
    assert y[:, 10:13] == pytest.approx(frames.frd_to_flu(x[:, 10:13]))
    # Its own inverse exactly, quaternion sign included (two half turns squared: -1 · -1).
    assert frames.state_enu_flu_to_ned_frd(y) == pytest.approx(x)


def test_level_north_heading_is_yaw_90_deg_in_enu():
    q = frames.quat_ned_frd_to_enu_flu(frames.euler_to_quat(np.zeros(3)))
    # Facing north in ENU is yaw +90°: the FLU x axis maps to ENU y.
    assert frames.rotate(q, np.array([1.0, 0, 0])) == pytest.approx([0.0, 1.0, 0.0])


def test_ssa_wraps_to_minus_pi_pi():
    assert frames.ssa(np.array([3 * np.pi, -3.5 * np.pi, 0.5])) == pytest.approx(
        [-np.pi, 0.5 * np.pi, 0.5])
