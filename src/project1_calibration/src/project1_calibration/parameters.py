"""calibration_node's parameters, each defined once (``CALIBRATION_NODE_PARAMETERS``, in the
form of project1.core.parameters), and ``CalibrationNodeConfig``, the checked values read
through any ``get_param(name, default)`` (no rospy).

A refusal is a ``ConfigError`` naming the parameter, ``~min_rpm must be a finite positive
number, got -5``; the node turns it into one fatal line and exit status 2.
"""

import os
from dataclasses import dataclass

from project1.core.config import robot
from project1.core.frames import GroundTruthExtrinsics
from project1.core.kinematics import RobotGeometry
from project1.core.parameters import (
    ROBOT_PARAMETERS,
    WHEEL_NAMES,
    ConfigError,
    Parameter,
    defaults,
    read_parameters,
    validate,
)

DEFAULT_OUTPUT = 'project1_calibration.yaml'


def writable_output(name, value):
    """``value`` as an absolute path (``~`` expanded) if a file can be written there: an
    existing writable file, or a new one in an existing writable directory; else ConfigError
    naming ``name``. Checked at start-up, not first found out when the estimates are saved."""
    if not isinstance(value, str) or not value.strip():
        raise ConfigError('%s must be a file path, got %r' % (name, value))
    path = os.path.abspath(os.path.expanduser(value))
    directory = os.path.dirname(path)
    if os.path.isdir(path):
        problem = 'a file path, not a directory'
    elif os.path.exists(path):
        problem = None if os.access(path, os.W_OK) else 'a writable file'
    elif not os.path.isdir(directory):
        problem = 'a file in an existing directory'
    elif not os.access(directory, os.W_OK | os.X_OK):
        problem = 'a file in a writable directory'
    else:
        problem = None
    if problem:
        raise ConfigError('%s must be %s, got %r' % (name, problem, value))
    return path


def _seconds(name, default, description, **options):
    return Parameter(name, 'double', default, description, 's', **options)


# Checked in this order; ~output last (the only check that looks at the file system).
CALIBRATION_NODE_PARAMETERS = validate(ROBOT_PARAMETERS + (
    _seconds('~min_interval', 0.1, 'a step spans at least this', positive=True),
    _seconds('~max_interval', 0.5, 'a longer gap between pairs is a dropout: the step is '
             'rejected, the baseline reset', positive=True, exceeds='~min_interval'),
    Parameter('~min_speed', 'double', 0.03, 'a step slower than this says nothing of r',
              'm/s', positive=True),
    Parameter('~min_turn_rate', 'double', 0.1, 'a step turning slower than this says '
              'nothing of l+w', 'rad/s', positive=True),
    Parameter('~min_rpm', 'double', 100.0, 'a step with wheels slower than this says nothing '
              'of N', 'rad/min', positive=True),
    WHEEL_NAMES,
    _seconds('~slop', 0.01, "ApproximateTime's largest stamp difference within a pair",
             minimum=0),
    Parameter('~queue_size', 'integer', 100, 'messages per topic ApproximateTime keeps for '
              'pairing', 'messages', minimum=1),
    _seconds('~print_period', 2.0, 'wall-clock time between logged estimates', positive=True),
    Parameter('~output', 'string', DEFAULT_OUTPUT,
              'where the estimates are written, at shutdown and on `~save`: `~` expanded, '
              "relative to the node's working directory (roslaunch's is ROS_HOME, `~/.ros`; "
              "the launch file's `output` arg is `$(env HOME)/.ros/project1_calibration.yaml`)",
              check=writable_output,
              must_be='a writable file, or a new one in an existing writable directory '
                      '(checked at start-up)'),
))

_DEFAULT = defaults(CALIBRATION_NODE_PARAMETERS)


@dataclass(frozen=True)
class CalibrationNodeConfig:
    """Everything calibration_node is configured with, checked; the defaults are the
    definitions' (``output`` as given: from_params makes it absolute)."""

    nominal: RobotGeometry = RobotGeometry()
    extrinsics: GroundTruthExtrinsics = GroundTruthExtrinsics()
    wheel_names: tuple = _DEFAULT['~wheel_names']
    min_interval: float = _DEFAULT['~min_interval']
    max_interval: float = _DEFAULT['~max_interval']
    min_speed: float = _DEFAULT['~min_speed']
    min_turn_rate: float = _DEFAULT['~min_turn_rate']
    min_rpm: float = _DEFAULT['~min_rpm']
    slop: float = _DEFAULT['~slop']
    queue_size: int = _DEFAULT['~queue_size']
    print_period: float = _DEFAULT['~print_period']
    output: str = _DEFAULT['~output']

    LIMITS = ('min_interval', 'max_interval', 'min_speed', 'min_turn_rate', 'min_rpm')

    @classmethod
    def from_params(cls, get_param):
        """The configuration from ``get_param(name, default)``, every parameter of
        CALIBRATION_NODE_PARAMETERS read and checked; ConfigError naming the first bad one."""
        values = read_parameters(CALIBRATION_NODE_PARAMETERS, get_param)
        nominal, extrinsics = robot(values)
        names = ('wheel_names', 'slop', 'queue_size', 'print_period', 'output') + cls.LIMITS
        return cls(nominal=nominal, extrinsics=extrinsics,
                   **{name: values['~' + name] for name in names})

    def limits(self):
        """The running calibration's step limits, as RunningCalibration takes them."""
        return {name: getattr(self, name) for name in self.LIMITS}
