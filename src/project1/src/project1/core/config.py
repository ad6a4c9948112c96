"""The nodes' parameters as plain values, read through any ``get_param(name, default)`` and
checked in one place (no rospy: tests pass a dict's lookup, the nodes rospy.get_param).

Every refusal is a ``ConfigError`` in one form, naming the parameter as a user sets it:
``~max_dt must be a finite positive number, got -1``. The node turns it into one fatal log
line and exit status 2 (project1.ros1.ros_params.construct_node).
"""

import math
from dataclasses import dataclass

from project1.core.frames import GroundTruthExtrinsics
from project1.core.integration import IntegrationMethod
from project1.core.kinematics import WHEELS, RobotGeometry
from project1.core.odometry import DEFAULT_MAX_DT, DEFAULT_MAX_WHEEL_SPEED, DEFAULT_TIME_JUMP_THRESHOLD, \
    Pose2D, VelocitySource
from project1.core.odometry_noise import NOISE_SECTION, OdometryNoise

# Planar odometry: x, y and yaw are estimated; z, roll and pitch are not (a large variance,
# not 1e308, which breaks filters that invert it).
DEFAULT_POSE_COVARIANCE = (1e-3, 1e-3, 1e6, 1e6, 1e6, 1e-2)
DEFAULT_TWIST_COVARIANCE = (1e-3, 1e-3, 1e6, 1e6, 1e6, 1e-2)
# With a noise model the x, y, yaw variances start here (the odom frame's origin is where
# the odometry starts: known exactly) and grow; z, roll, pitch keep the diagonal's.
DEFAULT_INITIAL_POSE_COVARIANCE = (0.0, 0.0, 0.0)


class ConfigError(ValueError):
    """A parameter a node cannot start with; the text is the one line to show."""


def _refuse(name, what, value):
    raise ConfigError('%s must be %s, got %r' % (name, what, value))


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
        _refuse(name, ' '.join(words), value)
    return int(value) if whole else float(value)


def boolean(name, value):
    """``value`` if it is a bool. A string is refused too: ``_publish_tf:='false'`` is the
    string 'false', which Python would take as true."""
    if not isinstance(value, bool):
        _refuse(name, 'true or false', value)
    return value


def text(name, value):
    """A non-empty string (frame names, topics)."""
    if not isinstance(value, str) or not value.strip():
        _refuse(name, 'a non-empty string', value)
    return value


def joint_names(name, value):
    """Four distinct joint names (strings), those of front_left, front_right, rear_left,
    rear_right in that order."""
    if not (isinstance(value, (list, tuple)) and len(value) == 4
            and all(isinstance(item, str) and item for item in value)
            and len(set(value)) == 4):
        _refuse(name, 'four distinct joint names (of %s, in that order)' % ', '.join(WHEELS),
                value)
    return tuple(value)


def _variances(name, value, count, positive, words):
    try:
        values = tuple(float(v) for v in value)
        accepted = (not isinstance(value, (str, bytes)) and len(values) == count
                    and all(math.isfinite(v) and (v > 0.0 if positive else v >= 0.0)
                            for v in values))
    except (TypeError, ValueError):
        accepted = False
    if not accepted:
        _refuse(name, words, value)
    return values


def covariance_diagonal(name, value):
    """Six finite positive variances (x, y, z, roll, pitch, yaw)."""
    return _variances(name, value, 6, True, 'a list of six finite positive variances')


def initial_covariance_diagonal(name, value):
    """Three finite variances of at least 0: x, y, yaw."""
    return _variances(name, value, 3, False,
                      'a list of three finite variances of at least 0 (x, y, yaw)')


def noise_model(name, value):
    """An OdometryNoise from a mapping with all its terms (None: no model)."""
    if value is None:
        return None
    try:
        return OdometryNoise.from_mapping(value, prefix=name + '/')
    except ValueError as error:
        raise ConfigError(str(error))


def integration_method(name, value):
    try:
        return IntegrationMethod.parse(value)
    except ValueError:
        _refuse(name, ' or '.join('%d (%s)' % (int(m), m.name.lower()) for m in IntegrationMethod)
                + ', by number or name', value)


def velocity_source(name, value):
    try:
        return VelocitySource.parse(value)
    except ValueError:
        _refuse(name, ' or '.join("'%s'" % s.value for s in VelocitySource), value)


class ParamReader:
    """Checked reads of one parameter source: ``get_param(name, default)`` as rospy's."""

    def __init__(self, get_param):
        self.get_param = get_param

    def number(self, name, default, minimum=None, positive=False, whole=False):
        return finite_number(name, self.get_param(name, default), minimum, positive, whole)

    def boolean(self, name, default):
        return boolean(name, self.get_param(name, default))

    def text(self, name, default):
        return text(name, self.get_param(name, default))

    def joint_names(self, name='~wheel_names', default=WHEELS):
        return joint_names(name, self.get_param(name, list(default)))

    def covariance_diagonal(self, name, default):
        return covariance_diagonal(name, self.get_param(name, list(default)))

    def integration_method(self, name, default=0):
        return integration_method(name, self.get_param(name, default))

    def initial_covariance_diagonal(self, name, default):
        return initial_covariance_diagonal(name, self.get_param(name, list(default)))

    def noise_model(self, namespace='~'):
        """The params file's ``odometry_noise`` mapping as an OdometryNoise, or None."""
        name = namespace + NOISE_SECTION
        return noise_model(name, self.get_param(name, None))

    def velocity_source(self, name, default='ticks'):
        return velocity_source(name, self.get_param(name, default))

    def robot(self, namespace='~'):
        """(RobotGeometry, GroundTruthExtrinsics) from the params-file keys in ``namespace``
        (wheel_radius, ..., ground_truth/marker_x, ...), nominal for those not set."""
        nominal = RobotGeometry()
        geometry = {key: self.number(namespace + key, default, positive=True)
                    for key, default in nominal.as_dict().items()}
        ground_truth = self.get_param(namespace + 'ground_truth', {})
        if not isinstance(ground_truth, dict):
            _refuse(namespace + 'ground_truth', 'a mapping of ' + ', '.join(
                GroundTruthExtrinsics().as_dict()), ground_truth)
        known = GroundTruthExtrinsics().as_dict()
        for key in sorted(set(ground_truth) - set(known)):
            raise ConfigError('%sground_truth/%s is not a parameter (known: %s)'
                              % (namespace, key, ', '.join(known)))
        extrinsics = {key: finite_number('%sground_truth/%s' % (namespace, key),
                                         ground_truth.get(key, default))
                      for key, default in known.items()}
        return RobotGeometry(**geometry), GroundTruthExtrinsics(**extrinsics)


