"""The twin over real DDS: lockstep parity with the Gymnasium env, realtime, bad input."""

import dataclasses
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from quad_sim.controllers import load_controller
from quad_sim.core.config import SimConfig
from quad_sim.core.config import to_mapping
from quad_sim.core.vehicle.baseline import BaselineController
from quad_sim.core.world.dynamics import QuadParams
from quad_sim.ros import conversions as conv
from quad_sim.ros import topics
from quad_train.env import QuadPathColavEnv
from quad_train.evaluate import fly
from ros_harness import nodes_in_process


def gym_flight(config: SimConfig, scenario: str, seed: int, ctl=None
               ) -> tuple[np.ndarray, list[dict]]:
    """Positions at every decision of one episode in the Gymnasium env (default: flown by
    the baseline), and the info of each decision."""
    env = QuadPathColavEnv(scenario, config)
    obs, _ = env.reset(seed=seed)
    ctl = ctl if ctl is not None else BaselineController.for_config(config)
    out, infos = [env.sim.x[0, :3].copy()], []
    while True:
        obs, _, term, trunc, info = env.step(ctl.predict(obs)[0])
        out.append(env.sim.x[0, :3].copy())
        infos.append(info)
        if term or trunc:
            return np.array(out), infos


def gym_positions(config: SimConfig, scenario: str, seed: int, ctl=None) -> np.ndarray:
    """The positions of :func:`gym_flight`."""
    return gym_flight(config, scenario, seed, ctl)[0]


def lockstep_states(procs, watcher, scenario: str, seed: int, config_file, *args: str
                    ) -> tuple[np.ndarray, np.ndarray]:
    """The true states and the estimates at every step of one lockstep episode of the twin,
    as published on ground_truth and odom."""
    states = {topics.GROUND_TRUTH: {}, topics.ODOM: {}}
    for topic, store in states.items():
        watcher.node.create_subscription(
            conv.Odometry, topic,
            lambda m, store=store: store.__setitem__(conv.stamp_key(m.header.stamp),
                                                     conv.odometry_to_state(m)),
            topics.DEEP)
    twin = procs.start([sys.executable, '-m', 'quad_sim.ros.twin', '--scenario', scenario,
                        '--seed', str(seed), '--config', str(config_file),
                        '--controller', 'baseline', *args,
                        '--observers', '1', '--timeout', '150'])
    watcher.spin_until(lambda: twin.poll() is not None, 170, 'the twin to finish')
    output = twin.stdout.read()
    assert twin.returncode == 0, output
    truth, estimate = (states[t] for t in (topics.GROUND_TRUTH, topics.ODOM))
    assert sorted(truth) == sorted(estimate)
    return (np.array([truth[k] for k in sorted(truth)]),
            np.array([estimate[k] for k in sorted(estimate)]))


def lockstep_positions(procs, watcher, scenario: str, seed: int, config_file, *args: str
                       ) -> np.ndarray:
    """Positions at every step of one lockstep episode of the twin (the truth, which in the
    ideal world is also its estimate)."""
    truth, estimate = lockstep_states(procs, watcher, scenario, seed, config_file, *args)
    if '--profile' not in args:
        assert np.array_equal(truth, estimate)
    return truth[:, :3]


# The last two fly collective thrust and body rates, each held for three steps: the policy
# node must decide on the env's steps and the held action fly in between, whether the sim
# flies it (actions, once a decision) or the policy node (rotor forces, every step).
RATE_3 = 'action: rate_command\ndecision_interval: 3\n'


@pytest.mark.parametrize('scenario, seed, extra, command', [
    ('3d', 3, '', 'action'), ('3d-obstacles', 1, '', 'action'),
    ('3d', 3, RATE_3, 'action'), ('3d', 3, RATE_3, 'rotor_forces')])
