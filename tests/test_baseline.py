"""The classical baseline flies the obstacle-free scenarios (the model is flyable)."""


import numpy as np
import pytest

from quad_sim.core.config import SimConfig
from quad_sim.core.simulator import BatchSimulator
from quad_sim.core.simulator import EndReason
from quad_sim.core.vehicle.actions import VelocityCommand
from quad_sim.core.vehicle.actions import action_to_forces
from quad_sim.core.vehicle.actions import forces_to_action
from quad_sim.core.vehicle.autopilot import Autopilot
from quad_sim.core.vehicle.autopilot import AutopilotGains
from quad_sim.core.vehicle.autopilot import mix
from quad_sim.core.vehicle.baseline import BaselineController
from quad_sim.core.vehicle.collision_prevention import CollisionPrevention
from quad_sim.core.vehicle.collision_prevention import cap_velocity
from quad_sim.core.vehicle.collision_prevention import guide_velocity
from quad_sim.core.vehicle.sensing import Sensing
from quad_sim.core.vehicle.sensing import no_returns
from quad_sim.core.world.disturbances import Airframe
from quad_sim.core.world.disturbances import Disturbances
from quad_sim.core.world.dynamics import QuadParams
from quad_sim.core.world.episode import EpisodeRules
from quad_sim.core.world.lidar import LidarConfig
from quad_sim.core.world.scenarios import Scenario
from quad_train.evaluate import run_episodes

P = QuadParams()


def seen(navigation):
    """A vehicle side's sensing of navigation observations alone (no LIDAR return)."""
    nav = np.asarray(navigation)
    return Sensing(np.zeros((len(nav), 13)), nav, *no_returns(len(nav), LidarConfig()))


def test_mixing_inverts_b():
    thrust, moments = np.array([-4.0]), np.array([[0.1, -0.2, 0.05]])
    forces = mix(thrust, moments, P)
    assert P.allocation @ forces[0] == pytest.approx(np.concatenate((thrust, moments[0])))


def test_desaturating_mix_cuts_the_yaw_moment_first():
    # Hover's collective (-1.22625 N a rotor) and a yaw moment of 4 λ 6 = 1.92 N m: ±6 N a
    # rotor on top, beyond the limits on rotors 1 and 3 (B's yaw row is λ [-1, 1, -1, 1]).
    thrust, moments = np.array([-P.mass * P.gravity]), np.array([[0.0, 0.0, 4 * 0.08 * 6]])
    clipped = P.allocation @ mix(thrust, moments, P)[0]
    assert clipped[0] == pytest.approx(2 * -6.0 + 2 * (6 - 1.22625))  # half the lift lost
    # Cut first, the yaw forces keep the share that takes rotors 1 and 3 to -6 N: 4.77375 / 6.
    forces = mix(thrust, moments, P, desaturate_yaw=True)[0]
    assert forces == pytest.approx([-6.0, 3.5475, -6.0, 3.5475])
    assert P.allocation @ forces == pytest.approx([thrust[0], 0.0, 0.0, 1.92 * 4.77375 / 6])
    # Within the limits, the same forces as plain mixing; no yaw, the rest as it is; each
    # row its own share.
    moments = np.array([[0.1, -0.2, 0.05]])
    assert mix(thrust, moments, P, desaturate_yaw=True) == pytest.approx(mix(thrust, moments, P))
    rows = mix(np.full(3, thrust[0]), np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.92],
                                                [0.0, 0.0, 0.96]]), P, desaturate_yaw=True)
    assert rows[0] == pytest.approx(np.full(4, -1.22625))
    assert rows[1] == pytest.approx(forces)
    assert rows[2] == pytest.approx(-1.22625 + 3.0 * np.array([-1, 1, -1, 1]))  # all of it
    # The autopilot mixes so where it is told to.
    autopilot = Autopilot(P, AutopilotGains(desaturate_yaw=True))
    yawing = autopilot.rotor_forces(np.zeros((1, 17)), thrust, np.array([[0.0, 0.0, 20.0]]))
    assert yawing == pytest.approx(mix(thrust, np.array([[0.0, 0.0, 0.01 * 25 * 20]]), P,
                                       desaturate_yaw=True))
    assert P.allocation[0] @ yawing[0] == pytest.approx(thrust[0])  # the lift kept


