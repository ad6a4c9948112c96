"""The nodes' parameters through rospy (project1.ros1.ros_params), without a ROS master: rospy's
get_param and logfatal are replaced by a dict and a list. The checks themselves are
tests/unit/test_config.py's."""

import math

import pytest

from project1.ros1 import ros_params
from project1.core.frames import GroundTruthExtrinsics
from project1.core.kinematics import WHEELS, RobotGeometry
from project1.ros1.ros_params import ConfigError, construct_node, number_param, robot_params, \
    wheel_names_param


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
    params.update({'~max_dt': 2, 'initial_x': 'one'})
    assert number_param('~max_dt', 1.0) == 2.0
    assert number_param('~min_rpm', 100) == 100.0  # not set: the default
    with pytest.raises(ConfigError, match="initial_x must be a finite number, got 'one'"):
        number_param('initial_x', 0.0)
    params['~queue_size'] = 7.0
    assert number_param('~queue_size', 100, minimum=1, whole=True) == 7
    with pytest.raises(ConfigError, match='^~max_dt must be a finite positive number of at '
                                          'least 3, got 2$'):
        number_param('~max_dt', 1.0, minimum=3, positive=True)
    assert wheel_names_param() == WHEELS
    params['~wheel_names'] = 'a'
    with pytest.raises(ConfigError, match=r"^~wheel_names must be .* got 'a'$"):
        wheel_names_param()


def test_robot_parameters_with_nominal_values_for_those_not_set(params):
    params.update({'~wheel_radius': 0.0674, '~ground_truth': {'marker_x': 0.03},
                   '~max_dt': 1.0})  # a node parameter, not a robot key: not passed on
    geometry, extrinsics = robot_params()
    assert geometry == RobotGeometry(wheel_radius=0.0674)
    assert extrinsics == GroundTruthExtrinsics(marker_x=0.03)


@pytest.mark.parametrize('private, words', [
    ({'~wheel_radius': -1.0}, '~wheel_radius must be a finite positive number'),
    ({'~encoder_cpr': 'many'}, '~encoder_cpr must be a finite positive number'),
    ({'~ground_truth': {'marker_x': math.nan}}, 'marker_x must be a finite number'),
])
def test_bad_robot_parameters_are_config_errors(params, private, words):
    params.update(private)
    with pytest.raises(ConfigError, match=words):
        robot_params()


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
def test_calibration_node_refuses_bad_parameters(params, name, value, message):
    from project1_calibration.ros1 import node
    params[name] = value
    with pytest.raises(ConfigError) as error:
        node.CalibrationNode()
    assert str(error.value) == message
