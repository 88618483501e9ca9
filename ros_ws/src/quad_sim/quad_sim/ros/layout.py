"""An episode's layout as its parts come: each on a latched topic of its own, all stamped
with the layout's stamp (path_node's), so a node knows a layout whole only when every part it
needs has come with one stamp. The sim node needs the path, the obstacles and the start pose;
the LIDAR node the path and the start pose (they key its noise)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rclpy.node import Node

from quad_sim.ros import conversions as conv


class LayoutParts:
    """The latest valid part of each name, with its stamp.

    Args:
        node: whose logger says what was rejected.
        needed: the parts that make the layout whole, e.g. ``('path', 'start')``.
    """

    def __init__(self, node: Node, needed: tuple[str, ...]) -> None:
        self.node = node
        self.needed = needed
        self.parts: dict[str, tuple[tuple[int, int], Any]] = {}

    def add(self, name: str, msg, parse: Callable[[Any], Any]) -> bool:
        """Take part ``name`` from ``msg`` (``parse`` decodes it); a part that does not decode
        is rejected with a throttled error and leaves the last one in place. Returns whether
        the layout is now whole."""
        try:
            value, stamp = parse(msg), conv.layout_stamp(msg)
        except (conv.MessageError, ValueError) as err:
            self.node.get_logger().error(f'rejected {name}: {err}', throttle_duration_sec=1.0)
            return False
        self.parts[name] = (stamp, value)
        return self.whole()

    def whole(self) -> bool:
        """Whether every needed part has come, all with one stamp."""
        got = [self.parts.get(n) for n in self.needed]
        return all(p is not None for p in got) and len({p[0] for p in got}) == 1

    def __getitem__(self, name: str) -> Any:
        return self.parts[name][1]
