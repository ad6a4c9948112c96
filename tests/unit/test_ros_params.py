"""The nodes' parameter checks (project1.ros_params), without a ROS master: rospy's
get_param and logfatal are replaced by a dict and a list."""

import math
import re

import pytest

from project1 import ros_params
from project1.frames import GroundTruthExtrinsics
from project1.kinematics import WHEELS, RobotGeometry
from project1.ros_params import ConfigError, construct_node, finite_number, joint_names, \
    number_param, robot_params, wheel_names_param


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


@pytest.mark.parametrize('value', [0, 3, -2.5, 1e300])
def test_finite_numbers_are_floats(value):
    result = finite_number('~x', value)
    assert result == value and isinstance(result, float)


@pytest.mark.parametrize('value', [True, False, None, '1.0', [1.0], math.nan, math.inf, -math.inf])
def test_anything_else_is_refused_naming_the_parameter_and_the_value(value):
    with pytest.raises(ConfigError) as error:
        finite_number('~max_dt', value)
    assert str(error.value) == '~max_dt must be a finite number, got %r' % (value,)


def test_four_distinct_joint_names_are_accepted():
    names = ['fl', 'fr', 'rl', 'rr']
    assert joint_names('~wheel_names', names) == names


@pytest.mark.parametrize('value', [
    'front_left', ['fl', 'fr', 'rl'], ['fl', 'fr', 'rl', 'rr', 'x'], ['fl', 'fl', 'rl', 'rr'],
    ['fl', 'fr', 'rl', 3], ('fl', 'fr', 'rl', 'rr'), [['fl'], 'fr', 'rl', 'rr'], None])
def test_joint_names_other_than_four_distinct_strings_are_refused(value):
    with pytest.raises(ConfigError) as error:
        joint_names('~wheel_names', value)
    message = str(error.value)
    assert message.startswith('~wheel_names must be a list of four distinct joint names')
    assert 'front_left, front_right, rear_left, rear_right' in message
    assert message.endswith('got %r' % (value,))


def test_parameters_are_read_and_checked(params):
    params.update({'~max_dt': 2, 'initial_x': 'one'})
    assert number_param('~max_dt', 1.0) == 2.0
    assert number_param('~min_rpm', 100) == 100.0  # not set: the default
    with pytest.raises(ConfigError, match="initial_x must be a finite number, got 'one'"):
        number_param('initial_x', 0.0)
    assert wheel_names_param() == list(WHEELS)
    params['~wheel_names'] = ['a', 'b']
    with pytest.raises(ConfigError, match=r"^~wheel_names must be .* got \['a', 'b'\]$"):
        wheel_names_param()


def test_robot_parameters_with_nominal_values_for_those_not_set(params):
    params.update({'~wheel_radius': 0.0674, '~ground_truth': {'marker_x': 0.03},
                   '~max_dt': 1.0})  # a node parameter, not a robot key: not passed on
    geometry, extrinsics = robot_params()
    assert geometry == RobotGeometry(wheel_radius=0.0674)
    assert extrinsics == GroundTruthExtrinsics(marker_x=0.03)


@pytest.mark.parametrize('private, words', [
    ({'~wheel_radius': -1.0}, 'wheel_radius must be finite and positive'),
    ({'~encoder_cpr': 'many'}, 'encoder_cpr must be a number'),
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
    assert logged == ['some_node: invalid parameter: ~max_dt must be a finite number, got nan']
    assert construct_node('some_node', lambda: 'the node') == 'the node'
    assert len(logged) == 1


@pytest.mark.parametrize('name, value, message', [
    ('~slop', -0.01, '~slop must be 0 or positive'),
    ('~queue_size', 0, '~queue_size must be a whole number, at least 1'),
    ('~queue_size', 2.5, '~queue_size must be a whole number, at least 1'),
    ('~print_period', 0.0, '~print_period must be positive'),
])
def test_calibration_node_refuses_bad_pairing_and_printing_values(params, monkeypatch, name,
                                                                  value, message):
    from project1_calibration import node
    monkeypatch.setattr(node.rospy, 'get_param', ros_params.rospy.get_param)
    params[name] = value
    with pytest.raises(ConfigError, match='^%s.*, got %r$' % (re.escape(message), float(value))):
        node.CalibrationNode()
