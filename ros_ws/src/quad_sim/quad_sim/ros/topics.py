"""The twin's topic and service names, their QoS, and the choices of its modes and commands."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy
from rclpy.qos import HistoryPolicy
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy

# Relative names, so a namespace or remapping moves the whole twin.
ODOM = 'odom'
"""The state estimate (what the vehicle's estimator reports): the vehicle side's."""
GROUND_TRUTH = 'ground_truth'
"""The true state: the world's (the LIDAR, the recorder)."""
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
FOXGLOVE_PORT = 8765
"""The live view's port (Foxglove's own default)."""
