"""The twin's graph, described once: which nodes run, with which parameters.

:func:`nodes` turns the user's :class:`Options` (the ``twin`` executable's flags, the launch
file's arguments) into the nodes to start; ``twin`` starts them as processes, the launch file
as ``launch_ros`` nodes, and the parameter template (``config/twin.yaml``) and the Docker
compose file are rendered from it (``python -m quad_sim.ros.graph --write``; a test checks the
committed files are what it renders).

A trained policy flies its own flight config (the ``sim.yaml`` of its folder): unless
``config`` is given, every node that simulates, senses or flies gets that file, so the sim,
the LIDAR and the policy agree on the action space, the decisions and the sensor.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from dataclasses import dataclass
from dataclasses import field
from pathlib import Path
from typing import Any

from quad_sim.ros import topics

SIM_TIME = ('auto', 'true', 'false')


@dataclass(frozen=True)
class Options:
    """What a user chooses about a twin."""

    scenario: str = field(default='3d-obstacles', metadata={'help': 'scenario name or YAML'})
    seed: int = field(default=0, metadata={'help': 'seed of the first episode'})
    controller: str = field(default='default', metadata={
        'help': "'baseline', a shipped policy's name ('default'), a policy folder or a .zip"})
    mode: str = field(default='lockstep', metadata={
        'help': "'lockstep' (each step waits for its command) or 'realtime' (100 Hz)"})
    config: str = field(default='', metadata={
        'help': "SimConfig YAML for every node (default: the policy's own flight config, the "
                "thesis's for the baseline)"})
    profile: str = field(default='', metadata={
        'help': "the world's disturbances: 'ideal', 'realistic', 'harsh' or a profile YAML "
                "file, for the sim and LIDAR nodes (default: the config's own, ideal for a "
                "policy's flight config)"})
    command: str = field(default='auto', metadata={
        'help': "what the policy node sends: 'action' once per decision (the sim flies it), "
                "'rotor_forces' every step, 'auto' actions unless the policy node flies a "
                'config the sim does not have'})
    record: str = field(default='', metadata={'help': 'record the run to this bag folder'})
    record_split: float = field(default=600.0, metadata={
        'help': 'split the recording into a new file every this many seconds of log time '
                "(0: one file); the recorder holds a file's index until the file closes"})
    busy_poll: float = field(default=0.005, metadata={
        'help': 'lockstep: seconds the sim and policy nodes poll for the next message '
                'without sleeping (0: never)'})
    observers: int = field(default=0, metadata={
        'help': 'lockstep: extra odom subscribers to wait for (monitors, tests)'})
    use_sim_time: str = field(default='auto', metadata={
        'help': "'true': every node on the sim's /clock (lockstep only: realtime has none) "
                "but the sim, which is the clock; 'false': none; 'auto': the recorder in "
                'lockstep (it logs by sim time; the other nodes stamp what they send with '
                'the stamp of the state it answers, and a /clock callback each would slow '
                'the loop)'})
    foxglove: int = field(default=0, metadata={
        'help': 'serve a live Foxglove view on this port of 127.0.0.1 (0: none; the twin '
                "command's bare --foxglove: 8765)"})

    def __post_init__(self) -> None:
        if self.mode not in topics.MODES:
            raise ValueError(f'mode must be one of {topics.MODES}, got {self.mode!r}')
        if self.command not in topics.COMMANDS:
            raise ValueError(f'command must be one of {topics.COMMANDS}, got {self.command!r}')
        if min(self.busy_poll, self.observers, self.seed, self.record_split) < 0:
            raise ValueError('busy_poll, observers, seed and record_split must be >= 0')
        if self.use_sim_time not in SIM_TIME:
            raise ValueError(f'use_sim_time must be one of {SIM_TIME}, got '
                             f'{self.use_sim_time!r}')
        if self.use_sim_time == 'true' and self.mode == 'realtime':
            raise ValueError('use_sim_time true needs lockstep: in realtime nothing publishes '
                             '/clock')
        if not 0 <= self.foxglove <= 65535:
            raise ValueError(f'foxglove must be a port in [0, 65535], got {self.foxglove}')

    @classmethod
    def from_strings(cls, values: dict[str, str]) -> Options:
        """Options from text (launch arguments), each converted to its field's type."""
        kinds = {f.name: type(f.default) for f in dataclasses.fields(cls)}
        try:
            return cls(**{k: kinds[k](v) for k, v in values.items()})
        except (TypeError, ValueError) as err:
            raise ValueError(f'bad twin argument: {err}') from err