def test_the_yaw_rate_gain_acts_about_body_z_alone():
    autopilot = Autopilot(P, AutopilotGains(yaw_rate_gain=10.0))
    nav, error = np.zeros((1, 17)), np.array([[0.4, -0.2, 1.0]])  # at rest: targets = error
    forces = autopilot.rotor_forces(nav, np.array([-P.mass * P.gravity]), error)
    inertia = np.asarray(P.inertia)
    assert P.allocation @ forces[0] == pytest.approx(
        [-P.mass * P.gravity, *(inertia * [25.0, 25.0, 10.0] * error[0])])


def test_a_softer_yaw_loop_shakes_a_vehicle_with_mismatched_rotors_less():
    # Rotors 2 and 4 carry the roll moment and turn the same way: a yaw moment raises both,
    # and where they differ by 40 % (with a 0.06 s lag) part of it comes out as roll.
    def peak_roll_pitch_rate(gains: AutopilotGains) -> float:
        # (A thrust spread so that the world scales each rotor: the scales are set below.)
        world = Disturbances(airframe=Airframe(thrust=(0.8, 1.2), rotor_time_constant=0.06))
        config = SimConfig(disturbances=world, episode=EpisodeRules(min_total=None),
                           autopilot=gains)
        sim = BatchSimulator(1, config)
        line = np.array([[0.0, 0, 0], [500, 0, 0], [1000, 0, 0]])
        sim.reset([0], [Scenario('hover', line, np.zeros((0, 3)), np.zeros(0),
                                 np.zeros(3), 0.0)])
        sim.world.thrust_scale[:] = [1.0, 1.2, 1.0, 0.8]
        autopilot, peak = Autopilot(P, gains), 0.0
        for _ in range(50):  # a 6 rad/s yaw-rate step, roll and pitch held at 0
            sim.step(autopilot.rotor_forces(sim.sensing().navigation,
                                            np.array([-P.mass * P.gravity]),
                                            np.array([[0.0, 0.0, 6.0]])))
            peak = max(peak, np.abs(sim.x[0, 10:12]).max())
        return peak

    stiff = peak_roll_pitch_rate(AutopilotGains())
    soft = peak_roll_pitch_rate(AutopilotGains(yaw_rate_gain=10.0))
    assert stiff > 4.0 and soft < 0.6 * stiff


def test_actions_map_affinely_to_force_limits():
    assert action_to_forces(np.array([[-1.0, 0.0, 1.0, 2.0]])) == pytest.approx(
        np.array([[-6.0, 0.0, 6.0, 6.0]]))
    hover = np.full((1, 4), P.hover_force)
    assert action_to_forces(forces_to_action(hover)) == pytest.approx(hover)


def test_baseline_at_rest_on_path_holds_weight_and_pitches_nose_down_to_go():
    nav = np.zeros((1, 17))  # level, at rest, on the path, heading north along it
    forces = BaselineController().forces(nav)
    thrust, roll, pitch, yaw = P.allocation @ forces[0]
    assert thrust == pytest.approx(-P.mass * P.gravity)  # collective carries the weight
    assert pitch < 0  # nose down: accelerate forward along the path
    assert roll == pytest.approx(0.0) and yaw == pytest.approx(0.0)


@pytest.mark.expensive
@pytest.mark.parametrize('scenario', ['simple-1d', '1d', '2d', '3d'])
def test_baseline_flies_obstacle_free_scenarios(scenario):
    result = run_episodes(BaselineController(P), scenario, episodes=50, seed=0)
    assert result.metrics['failure_rate'] == 0.0
    assert result.metrics['median_ape_m'] < 1.0
    assert set(result.end_reasons) == {'reached_end'}


