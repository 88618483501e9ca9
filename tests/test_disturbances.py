"""The realistic world against physics and hand-derived values (docs/model.md §13)."""

import ast
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from quad_sim.core.config import SimConfig
from quad_sim.core.simulator import BatchSimulator
from quad_sim.core.vehicle.sensing import Sensing
from quad_sim.core.world import dynamics
from quad_sim.core.world import noise
from quad_sim.core.world.disturbances import Aero
from quad_sim.core.world.disturbances import Airframe
from quad_sim.core.world.disturbances import Disturbances
from quad_sim.core.world.disturbances import Estimate
from quad_sim.core.world.disturbances import LidarNoise
from quad_sim.core.world.disturbances import Wind
from quad_sim.core.world.disturbances import WorldState
from quad_sim.core.world.disturbances import load_profile
from quad_sim.core.world.disturbances import noisy_ranges
from quad_sim.core.world.dynamics import QuadParams
from quad_sim.core.world.episode import EpisodeRules
from quad_sim.core.world.scenarios import Scenario
from quad_sim.core.world.scenarios import get_scenario

P = QuadParams()


def keys(n: int) -> np.ndarray:
    return np.arange(1, n + 1, dtype=np.uint64) * np.uint64(7919)


def hovering(n: int, config: SimConfig) -> BatchSimulator:
    """N vehicles at rest, level, far from everything, flying the thesis's rotor forces."""
    sim = BatchSimulator(n, config)
    line = np.array([[0.0, 0, 0], [500, 0, 0], [1000, 0, 0]])
    sim.reset(range(n), [Scenario('hover', line, np.zeros((0, 3)), np.zeros(0),
                                  np.array([0.0, 10.0 * k, 0.0]), 0.0) for k in range(n)])
    return sim


def test_a_steady_wind_drifts_a_hovering_vehicle_to_the_drag_laws_terminal_velocity():
    # Level, at hover thrust, in a steady 4 m/s wind through linear drag D = 0.5 1/s: the
    # ground velocity follows w (1 - exp(-D t)) along the wind, whatever its direction.
    wind = Disturbances(wind=Wind(mean_speed=(4.0, 4.0)), aero=Aero(rotor_drag=(0.5, 0.5, 0.0)))
    sim = hovering(3, SimConfig(disturbances=wind,
                                episode=EpisodeRules(min_total=None, max_steps=10_000)))
    hover = np.full((3, 4), P.hover_force)
    direction = sim.world.mean_wind / 4.0
    for seconds in (2.0, 10.0):
        while sim.steps[0] < round(seconds / P.step_size):
            sim.step(hover)
        v = dynamics.QuadState(sim.x).velocity_ned
        expected = 4.0 * (1.0 - math.exp(-0.5 * seconds))
        assert np.sum(v * direction, axis=1) == pytest.approx(np.full(3, expected), rel=1e-4)
        assert np.abs(v[:, 2]).max() < 1e-9  # no lift is lost or gained
    assert not np.allclose(direction[0], direction[1])  # drawn per episode


def test_parasitic_drag_is_quadratic_in_the_airspeed():
    # Still air, 10 m/s forward, level at hover thrust: the first step's deceleration is
    # c_D v² / m (0.01 * 100 / 0.5 = 2 m/s²).
    x = dynamics.QuadState.at_rest(np.zeros((1, 3))).x
    x[0, 7] = 10.0
    nxt = dynamics.step(x, np.full((1, 4), P.hover_force), P,
                        air=(np.zeros((1, 3)), (0.0, 0.0, 0.0), (0.01, 0.0, 0.0)))
    assert (x[0, 7] - nxt[0, 7]) / P.step_size == pytest.approx(2.0, rel=1e-2)


def _autocorrelation(series: np.ndarray, lag: int) -> float:
    a = series[:, :-lag] if lag else series
    b = series[:, lag:]
    return float(np.mean(a * b))


