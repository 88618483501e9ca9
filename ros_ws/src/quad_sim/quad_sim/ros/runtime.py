"""What every twin node's process shares: its parameters, the executor loop and the Jazzy
``main()``.

A node states its parameters once, as a table of :class:`Parameter` (its class attribute
``PARAMETERS``), and :func:`declare_parameters` declares, converts and checks them: a bad
value or an unknown parameter is a clear error that names it, and the process exits with
code 2 (:func:`run`). ``--help`` prints the table; :mod:`quad_sim.ros.graph` renders the
parameter template from the same tables.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions

from quad_sim.core.config import SimConfig


@dataclass(frozen=True)
class Parameter:
    """One parameter of a node: its default (whose type is the parameter's; an integer is
    taken for a float), what it is, and the rule its values keep."""

    default: Any
    description: str
    valid: Callable[[Any], bool] | None = None
    """None: any value of the type."""
    rule: str = ''
    """What ``valid`` asks, for the error (e.g. ``'> 0'``)."""


def positive(description: str, default: float) -> Parameter:
    return Parameter(default, description, lambda v: v > 0, '> 0')


def non_negative(description: str, default: float) -> Parameter:
    return Parameter(default, description, lambda v: v >= 0, '>= 0')


def choice(description: str, default: str, choices: tuple[str, ...]) -> Parameter:
    return Parameter(default, description, lambda v: v in choices, f'one of {choices}')


CONFIG = Parameter('', 'SimConfig YAML file, the same file the trainer and the evaluation '
                       "take ('': the thesis's defaults; for the policy node, its policy's "
                       'own flight config)')
"""The ``config`` parameter of every node that simulates, senses or flies."""

PROFILE = Parameter('', "the world's disturbances: 'ideal', 'realistic', 'harsh' or a profile "
                        "YAML file (docs/model.md §13); '': the config's own (a policy's flight "
                        'config: ideal)')
"""The ``profile`` parameter of the nodes that make the world (the sim and the LIDAR)."""

BUSY_POLL = non_negative(
    'lockstep: seconds to poll for the next message without sleeping after each answer (0: '
    'sleep at once); faster, at the cost of a busy core while the loop runs', 0.0)
"""How long a node polls for the next message without sleeping after each answer
(:func:`spin`)."""

_BUILTIN = {'use_sim_time'}
"""Parameters every rclpy node declares itself."""


_KINDS = {int: 'an integer', float: 'a number', str: 'a string', bool: 'true or false',
          list: 'a list of strings'}


def _typed(name: str, value: Any, default: Any) -> Any:
    """``value`` as the type of ``default`` (an integer taken for a float), or ValueError."""
    kind = type(default)
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if kind is list:
        ok = isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value)
    else:
        ok = isinstance(value, kind) and not (kind is int and isinstance(value, bool))
    if not ok:
        raise ValueError(f'parameter {name} must be {_KINDS[kind]}, got {value!r}')
    return list(value) if kind is list else value


def declare_parameters(node: Node, table: dict[str, Parameter]) -> SimpleNamespace:
    """Declare the parameters of ``table`` (read-only, with their descriptions) and return
    their values by name.

    Raises:
        ValueError: a value of the wrong type or outside its rule, or a parameter given that
            the node does not have (names them, and lists the node's parameters).
    """
    values = {}
    for name, p in table.items():
        # Typed here, not by rclpy: a launch file's `1` for a float parameter is fine, and a
        # wrong type is a clear error, not an InvalidParameterTypeException traceback.
        descriptor = ParameterDescriptor(description=p.description, read_only=True,
                                         dynamic_typing=True)
        value = _typed(name, node.declare_parameter(name, p.default, descriptor).value,
                       p.default)
        if p.valid is not None and not p.valid(value):
            raise ValueError(f'parameter {name} must be {p.rule}, got {value!r}')
        values[name] = value
    # rclpy keeps the overrides of undeclared names silently: a typo would go unnoticed.
    unknown = sorted(set(node._parameter_overrides) - set(table) - _BUILTIN)
    if unknown:
        raise ValueError(f'{node.get_name()} has no parameter {", ".join(unknown)}; its '
                         f'parameters: {", ".join(table)}')
    return SimpleNamespace(**values)


def sim_config(file: str, profile: str = '') -> SimConfig:
    """The SimConfig of a ``config`` parameter's value (:data:`CONFIG`), in the world of a
    ``profile`` parameter's (:data:`PROFILE`; '': the config's own)."""
    config = SimConfig.from_yaml(file) if file else SimConfig()
    return config.with_profile(profile) if profile else config


def help_text(name: str, table: dict[str, Parameter]) -> str:
    """The parameters of node ``name``, for ``--help``."""
    lines = [f'usage: ros2 run quad_sim {name} [--ros-args -p NAME:=VALUE ...]', '',
             'parameters:']
    for key, p in table.items():
        rule = f'; {p.rule}' if p.rule else ''
        lines.append(f'  {key} ({type(p.default).__name__}, default {p.default!r}{rule})')
        lines.append(f'      {p.description}')
    return '\n'.join(lines)


def subscribe(node: Node, msg_type: type, topic: str, callback: Callable[[Any], None],
              qos) -> Any:
    """A subscription whose messages are deserialised here, not by rmw: a malformed message
    a peer sends is then a rejected message, logged (throttled). Deserialised by rmw, it
    fails inside the executor's take, and a node's EventsExecutor stopped handling its
    timers and messages there (a sim that stopped stepping under a flood of bad bytes)."""
    def on_data(data: bytes) -> None:
        try:
            message = deserialize_message(data, msg_type)
        except Exception as err:  # noqa: BLE001 (rclpy raises RMWError and others)
            node.get_logger().error(f'rejected {topic}: {err}', throttle_duration_sec=1.0)
            return
        callback(message)

    return node.create_subscription(msg_type, topic, on_data, qos, raw=True)


def spin(node: Node, stop: threading.Event) -> None:
    """Run ``node``'s callbacks with rclpy's EventsExecutor until ``stop`` is set or the
    context shuts down.

    It dispatches from a C++ event queue instead of rebuilding a wait set per callback: the
    lockstep loop, a chain of several messages per step through three processes, runs several
    times faster than with the SingleThreadedExecutor. Its ``spin()`` never dispatches with the
    Jazzy wheels here (it busy-waits and misses even a steady stream), while ``spin_once`` does,
    latched samples that arrived before the node was added included: hence the loop.

    Until the monotonic time ``node.poll_until`` (if the node sets it: ``busy_poll``) it polls
    without sleeping, yielding the core to anything else runnable at each turn. In lockstep
    the next message comes within a millisecond or two, and a thread that sleeps in between
    comes back to cold caches: on this 2-core VM each callback then costs 2-3x the CPU time
    it takes in a loop that does not sleep, and polling sim and policy ran the loop 1.15-1.45x
    faster (scripts/bench_twin.py).
    """
    executor = EventsExecutor(context=node.context)
    executor.add_node(node)
    try:
        while node.context.ok() and not stop.is_set():
            if time.monotonic() < getattr(node, 'poll_until', 0.0):
                executor.spin_once(timeout_sec=0.0)
                os.sched_yield()
            else:
                executor.spin_once(timeout_sec=0.1)
    finally:
        executor.shutdown()


def run(make_node: Callable[[], Node], args: list[str] | None = None) -> int:
    """Spin a node until SIGINT or SIGTERM; a bad parameter is a clear error and exit code 2;
    ``--help`` before any ``--ros-args`` prints the node's parameters (the ``NAME`` and
    ``PARAMETERS`` of ``make_node``, a node class) and exits.

    The signals only ask the loop to stop between callbacks: rclpy's own handlers raise
    KeyboardInterrupt wherever the main thread is, and inside an EventsExecutor callback that
    is logged as a fatal callback error with its traceback.
    """
    argv = sys.argv[1:] if args is None else list(args)
    own = argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
    if '--help' in own or '-h' in own:
        print(help_text(getattr(make_node, 'NAME', 'node'), getattr(make_node, 'PARAMETERS', {})))
        return 0
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    node = None
    try:
        node = make_node()
        spin(node, stop)
    except ExternalShutdownException:
        pass
    except (ValueError, FileNotFoundError) as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    finally:
        if node is not None:
            close = getattr(node, 'close', None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