@dataclass(frozen=True)
class OdometryNodeConfig:
    """Everything fw_omnidirectional_robot_node is configured with, checked."""

    geometry: RobotGeometry = RobotGeometry()
    extrinsics: GroundTruthExtrinsics = GroundTruthExtrinsics()
    wheel_names: tuple = WHEELS
    initial_pose: Pose2D = Pose2D()
    method: IntegrationMethod = IntegrationMethod.EULER
    velocity_source: VelocitySource = VelocitySource.TICKS
    max_dt: float = DEFAULT_MAX_DT
    max_wheel_speed: float = DEFAULT_MAX_WHEEL_SPEED
    time_jump_threshold: float = DEFAULT_TIME_JUMP_THRESHOLD
    reset_on_time_jump: bool = True
    odom_frame: str = 'odom'
    base_frame: str = 'base_link'
    world_frame: str = 'world'
    publish_tf: bool = True
    align_to_ground_truth: bool = False
    ground_truth_topic: str = 'robot/pose'
    pose_covariance_diagonal: tuple = DEFAULT_POSE_COVARIANCE
    twist_covariance_diagonal: tuple = DEFAULT_TWIST_COVARIANCE
    # The odometry's noise model (project1.core.odometry_noise.OdometryNoise): when set, odom's
    # x, y, yaw covariance is propagated from initial_pose_covariance and the twist's follows
    # the motion; None: the fixed diagonals above.
    noise: object = None
    initial_pose_covariance: tuple = DEFAULT_INITIAL_POSE_COVARIANCE
    warning_period: float = 5.0
    input_queue_size: int = 100000
    # Updates per second at most (0: no limit): a backlog goes out at a pace that subscribers
    # with small queues (rosbag record's 100 per topic) keep up with; 20 times the wheels' rate.
    max_rate: float = 1000.0
    diagnostics_period: float = 1.0   # s, wall clock: diagnostics go on while /clock pauses
    master_check_period: float = 1.0  # s, 0: off

    @classmethod
    def from_params(cls, get_param):
        """The configuration from ``get_param(name, default)``; ConfigError naming the first
        bad parameter."""
        read = ParamReader(get_param)
        default = cls()
        geometry, extrinsics = read.robot()
        # Relative names: /initial_x at the top level, the namespace's own under a <group ns>.
        initial = tuple(read.number(name, 0.0)
                        for name in ('initial_x', 'initial_y', 'initial_theta'))
        return cls(
            geometry=geometry, extrinsics=extrinsics,
            wheel_names=read.joint_names(),
            initial_pose=Pose2D(*initial),
            method=read.integration_method('~odometry_integration_type'),
            velocity_source=read.velocity_source('~velocity_source'),
            max_dt=read.number('~max_dt', default.max_dt, positive=True),
            max_wheel_speed=read.number('~max_wheel_speed', default.max_wheel_speed,
                                        positive=True),
            time_jump_threshold=read.number('~time_jump_threshold',
                                            default.time_jump_threshold, positive=True),
            reset_on_time_jump=read.boolean('~reset_on_time_jump', default.reset_on_time_jump),
            odom_frame=read.text('~odom_frame', default.odom_frame),
            base_frame=read.text('~base_frame', default.base_frame),
            world_frame=read.text('~world_frame', default.world_frame),
            publish_tf=read.boolean('~publish_tf', default.publish_tf),
            align_to_ground_truth=read.boolean('~align_to_ground_truth',
                                               default.align_to_ground_truth),
            ground_truth_topic=read.text('~ground_truth_topic', default.ground_truth_topic),
            pose_covariance_diagonal=read.covariance_diagonal(
                '~pose_covariance_diagonal', default.pose_covariance_diagonal),
            twist_covariance_diagonal=read.covariance_diagonal(
                '~twist_covariance_diagonal', default.twist_covariance_diagonal),
            noise=read.noise_model(),
            initial_pose_covariance=read.initial_covariance_diagonal(
                '~initial_pose_covariance', default.initial_pose_covariance),
            warning_period=read.number('~warning_period', default.warning_period,
                                       positive=True),
            input_queue_size=read.number('~input_queue_size', default.input_queue_size,
                                         minimum=1, whole=True),
            max_rate=read.number('~max_rate', default.max_rate, minimum=0),
            diagnostics_period=read.number('~diagnostics_period', default.diagnostics_period,
                                           positive=True),
            master_check_period=read.number('~master_check_period',
                                            default.master_check_period, minimum=0))