def test_the_dryden_filters_have_the_models_variance_and_correlation():
    # At 10 ft and W = 10 m/s (σ_w = 1 m/s): L_w = 3.048 m, L_u = L_v = 10 ft / 0.1852^1.2,
    # σ_u = σ_v = σ_w / 0.1852^0.4. Longitudinal: R(τ) = σ² exp(-V τ / L); lateral and
    # vertical: R(τ) = σ² exp(-V τ / L) (1 - V τ / (2 L)), which crosses 0 at τ = 2 L / V.
    wind = Wind(mean_speed=(10.0, 10.0), turbulence=(1.0, 1.0), altitude=10 * 0.3048)
    lengths, ratios = wind.scales
    base = 0.177 + 0.000823 * 10
    assert lengths == pytest.approx([10 / base**1.2 * 0.3048, 10 / base**1.2 * 0.3048, 3.048])
    assert ratios == pytest.approx([base**-0.4, base**-0.4, 1.0])
    n, steps = 64, 40_000
    world = WorldState(n, Disturbances(wind=wind), P)
    world.reset(np.arange(n), keys(n))
    gusts = np.empty((steps, n, 3))
    for k in range(steps):
        gusts[k] = world.wind(np.full(n, k))
    gusts -= world.mean_wind
    # Into the wind's own axes: along, across, down.
    along = world.mean_wind / 10.0
    across = np.stack((-along[:, 1], along[:, 0], np.zeros(n)), axis=-1)
    u = np.einsum('knj,nj->nk', gusts, along)
    v = np.einsum('knj,nj->nk', gusts, across)
    w = gusts[:, :, 2].T
    sigma_w = 0.1 * 10.0
    for series, sigma in ((u, sigma_w * ratios[0]), (v, sigma_w * ratios[1]), (w, sigma_w)):
        assert np.var(series) == pytest.approx(sigma**2, rel=0.05)
    t_u, t_w = lengths[0] / 10.0, lengths[2] / 10.0
    lag_u, lag_w = round(t_u / P.step_size), round(t_w / P.step_size)
    assert _autocorrelation(u, lag_u) / np.var(u) == pytest.approx(math.exp(-1), abs=0.03)
    assert _autocorrelation(v, lag_u) / np.var(v) == pytest.approx(0.5 * math.exp(-1),
                                                                    abs=0.03)
    assert _autocorrelation(w, lag_w) / np.var(w) == pytest.approx(0.5 * math.exp(-1),
                                                                    abs=0.03)
    assert _autocorrelation(w, 2 * lag_w) / np.var(w) == pytest.approx(0.0, abs=0.03)


def test_a_rotor_reaches_63_percent_of_a_step_at_its_time_constant():
    # τ = 0.03 s on 0.01 s steps: three steps are one time constant, 1 - e^-1 of the way.
    world = WorldState(1, Disturbances(airframe=Airframe(rotor_time_constant=0.03)), P)
    world.reset(np.arange(1), keys(1))
    start, target = P.hover_force, -4.0
    for _ in range(3):
        forces = world.rotor_forces(np.full((1, 4), target))
    assert (forces - start) / (target - start) == pytest.approx(
        np.full((1, 4), 1 - math.exp(-1)), rel=1e-12)


def test_the_airframe_is_drawn_within_its_bounds_per_episode():
    frame = Airframe(mass=(0.85, 1.15), inertia=(0.8, 1.2), arm_length=(0.95, 1.05),
                     thrust=(0.9, 1.1), torque=(0.9, 1.1))
    world = WorldState(500, Disturbances(airframe=frame), P)
    world.reset(np.arange(500), keys(500))
    body = world.body
    for values, nominal, (lo, hi) in ((body.mass, P.mass, frame.mass),
                                      (body.ix, P.inertia[0], frame.inertia),
                                      (body.arm_length, P.arm_length, frame.arm_length),
                                      (body.yaw_moment_coef, P.yaw_moment_coef, frame.torque),
                                      (world.thrust_scale, 1.0, frame.thrust)):
        scale = values / nominal
        assert scale.min() >= lo and scale.max() <= hi
        assert scale.min() < lo + 0.05 * (hi - lo) and scale.max() > hi - 0.05 * (hi - lo)
    # A heavier vehicle at the nominal hover force sinks at (1 - m0 / m) g.
    sim = hovering(500, SimConfig(disturbances=Disturbances(airframe=frame),
                                  episode=EpisodeRules(min_total=None)))
    thrust = np.full((500, 4), P.hover_force)
    sim.step(thrust * 1.0 / sim.world.thrust_scale)
    accel = dynamics.QuadState(sim.x).velocity_ned[:, 2] / P.step_size
    assert accel == pytest.approx((1.0 - P.mass / sim.world.body.mass) * P.gravity, rel=1e-6)