def test_rate_command_zero_is_hover_at_rest():
    from quad_sim.core.vehicle.actions import RateCommand
    from quad_sim.core.vehicle.autopilot import rate_command_to_forces

    forces = rate_command_to_forces(np.zeros((1, 4)), np.zeros((1, 3)), RateCommand(), P)
    assert forces == pytest.approx(np.full((1, 4), P.hover_force))
    # Full positive roll command at rest: a positive roll moment, collective unchanged.
    forces = rate_command_to_forces(np.array([[0.0, 1.0, 0.0, 0.0]]), np.zeros((1, 3)),
                                    RateCommand(), P)
    thrust, roll, pitch, yaw = P.allocation @ forces[0]
    assert thrust == pytest.approx(-P.mass * P.gravity)
    assert roll == pytest.approx(P.inertia[0] * 25.0 * 3.0)
    assert pitch == pytest.approx(0.0) and yaw == pytest.approx(0.0)


def test_rate_action_is_what_rate_command_to_forces_decodes():
    from quad_sim.core.vehicle.actions import RateCommand
    from quad_sim.core.vehicle.actions import rate_action
    from quad_sim.core.vehicle.autopilot import rate_command_to_forces
    from quad_sim.core.vehicle.autopilot import rate_control

    command, rates = RateCommand(), np.array([[0.3, -0.2, 0.1]])
    thrust, targets = np.array([-1.2 * P.mass * P.gravity]), np.array([[1.5, -2.0, 0.4]])
    action = rate_action(thrust, targets, command, P)
    assert action == pytest.approx(np.array([[0.2, 0.5, -2.0 / 3.0, 0.2]]))
    expected = mix(thrust, rate_control(rates, targets, command.rate_gain, P), P)
    assert rate_command_to_forces(action, rates, command, P) == pytest.approx(expected)
    # Beyond the action's range: clipped, as a policy's action is.
    assert rate_action(np.array([-5 * P.mass * P.gravity]), np.zeros((1, 3)), command,
                       P)[0, 0] == 1.0


@pytest.mark.expensive
def test_baseline_flies_3d_through_the_rate_command_action():
    from quad_sim.core.config import SimConfig

    config = SimConfig(action='rate_command')
    ctl = BaselineController(P, action='rate_command')
    result = run_episodes(ctl, '3d', episodes=20, seed=0, config=config)
    assert result.metrics['failure_rate'] == 0.0
    assert result.metrics['median_ape_m'] < 1.0


def test_velocity_command_zero_is_the_baseline_and_offsets_turn_the_velocity():
    from quad_sim.core.vehicle.actions import VelocityCommand

    rng = np.random.default_rng(0)
    nav = rng.uniform(-0.5, 0.5, (8, 17)).astype(np.float32)  # any attitude, speed, errors
    # ... but a line of sight within ±90° of elevation, as a real one is (the velocity
    # command clips the elevation it asks for there; the baseline never needs to).
    nav[:, [10, 12, 14]] = 0.0
    ctl = BaselineController(P, action='velocity_command')
    autopilot = Autopilot(P)
    assert np.array_equal(autopilot.velocity_forces(np.zeros((8, 4)), seen(nav)),
                          BaselineController(P).forces(nav))
    assert ctl.predict({'navigation': nav[0]})[0] == pytest.approx(np.zeros(4))
    # At rest, level, on the path heading north: a full course offset to the right with the
    # heading turned back by as much asks for 5 m/s east facing north, so the rotors roll the
    # vehicle right (positive roll moment) and nothing else.
    at_rest = np.zeros((1, 17))
    forces = autopilot.velocity_forces(np.array([[0.0, 1.0, 0.0, -1.0]]), seen(at_rest))
    _, roll, pitch, yaw = P.allocation @ forces[0]
    assert roll > 0 and pitch == pytest.approx(0.0, abs=1e-12)
    assert yaw == pytest.approx(0.0, abs=1e-12)
    # Speed -1 at rest on the path: hold position (hover).
    forces = autopilot.velocity_forces(np.array([[-1.0, 0.0, 0.0, 0.0]]), seen(at_rest))
    assert forces == pytest.approx(np.full((1, 4), P.hover_force))
    with pytest.raises(ValueError, match='max_speed'):
        VelocityCommand(max_speed=-1.0)
    # A speed band: a[0] spans 4-6 m/s, and the baseline's 5 m/s is a[0] = 0 again.
    band = VelocityCommand(min_speed=4.0, max_speed=6.0)
    assert band.speed(np.array([-1.0, 0.0, 1.0])) == pytest.approx([4.0, 5.0, 6.0])
    ctl = BaselineController(P, action='velocity_command', velocity_command=band)
    assert ctl.predict({'navigation': nav[0]})[0] == pytest.approx(np.zeros(4))
    with pytest.raises(ValueError, match='min_speed'):
        VelocityCommand(min_speed=7.0, max_speed=6.0)


