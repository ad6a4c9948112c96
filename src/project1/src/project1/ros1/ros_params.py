"""The nodes' parameters through rospy: project1.core.config's checked reads of the parameter
server, and the one way a node refuses to start on a bad one (``construct_node``).
"""

import rospy

from project1.core.config import ConfigError, ParamReader, finite_number, joint_names  # noqa: F401


def reader():
    """A config.ParamReader of the parameter server (private names with a ~)."""
    return ParamReader(rospy.get_param)


def number_param(name, default, minimum=None, positive=False, whole=False):
    return reader().number(name, default, minimum, positive, whole)


def bool_param(name, default):
    return reader().boolean(name, default)


def wheel_names_param():
    """~wheel_names: the joint names of front_left, front_right, rear_left, rear_right."""
    return reader().joint_names()


def robot_params():
    """(RobotGeometry, GroundTruthExtrinsics) from the private params-file keys."""
    return reader().robot()


def construct_node(node_name, node_class, *args):
    """``node_class(*args)``, or one fatal log line and exit status 2 on a ConfigError."""
    try:
        return node_class(*args)
    except ConfigError as error:
        rospy.logfatal('%s: %s', node_name, error)
        raise SystemExit(2)