def test_lidar_noise_has_its_mean_sigma_and_rates():
    config = LidarNoise(range_sigma=0.03, dropout=0.02, spurious=0.01)
    true = np.full((400, 15, 15), 10.0, dtype=np.float32)
    true[:, 0] = 25.0  # no hit: stays at the maximum unless spurious
    seen = noisy_ranges(true, keys(400), np.zeros(400, dtype=np.int64), config, 25.0)
    returns = seen[:, 1:][(seen[:, 1:] > 9.5) & (seen[:, 1:] < 10.5)]
    assert returns.mean() == pytest.approx(10.0, abs=0.002)
    assert returns.std() == pytest.approx(0.03, rel=0.03)
    hits = seen[:, 1:]
    assert np.mean(hits == 25.0) == pytest.approx(0.02, abs=0.003)
    assert np.mean(hits < 9.5) == pytest.approx(0.01 * 0.98, abs=0.002)  # short, not dropped
    assert np.mean(seen[:, 0] < 25.0) == pytest.approx(0.01 * 0.98, abs=0.004)
    # The same episode and step: the same scan, in any batch.
    again = noisy_ranges(true[3:4], keys(400)[3:4], np.zeros(1, dtype=np.int64), config, 25.0)
    assert np.array_equal(again[0], seen[3])


@pytest.mark.parametrize('config, expect', [
    (LidarNoise(dropout=1.0), 'all dropped'),
    (LidarNoise(spurious=1.0), 'all short'),
    # A gap longer than int64 holds: none dropped (it once wrote far outside the scan).
    (LidarNoise(dropout=1e-300), 'none'),
    (LidarNoise(dropout=5e-324), 'none'),
])
def test_lidar_noise_at_the_ends_of_its_probabilities(config, expect):
    true = np.full((50, 15, 15), 10.0)
    seen = noisy_ranges(true, keys(50), np.zeros(50, dtype=np.int64), config, 25.0)
    if expect == 'all dropped':
        assert np.all(seen == 25.0)
    elif expect == 'all short':
        assert np.all(seen < 10.0) and np.all(seen >= 0.0)
    else:
        assert np.all(seen == 10.0)


@pytest.mark.expensive
def test_the_estimates_errors_have_their_sigmas_and_the_bias_drifts():
    est = Estimate(position=0.05, velocity=0.1, attitude=1.0, rate=0.02, position_bias=0.1,
                   bias_time=60.0)
    n = 2000
    world = WorldState(n, Disturbances(estimate=est), P)
    world.reset(np.arange(n), keys(n))
    x = dynamics.QuadState.at_rest(np.zeros((n, 3))).x
    first = world.estimate(x, np.zeros(n, dtype=np.int64))
    error = first - x
    assert np.std(error[:, 7:10]) == pytest.approx(0.1, rel=0.05)
    assert np.std(error[:, 10:13]) == pytest.approx(0.02, rel=0.05)
    assert np.std(error[:, 0:3]) == pytest.approx(math.hypot(0.05, 0.1), rel=0.05)
    tilt = 2 * np.degrees(np.arccos(np.clip(first[:, 3], -1, 1)))  # rotation angle, deg
    assert np.sqrt(np.mean(tilt**2) / 3) == pytest.approx(1.0, rel=0.05)  # 1 deg per axis
    # The bias: a Gauss-Markov process of correlation time 60 s, stationary σ 0.1 m.
    bias0 = world.bias[:, 0:3].copy()
    for k in range(1, 6001):  # 60 s
        world.estimate(x, np.full(n, k))
    assert np.std(world.bias[:, 0:3]) == pytest.approx(0.1, rel=0.06)
    assert np.mean(bias0 * world.bias[:, 0:3]) / 0.01 == pytest.approx(math.exp(-1), abs=0.06)


def test_latency_delays_the_command_by_its_steps():
    # Thesis rotor forces, a decision every step: with 20 ms of latency the actions given at
    # step k act at k + 2, the first two steps flying the first, bit for bit.
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.3, -0.1, (30, 1, 4))
    late = hovering(1, SimConfig(disturbances=Disturbances(latency=0.02)))
    now = hovering(1, SimConfig())
    shifted = np.concatenate((actions[:1], actions[:1], actions[:-2]))
    for given, acting in zip(actions, shifted):
        late.step_actions(given)
        now.step_actions(acting)
    assert np.array_equal(late.x, now.x)
    assert np.array_equal(late.action, actions[-1].astype(np.float32))  # observed as given