def arguments() -> list[tuple[str, Any, str]]:
    """(name, default, description) of every option, for the CLI and the launch file."""
    return [(f.name, f.default, f.metadata['help']) for f in dataclasses.fields(Options)]


@dataclass(frozen=True)
class NodeSpec:
    """One node of the graph: its executable (and node name) and the parameters it is given."""

    executable: str
    parameters: dict[str, Any]


def flight_config(options: Options, root: Path | None = None) -> str:
    """The ``config`` every node gets: the given one, else a policy's flight config (with
    ``root``, a rendered file's: a shipped policy's of ``root``'s own ``policies/``, not an
    installed copy, relative to ``root``, as the Docker image's /ws and a checkout both hold
    ``policies/``)."""
    if options.config:
        return options.config
    from quad_sim.controllers import flight_config_file

    name: str | Path = options.controller
    if root is not None and (root / 'policies' / name).is_dir():
        name = root / 'policies' / name
    file = flight_config_file(name)
    if file is None:
        return ''
    file = file.resolve()
    if root is not None and file.is_relative_to(root.resolve()):
        return str(file.relative_to(root.resolve()))
    return str(file)


def nodes(options: Options, root: Path | None = None) -> list[NodeSpec]:
    """The nodes of a twin, in the order they start (the recorder first, so that it sees
    everything) and stop in reverse, but for the sim, which stops first: nothing flies
    without its vehicle side. (Started before its LIDAR and policy nodes, the sim has matched
    every other subscriber long before they let its lockstep loop run.)"""
    lockstep = options.mode == 'lockstep'
    # Only the recorder reads the clock (its log time); the LIDAR and policy nodes stamp what
    # they send with the stamp of what they answer, and a /clock subscription would cost each
    # of them a callback per step on the lockstep loop's critical path.
    sim_time = {'use_sim_time': lockstep if options.use_sim_time == 'auto'
                else options.use_sim_time == 'true'}
    # The two nodes of every lockstep step poll for its next message instead of sleeping.
    poll = {'busy_poll': options.busy_poll} if lockstep else {}
    config = flight_config(options, root)
    config = {'config': config} if config else {}
    world = {'profile': options.profile} if options.profile else {}
    out = []
    if options.record:
        out.append(NodeSpec('recorder_node', {'output': options.record,
                                              'max_bag_duration': options.record_split,
                                              **sim_time}))
    out += [
        NodeSpec('path_node', {'scenario': options.scenario, 'seed': options.seed}),
        # The policy node (the estimate), the LIDAR node (the truth), and the recorder and any
        # observer, must all see the episode's first state.
        NodeSpec('sim_node', {'mode': options.mode,
                              'odom_subscribers': 1 + bool(options.record) + options.observers,
                              'truth_subscribers': 1 + bool(options.record),
                              **poll, **config, **world}),
        NodeSpec('lidar_node', {**config, **world}),
        NodeSpec('policy_node', {'controller': options.controller, 'command': options.command,
                                 **poll, **config}),
    ]
    if options.foxglove:
        out.append(NodeSpec('viewer_node', {'port': options.foxglove}))
    if options.use_sim_time != 'auto':  # every node but the clock, as the user asked
        out = [n if n.executable == 'sim_node' else
               NodeSpec(n.executable, {**n.parameters, **sim_time}) for n in out]
    return out


def text(value: Any) -> str:
    """A parameter value as ``-p name:=value`` and YAML take it."""
    return str(value).lower() if isinstance(value, bool) else str(value)


# --- rendered files -----------------------------------------------------------------------

TEMPLATE = Path('ros_ws/src/quad_sim/config/twin.yaml')
COMPOSE = Path('docker/compose.yaml')
"""The rendered files, relative to the repository's root."""


