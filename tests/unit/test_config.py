"""The odometry node's configuration (project1.core.config) built from a dict, without a master:
every parameter read through its definition (project1.core.parameters), checked, and refused
in one form naming it."""

import dataclasses
import math

import pytest

from project1.core.config import ConfigError, OdometryNodeConfig, boolean, finite_number
from project1.core.frames import GroundTruthExtrinsics
from project1.core.integration import IntegrationMethod
from project1.core.kinematics import WHEELS, RobotGeometry
from project1.core.odometry import Pose2D, VelocitySource
from project1.core.parameters import ODOMETRY_NODE_PARAMETERS, find, read_parameters
from project1_calibration.parameters import CALIBRATION_NODE_PARAMETERS


def server(values):
    """rospy.get_param over a dict of names as the node asks for them ('~x', 'initial_x')."""
    def get_param(name, default=None):
        return values.get(name, default)
    return get_param


def config_of(**values):
    return OdometryNodeConfig.from_params(server(values))


def refusal(**values):
    with pytest.raises(ConfigError) as error:
        config_of(**values)
    return str(error.value)


def test_no_parameters_give_the_documented_defaults():
    config = config_of()
    assert config == OdometryNodeConfig()
    assert config.geometry == RobotGeometry() and config.extrinsics == GroundTruthExtrinsics()
    assert config.wheel_names == WHEELS and config.initial_pose == Pose2D()
    assert (config.method, config.velocity_source) == (IntegrationMethod.EULER,
                                                      VelocitySource.TICKS)
    assert (config.max_dt, config.max_wheel_speed, config.time_jump_threshold) == (1.0, 100.0,
                                                                                   1.0)
    assert (config.publish_tf, config.align_to_ground_truth, config.reset_on_time_jump) == (
        True, False, True)
    assert (config.odom_frame, config.base_frame, config.world_frame) == ('odom', 'base_link',
                                                                          'world')
    assert config.pose_covariance_diagonal == (1e-3, 1e-3, 1e6, 1e6, 1e6, 1e-2)
    assert (config.input_queue_size, config.max_rate) == (100000, 1000.0)
    assert (config.warning_period, config.diagnostics_period, config.master_check_period) == (
        5.0, 1.0, 1.0)


def test_every_parameter_is_read_under_its_documented_name():
    config = config_of(**{
        '~wheel_radius': 0.0674, '~wheel_position_x': 0.19, '~wheel_position_y': 0.16,
        '~encoder_cpr': 37.5, '~gear_ratio': 4, '~ground_truth': {'marker_x': 0.03,
                                                                  'time_offset': -0.005},
        'initial_x': 1, 'initial_y': -2.5, 'initial_theta': 0.5,
        '~wheel_names': ['a', 'b', 'c', 'd'], '~odometry_integration_type': 1,
        '~velocity_source': 'rpm', '~max_dt': 2.0, '~max_wheel_speed': 50,
        '~time_jump_threshold': 0.5, '~reset_on_time_jump': False, '~odom_frame': 'o',
        '~base_frame': 'b', '~world_frame': 'w', '~publish_tf': False,
        '~align_to_ground_truth': True, '~ground_truth_topic': '/mocap',
        '~pose_covariance_diagonal': [1, 2, 3, 4, 5, 6],
        '~twist_covariance_diagonal': [6, 5, 4, 3, 2, 1], '~warning_period': 1,
        '~input_queue_size': 5.0, '~max_rate': 0, '~diagnostics_period': 0.5,
        '~master_check_period': 0})
    assert config.geometry == RobotGeometry(0.0674, 0.19, 0.16, 37.5, 4.0)
    assert config.extrinsics == GroundTruthExtrinsics(marker_x=0.03, time_offset=-0.005)
    assert config.initial_pose == Pose2D(1.0, -2.5, 0.5)
    assert config.wheel_names == ('a', 'b', 'c', 'd')
    assert config.method is IntegrationMethod.RK
    assert config.velocity_source is VelocitySource.RPM
    assert (config.max_dt, config.max_wheel_speed, config.time_jump_threshold) == (2.0, 50.0,
                                                                                   0.5)
    assert not config.reset_on_time_jump and not config.publish_tf
    assert config.align_to_ground_truth and config.ground_truth_topic == '/mocap'
    assert (config.odom_frame, config.base_frame, config.world_frame) == ('o', 'b', 'w')
    assert config.pose_covariance_diagonal == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    assert config.twist_covariance_diagonal == (6.0, 5.0, 4.0, 3.0, 2.0, 1.0)
    assert config.input_queue_size == 5 and isinstance(config.input_queue_size, int)
    assert (config.max_rate, config.master_check_period) == (0.0, 0.0)  # no limit, no checks
    assert (config.warning_period, config.diagnostics_period) == (1.0, 0.5)


