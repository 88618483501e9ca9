"""path_node: draws each episode's layout and publishes it, latched.

Episode 0 is drawn from a generator seeded with ``seed``, later episodes (service
``next_episode``) from the same generator, exactly as ``QuadPathColavEnv.reset(seed=seed)``
then plain ``reset()`` calls draw them. Publishes ``path``, ``obstacles`` and ``start_pose``,
all with the same stamp (the episode's identity).
"""

from __future__ import annotations

import sys

import numpy as np
from rclpy.node import Node
from std_srvs.srv import Trigger

from quad_sim.core.world.scenarios import get_scenario
from quad_sim.ros import conversions as conv
from quad_sim.ros import runtime
from quad_sim.ros import topics


class PathNode(Node):
    NAME = 'path_node'
    PARAMETERS = {
        'scenario': runtime.Parameter('3d-obstacles',
                                      'built-in scenario name or scenario YAML file'),
        'seed': runtime.non_negative('seed of the first episode', 0),
    }

    def __init__(self) -> None:
        super().__init__(self.NAME)
        p = runtime.declare_parameters(self, self.PARAMETERS)
        self.spec = get_scenario(p.scenario)
        # default_rng(seed) is the generator Gymnasium's reset(seed=seed) makes.
        self.rng = np.random.default_rng(p.seed)
        self.episode = -1
        self.path_pub = self.create_publisher(conv.Path, topics.PATH, topics.LATCHED)
        self.obstacle_pub = self.create_publisher(conv.MarkerArray, topics.OBSTACLES,
                                                  topics.LATCHED)
        self.start_pub = self.create_publisher(conv.PoseStamped, topics.START, topics.LATCHED)
        self.create_service(Trigger, topics.NEXT_EPISODE, self._next)
        self.publish_next()

    def publish_next(self) -> None:
        layout = self.spec.sample(self.rng)
        self.episode += 1
        # The stamp names the episode; the sim clock of episode e starts well after e - 1's.
        stamp = conv.to_time(float(self.episode))
        self.path_pub.publish(conv.waypoints_to_path(layout.waypoints, stamp))
        self.obstacle_pub.publish(conv.spheres_to_markers(layout.centers, layout.radii, stamp))
        self.start_pub.publish(conv.start_to_pose(layout.start_position, layout.start_yaw,
                                                  stamp))
        self.get_logger().info(
            f'episode {self.episode}: {layout.name}, {len(layout.waypoints)} waypoints, '
            f'{len(layout.radii)} spheres')

    def _next(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.publish_next()
        response.success, response.message = True, f'episode {self.episode}'
        return response


def main(args: list[str] | None = None) -> int:
    return runtime.run(PathNode, args)


if __name__ == '__main__':
    sys.exit(main())
