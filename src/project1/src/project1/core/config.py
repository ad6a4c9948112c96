"""The odometry node's parameters as one plain value, ``OdometryNodeConfig``, read through any
``get_param(name, default)`` (no rospy: tests pass a dict's lookup, the node rospy.get_param)
and checked by their definitions (project1.core.parameters, which also has the checks and
``ConfigError``; both are importable from here).

Every refusal is a ``ConfigError`` in one form, naming the parameter as a user sets it:
``~max_dt must be a finite positive number, got -1``. The node turns it into one fatal log
line and exit status 2 (project1.ros1.ros_params.construct_node).
"""

from dataclasses import dataclass, fields

from project1.core.frames import GroundTruthExtrinsics
from project1.core.integration import IntegrationMethod
from project1.core.kinematics import RobotGeometry
from project1.core.odometry import Pose2D, VelocitySource
from project1.core.odometry_noise import OdometryNoise
from project1.core.parameters import (
    DEFAULT_INITIAL_POSE_COVARIANCE,
    DEFAULT_POSE_COVARIANCE,
    DEFAULT_TWIST_COVARIANCE,
    GROUND_TRUTH,
    NOISE,
    ODOMETRY_NODE_PARAMETERS,
    ConfigError,
    boolean,
    defaults,
    finite_number,
    read_parameters,
    text,
)

__all__ = ['DEFAULT_INITIAL_POSE_COVARIANCE', 'DEFAULT_POSE_COVARIANCE',
           'DEFAULT_TWIST_COVARIANCE', 'ConfigError', 'OdometryNodeConfig', 'boolean',
           'finite_number', 'robot', 'text']

_DEFAULT = defaults(ODOMETRY_NODE_PARAMETERS)


def robot(values):
    """(RobotGeometry, GroundTruthExtrinsics) from read_parameters' ``values`` of
    project1.core.parameters.ROBOT_PARAMETERS (as every node has them)."""
    geometry = {key: values['~' + key] for key in RobotGeometry().as_dict()}
    extrinsics = {key: values['%s/%s' % (GROUND_TRUTH.name, key)]
                  for key in GroundTruthExtrinsics().as_dict()}
    return RobotGeometry(**geometry), GroundTruthExtrinsics(**extrinsics)


@dataclass(frozen=True)
class OdometryNodeConfig:
    """Everything fw_omnidirectional_robot_node is configured with, checked; the defaults
    are the definitions' (ODOMETRY_NODE_PARAMETERS)."""

    geometry: RobotGeometry = RobotGeometry()
    extrinsics: GroundTruthExtrinsics = GroundTruthExtrinsics()
    wheel_names: tuple = _DEFAULT['~wheel_names']
    initial_pose: Pose2D = Pose2D(*(_DEFAULT[name] for name in ('initial_x', 'initial_y',
                                                             'initial_theta')))
    method: IntegrationMethod = _DEFAULT['~odometry_integration_type']
    velocity_source: VelocitySource = _DEFAULT['~velocity_source']
    max_dt: float = _DEFAULT['~max_dt']
    max_wheel_speed: float = _DEFAULT['~max_wheel_speed']
    time_jump_threshold: float = _DEFAULT['~time_jump_threshold']
    reset_on_time_jump: bool = _DEFAULT['~reset_on_time_jump']
    odom_frame: str = _DEFAULT['~odom_frame']
    base_frame: str = _DEFAULT['~base_frame']
    world_frame: str = _DEFAULT['~world_frame']
    publish_tf: bool = _DEFAULT['~publish_tf']
    align_to_ground_truth: bool = _DEFAULT['~align_to_ground_truth']
    ground_truth_topic: str = _DEFAULT['~ground_truth_topic']
    pose_covariance_diagonal: tuple = _DEFAULT['~pose_covariance_diagonal']
    twist_covariance_diagonal: tuple = _DEFAULT['~twist_covariance_diagonal']
    # The odometry's noise model (project1.core.odometry_noise.OdometryNoise): when set, odom's
    # x, y, yaw covariance is propagated from initial_pose_covariance and the twist's follows
    # the motion; None: the fixed diagonals above.
    noise: object = None
    initial_pose_covariance: tuple = _DEFAULT['~initial_pose_covariance']
    warning_period: float = _DEFAULT['~warning_period']
    input_queue_size: int = _DEFAULT['~input_queue_size']
    max_rate: float = _DEFAULT['~max_rate']  # 0: no limit
    diagnostics_period: float = _DEFAULT['~diagnostics_period']  # s, wall clock
    master_check_period: float = _DEFAULT['~master_check_period']  # s, 0: off

    @classmethod
    def from_params(cls, get_param):
        """The configuration from ``get_param(name, default)``, every parameter of
        ODOMETRY_NODE_PARAMETERS read and checked; ConfigError naming the first bad one."""
        values = read_parameters(ODOMETRY_NODE_PARAMETERS, get_param)
        geometry, extrinsics = robot(values)
        terms = {key: values['%s/%s' % (NOISE.name, key)] for key in OdometryNoise.keys()}
        # Relative names: /initial_x at the top level, the namespace's own under a <group ns>.
        initial = (values['initial_x'], values['initial_y'], values['initial_theta'])
        plain = {field.name: values['~' + field.name] for field in fields(cls)
                 if '~' + field.name in values}
        return cls(geometry=geometry, extrinsics=extrinsics, initial_pose=Pose2D(*initial),
                   method=values['~odometry_integration_type'],
                   noise=None if None in terms.values() else OdometryNoise(**terms), **plain)