def test_velocity_command_lookahead_moves_the_line_of_sight():
    from quad_sim.core.vehicle.actions import VelocityCommand

    # At rest, level, facing north on a path north: 4 m right of it and 2 m below, the line
    # of sight of look-ahead Δ is χ_d = atan2(-4, Δ), υ_d = atan2(2, |(4, Δ)|) (docs/model.md
    # §4), and the observation holds the errors at Δ = 3 m: χ_e = -χ_d / π (the course is 0).
    def nav_at(delta):
        nav = np.zeros((1, 17))
        nav[0, 15], nav[0, 16] = 4.0, 2.0
        nav[0, 11] = -np.arctan2(-4.0, delta) / np.pi
        nav[0, 12] = -np.arctan2(2.0, np.hypot(4.0, delta)) / np.pi
        return nav

    action = np.array([[0.3, 0.2, -0.1, 0.0]])
    ten = Autopilot(P, velocity_command=VelocityCommand(lookahead=10.0))
    # Seen at Δ = 3 m and moved to 10 m, it asks for what the baseline's own Δ asks for when
    # its errors say the line of sight is that of 10 m.
    assert ten.velocity_forces(action, seen(nav_at(3.0))) == pytest.approx(
        Autopilot(P).velocity_forces(action, seen(nav_at(10.0))),
        abs=1e-12)
    # Δ given as the baseline's own is the same bits as leaving it out.
    three = Autopilot(P, velocity_command=VelocityCommand(lookahead=3.0))
    assert np.array_equal(three.velocity_forces(action, seen(nav_at(3.0))),
                          Autopilot(P).velocity_forces(action, seen(nav_at(3.0))))
    with pytest.raises(ValueError, match='lookahead'):
        VelocityCommand(lookahead=0.0)


def test_the_vertical_acceleration_limit_bounds_the_climb_and_not_the_horizontal():
    # At rest, level, on a path north: 5 m/s turned 45 deg up asks for (7.07, 0, -7.07) m/s^2
    # (velocity gain 2), within the 12 m/s^2 of max_accel. Held level, the collective is
    # m (g + a_up); a vertical limit of 4 leaves a_up 4 and the horizontal 7.07 m/s^2, which
    # tilts the thrust atan(7.07 / (g + 4)) forward: more than the unlimited 7.07 / (g + 7.07).
    nav = np.zeros((1, 17))
    speed, offsets = np.array([5.0]), np.array([[0.0, np.pi / 4, 0.0]])
    thrusts, pitch_rates = [], []
    for vertical in (None, 4.0):
        gains = AutopilotGains(max_accel=12.0, max_tilt_deg=50.0, max_vertical_accel=vertical)
        thrust, targets = Autopilot(P, gains).fly(nav, speed, offsets, 3.0)
        thrusts.append(thrust[0])
        pitch_rates.append(targets[0, 1])
    up = 2.0 * 5.0 * np.sin(np.pi / 4)
    assert thrusts == pytest.approx([-P.mass * (P.gravity + up), -P.mass * (P.gravity + 4.0)])
    # The attitude loop asks for sin of the tilt (gain 8), nose down: a negative pitch rate.
    assert pitch_rates == pytest.approx([-8.0 * np.sin(np.arctan2(up, P.gravity + up)),
                                         -8.0 * np.sin(np.arctan2(up, P.gravity + 4.0))])
    with pytest.raises(ValueError, match='max_vertical_accel'):
        AutopilotGains(max_vertical_accel=-1.0)


