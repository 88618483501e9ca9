"""The flight controller: the held action, the latency queue, the loops' state, and the
simulator, the env and the nodes flying through it."""

import dataclasses

import numpy as np
import pytest

from quad_sim.core.config import SimConfig
from quad_sim.core.simulator import BatchSimulator
from quad_sim.core.vehicle.actions import action_to_forces
from quad_sim.core.vehicle.autopilot import AutopilotGains
from quad_sim.core.vehicle.collision_prevention import CollisionPrevention
from quad_sim.core.vehicle.flight_controller import FlightController
from quad_sim.core.vehicle.sensing import Sensing
from quad_sim.core.vehicle.sensing import no_returns
from quad_sim.core.world.disturbances import Disturbances
from quad_sim.core.world.scenarios import get_scenario

CONFIG = SimConfig()


def sensing(n: int, config: SimConfig = CONFIG) -> Sensing:
    """At rest, level, on a straight path: what the thesis's rotor forces ignore."""
    x = np.zeros((n, 13))
    x[:, 3] = 1.0
    return Sensing(x, np.zeros((n, 17)), *no_returns(n, config.lidar))


def test_a_held_action_flies_on_until_the_next_decision():
    ctl = FlightController(2, CONFIG)
    a = np.array([[0.2, -0.1, 0.0, 0.5], [-0.3, 0.3, 0.1, -0.2]])
    first = ctl.act(sensing(2), a)
    assert np.array_equal(first, action_to_forces(a))
    for _ in range(3):
        assert np.array_equal(ctl.act(sensing(2)), first)
    assert ctl.steps.tolist() == [4, 4]
    assert ctl.action.dtype == np.float32 and np.array_equal(ctl.action, a.astype(np.float32))
    # Clipped as the env clips it: observed and flown within [-1, 1].
    ctl.act(sensing(2), np.array([[2.0, 0, 0, 0], [0, -3.0, 0, 0]]))
    assert np.array_equal(ctl.action, [[1, 0, 0, 0], [0, -1, 0, 0]])


def test_decisions_are_due_on_the_grid_of_each_vehicles_episode():
    ctl = FlightController(2, dataclasses.replace(CONFIG, decision_interval=3))
    due = []
    for k in range(7):
        due.append(ctl.due().tolist())
        ctl.act(sensing(2), np.zeros((2, 4)) if ctl.due().any() else None)
        if k == 3:
            ctl.reset([1])  # a new episode on row 1 restarts its grid
    assert due == [[True, True], [False, False], [False, False], [True, True],
                   [False, True], [False, False], [True, False]]


def test_latency_acts_the_action_given_its_steps_before_and_skipped_steps_count():
    # 30 ms at 0.01 s steps: the action given at step k acts from k + 3, the episode's first
    # until then. A step flown by other forces (skip) moves the queue on all the same.
    ctl = FlightController(1, SimConfig(disturbances=Disturbances(latency=0.03)))
    given = [np.full((1, 4), v) for v in (-0.5, -0.2, 0.1, 0.4, 0.7)]
    acting = []
    for a in given:
        acting.append(ctl.act(sensing(1), a))
    ctl.skip()
    acting.append(ctl.act(sensing(1)))
    expected = [given[0], given[0], given[0], given[0], given[1], given[3]]
    for got, want in zip(acting, expected):
        assert np.allclose(got, action_to_forces(want))
    # A new episode starts its queue anew: its first action acts at once.
    ctl.reset([0])
    assert np.allclose(ctl.act(sensing(1), given[2]), action_to_forces(given[2]))


def test_the_velocity_loops_integral_is_the_controllers_and_a_reset_clears_it():
    config = SimConfig(action='velocity_command',
                       autopilot=AutopilotGains(velocity_integral=1.0))
    ctl = FlightController(2, config)
    ctl.act(sensing(2, config), np.array([[1.0, 0, 0, 0], [1.0, 0, 0, 0]]))
    for _ in range(9):
        ctl.act(sensing(2, config))
    # At rest, asked for the band's top speed along x: k_i e dt a step, ten steps.
    speed = config.velocity_command.speed(np.array([1.0]))[0]
    assert ctl.integral[:, 0] == pytest.approx(np.full(2, min(10 * 0.01 * speed, 4.0)))
    ctl.reset([0])
    assert not ctl.integral[0].any() and ctl.integral[1, 0] > 0


def test_a_stage_may_change_the_loops_but_not_the_latency():
    ctl = FlightController(1, SimConfig(action='velocity_command'))
    faster = SimConfig(action='velocity_command', autopilot=AutopilotGains(max_accel=12.0))
    ctl.configure(faster)
    assert ctl.autopilot.gains.max_accel == 12.0
    with pytest.raises(ValueError, match='latency cannot change'):
        ctl.configure(SimConfig(disturbances=Disturbances(latency=0.02)))


def test_bad_actions_are_refused_with_the_shape_or_the_rows():
    ctl = FlightController(2, CONFIG)
    with pytest.raises(ValueError, match=r'shape \(2, 4\)'):
        ctl.act(sensing(2), np.zeros((3, 4)))
    with pytest.raises(ValueError, match='NaN or inf for vehicles'):
        ctl.act(sensing(2), np.array([[0, 0, 0, 0], [np.nan, 0, 0, 0]]))
    with pytest.raises(ValueError, match='num_vehicles'):
        FlightController(0, CONFIG)


def test_the_simulator_flies_through_its_flight_controller():
    # The simulator's forces are its flight controller's, handed the simulator's sensing:
    # prevention on, a sphere in the scan, decisions every 5 steps.
    config = SimConfig(action='velocity_command', decision_interval=5,
                       prevention=CollisionPrevention(stop_distance=3.0))
    layout = get_scenario('3d-obstacles').sample(np.random.default_rng(2))
    sim = BatchSimulator(1, config)
    sim.reset([0], [layout])
    own = FlightController(1, config)
    rng = np.random.default_rng(0)
    for _ in range(60):
        action = rng.uniform(-1, 1, (1, 4)) if sim.controller.due()[0] else None
        view = sim.sensing()
        mine = own.act(Sensing(*(f.copy() for f in view)), action)
        assert np.array_equal(sim.forces(action), mine)
        sim.integrate(mine)
        sim.evaluate()
    assert np.array_equal(sim.action, own.action)


def test_a_stage_changes_the_simulators_sections_through_one_call():
    sim = BatchSimulator(1, SimConfig(action='velocity_command'))
    sim.set_sections(prevention=CollisionPrevention(stop_distance=1.0),
                     autopilot=AutopilotGains(max_accel=10.0))
    assert sim.config.prevents_collisions
    assert sim.controller.autopilot.prevention.stop_distance == 1.0
    assert sim.controller.autopilot.gains.max_accel == 10.0
    with pytest.raises(ValueError, match="'action' cannot change while a simulator runs"):
        sim.set_sections(action='rate_command')
    with pytest.raises(ValueError, match='prevention must be a CollisionPrevention'):
        sim.set_sections(prevention={'stop_distance': 1.0})