@pytest.mark.parametrize('name', ['~publish_tf', '~align_to_ground_truth',
                                  '~reset_on_time_jump'])
@pytest.mark.parametrize('value', ['false', 'true', 'maybe', 0, 1, None, [True]])
def test_a_boolean_parameter_takes_only_true_or_false(name, value):
    assert refusal(**{name: value}) == '%s must be true or false, got %r' % (name, value)


@pytest.mark.parametrize('values, message', [
    ({'~odometry_integration_type': 7},
     '~odometry_integration_type must be 0 (euler) or 1 (rk) or 2 (exact), by number or '
     'name, got 7'),
    ({'~odometry_integration_type': 'midpoint'},
     "~odometry_integration_type must be 0 (euler) or 1 (rk) or 2 (exact), by number or "
     "name, got 'midpoint'"),
    ({'~velocity_source': 'rmp'}, "~velocity_source must be 'ticks' or 'rpm', got 'rmp'"),
    ({'~wheel_radius': -0.07}, '~wheel_radius must be a finite positive number, got -0.07'),
    ({'~encoder_cpr': 'many'}, "~encoder_cpr must be a finite positive number, got 'many'"),
    ({'~ground_truth': {'marker_x': math.nan}},
     '~ground_truth/marker_x must be a finite number, got nan'),
    ({'~ground_truth': {'marker_z': 0.1}},
     '~ground_truth/marker_z is not a parameter (known: marker_x, marker_y, yaw_offset, '
     'time_offset)'),
    ({'~ground_truth': 3}, '~ground_truth must be a mapping of marker_x, marker_y, '
                           'yaw_offset, time_offset, got 3'),
    ({'initial_x': 'one'}, "initial_x must be a finite number, got 'one'"),
    ({'initial_theta': math.inf}, 'initial_theta must be a finite number, got inf'),
    ({'~max_dt': 0.0}, '~max_dt must be a finite positive number, got 0.0'),
    ({'~max_wheel_speed': -1}, '~max_wheel_speed must be a finite positive number, got -1'),
    ({'~time_jump_threshold': math.nan},
     '~time_jump_threshold must be a finite positive number, got nan'),
    ({'~warning_period': 0}, '~warning_period must be a finite positive number, got 0'),
    ({'~input_queue_size': 2.5},
     '~input_queue_size must be a whole number of at least 1, got 2.5'),
    ({'~input_queue_size': 0}, '~input_queue_size must be a whole number of at least 1, got 0'),
    ({'~max_rate': -1.0}, '~max_rate must be a finite number of at least 0, got -1.0'),
    ({'~diagnostics_period': 0.0},
     '~diagnostics_period must be a finite positive number, got 0.0'),
    ({'~master_check_period': -0.5},
     '~master_check_period must be a finite number of at least 0, got -0.5'),
    ({'~wheel_names': ['a', 'b', 'c', 'c']},
     "~wheel_names must be four distinct joint names (of front_left, front_right, rear_left, "
     "rear_right, in that order), got ['a', 'b', 'c', 'c']"),
    ({'~wheel_names': 'abcd'},
     "~wheel_names must be four distinct joint names (of front_left, front_right, rear_left, "
     "rear_right, in that order), got 'abcd'"),
    ({'~odom_frame': ''}, "~odom_frame must be a non-empty string, got ''"),
    ({'~ground_truth_topic': 5}, '~ground_truth_topic must be a non-empty string, got 5'),
    ({'~pose_covariance_diagonal': [1e-3] * 5},
     '~pose_covariance_diagonal must be a list of six finite positive variances, got %r'
     % ([1e-3] * 5,)),
    ({'~twist_covariance_diagonal': [1, 1, 1, 1, 1, 0]},
     '~twist_covariance_diagonal must be a list of six finite positive variances, got '
     '[1, 1, 1, 1, 1, 0]'),
])
def test_a_bad_value_is_refused_in_one_form_naming_the_parameter(values, message):
    assert refusal(**values) == message