def test_course_blend_measures_the_errors_and_the_line_of_sight_from_the_heading_at_rest():
    # At rest, on a path north, facing 0.3 rad right of it: the simulator with the blend
    # observes the course error of the heading (0.3 / π); without it, that of a zero
    # velocity's course, 0. Either way the line of sight the autopilot recovers is north, so
    # both ask for the same forces (a turn back to the left).
    layout = Scenario('north', np.array([[0.0, 0, 0], [50, 0, 0], [100, 0, 0]]),
                      np.zeros((0, 3)), np.zeros(0), np.zeros(3), 0.3)
    forces, errors = [], []
    for blend in (2.0, 0.0):
        config = SimConfig(action='velocity_command', course_blend_speed=blend)
        sim = BatchSimulator(1, config)
        sim.reset([0], [layout])
        errors.append(sim.tracking.course_error[0])
        action = np.array([[0.0, 0.0, 0.0, 0.0]])
        forces.append(Autopilot.for_config(config).velocity_forces(action, sim.sensing()))
    assert errors[0] == pytest.approx(np.full(3, 0.3 / np.pi))
    assert errors[1] == pytest.approx(np.zeros(3))
    assert forces[0] == pytest.approx(forces[1], abs=1e-6)  # float32 observations
    _, _, _, yaw_moment = P.allocation @ forces[0][0]
    assert yaw_moment < 0  # turning left, back to the path's heading
    with pytest.raises(ValueError, match='course_blend_speed'):
        SimConfig(course_blend_speed=-1.0)


@pytest.mark.expensive
def test_baseline_flies_3d_through_the_velocity_command_action():
    from quad_sim.core.config import SimConfig

    config = SimConfig(action='velocity_command')
    ctl = BaselineController.for_config(config)
    result = run_episodes(ctl, '3d', episodes=20, seed=0, config=config)
    assert result.metrics['failure_rate'] == 0.0
    assert result.metrics['median_ape_m'] < 1.0


def _straight_at_a_sphere(command: VelocityCommand, action, seconds: float,
                          prevention: CollisionPrevention = CollisionPrevention()):
    """One vehicle on a straight path along north, a sphere of radius 6 m on it at 60 m,
    flying a held velocity-command action; returns (simulator, end reasons per step, the
    gap to the sphere's safety radius per step)."""
    config = SimConfig(action='velocity_command', velocity_command=command,
                       prevention=prevention,
                       episode=EpisodeRules(min_total=None, max_steps=100_000))
    sim = BatchSimulator(1, config)
    layout = Scenario('ahead', np.array([[0.0, 0, 0], [50, 0, 0], [100, 0, 0]]),
                      np.array([[60.0, 0, 0]]), np.array([6.0]), np.zeros(3), 0.0)
    sim.reset([0], [layout])
    reasons, gaps = [], []
    for _ in range(round(seconds / P.step_size)):
        reasons.append(sim.step_actions(np.array([action], dtype=float)).reason[0])
        gaps.append(np.linalg.norm(sim.x[0, :3] - [60.0, 0, 0]) - 6.0
                    - sim.config.episode.safety_radius)
    return sim, reasons, np.array(gaps)