@pytest.mark.expensive
def test_lockstep_twin_flies_the_same_trajectory_as_the_gym_env(
        tmp_path, procs, watcher, scenario, seed, extra, command):
    config_file = tmp_path / 'sim.yaml'
    config_file.write_text('episode: {max_steps: 300}\n' + extra)
    twin_positions = lockstep_positions(procs, watcher, scenario, seed, config_file,
                                        '--command', command)
    config = SimConfig.from_yaml(config_file)
    expected = gym_positions(config, scenario, seed)
    assert len(twin_positions) == 301
    twin_positions = twin_positions[::config.decision_interval]
    assert len(twin_positions) == len(expected) == 1 + 300 // config.decision_interval
    assert np.max(np.abs(twin_positions - expected)) < 1e-6


@pytest.mark.expensive
def test_lockstep_twin_flies_a_policy_that_observes_its_held_action(tmp_path, procs, watcher,
                                                                   tiny_policy):
    # An untrained policy's actions depend on every input: a node that showed it another
    # held action than the env does (or none), or the scan of another state, would fly
    # elsewhere. The sphere ahead is in LIDAR range at nearly every decision, and the
    # policy decides every 10 steps: the LIDAR node scans those states only.
    scenario = tmp_path / 'sphere_ahead.yaml'
    scenario.write_text('waypoints: [[0, 0, 0], [50, 0, 0], [100, 0, 0]]\n'
                        'spheres: [{center: [20, 0.5, 0], radius: 2}]\n'
                        'start_offset_m: [0, 0]\n')
    # The sim node prices each decision's change of the action as the env does.
    model = tiny_policy
    policy, trained = load_controller(model)
    sim = dataclasses.replace(
        trained, reward=dataclasses.replace(trained.reward, action_rate_coef=-0.25),
        episode=dataclasses.replace(trained.episode, max_steps=300))
    config_file = tmp_path / 'sim.yaml'
    config_file.write_text(yaml.safe_dump(to_mapping(sim)))
    statuses = {}
    watcher.node.create_subscription(
        conv.DiagnosticStatus, topics.STATUS,
        lambda m: statuses.setdefault(conv.status_values(m)['step'], conv.status_values(m)),
        topics.DEEP)
    twin_positions = lockstep_positions(procs, watcher, str(scenario), 2, config_file,
                                        '--controller', str(model))[::sim.decision_interval]
    expected, infos = gym_flight(sim, str(scenario), 2, policy)
    assert len(twin_positions) == len(expected) == 31
    assert np.max(np.abs(twin_positions - expected)) < 1e-6
    priced = [info['reward_action_rate'] for info in infos]
    twin_priced = [float(statuses[str(k)]['reward_action_rate']) for k in range(1, 301)]
    assert sum(p != 0.0 for p in twin_priced) >= 20  # an untrained policy's changes
    np.testing.assert_allclose(np.reshape(twin_priced, (30, 10)).sum(axis=1), priced,
                               rtol=1e-9, atol=1e-12)


@pytest.mark.expensive
def test_lockstep_twin_flies_the_envs_trajectory_in_the_realistic_world(tmp_path, procs,
                                                                         watcher, tiny_policy):
    # Every disturbance on: wind and drag, the airframe, rotor lag, latency in the sim node;
    # the estimate it publishes on odom; the LIDAR node's noisy scan, which the policy reads.
    # The draws are keyed by the episode's layout and step, so the nodes draw the env's.
    scenario = tmp_path / 'sphere_ahead.yaml'
    scenario.write_text('waypoints: [[0, 0, 0], [50, 0, 0], [100, 0, 0]]\n'
                        'spheres: [{center: [20, 0.5, 0], radius: 2}]\n'
                        'start_offset_m: [1, 2]\n')
    policy, trained = load_controller(tiny_policy)
    sim = dataclasses.replace(trained, episode=dataclasses.replace(trained.episode, max_steps=300))
    config_file = tmp_path / 'sim.yaml'
    config_file.write_text(yaml.safe_dump(to_mapping(sim)))
    truth, estimate = lockstep_states(procs, watcher, str(scenario), 2, config_file,
                                      '--controller', str(tiny_policy), '--profile', 'realistic')
    expected = gym_positions(sim.with_profile('realistic'), str(scenario), 2, policy)
    assert len(truth[::sim.decision_interval]) == len(expected) == 31
    assert np.max(np.abs(truth[::sim.decision_interval, :3] - expected)) < 1e-6
    error = np.linalg.norm(estimate[:, :3] - truth[:, :3], axis=1)
    assert 0.02 < np.median(error) < 0.5  # the estimate's noise and bias, published
    # And the world is not the ideal one: the ideal env flies elsewhere.
    ideal = gym_positions(sim, str(scenario), 2, policy)
    assert np.max(np.abs(ideal - expected)) > 0.1


