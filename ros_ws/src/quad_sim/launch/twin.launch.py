"""ros2 launch quad_sim twin.launch.py [scenario:=3d-obstacles] [seed:=0] [controller:=default]
[mode:=lockstep] [config:=''] [profile:=''] [command:=auto] [record:=''] [record_split:=600.0]
[busy_poll:=0.005] [observers:=0] [use_sim_time:=auto] [foxglove:=0]

The twin's graph (quad_sim.ros.graph, the same nodes and parameters as the `twin` executable)
for a real ROS 2 install: `ros2 launch quad_sim twin.launch.py --show-args` describes each
argument. Parameters can also come from `--params-file` with share/quad_sim/config/twin.yaml
as a template.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.actions import OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from quad_sim.ros import graph


def _nodes(context):
    values = {name: LaunchConfiguration(name).perform(context)
              for name, _, _ in graph.arguments()}
    return [Node(package='quad_sim', executable=n.executable, name=n.executable,
                 parameters=[n.parameters], output='screen')
            for n in graph.nodes(graph.Options.from_strings(values))]


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        *(DeclareLaunchArgument(name, default_value=graph.text(default),
                                description=description)
          for name, default, description in graph.arguments()),
        OpaqueFunction(function=_nodes),
    ])
