"""The ROS 2 launch file (ros2/project1/launch/project1.launch.py) takes the ROS 1 launch
file's arguments with the same defaults, and passes each but rviz to the node as the
parameter of its name. launch and launch_ros are not on PyPI: the file is read, not run."""

import ast
import xml.etree.ElementTree as ElementTree

from project1.core.parameters import ODOMETRY_NODE_PARAMETERS
from testsupport.course_bags import REPO_ROOT

ROS1 = REPO_ROOT / 'src' / 'project1' / 'launch' / 'project1.launch'
ROS2 = REPO_ROOT / 'ros2' / 'project1' / 'launch' / 'project1.launch.py'


def ros2_arguments():
    """{argument: default} of the launch file's ARGUMENTS, and rviz's."""
    tree = ast.parse(ROS2.read_text())
    [table] = [node.value for node in tree.body if isinstance(node, ast.Assign)
               and node.targets[0].id == 'ARGUMENTS']
    arguments = {key.value: value.elts[0].value
                 for key, value in zip(table.keys, table.values)}
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, 'id', '') == 'DeclareLaunchArgument' \
                and node.args and isinstance(node.args[0], ast.Constant):
            arguments[node.args[0].value] = node.keywords[0].value.value
    return arguments


def test_the_ros1_launch_files_arguments():
    ros1 = {arg.get('name'): arg.get('default')
            for arg in ElementTree.parse(str(ROS1)).getroot().iter('arg')}
    assert ros2_arguments() == ros1


def test_each_argument_is_a_parameter_of_the_node():
    names = {p.ros2_name for p in ODOMETRY_NODE_PARAMETERS} | {'params_file'}
    assert set(ros2_arguments()) - names == {'rviz'}