@pytest.mark.expensive
@pytest.mark.parametrize('profile', ['ideal', 'realistic'])
def test_lockstep_twin_flies_the_shipped_policys_whole_episode_as_evaluate_does(
        procs, watcher, profile):
    # The shipped policy on 3d-obstacles from its first step to its end (seven thousand steps
    # and more), in each world: the twin, whose policy node decides on one observation at a
    # time, and evaluate, which decides for its episodes in one batch, fly the same episode.
    # Each step goes through one flight controller, and the policy's action does not depend
    # on its batch.
    shipped = Path(__file__).resolve().parents[1] / 'policies' / 'default'
    truth, _ = lockstep_states(procs, watcher, '3d-obstacles', 0, shipped / 'sim.yaml',
                               '--controller', str(shipped), '--profile', profile)
    controller, config = load_controller(shipped)
    flight = fly(controller, '3d-obstacles', range(3), 0, config.with_profile(profile))
    expected = flight.trajectories[0]
    assert len(truth) == len(expected) > 5000
    assert np.max(np.abs(truth[:, :3] - expected)) < 1e-6


@pytest.mark.expensive
def test_lockstep_twin_slides_along_a_sphere_as_the_env_does(tmp_path, procs, watcher):
    # The baseline flies velocity commands along the path, into a sphere on it; collision
    # prevention from the LIDAR's returns, in the flight controller of the sim node,
    # holds it off the sphere, sliding along it, as in the env.
    scenario = tmp_path / 'sphere_on_path.yaml'
    scenario.write_text('waypoints: [[0, 0, 0], [50, 0, 0], [100, 0, 0]]\n'
                        'spheres: [{center: [25, 0, 0], radius: 3}]\n'
                        'start_offset_m: [0, 0]\n')
    config_file = tmp_path / 'sim.yaml'
    config_file.write_text('action: velocity_command\nprevention: {stop_distance: 1.5}\n'
                           'episode: {max_steps: 800, min_total: null}\n')
    twin_positions = lockstep_positions(procs, watcher, str(scenario), 0, config_file)
    config = SimConfig.from_yaml(config_file)
    expected = gym_positions(config, str(scenario), 0)
    assert len(twin_positions) == len(expected) == 801  # no collision: the time limit
    assert np.max(np.abs(twin_positions - expected)) < 1e-6
    gaps = np.linalg.norm(twin_positions - [25.0, 0, 0], axis=1) - 3.0
    assert 1.0 < gaps.min() < 1.0 + 1.5  # within the stop distance, outside the safety radius
    # A policy node that sends rotor forces hosts the flight controller itself, prevention
    # and all, from the LIDAR node's scans: the same flight.
    forces = lockstep_positions(procs, watcher, str(scenario), 0, config_file,
                                '--command', 'rotor_forces')
    assert np.max(np.abs(forces - expected)) < 1e-6


