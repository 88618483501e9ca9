"""What every twin node shares: topic names, QoS, parameters and the Jazzy ``main()``."""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy
from rclpy.qos import HistoryPolicy
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from quad_sim.core.config import SimConfig

# Relative names, so a namespace or remapping moves the whole twin.
ODOM = 'odom'
COMMAND = 'cmd/rotor_forces'
ACTION = 'cmd/action'
SCAN = 'scan'
PATH = 'path'
OBSTACLES = 'obstacles'
START = 'start_pose'
STATUS = 'episode/status'
EPISODE_END = 'episode/end'
RESET = 'reset'
NEXT_EPISODE = 'next_episode'

# The scenario is published once per episode and must reach late joiners (the recorder, a
# node restarted mid-run): reliable, transient local, the latest only.
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     history=HistoryPolicy.KEEP_LAST)
# Episode ends, once each: a supervisor that joins late still learns of the last few.
EVENTS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.TRANSIENT_LOCAL,
                    history=HistoryPolicy.KEEP_LAST)
# Per-step streams are reliable in both modes: in lockstep one lost message stalls the loop,
# and the recorder must see every step; on loopback at 100 Hz reliability costs nothing.
STREAM = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)

# Subscribers that must not lose a message in a burst (recorder, monitors) keep a deep queue:
# a reliable reader with a shallow KEEP_LAST history still drops what it takes too late.
DEEP = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                  durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)

MODES = ('lockstep', 'realtime')
COMMANDS = ('auto', 'action', 'rotor_forces')
"""What the policy node sends (its ``command`` parameter, the twin's ``--command``)."""


def declare(node: Node, name: str, default: Any, description: str, read_only: bool = True):
    """Declare one parameter with a description and return its value."""
    descriptor = ParameterDescriptor(description=description, read_only=read_only)
    return node.declare_parameter(name, default, descriptor).value


def sim_config(node: Node) -> SimConfig:
    """The ``config`` parameter: a SimConfig YAML file ('' = the thesis defaults), the same
    file the trainer takes, so the twin and the training cannot drift apart."""
    file = declare(node, 'config', '', 'SimConfig YAML file (empty: thesis defaults)')
    return SimConfig.from_yaml(file) if file else SimConfig()


def tick(key: tuple[int, int], step_size: float) -> int:
    """The sim step a stamp (sec, nanosec) marks: the sim stamps step k with k x step_size,
    and starts every episode on a multiple of the decision interval, so ``tick % interval == 0``
    marks the decisions (the env's steps 0, N, 2N... of the episode) in every node alike,
    whenever that node joined."""
    return round((key[0] + key[1] * 1e-9) / step_size)


def declare_busy_poll(node: Node) -> float:
    """The ``busy_poll`` parameter (s): how long the node polls for the next message without
    sleeping after each answer (:func:`spin`); 0 = never."""
    seconds = declare(
        node, 'busy_poll', 0.0,
        'lockstep: seconds to poll for the next message without sleeping after each answer '
        '(0: sleep at once); faster, at the cost of a busy core while the loop runs')
    if not seconds >= 0.0:
        raise ValueError(f'parameter busy_poll must be >= 0, got {seconds}')
    return seconds


def check_choice(name: str, value: str, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise ValueError(f'parameter {name} must be one of {choices}, got {value!r}')
    return value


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
    """Spin a node until SIGINT or SIGTERM; a bad parameter is a clear error and exit code 2.

    The signals only ask the loop to stop between callbacks: rclpy's own handlers raise
    KeyboardInterrupt wherever the main thread is, and inside an EventsExecutor callback that
    is logged as a fatal callback error with its traceback.
    """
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