@pytest.mark.expensive
def test_collision_prevention_takes_the_vehicle_round_a_sphere_head_on():
    fast = VelocityCommand(max_speed=6.0, min_speed=4.0)  # the action cannot ask to stop
    sim, reasons, _ = _straight_at_a_sphere(fast, [1.0, 0, 0, 0], 11.0)
    assert EndReason.COLLISION in reasons  # 6 m/s into it at 9.3 s
    sim, reasons, gaps = _straight_at_a_sphere(fast, [1.0, 0, 0, 0], 30.0,
                                               CollisionPrevention(stop_distance=1.5))
    # Capped towards each return of the sphere's near side, the velocity keeps what runs
    # across them, and the vehicle slides round the sphere without touching it.
    assert EndReason.COLLISION not in reasons
    assert 0.0 < gaps.min() <= 1.5
    assert sim.x[0, 0] > 66.0
    # Turned by the guide where the cap slows it, it keeps more speed round the sphere and
    # further from it: further along the path in the same 30 s.
    guided, reasons, guided_gaps = _straight_at_a_sphere(
        fast, [1.0, 0, 0, 0], 30.0, CollisionPrevention(stop_distance=1.5, guide_angle_deg=30.0))
    assert EndReason.COLLISION not in reasons
    assert guided_gaps.min() > gaps.min()
    assert guided.x[0, 0] > sim.x[0, 0] + 5.0


def test_collision_prevention_caps_only_the_speed_towards_a_return():
    # A return 3 m north of the vehicle (the near side of a sphere of radius 2 m 5 m away),
    # safety radius 1 m: gap 2 m, 0.5 m beyond a stop distance of 1.5 m, so at most
    # sqrt(2 * 3 * 0.5) = 1.732 m/s towards it; what flies across it (east) is left as it was.
    returns, hit = np.array([[3.0, 0, 0]]), np.array([True])
    for wanted, expected in (([4.0, 3.0, 0.0], [np.sqrt(3.0), 3.0, 0.0]),
                             ([-4.0, 3.0, 0.0], [-4.0, 3.0, 0.0]),   # flying away from it
                             ([1.0, 0.0, 0.0], [1.0, 0.0, 0.0])):    # slower than the cap
        v = np.array(wanted)
        cap_velocity(np.zeros(3), v, returns, hit, 1.0, 1.5, 3.0)
        assert v == pytest.approx(expected)
    v = np.array([4.0, 3.0, 0.0])
    cap_velocity(np.zeros(3), v, returns, np.array([False]), 1.0, 1.5, 3.0)  # no return
    assert v == pytest.approx([4.0, 3.0, 0.0])


def test_collision_prevention_keeps_every_return_that_can_cap_the_command():
    # Head on at 3 m/s, stop 1.5 m and safety 1 m: a return at d allows sqrt(6 (d - 2.5)),
    # 3 m/s at 4 m. The cap measures only the returns that allow less than the command's
    # speed; one at 3.9 m (2.898 m/s) behind one at 20 m must still cap it, and one at 4 m
    # or beyond leaves it as it was.
    for far, expected in ((3.9, np.sqrt(6 * 1.4)), (4.0, 3.0), (4.1, 3.0)):
        returns = np.array([[20.0, 0, 0], [far, 0, 0]])
        v = np.array([3.0, 0.0, 0.0])
        cap_velocity(np.zeros(3), v, returns, np.array([True, True]), 1.0, 1.5, 3.0)
        assert v == pytest.approx([expected, 0.0, 0.0], abs=1e-12)
    # The guide's tries fly the command's speed, turned 15° or 30°: 3 cos 15° = 2.8978 m/s
    # towards the return at 3.9 m, less than the 2.8983 it allows, so none is capped, and
    # each scores its speed along the command, 2.8978 or 2.598: the cap alone is flown.
    v = np.array([3.0, 0.0, 0.0])
    returns = np.array([[20.0, 0, 0], [3.9, 0, 0]])
    guide_velocity(np.zeros(3), v, returns, np.array([True, True]), 1.0, 1.5, 3.0,
                   np.radians(30.0))
    assert v == pytest.approx([np.sqrt(6 * 1.4), 0.0, 0.0], abs=1e-12)