@pytest.mark.parametrize('value', [0, 3, -2.5, 1e300])
def test_finite_numbers_are_floats(value):
    result = finite_number('~x', value)
    assert result == value and isinstance(result, float)


@pytest.mark.parametrize('value', [True, False, None, '1.0', [1.0], math.nan, math.inf])
def test_anything_else_is_not_a_number(value):
    with pytest.raises(ConfigError) as error:
        finite_number('~max_dt', value)
    assert str(error.value) == '~max_dt must be a finite number, got %r' % (value,)


@pytest.mark.parametrize('options, value, expected', [
    ({'minimum': 0}, -0.01, 'a finite number of at least 0'),
    ({'minimum': 0.5}, 0.25, 'a finite number of at least 0.5'),
    ({'positive': True}, 0, 'a finite positive number'),
    ({'minimum': 1, 'whole': True}, 2.5, 'a whole number of at least 1'),
    ({'minimum': 1, 'whole': True}, '3', 'a whole number of at least 1'),
    ({'positive': True, 'whole': True}, 0.5, 'a positive whole number'),
])
def test_numbers_out_of_range_are_refused_in_one_form(options, value, expected):
    with pytest.raises(ConfigError) as error:
        finite_number('~queue_size', value, **options)
    assert str(error.value) == '~queue_size must be %s, got %r' % (expected, value)


def test_checks_of_single_values():
    joint_names = find(ODOMETRY_NODE_PARAMETERS, '~wheel_names').checked
    covariance_diagonal = find(ODOMETRY_NODE_PARAMETERS, '~pose_covariance_diagonal').checked
    assert boolean('~b', True) is True and boolean('~b', False) is False
    assert joint_names(['a', 'b', 'c', 'd'], '~j') == ('a', 'b', 'c', 'd')
    assert covariance_diagonal((1, 2, 3, 4, 5, 6), '~c') == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    with pytest.raises(ConfigError, match="^~c must be a list of six finite positive "
                                          "variances, got 'abcdef'$"):
        covariance_diagonal('abcdef', '~c')


def test_the_reader_reads_through_the_given_lookup():
    asked = []

    def get_param(name, default):
        asked.append(name)
        return {'~min_rpm': 50}.get(name, default)

    limits = [p for p in CALIBRATION_NODE_PARAMETERS if p.name in ('~min_rpm', '~min_speed')]
    assert read_parameters(limits, get_param) == {'~min_speed': 0.03, '~min_rpm': 50.0}
    assert asked == ['~min_speed', '~min_rpm']


def test_a_config_is_not_changed_in_place():
    """The node's threads share one config; a change (dynamic reconfigure, ROS 2's parameter
    set) makes a new one, so a reader never sees half of it changed."""
    config = OdometryNodeConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.method = IntegrationMethod.RK
    changed = dataclasses.replace(config, method=IntegrationMethod.RK)
    assert changed.method == IntegrationMethod.RK and config.method == IntegrationMethod.EULER