def test_the_ideal_profile_is_the_default_world_and_each_part_changes_it():
    assert load_profile('ideal') == Disturbances(name='ideal')
    layout = get_scenario('3d-obstacles').sample(np.random.default_rng(3))

    def flown(dist: Disturbances) -> np.ndarray:
        config = SimConfig(action='velocity_command', disturbances=dist)
        sim = BatchSimulator(1, config)
        sim.reset([0], [layout])
        for k in range(200):  # an action that changes, so that a delay shows
            sim.step_actions(np.array([[0.5 * np.sin(0.05 * k), 0.2, 0.1, 0.0]]))
        return sim.x.copy()

    ideal = flown(Disturbances())
    assert np.array_equal(flown(Disturbances(wind=Wind(mean_speed=(0.0, 0.0)),
                                             estimate=Estimate(bias_time=5.0))), ideal)
    real = load_profile('realistic')
    for part in (dict(wind=real.wind, aero=real.aero), dict(aero=real.aero),
                 dict(airframe=real.airframe), dict(estimate=real.estimate),
                 dict(latency=real.latency)):
        assert not np.allclose(flown(Disturbances(**part)), ideal, atol=1e-6), part


def test_noise_is_keyed_by_the_episode_not_by_the_batch():
    # The same layout in a batch of one and as row 2 of three draws the same world.
    config = SimConfig(action='velocity_command', disturbances=load_profile('realistic'))
    spec = get_scenario('3d')
    layouts = [spec.sample(np.random.default_rng(k)) for k in range(3)]
    one, three = BatchSimulator(1, config), BatchSimulator(3, config)
    one.reset([0], [layouts[2]])
    three.reset(range(3), layouts)
    for _ in range(50):
        one.step_actions(np.zeros((1, 4)))
        three.step_actions(np.zeros((3, 4)))
    assert one.x[0] == pytest.approx(three.x[2], abs=1e-9)  # float rows vs NumPy rows
    assert np.array_equal(one.closeness[0], three.closeness[2])
    assert noise.episode_key(layouts[0].start_position, layouts[0].waypoints) != \
        noise.episode_key(layouts[1].start_position, layouts[1].waypoints)


@pytest.mark.parametrize('text, message', [
    ('wind: {mean_speed: [0, 5], gust: 1}', "unknown key.*'gust'"),
    ('lidar: {range_sigma: -0.1}', 'lidar.range_sigma must be >= 0'),
    ('lidar: {dropout: 1.5}', r'lidar.dropout must be a probability in \[0, 1\]'),
    ('airframe: {mass: [0.0, 1.2]}', 'airframe.mass must be'),
    ('airframe: {rotor_time_constant: -0.03}', 'airframe.rotor_time_constant must be >= 0'),
    ('estimate: {velocity: .nan}', 'must be finite'),
    ('latency: -0.02', 'latency must be >= 0'),
])
def test_a_bad_profile_names_its_file_and_field(tmp_path, text, message):
    file = tmp_path / 'mine.yaml'
    file.write_text(text)
    with pytest.raises(ValueError, match=message) as err:
        load_profile(file)
    assert 'mine.yaml' in str(err.value)
    with pytest.raises(FileNotFoundError, match="no disturbance profile 'windy'"):
        load_profile('windy')


def test_the_named_profiles_meet_the_realistic_floor_and_harsh_doubles_it():
    real, harsh = load_profile('realistic'), load_profile('harsh')
    assert real.wind.mean_speed[1] >= 5.0 and real.wind.turbulence[1] > 0
    assert real.lidar.range_sigma >= 0.03 and real.lidar.dropout >= 0.02
    e = real.estimate
    assert (e.position, e.velocity, e.attitude, e.rate) >= (0.05, 0.1, 1.0, 0.02)
    assert e.position_bias > 0 and real.airframe.rotor_time_constant >= 0.03
    assert real.airframe.mass[0] <= 0.85 and real.airframe.inertia[1] >= 1.15
    assert real.latency >= 0.02 and real.aero.active
    assert harsh.wind.mean_speed[1] == 8.0
    assert harsh.lidar.range_sigma == pytest.approx(2 * real.lidar.range_sigma)
    assert harsh.latency == pytest.approx(2 * real.latency)


