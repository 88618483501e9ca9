"""Dynamics against physics: free fall, hover, moment signs, Coriolis, robustness."""

import numpy as np
import pytest

from quad_sim.core import frames
from quad_sim.core.world import dynamics
from quad_sim.core.world.dynamics import QuadParams
from quad_sim.core.world.dynamics import QuadState

P = QuadParams()
HOVER = np.full((1, 4), P.hover_force)


def fly(x, forces, steps, model='rigid_body'):
    for _ in range(steps):
        x = dynamics.step(x, forces, P, model)
    return x


def test_hover_force_is_minus_mg_over_4():
    assert P.hover_force == pytest.approx(-0.5 * 9.81 / 4)
    assert P.hover_force == pytest.approx(-1.22625)


def test_free_fall_follows_half_g_t_squared():
    x = QuadState.at_rest(np.zeros((1, 3))).x
    x = fly(x, np.zeros((1, 4)), 100)  # 1 s
    state = QuadState(x)
    assert state.position[0] == pytest.approx([0.0, 0.0, 0.5 * 9.81], abs=1e-9)
    assert state.velocity_ned[0] == pytest.approx([0.0, 0.0, 9.81], abs=1e-9)


@pytest.mark.parametrize('model', ['rigid_body', 'thesis'])
def test_hover_forces_keep_position_and_attitude(model):
    start = np.array([[3.0, -2.0, -10.0]])
    x = QuadState.at_rest(start, np.array([[0.0, 0.0, 1.0]])).x
    x = fly(x, HOVER, 1000, model)
    state = QuadState(x)
    assert state.position == pytest.approx(start, abs=1e-9)
    assert state.euler[0] == pytest.approx([0.0, 0.0, 1.0], abs=1e-12)


@pytest.mark.parametrize(
    'delta, axis, sign',
    [
        ([0, -1, 0, 1], 0, +1),   # F4 > F2: right side pushed down, positive roll rate p
        ([-1, 0, 1, 0], 1, +1),   # F3 > F1: tail pushed down, nose up, positive pitch rate q
        ([-1, 1, -1, 1], 2, +1),  # drag moments: positive yaw rate r
    ],
)
def test_moments_give_rate_of_right_sign_and_magnitude(delta, axis, sign):
    d = 0.1
    forces = HOVER + d * np.array([delta], dtype=float)
    x = fly(QuadState.at_rest(np.zeros((1, 3))).x, forces, 1)
    rates = QuadState(x).angular_velocity[0]
    arm = [P.arm_length * 2 * d, P.arm_length * 2 * d, P.yaw_moment_coef * 4 * d][axis]
    expected = arm / P.inertia[axis] * P.step_size
    assert rates[axis] == pytest.approx(sign * expected, rel=1e-9)
    assert np.delete(rates, axis) == pytest.approx([0.0, 0.0], abs=1e-12)


def test_coriolis_term_only_in_rigid_body_model():
    eta = np.zeros((1, 6))
    nu = np.array([[1.0, 0.0, 0.0, 0.0, 0.0, 1.0]])  # forward at 1 m/s, yawing at 1 rad/s
    _, nu_dot_rb = dynamics.derivative(eta, nu, HOVER, P, 'rigid_body')
    _, nu_dot_th = dynamics.derivative(eta, nu, HOVER, P, 'thesis')
    # -ω × v = -[0, 0, 1] × [1, 0, 0] = [0, -1, 0].
    assert nu_dot_rb[0, :3] == pytest.approx([0.0, -1.0, 0.0], abs=1e-12)
    assert nu_dot_th[0, :3] == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)


def test_yawing_vehicle_keeps_world_velocity_only_with_coriolis():
    x = QuadState.at_rest(np.zeros((1, 3))).x
    x[0, dynamics.VELOCITY] = [2.0, 0.0, 0.0]
    x[0, dynamics.ANGULAR_VELOCITY] = [0.0, 0.0, 1.0]
    rb = QuadState(fly(x.copy(), HOVER, 100, 'rigid_body'))
    th = QuadState(fly(x.copy(), HOVER, 100, 'thesis'))
    # No force acts in the horizontal plane: a rigid body keeps its world velocity.
    assert rb.velocity_ned[0] == pytest.approx([2.0, 0.0, 0.0], abs=1e-8)
    # The thesis equations carry the velocity round with the body (rotated by 1 rad).
    assert th.velocity_ned[0] == pytest.approx([2 * np.cos(1.0), 2 * np.sin(1.0), 0], abs=1e-6)


