"""The nodes' ROS parameters, read through rospy and checked (one place for every node).

A bad value raises ``ConfigError`` naming the parameter; ``construct_node`` turns it into
one fatal log line and exit status 2 instead of a traceback. The checks themselves
(``finite_number``, ``joint_names``) are plain functions of a value, testable without a
master.
"""

import math

import rospy

from .kinematics import WHEELS
from .params_file import GEOMETRY_KEYS, ParamsFileError, parse_params


class ConfigError(ValueError):
    """A parameter a node cannot start with."""


def finite_number(name, value):
    """``value`` as a float: ConfigError unless it is a finite int or float (not a bool)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError('%s must be a finite number, got %r' % (name, value))
    return float(value)


def joint_names(name, value):
    """``value`` as a list of four distinct joint names (strings), else ConfigError."""
    if not (isinstance(value, list) and all(isinstance(item, str) for item in value)
            and len(set(value)) == len(value) == 4):
        raise ConfigError('%s must be a list of four distinct joint names (of %s, in that '
                          'order), got %r' % (name, ', '.join(WHEELS), value))
    return value


def number_param(name, default):
    """The parameter ``name`` (private with a ~), which must be a finite number."""
    return finite_number(name, rospy.get_param(name, default))


def wheel_names_param():
    """~wheel_names: the joint names of front_left, front_right, rear_left, rear_right."""
    return joint_names('~wheel_names', rospy.get_param('~wheel_names', list(WHEELS)))


def robot_params():
    """(RobotGeometry, GroundTruthExtrinsics) from the private parameters in the params-file
    keys (wheel_radius, ..., ground_truth/...), nominal values for those not set."""
    private = rospy.get_param('~', {})
    params = {key: private[key] for key in GEOMETRY_KEYS + ('ground_truth',) if key in private}
    try:
        return parse_params(params, source='parameters')
    except ParamsFileError as error:
        raise ConfigError(str(error))


def construct_node(node_name, node_class):
    """``node_class()``, or a fatal log line and exit status 2 on a ConfigError."""
    try:
        return node_class()
    except ConfigError as error:
        rospy.logfatal('%s: invalid parameter: %s', node_name, error)
        raise SystemExit(2)