VEHICLE = Path(dynamics.__file__).parents[1] / 'vehicle'
WORLD_TYPES = {'QuadParams', 'POSITION', 'QUATERNION', 'VELOCITY', 'ANGULAR_VELOCITY',
               'LidarConfig', 'ray_directions', 'closeness'}
"""All the vehicle side may take from the world side: the vehicle's parameters and its state's
layout, and the LIDAR's config and geometry (its rays' directions and the grid it reports)."""


def test_the_vehicle_side_takes_only_types_and_config_from_the_world():
    # Its modules import nothing of the world but WORLD_TYPES (no module of it, no simulator,
    # no scenario), and no function of theirs takes the spheres or a true state: the loops
    # are handed a Sensing, whose fields are what the vehicle's sensors report.
    assert Sensing._fields == ('estimate', 'navigation', 'returns', 'hit')
    modules = sorted(VEHICLE.glob('*.py'))
    assert {m.stem for m in modules} >= {'actions', 'autopilot', 'collision_prevention',
                                         'baseline', 'flight_controller', 'sensing'}
    for file in modules:
        tree = ast.parse(file.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                assert not any('quad_sim.core' in a.name for a in node.names), file.name
            if not isinstance(node, ast.ImportFrom) or not (node.module or '').startswith(
                    'quad_sim.core'):
                continue
            parts = node.module.split('.')
            names = {a.name for a in node.names}
            if 'world' in parts:
                assert len(parts) == 4 and names <= WORLD_TYPES, (file.name, node.module, names)
            elif len(parts) == 2:  # modules of the maths both sides share
                assert names <= {'frames', 'path'}, (file.name, names)
            else:
                assert parts[2] in ('vehicle', 'frames', 'path'), (file.name, node.module)
        for fn in ast.walk(tree):
            if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                args = {a.arg for a in fn.args.args + fn.args.kwonlyargs}
                assert not args & {'centers', 'radii', 'spheres', 'obstacles', 'x'}, \
                    f'{file.stem}.{fn.name}'


def test_collision_prevention_from_the_scan_stops_short_of_a_wall():
    # A wall of spheres 40 m ahead across the path, flown into at the band's full speed:
    # prevention from the LIDAR's returns alone holds the vehicle short of it, in the ideal
    # world and in the realistic one, where it needs the velocity loop's integral (a P loop
    # held at zero commanded velocity against a 4 m/s tail wind creeps on at
    # D w / (k + D) = 0.73 m/s, into the wall).
    from quad_sim.core.vehicle.actions import VelocityCommand
    from quad_sim.core.vehicle.autopilot import AutopilotGains
    from quad_sim.core.vehicle.collision_prevention import CollisionPrevention

    command = VelocityCommand(max_speed=6.0, min_speed=4.0)
    config = SimConfig(action='velocity_command', velocity_command=command,
                       prevention=CollisionPrevention(stop_distance=1.5),
                       episode=EpisodeRules(min_total=None, max_steps=100_000),
                       autopilot=AutopilotGains(velocity_integral=1.0))
    ys, zs = np.meshgrid(np.arange(-12.0, 13.0, 4.0), np.arange(-12.0, 13.0, 4.0))
    centers = np.stack((np.full(ys.size, 40.0), ys.ravel(), zs.ravel()), axis=-1)
    layout = Scenario('wall', np.array([[0.0, 0, 0], [50, 0, 0], [100, 0, 0]]), centers,
                      np.full(len(centers), 2.5), np.zeros(3), 0.0)
    for profile in ('ideal', 'realistic'):
        sim = BatchSimulator(1, replace(config, disturbances=load_profile(profile)))
        sim.reset([0], [layout])
        for _ in range(2500):
            assert not sim.step_actions(np.array([[1.0, 0, 0, 0]])).terminated[0], profile
        assert sim.x[0, 0] < 40.0 - 2.5 - 1.0
        assert np.linalg.norm(dynamics.QuadState(sim.x).velocity_ned) < 0.5
