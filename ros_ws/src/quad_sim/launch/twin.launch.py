"""ros2 launch quad_sim twin.launch.py [scenario:=3d-obstacles] [seed:=0] [controller:=baseline]
[mode:=lockstep] [config:=''] [record:=''] [busy_poll:=0.005] [command:=auto]

The same graph as the `twin` executable, for a real ROS 2 install (launch is not on PyPI, so
`twin` supervises the nodes where launch is missing). Parameters can also come from
`--params-file` with share/quad_sim/config/twin.yaml as a template.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch.substitutions import PythonExpression
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    arg = LaunchConfiguration
    lockstep = PythonExpression(["'", arg('mode'), "' == 'lockstep'"])
    recording = PythonExpression(["'", arg('record'), "' != ''"])
    common = {'config': arg('config')}
    # As the twin executable: in lockstep, sim and policy poll for their next message.
    poll = {'busy_poll': PythonExpression([arg('busy_poll'), ' if ', lockstep, ' else 0.0'])}
    return LaunchDescription([
        DeclareLaunchArgument('scenario', default_value='3d-obstacles'),
        DeclareLaunchArgument('seed', default_value='0'),
        DeclareLaunchArgument('controller', default_value='baseline'),
        DeclareLaunchArgument('mode', default_value='lockstep'),
        DeclareLaunchArgument('config', default_value=''),
        DeclareLaunchArgument('record', default_value=''),
        DeclareLaunchArgument('busy_poll', default_value='0.005'),
        DeclareLaunchArgument('command', default_value='auto'),
        Node(package='quad_sim', executable='recorder_node', condition=IfCondition(recording),
             parameters=[{'output': arg('record'), 'use_sim_time': lockstep}]),
        Node(package='quad_sim', executable='path_node',
             parameters=[{'scenario': arg('scenario'), 'seed': arg('seed')}]),
        Node(package='quad_sim', executable='sim_node',
             parameters=[{**common, **poll, 'mode': arg('mode'),
                          'odom_subscribers': PythonExpression(['2 + int(', recording, ')'])}]),
        Node(package='quad_sim', executable='lidar_node', parameters=[common]),
        Node(package='quad_sim', executable='policy_node',
             parameters=[{**common, **poll, 'controller': arg('controller'),
                          'command': arg('command')}]),
    ])
