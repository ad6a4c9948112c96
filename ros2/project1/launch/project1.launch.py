"""ros2 launch project1 project1.launch.py: the odometry node with the arguments of the ROS 1
launch file (src/project1/launch/project1.launch), as node parameters. launch_ros is not on
PyPI, so this file has not been run here (docs/ros2.md)."""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, Shutdown
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

# argument: (default, the parameter's type)
ARGUMENTS = {
    'initial_x': ('0.0', float),
    'initial_y': ('0.0', float),
    'initial_theta': ('0.0', float),
    # a params file as calibrate writes it, e.g. docs/calibration/params_bag1_bag2.yaml
    'params_file': ('', str),
    'velocity_source': ('ticks', str),
    'odometry_integration_type': ('0', int),
    'publish_tf': ('true', bool),
    'align_to_ground_truth': ('false', bool),
}


def generate_launch_description():
    rviz = LaunchConfiguration('rviz')
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default)
         for name, (default, _) in ARGUMENTS.items()]
        + [DeclareLaunchArgument('rviz', default_value='false'),
           Node(package='project1', executable='odometry_node',
                name='fw_omnidirectional_robot_node', output='screen',
                on_exit=Shutdown(),  # as ROS 1's required="true"
                parameters=[{name: ParameterValue(LaunchConfiguration(name), value_type=kind)
                             for name, (_, kind) in ARGUMENTS.items()}]),
           # rviz2 cannot read the ROS 1 rviz/odometry.rviz: it opens with its defaults
           Node(package='rviz2', executable='rviz2', name='rviz', condition=IfCondition(rviz))])
