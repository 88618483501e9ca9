"""The twin's graph is described once: the twin, the launch file, the parameter template and
the compose file follow from quad_sim.ros.graph."""

import re
import sys
import types
from pathlib import Path

import pytest
import yaml

from quad_sim.ros import graph

ROOT = Path(__file__).resolve().parents[1]


def test_rendered_files_are_committed_as_rendered():
    assert graph.main(['--root', str(ROOT)]) == 0, (
        'run `python -m quad_sim.ros.graph --write` and commit the result')
    template = yaml.safe_load((ROOT / graph.TEMPLATE).read_text())
    # Every parameter of every node is in the template, as the nodes declare them.
    for name, table in graph._tables().items():
        assert set(table) <= set(template[name]['ros__parameters']), name
    # The policy (odom), the LIDAR (ground truth), each + the recorder.
    sim = template['sim_node']['ros__parameters']
    assert (sim['odom_subscribers'], sim['truth_subscribers']) == (2, 2)
    compose = yaml.safe_load((ROOT / graph.COMPOSE).read_text())
    assert set(compose['services']) == {'recorder', 'path', 'sim', 'lidar', 'policy'}


def test_a_policy_flies_its_flight_config_in_every_node(monkeypatch):
    monkeypatch.chdir(ROOT)  # 'default' is looked up in ./policies
    nodes = {n.executable: n.parameters for n in graph.nodes(graph.Options(controller='default'))}
    flight = str((ROOT / 'policies' / 'default' / 'sim.yaml').resolve())
    assert nodes['sim_node']['config'] == nodes['lidar_node']['config'] == flight
    assert nodes['policy_node']['config'] == flight
    given = graph.nodes(graph.Options(controller='default', config='mine.yaml'))
    assert {n.parameters.get('config') for n in given if n.executable != 'path_node'} == {
        'mine.yaml'}
    # The shipped policy is every entry point's default; the baseline flies any config: none
    # unless given.
    assert graph.Options().controller == 'default'
    assert {n.parameters.get('config') for n in graph.nodes(graph.Options())
            if n.executable != 'path_node'} == {flight}
    assert all('config' not in n.parameters
               for n in graph.nodes(graph.Options(controller='baseline')))
    # Realtime: no busy polling, no sim time; a recorder adds a subscriber to wait for.
    realtime = {n.executable: n.parameters
                for n in graph.nodes(graph.Options(mode='realtime', record='bag'))}
    assert 'busy_poll' not in realtime['sim_node'] and 'busy_poll' not in realtime['policy_node']
    assert realtime['recorder_node'] == {'output': 'bag', 'max_bag_duration': 600.0,
                                         'use_sim_time': False}
    assert realtime['sim_node']['odom_subscribers'] == 2
    assert realtime['sim_node']['truth_subscribers'] == 2
    # use_sim_time: every node, or none, where the user says so.
    for value in (True, False):
        told = graph.nodes(graph.Options(record='bag', use_sim_time=str(value).lower()))
        assert all(n.parameters['use_sim_time'] is value for n in told
                   if n.executable != 'sim_node')
        assert 'use_sim_time' not in next(
            n for n in told if n.executable == 'sim_node').parameters  # it is the clock
    with pytest.raises(ValueError, match='use_sim_time must be one of'):
        graph.Options(use_sim_time='yes')
    with pytest.raises(ValueError, match='needs lockstep'):
        graph.Options(mode='realtime', use_sim_time='true')
    # The world's nodes get its profile.
    windy = {n.executable: n.parameters for n in graph.nodes(graph.Options(profile='harsh'))}
    assert windy['sim_node']['profile'] == windy['lidar_node']['profile'] == 'harsh'
    assert 'profile' not in windy['policy_node']


def test_options_from_launch_arguments_are_typed_and_checked():
    options = graph.Options.from_strings({'seed': '4', 'busy_poll': '0', 'observers': '1'})
    assert (options.seed, options.busy_poll, options.observers) == (4, 0.0, 1)
    with pytest.raises(ValueError, match='bad twin argument'):
        graph.Options.from_strings({'seed': 'abc'})
    with pytest.raises(ValueError, match='mode must be one of'):
        graph.Options(mode='warp')


def test_launch_file_declares_every_argument_with_a_description_and_starts_the_graph(
        monkeypatch):
    # launch and launch_ros are not on PyPI: stand-ins that record what the file builds.
    class Recorded:
        def __init__(self, *args, **kwargs):
            self.args, self.kwargs = args, kwargs

    class LaunchConfiguration:
        def __init__(self, name):
            self.name = name

        def perform(self, context):
            return context[self.name]

    fakes = {'launch': {'LaunchDescription': Recorded},
             'launch.actions': {'DeclareLaunchArgument': Recorded, 'OpaqueFunction': Recorded},
             'launch.substitutions': {'LaunchConfiguration': LaunchConfiguration},
             'launch_ros.actions': {'Node': Recorded}}
    for module, names in fakes.items():
        monkeypatch.setitem(sys.modules, module, types.SimpleNamespace(**names))
    monkeypatch.setitem(sys.modules, 'launch_ros', types.SimpleNamespace())
    code = (ROOT / 'ros_ws/src/quad_sim/launch/twin.launch.py').read_text()
    namespace: dict = {}
    exec(compile(code, 'twin.launch.py', 'exec'), namespace)
    description = namespace['generate_launch_description']()
    *declared, opaque = description.args[0]
    assert [(d.args[0], d.kwargs['default_value']) for d in declared] == [
        (name, graph.text(default)) for name, default, _ in graph.arguments()]
    assert all(d.kwargs['description'] for d in declared)
    # Its usage line names each argument with its default, in the order declared.
    usage = re.findall(r'\[(\w+):=([^\]]*)\]', namespace['__doc__'])
    assert usage == [(name, graph.text(default) or "''") for name, default, _ in
                     graph.arguments()]
    context = {name: graph.text(default) for name, default, _ in graph.arguments()}
    context.update(record='runs/x', mode='realtime')
    started = opaque.kwargs['function'](context)
    expected = graph.nodes(graph.Options(record='runs/x', mode='realtime'))
    assert [(n.kwargs['executable'], n.kwargs['parameters']) for n in started] == [
        (n.executable, [n.parameters]) for n in expected]