@pytest.mark.expensive
def test_realtime_sim_keeps_stepping_and_survives_bad_commands(procs, watcher):
    stamps = []
    watcher.node.create_subscription(
        conv.Odometry, topics.ODOM, lambda m: stamps.append(conv.from_time(m.header.stamp)),
        topics.DEEP)
    bad = watcher.node.create_publisher(conv.JointState, topics.COMMAND, topics.STREAM)
    procs.node('path_node', 'scenario:=3d', 'seed:=0')
    sim = procs.node('sim_node', 'mode:=realtime')
    # Until a first command comes, the episode waits: its first state, re-sent.
    watcher.spin_until(lambda: len(stamps) >= 3, 60, 'the first state, re-sent')
    assert set(stamps) == {0.0}
    hover = conv.forces_to_command(np.full(4, QuadParams().hover_force), conv.to_time(0))

    def flying() -> bool:  # commands (once the sim has matched us): it flies, and then the
        bad.publish(hover)  # failsafe holds it when they stop
        return len(stamps) > 50

    watcher.spin_until(flying, 60, 'realtime odometry')
    bad_action = watcher.node.create_publisher(conv.JointState, topics.ACTION, topics.STREAM)
    for effort in ([1.0, 2.0], [float('nan')] * 4):
        msg = conv.JointState(effort=effort)
        bad.publish(msg)
    # An action of another action space than the sim's config (thesis: rotor forces).
    bad_action.publish(conv.action_to_message(np.zeros(4), 'velocity_command', conv.to_time(0)))
    count = len(stamps)
    watcher.spin_until(lambda: len(stamps) > count + 100, 30, 'odometry after bad commands')
    assert sim.poll() is None  # still up
    steps = np.diff(stamps[-100:])
    assert steps == pytest.approx(np.full(99, 0.01))  # one sim step per message, no gaps
    sim.send_signal(2)
    sim.wait(20)
    log = sim.stdout.read()
    assert 'rejected command' in log and 'failsafe' in log
    assert 'rejected action' in log and 'another action space' in log


@pytest.mark.expensive
def test_realtime_sim_flies_the_held_action_between_decisions(tmp_path, procs, watcher):
    # The policy node sends an action every 50 steps (0.5 s); between them the sim flies it
    # through the velocity loops. Were an action stale after the command timeout alone
    # (0.1 s), four steps in five would be failsafe steps; were it not held, it would hover.
    # A loaded machine may stall a node now and then: only a stall beyond the action's 0.6 s
    # costs failsafe steps.
    config_file = tmp_path / 'sim.yaml'
    config_file.write_text('action: velocity_command\ndecision_interval: 50\n'
                           'episode: {max_steps: 1000}\n')
    statuses = []
    watcher.node.create_subscription(
        conv.DiagnosticStatus, topics.STATUS,
        lambda m: statuses.append(conv.status_values(m)), topics.DEEP)
    twin = procs.start([sys.executable, '-m', 'quad_sim.ros.twin', '--scenario', '3d',
                        '--controller', 'baseline', '--mode', 'realtime', '--config',
                        str(config_file), '--timeout', '60'])
    watcher.spin_until(lambda: twin.poll() is not None, 80, 'the twin to finish')
    assert twin.returncode == 0, twin.stdout.read()
    log = twin.stdout.read()
    assert 'velocity_command actions on cmd/action' in log
    # The policy's answer to the episode's final state comes after the end: not a warning.
    # (A stall beyond the action's 0.6 s may make an answer stale before it, and warn.)
    end = log.index('[sim_node]: episode 0 ended')
    assert 'ignored a command' not in log[end:]
    last = [s for s in statuses if int(s['step']) > 500]
    assert len(last) > 400 and last[-1]['end_reason'] == 'time_limit'
    # Nothing flew before the vehicle side answered: no failsafe step at the start (there
    # were 48 and more while the policy node started)...
    # (This node may match the sim a little after its first steps: the first it sees.)
    early = [s for s in statuses if 0 < int(s['step']) <= 200]
    assert early and int(early[0]['missed_commands']) == 0
    # ...and only a stall beyond the action's 0.6 s costs any after it.
    assert int(last[-1]['missed_commands']) - int(last[0]['missed_commands']) < 100
    assert float(last[-1]['progress']) > 0.05  # it flew along the path meanwhile
    # The final status carries what DDS and the vehicle side took from state to command.
    median, p99 = (float(last[-1][k]) for k in ('latency_median_ms', 'latency_p99_ms'))
    assert 0.0 < median <= p99 < 1000.0


