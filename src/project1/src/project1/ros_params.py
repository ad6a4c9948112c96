"""The nodes' ROS parameters, read through rospy and checked (one place for every node).

A bad value raises ``ConfigError`` naming the parameter, in one form ("~queue_size must be
a whole number of at least 1, got 2.5"); ``construct_node`` turns it into one fatal log line
and exit status 2 instead of a traceback. The checks themselves (``finite_number``,
``joint_names``) are plain functions of a value, testable without a master.
"""

import math

import rospy

from .kinematics import WHEELS
from .params_file import GEOMETRY_KEYS, ParamsFileError, parse_params


class ConfigError(ValueError):
    """A parameter a node cannot start with."""


def finite_number(name, value, minimum=None, positive=False, whole=False):
    """``value`` as a float (an int when ``whole``): ConfigError unless it is a finite int or
    float (not a bool), and also positive, at least ``minimum``, a whole number, as asked."""
    accepted = (not isinstance(value, bool) and isinstance(value, (int, float))
                and math.isfinite(value) and (not positive or value > 0)
                and (minimum is None or value >= minimum)
                and (not whole or value == int(value)))
    if not accepted:
        words = ['a'] + ([] if whole else ['finite']) + (['positive'] if positive else []) + \
            ['whole number' if whole else 'number'] + \
            ([] if minimum is None else ['of at least %g' % minimum])
        raise ConfigError('%s must be %s, got %r' % (name, ' '.join(words), value))
    return int(value) if whole else float(value)


def joint_names(name, value):
    """``value`` if it is a list of joint names (strings), else ConfigError; that there are
    four distinct ones is odometry.WheelReader's check, whose ValueError the nodes turn into
    a ConfigError too."""
    if not (isinstance(value, list) and all(isinstance(item, str) for item in value)):
        raise ConfigError('%s must be a list of joint names (strings), got %r' % (name, value))
    return value


def number_param(name, default, minimum=None, positive=False, whole=False):
    """The parameter ``name`` (private with a ~): a finite number, and positive, at least
    ``minimum``, whole (then an int), as asked (``finite_number``)."""
    return finite_number(name, rospy.get_param(name, default), minimum, positive, whole)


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