def test_collision_prevention_guide_turns_a_capped_command_where_it_keeps_its_speed():
    # The return of the test above, 3 m ahead, with the vehicle sent at 4 m/s straight at it:
    # capped, 1.732 m/s are left. Turned 30 deg to a side (PX4's CP_GUIDE_ANG default), the
    # command is (3.464, +-2, 0), capped to (1.732, +-2, 0): 2.646 m/s, times cos 30 deg
    # 2.291, the most of any direction tried (15 deg: 2.018 m/s, 1.949; every 30 deg one
    # ties); the first side tried (east, +y, of a command north) wins the tie.
    returns, hit = np.array([[3.0, 0, 0]]), np.array([True])
    v = np.array([4.0, 0.0, 0.0])
    guide_velocity(np.zeros(3), v, returns, hit, 1.0, 1.5, 3.0, np.radians(30.0))
    assert v == pytest.approx([np.sqrt(3.0), 2.0, 0.0])
    for wanted, guide in (([4.0, 0.0, 0.0], 0.0),     # no guide: the cap alone
                          ([4.0, 3.0, 0.0], np.radians(30.0)),
                          ([-4.0, 3.0, 0.0], np.radians(30.0))):  # not capped: not turned
        guided, capped = np.array(wanted), np.array(wanted)
        guide_velocity(np.zeros(3), guided, returns, hit, 1.0, 1.5, 3.0, guide)
        cap_velocity(np.zeros(3), capped, returns, hit, 1.0, 1.5, 3.0)
        if guide > 0.0 and wanted[0] > 0.0:
            # (4, 3) is capped to (1.732, 3): 3.464 m/s; turned 30 deg further east,
            # 5 (cos 66.9, sin 66.9) deg = (1.964, 4.598) is capped to (1.732, 4.598): 4.914,
            # times cos 30 deg 4.256 (15 deg: (1.732, 3.933), 4.298, times cos 15 deg 4.151).
            east = 5.0 * np.sin(np.arctan2(3.0, 4.0) + np.radians(30.0))
            assert guided == pytest.approx([np.sqrt(3.0), east, 0.0])
        else:
            assert guided == pytest.approx(capped)


def test_collision_prevention_guide_does_not_turn_for_a_cap_that_takes_little():
    # A return 45 deg off a 4 m/s command, 2.7 m/s allowed towards it (gap 1.215 m beyond the
    # stop distance): the cap takes 0.128 m/s off along it and keeps 3.910 m/s, nearly all of
    # it along the command. Turned 15 deg away, the command is not capped (2.0 m/s towards
    # it) but keeps only 4 cos 15 = 3.864 m/s along the command: not worth the turn.
    distance = 1.0 + 1.5 + 2.7 ** 2 / 6.0
    returns = np.array([[distance * np.cos(np.pi / 4), distance * np.sin(np.pi / 4), 0.0]])
    hit = np.array([True])
    guided, capped = np.array([4.0, 0.0, 0.0]), np.array([4.0, 0.0, 0.0])
    guide_velocity(np.zeros(3), guided, returns, hit, 1.0, 1.5, 3.0, np.radians(30.0))
    cap_velocity(np.zeros(3), capped, returns, hit, 1.0, 1.5, 3.0)
    excess = 4.0 * np.cos(np.pi / 4) - 2.7
    assert capped == pytest.approx([4.0 - excess / np.sqrt(2), -excess / np.sqrt(2), 0.0])
    assert guided == pytest.approx(capped)


def test_collision_prevention_rejects_bad_values():
    with pytest.raises(ValueError, match='stop_distance must be >= 0'):
        CollisionPrevention(stop_distance=-1.0)
    with pytest.raises(ValueError, match='brake must be > 0'):
        CollisionPrevention(brake=0.0)
    with pytest.raises(ValueError, match='guide_angle_deg must be in'):
        CollisionPrevention(guide_angle_deg=120.0)