@pytest.mark.expensive
def test_bad_parameter_is_a_clear_error_at_start(procs):
    sim = procs.node('sim_node', 'mode:=warp')
    assert sim.wait(60) == 2
    assert "mode must be one of ('lockstep', 'realtime')" in sim.stdout.read()
    path = procs.node('path_node', 'scenario:=4d')
    assert path.wait(60) == 2
    assert 'unknown scenario' in path.stdout.read()
    policy = procs.node('policy_node', 'torch_threads:=0')
    assert policy.wait(60) == 2
    assert 'torch_threads must be > 0, got 0' in policy.stdout.read()
    # Every value is checked against its type and rule, and the error names the parameter.
    for node, args, message in (
            ('policy_node', ['report_every:=0'], 'report_every must be > 0, got 0'),
            ('path_node', ['seed:=abc'], "seed must be an integer, got 'abc'"),
            ('path_node', ['seed:=-5'], 'seed must be >= 0, got -5'),
            ('sim_node', ['odom_subscribers:=-3'], 'odom_subscribers must be >= 0'),
            ('sim_node', ['odom_subscriberz:=3'], 'sim_node has no parameter odom_subscriberz')):
        proc = procs.node(node, *args)
        assert proc.wait(60) == 2, (node, args)
        assert message in proc.stdout.read(), (node, args)
    sim = procs.node('sim_node', 'busy_poll:=-0.001')
    assert sim.wait(60) == 2
    assert 'busy_poll must be >= 0, got -0.001' in sim.stdout.read()


@pytest.mark.expensive
def test_policy_node_rejects_malformed_messages_and_keeps_answering(procs, watcher,
                                                                    tiny_policy):
    import numpy as np

    from quad_sim.core.world import lidar
    from quad_sim.core.world.dynamics import QuadState

    commands = []
    watcher.node.create_subscription(conv.JointState, topics.COMMAND, commands.append,
                                     topics.DEEP)
    path = watcher.node.create_publisher(conv.Path, topics.PATH, topics.LATCHED)
    odom = watcher.node.create_publisher(conv.Odometry, topics.ODOM, topics.STREAM)
    scan = watcher.node.create_publisher(conv.PointCloud2, topics.SCAN, topics.STREAM)
    path.publish(conv.waypoints_to_path(np.array([[0.0, 0, 0], [50, 0, 0], [100, 0, 0]]),
                                        conv.to_time(0)))
    policy = procs.node('policy_node', f'controller:={tiny_policy}')  # it reads the scan
    watcher.spin_until(lambda: odom.get_subscription_count() and scan.get_subscription_count(),
                       60, 'the policy node')
    cfg = lidar.LidarConfig()
    stamp = conv.to_time(0.0)
    good_odom = conv.state_to_odometry(QuadState.at_rest(np.zeros((1, 3))).x[0], stamp)
    good_scan = conv.scan_to_cloud(np.full((15, 15), 25.0, np.float32), cfg.directions,
                                   np.zeros(3), 25.0, stamp)
    bad_odom = conv.state_to_odometry(QuadState.at_rest(np.zeros((1, 3))).x[0], stamp)
    bad_odom.pose.pose.position.z = float('nan')
    bad_scan = conv.scan_to_cloud(np.full((15, 15), 25.0, np.float32), cfg.directions,
                                  np.zeros(3), 25.0, stamp)
    bad_scan.data = bytes(bad_scan.data)[:100]

    def send():
        for msg in (bad_odom, bad_scan, good_odom, good_scan):
            (odom if isinstance(msg, conv.Odometry) else scan).publish(msg)
        return bool(commands)

    # Re-send until answered: the first ones may go out before the node has matched us.
    watcher.spin_until(send, 60, 'a command for a good state')
    assert conv.command_to_forces(commands[0]).shape == (4,)
    assert policy.poll() is None
    policy.send_signal(2)
    policy.wait(20)
    log = policy.stdout.read()
    assert 'rejected odometry' in log and 'rejected scan' in log


