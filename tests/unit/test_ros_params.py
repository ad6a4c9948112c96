"""The nodes' parameters through rospy, without a ROS master: rospy's get_param and logfatal
are replaced by a dict and a list. A node's configuration reads rospy.get_param through the
parameters' definitions, and construct_node (project1.ros1.ros_params) turns a refusal into
one fatal line and exit status 2. The checks themselves are tests/unit/test_config.py's."""

import math

import pytest

from project1.core.config import OdometryNodeConfig
from project1.core.frames import GroundTruthExtrinsics
from project1.core.kinematics import WHEELS, RobotGeometry
from project1.ros1 import ros_params
from project1.ros1.ros_params import ConfigError, construct_node
from project1_calibration.parameters import CalibrationNodeConfig


def calibration_config():
    return CalibrationNodeConfig.from_params(ros_params.rospy.get_param)


@pytest.fixture
def params(monkeypatch):
    """The parameter server as a dict of resolved names ('~' alone: the private mapping)."""
    server = {}

    def get_param(name, default=None):
        if name == '~':
            return {key[1:]: value for key, value in server.items() if key.startswith('~')}
        return server.get(name, default)

    monkeypatch.setattr(ros_params.rospy, 'get_param', get_param)
    return server


def test_parameters_are_read_and_checked(params):
    params.update({'~max_dt': 2, '~queue_size': 7.0})
    assert OdometryNodeConfig.from_params(ros_params.rospy.get_param).max_dt == 2.0
    config = calibration_config()
    assert config.min_rpm == 100.0  # not set: the default
    assert config.queue_size == 7 and isinstance(config.queue_size, int)
    assert config.wheel_names == WHEELS
    params['initial_x'] = 'one'
    with pytest.raises(ConfigError, match="initial_x must be a finite number, got 'one'"):
        OdometryNodeConfig.from_params(ros_params.rospy.get_param)
    params['~wheel_names'] = 'a'
    with pytest.raises(ConfigError, match=r"^~wheel_names must be .* got 'a'$"):
        calibration_config()


def test_robot_parameters_with_nominal_values_for_those_not_set(params):
    params.update({'~wheel_radius': 0.0674, '~ground_truth': {'marker_x': 0.03},
                   '~max_dt': 1.0})  # a node parameter, not a robot key: not passed on
    config = calibration_config()
    assert config.nominal == RobotGeometry(wheel_radius=0.0674)
    assert config.extrinsics == GroundTruthExtrinsics(marker_x=0.03)


@pytest.mark.parametrize('private, words', [
    ({'~wheel_radius': -1.0}, '~wheel_radius must be a finite positive number'),
    ({'~encoder_cpr': 'many'}, '~encoder_cpr must be a finite positive number'),
    ({'~ground_truth': {'marker_x': math.nan}}, 'marker_x must be a finite number'),
])
def test_bad_robot_parameters_are_config_errors(params, private, words):
    params.update(private)
    with pytest.raises(ConfigError, match=words):
        calibration_config()


def test_construct_node_turns_a_config_error_into_one_fatal_line_and_exit_2(monkeypatch):
    logged = []
    monkeypatch.setattr(ros_params.rospy, 'logfatal', lambda text, *args: logged.append(
        text % args))

    def bad_node():
        raise ConfigError('~max_dt must be a finite number, got nan')

    with pytest.raises(SystemExit) as exit_status:
        construct_node('some_node', bad_node)
    assert exit_status.value.code == 2
    assert logged == ['some_node: ~max_dt must be a finite number, got nan']
    assert construct_node('some_node', lambda: 'the node') == 'the node'
    assert len(logged) == 1


WHEEL_NAMES_MESSAGE = ('~wheel_names must be four distinct joint names (of front_left, '
                       'front_right, rear_left, rear_right, in that order), got %r')


@pytest.mark.parametrize('name, value, message', [
    ('~slop', -0.01, '~slop must be a finite number of at least 0, got -0.01'),
    ('~queue_size', 0, '~queue_size must be a whole number of at least 1, got 0'),
    ('~queue_size', 2.5, '~queue_size must be a whole number of at least 1, got 2.5'),
    ('~print_period', 0.0, '~print_period must be a finite positive number, got 0.0'),
    ('~min_interval', 0.0, '~min_interval must be a finite positive number, got 0.0'),
    ('~min_rpm', -5, '~min_rpm must be a finite positive number, got -5'),
    ('~max_interval', 0.05, '~max_interval must be longer than ~min_interval (0.1), got 0.05'),
    ('~wheel_names', ['a', 'b', 'a', 'c'], WHEEL_NAMES_MESSAGE % ['a', 'b', 'a', 'c']),
    ('~wheel_names', ['a', 'b', 'c'], WHEEL_NAMES_MESSAGE % ['a', 'b', 'c']),
])
def test_calibration_node_refuses_bad_parameters(params, monkeypatch, name, value, message):
    """As its main() reads them: one fatal line naming the parameter, exit status 2."""
    logged = []
    monkeypatch.setattr(ros_params.rospy, 'logfatal', lambda text, *args: logged.append(
        text % args))
    params[name] = value
    with pytest.raises(ConfigError) as error:
        calibration_config()
    assert str(error.value) == message
    with pytest.raises(SystemExit) as exit_status:
        construct_node('calibration_node', CalibrationNodeConfig.from_params,
                       ros_params.rospy.get_param)
    assert exit_status.value.code == 2
    assert logged == ['calibration_node: ' + message]