def _tables() -> dict[str, dict]:
    from quad_sim.ros.lidar_node import LidarNode
    from quad_sim.ros.path_node import PathNode
    from quad_sim.ros.policy_node import PolicyNode
    from quad_sim.ros.recorder_node import RecorderNode
    from quad_sim.ros.sim_node import SimNode
    from quad_sim.ros.viewer_node import ViewerNode

    return {n.NAME: n.PARAMETERS for n in (RecorderNode, PathNode, SimNode, LidarNode,
                                           PolicyNode, ViewerNode)}


def _yaml_scalar(value: Any) -> str:
    if isinstance(value, str):
        return "''" if value == '' else value
    if isinstance(value, list):
        return '[' + ', '.join(value) + ']'
    return text(value)


def render_template(root: Path) -> str:
    """``config/twin.yaml``: every parameter of every node, at the value the default twin
    gives it (else its default), with its description."""
    lines = ["# Parameters of the twin's nodes, for `--params-file` (ros2 run / ros2 launch).",
             "# Rendered by `python -m quad_sim.ros.graph --write` from the nodes' parameter",
             "# tables and the twin's graph (quad_sim/ros/graph.py): edit those, not this.",
             "# The shipped policy's flight config (config) is relative to the repository (the",
             "# Docker image's /ws): run from there, or give its path."]
    given = {n.executable: n.parameters for n in nodes(Options(record='runs/bag'), root)}
    for name, table in _tables().items():
        lines += [f'{name}:', '  ros__parameters:']
        values = given.get(name, {})
        for key, p in table.items():
            lines.append(f'    # {p.description}')
            lines.append(f'    {key}: {_yaml_scalar(values.get(key, p.default))}')
        if 'use_sim_time' in values:
            lines.append('    # log time from /clock (lockstep)')
            lines.append(f'    use_sim_time: {text(values["use_sim_time"])}')
    return '\n'.join(lines) + '\n'


def render_compose(root: Path) -> str:
    """``docker/compose.yaml``: one container per node of the default twin, recorded."""
    lines = [
        '# One container per node of the twin, talking DDS across containers on a private',
        "# bridge network. Rendered by `python -m quad_sim.ros.graph --write` from the twin's",
        '# graph (quad_sim/ros/graph.py): edit that, not this.',
        '# Build the image first:  docker build -f docker/Dockerfile -t quad-twin .',
        '# Then:                   docker compose -f docker/compose.yaml up',
        "# Bags land in ./runs/compose (the recorder's volume).",
        'x-node: &node',
        '  image: quad-twin',
        '  environment:',
        '    ROS_DOMAIN_ID: "7"',
        "    # Across containers discovery must leave the host's loopback: SUBNET keeps it on",
        '    # the compose network.',
        '    ROS_AUTOMATIC_DISCOVERY_RANGE: SUBNET',
        '  networks: [twin]',
        '',
        'services:',
    ]
    for node in nodes(Options(record='/runs/compose/bag'), root):
        args = ' '.join(f'-p {k}:={text(v)}' for k, v in node.parameters.items())
        lines += [f'  {node.executable.removesuffix("_node")}:', '    <<: *node',
                  f'    command: ros2 run quad_sim {node.executable}'
                  + (f' --ros-args {args}' if args else '')]
        if node.executable == 'recorder_node':
            lines.append('    volumes: ["../runs:/runs"]')
    return '\n'.join(lines + ['', 'networks:', '  twin: {}']) + '\n'


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description='render the files that follow from the '
                                                 "twin's graph")
    parser.add_argument('--write', action='store_true', help='write them (default: check)')
    parser.add_argument('--root', type=Path, default=Path.cwd(),
                        help='the repository (default: the working directory)')
    args = parser.parse_args(argv)
    stale = []
    for name, rendered in ((TEMPLATE, render_template(args.root)),
                           (COMPOSE, render_compose(args.root))):
        file = args.root / name
        if args.write:
            file.write_text(rendered)
        elif not file.is_file() or file.read_text() != rendered:
            stale.append(str(file))
    if stale:
        print(f'out of date (run with --write): {", ".join(stale)}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