@pytest.mark.parametrize('command, answered', [('rotor_forces', list(range(12))),
                                               ('action', [0, 10])])
def test_policy_node_decides_a_step_once_when_its_state_comes_again(tiny_policy, command,
                                                                    answered):
    # In lockstep the sim re-sends a state every 0.5 s, also while its first copy is being
    # answered; the LIDAR node scans the copy too, and that late scan must not decide the
    # step again once the next state has come (the node would fly another held action).
    # Rotor forces answer every state; actions only the decisions' (every 10 steps).
    from quad_sim.core.world import lidar
    from quad_sim.core.world.dynamics import QuadState
    from quad_sim.ros import wire
    from quad_sim.ros.policy_node import PolicyNode

    with nodes_in_process('-p', f'controller:={tiny_policy}', '-p', f'command:={command}'):
        node = PolicyNode()
        space = node.config.action
        sent = []
        node.pub.publish = lambda data: sent.append(node.clock.tick(
            (wire.read_command(data) if command == 'rotor_forces'
             else wire.read_action(data, space))[0]))
        node._on_path(conv.waypoints_to_path(np.array([[0.0, 0, 0], [50, 0, 0], [100, 0, 0]]),
                                             conv.to_time(0)))
        x = QuadState.at_rest(np.zeros((1, 3))).x[0]
        cfg = node.config.lidar
        ranges = np.full((15, 15), 25.0)
        ranges[7, 7] = 9.0  # a sphere ahead
        dirs = lidar.ray_directions(np.zeros(1), np.zeros(1), cfg)[0]

        def odom(tick):
            node._on_odom(wire.odometry(x, conv.stamp_key(conv.to_time(tick * 0.01))))

        def scan(tick):
            node._on_scan(node.codec.cloud(ranges, dirs, x[:3], cfg.max_range,
                                           conv.stamp_key(conv.to_time(tick * 0.01))))

        for tick in range(11):
            odom(tick)
            if tick % 10 == 0:
                scan(tick)
        decided = node.action.copy()
        odom(10)  # the re-sent copy of step 10...
        odom(11)  # ...the sim has its command and moves on...
        scan(10)  # ...and the copy's scan comes late
        assert sent == answered
        assert np.array_equal(node.action, decided)
        # In realtime a decision's scan may come after the next state: the decision is made
        # then (it was dropped before, and the sim flew a stale action into its failsafe).
        for tick in range(12, 21):
            odom(tick)
        odom(21)
        scan(20)
        # (Rotor forces: state 21 is flown on the held action until the decision comes.)
        late = list(range(12, 20)) + [21, 20] if command == 'rotor_forces' else [20]
        assert sent == answered + late
        assert node.decided == conv.stamp_key(conv.to_time(0.2))
        node.destroy_node()


def test_policy_node_refuses_a_config_that_changes_what_its_actions_mean(tmp_path,
                                                                         tiny_policy):
    from quad_sim.core.vehicle.actions import VelocityCommand
    from quad_sim.ros.policy_node import PolicyNode

    trained = load_controller(tiny_policy)[1]
    assert trained.action == 'velocity_command'
    config_file = tmp_path / 'sim.yaml'
    for change, field in ((dict(velocity_command=VelocityCommand(lookahead=20.0)),
                           'velocity_command'),
                          (dict(course_blend_speed=0.0), 'course_blend_speed')):
        config_file.write_text(yaml.safe_dump(to_mapping(dataclasses.replace(trained,
                                                                             **change))))
        with nodes_in_process('-p', f'controller:={tiny_policy}',
                              '-p', f'config:={config_file}'):
            with pytest.raises(ValueError, match=f'was trained with {field}'):
                PolicyNode()