def test_euler_form_matches_quaternion_integration():
    rng = np.random.default_rng(3)
    n = 20
    euler = rng.uniform([-1, -1, -3], [1, 1, 3], size=(n, 3))
    nu = rng.normal(size=(n, 6))
    # Near hover, so the rates barely change within the finite-difference step.
    forces = P.hover_force + rng.uniform(-0.01, 0.01, size=(n, 4))
    x = QuadState.at_rest(rng.normal(size=(n, 3)), euler).x
    x[:, dynamics.VELOCITY.start:] = nu
    eta_dot, nu_dot = dynamics.derivative(QuadState(x).eta, nu, forces, P)
    h = 1e-6
    params = QuadParams(step_size=h)
    nxt = QuadState(dynamics.step(x, forces, params))
    pos_rate = (nxt.position - QuadState(x).position) / h
    assert pos_rate == pytest.approx(eta_dot[:, :3], rel=1e-4, abs=1e-5)
    d_euler = frames.ssa(nxt.euler - euler) / h
    assert d_euler == pytest.approx(eta_dot[:, 3:], rel=1e-4, abs=1e-5)
    assert (nxt.nu - nu) / h == pytest.approx(nu_dot, rel=1e-4, abs=1e-4)


def test_forces_are_clipped_to_limits():
    x = QuadState.at_rest(np.zeros((1, 3))).x
    a = dynamics.step(x, np.full((1, 4), -100.0), P)
    b = dynamics.step(x, np.full((1, 4), P.force_min), P)
    assert a == pytest.approx(b)


@pytest.mark.parametrize('model', ['rigid_body', 'thesis'])
def test_small_batches_in_floats_step_exactly_as_large_ones_in_numpy(model):
    # One vehicle (the env, the ROS node) steps in Python floats, a large batch in NumPy rows:
    # the same equations in the same order, so the same bits.
    rng = np.random.default_rng(1)
    n = frames.ROWS_MAX + 1
    x = rng.normal(size=(n, 13))
    x[:, dynamics.QUATERNION] /= np.linalg.norm(x[:, dynamics.QUATERNION], axis=1)[:, None]
    forces = rng.uniform(-1.0, 8.0, size=(n, 4))
    batch = dynamics.step(x, forces, P, model)
    one_by_one = np.concatenate([dynamics.step(x[k:k + 1], forces[k:k + 1], P, model)
                                 for k in range(n)])
    assert np.array_equal(batch, one_by_one)
    assert dynamics.step(x[:0], forces[:0], P, model).shape == (0, 13)


def test_random_actions_never_produce_nan_or_inf():
    rng = np.random.default_rng(0)
    n, steps = 100, 1000  # 100,000 vehicle steps
    x = QuadState.at_rest(np.zeros((n, 3))).x
    pitch_seen = np.zeros(n)
    for k in range(steps):
        # Bang-bang half of the time: spins and flips through ±90° pitch.
        forces = rng.uniform(P.force_min, P.force_max, size=(n, 4))
        if k % 2:
            forces = np.sign(forces) * 6.0
        x = dynamics.step(x, forces, P)
        pitch_seen = np.maximum(pitch_seen, np.abs(QuadState(x).euler[:, 1]))
    assert np.all(np.isfinite(x))
    assert np.linalg.norm(x[:, dynamics.QUATERNION], axis=1) == pytest.approx(np.ones(n))
    assert np.all(np.abs(x[:, dynamics.ANGULAR_VELOCITY]) <= P.max_body_rate)
    assert pitch_seen.max() > np.radians(89)


@pytest.mark.parametrize('field, value', [('mass', 0.0), ('step_size', 0.0),
                                          ('force_min', 7.0), ('inertia', (1.0, 0.0, 1.0))])
def test_invalid_params_are_rejected_by_name(field, value):
    with pytest.raises(ValueError, match=field):
        QuadParams(**{field: value})


def test_unknown_model_is_rejected():
    with pytest.raises(ValueError, match='unknown dynamics model'):
        dynamics.step(QuadState.at_rest(np.zeros((1, 3))).x, HOVER, P, 'newtonian')