def test_lidar_node_scans_the_decisions_and_any_state_sent_again(tmp_path, procs, watcher):
    from quad_sim.core.world.dynamics import QuadState

    config_file = tmp_path / 'sim.yaml'
    config_file.write_text('decision_interval: 10\n')
    scans = []
    watcher.node.create_subscription(
        conv.PointCloud2, topics.SCAN,
        lambda m: scans.append(round(conv.from_time(m.header.stamp) / 0.01)), topics.DEEP)
    obstacles = watcher.node.create_publisher(conv.MarkerArray, topics.OBSTACLES,
                                              topics.LATCHED)
    obstacles.publish(conv.spheres_to_markers(np.array([[20.0, 0, 0]]), np.array([2.0]),
                                              conv.to_time(0)))
    odom = watcher.node.create_publisher(conv.Odometry, topics.GROUND_TRUTH, topics.STREAM)
    procs.node('lidar_node', f'config:={config_file}')
    x = QuadState.at_rest(np.zeros((1, 3))).x[0]

    def send(tick):
        odom.publish(conv.state_to_odometry(x, conv.to_time(tick * 0.01)))

    # Step 0 until its scan comes back: then the node has the obstacles and has matched us.
    watcher.spin_until(lambda: send(0) or scans, 60, 'the scan of step 0')
    scans.clear()
    for tick in (1, 2, 2, 9, 10):
        send(tick)
    watcher.spin_until(lambda: 10 in scans, 30, 'the scan of step 10')
    # Step 2 as it came again; 1 and 9 are no decision (scans of step 0 still in flight
    # when the list was cleared come first).
    assert [t for t in scans if t] == [2, 10]


def test_missing_policy_stops_the_twin_before_any_node_starts(procs):
    twin = procs.start([sys.executable, '-m', 'quad_sim.ros.twin', '--scenario', '3d',
                        '--controller', '/nonexistent/model.zip', '--timeout', '100'])
    out, _ = twin.communicate(timeout=150)
    assert twin.returncode == 2
    assert 'policy file not found: /nonexistent/model.zip' in out
    assert 'exited with code' not in out  # none was started


@pytest.mark.expensive
def test_a_node_that_dies_stops_the_twin_naming_the_node(procs, tmp_path):
    twin = procs.start([sys.executable, '-m', 'quad_sim.ros.twin', '--scenario', '3d',
                        '--controller', 'baseline', '--config', str(tmp_path / 'missing.yaml'),
                        '--timeout', '100'])
    out, _ = twin.communicate(timeout=150)
    assert twin.returncode == 1
    assert 'missing.yaml' in out
    assert re.search(r'(sim|lidar|policy)_node exited with code 2', out)


def test_params_template_names_only_parameters_the_nodes_declare(tmp_path):
    # rclpy ignores a parameter file's undeclared names: a typo in the template would
    # silently leave the default in force.
    from quad_sim.ros.lidar_node import LidarNode
    from quad_sim.ros.path_node import PathNode
    from quad_sim.ros.policy_node import PolicyNode
    from quad_sim.ros.recorder_node import RecorderNode
    from quad_sim.ros.sim_node import SimNode
    from quad_sim.ros.viewer_node import ViewerNode

    template = yaml.safe_load(
        (Path(__file__).parents[1] / 'ros_ws/src/quad_sim/config/twin.yaml').read_text())
    with nodes_in_process('-p', f'recorder_node:output:={tmp_path / "bag"}',
                          '-p', 'viewer_node:port:=0'):
        nodes = {n.get_name(): n for n in (SimNode(), LidarNode(), PolicyNode(), PathNode(),
                                           RecorderNode(), ViewerNode())}
        assert set(template) == set(nodes)
        for name, section in template.items():
            declared = set(nodes[name]._parameters)
            assert set(section['ros__parameters']) <= declared, name
        for node in nodes.values():
            close = getattr(node, 'close', None)
            if close is not None:
                close()
            node.destroy_node()


def test_an_integer_is_taken_for_a_float_parameter_and_help_lists_the_parameters():
    from quad_sim.ros.sim_node import SimNode

    with nodes_in_process('-p', 'command_timeout:=1', '-p', 'resend_period:=2'):
        node = SimNode()
        assert node.command_timeout == 1.0 and isinstance(node.command_timeout, float)
        assert node.resend_period == 2.0
        node.destroy_node()
    # --help lists every parameter with its type, default and rule, and starts no node.
    run = subprocess.run([sys.executable, '-m', 'quad_sim.ros.sim_node', '--help'],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0
    assert 'command_timeout (float, default 0.1; > 0)' in run.stdout
    assert set(SimNode.PARAMETERS) <= set(re.findall(r'^  (\w+) \(', run.stdout, re.M))


def test_sim_node_rejects_a_layout_the_core_refuses_and_waits_for_a_good_one():
    from quad_sim.ros.sim_node import SimNode

    good = np.array([[0.0, 0, 0], [50, 0, 0], [100, 0, 0]])
    with nodes_in_process():
        node = SimNode()
        errors = []
        node.get_logger().error = lambda text, **_: errors.append(text)
        for waypoints, stamp in ((good[[0, 1, 1, 2]], 0), (good * 1e300, 1), (good, 2)):
            t = conv.to_time(stamp)
            node._on_path(conv.waypoints_to_path(waypoints, t))
            node._on_obstacles(conv.spheres_to_markers(np.zeros((0, 3)), np.zeros(0), t))
            start = conv.start_to_pose(np.zeros(3), 0.0, t)
            if stamp == 1:
                start.pose.orientation.w = 0.0  # and a quaternion of norm 0
            node._on_start(start)
            assert node.running == (stamp == 2), stamp
        assert any('coincide' in e for e in errors) and any('beyond' in e for e in errors)
        assert any('unit quaternion' in e for e in errors)
        node.destroy_node()


def test_policy_node_keeps_a_bounded_window_of_latencies():
    from quad_sim.ros.policy_node import LATENCY_WINDOW
    from quad_sim.ros.policy_node import PolicyNode

    with nodes_in_process('-p', 'controller:=baseline'):
        node = PolicyNode()
        nav = np.zeros((1, 17), np.float32)
        for _ in range(LATENCY_WINDOW + 50):
            node.decide(nav, None, np.zeros((1, 4), np.float32))
        assert len(node.latency_ms) == LATENCY_WINDOW and node.commands == LATENCY_WINDOW + 50
        node.destroy_node()


@pytest.mark.expensive
def test_no_node_outlives_a_killed_twin(tmp_path, procs, watcher):
    config_file = tmp_path / 'sim.yaml'  # every node's argv names it
    config_file.write_text('episode: {max_steps: 100000, min_total: null}\n')
    statuses = []
    watcher.node.create_subscription(conv.DiagnosticStatus, topics.STATUS, statuses.append,
                                     topics.DEEP)
    twin = procs.start([sys.executable, '-m', 'quad_sim.ros.twin', '--scenario', '3d',
                        '--controller', 'baseline', '--config', str(config_file),
                        '--timeout', '200'])
    watcher.spin_until(lambda: len(statuses) > 10, 120, 'the twin to fly')
    os.kill(twin.pid, signal.SIGKILL)  # the twin alone, not its nodes' process groups
    twin.wait(30)

    def nodes_left() -> str:
        return subprocess.run(['pgrep', '-af', str(config_file)], capture_output=True,
                              text=True).stdout

    end = time.monotonic() + 60
    while nodes_left() and time.monotonic() < end:
        time.sleep(0.2)  # polling the process table, not waiting on an event: there is none
    assert not nodes_left(), f'outlived the twin: {nodes_left()}'
