"""The nodes' parameter checks (project1.ros_params), without a ROS master: rospy's
get_param and logfatal are replaced by a dict and a list."""

import math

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


@pytest.mark.parametrize('options, value, result', [
    ({'minimum': 0}, 0, 0.0), ({'minimum': 1, 'whole': True}, 2.0, 2),
    ({'positive': True}, 1e-9, 1e-9), ({'positive': True, 'whole': True}, 3, 3),
    ({'minimum': -1.5}, -1.5, -1.5)])
def test_numbers_in_range_are_accepted(options, value, result):
    accepted = finite_number('~x', value, **options)
    assert accepted == result and type(accepted) is type(result)


@pytest.mark.parametrize('options, value, expected', [
    ({'minimum': 0}, -0.01, 'a finite number of at least 0'),
    ({'minimum': 0}, math.inf, 'a finite number of at least 0'),
    ({'minimum': 0.5}, 0.25, 'a finite number of at least 0.5'),
    ({'positive': True}, 0, 'a finite positive number'),
    ({'positive': True}, -2.0, 'a finite positive number'),
    ({'positive': True}, math.nan, 'a finite positive number'),
    ({'minimum': 1, 'whole': True}, 2.5, 'a whole number of at least 1'),
    ({'minimum': 1, 'whole': True}, 0, 'a whole number of at least 1'),
    ({'minimum': 1, 'whole': True}, '3', 'a whole number of at least 1'),
    ({'positive': True, 'whole': True}, 0.5, 'a positive whole number'),
])
def test_numbers_out_of_range_are_refused_in_one_form(options, value, expected):
    with pytest.raises(ConfigError) as error:
        finite_number('~queue_size', value, **options)
    assert str(error.value) == '~queue_size must be %s, got %r' % (expected, value)


@pytest.mark.parametrize('value', [['fl', 'fr', 'rl', 'rr'], ['fl', 'fr', 'rl'], []])
def test_lists_of_joint_names_are_passed_on(value):
    assert joint_names('~wheel_names', value) == value  # their count: WheelReader's check


@pytest.mark.parametrize('value', [
    'front_left', 'abcd', ['fl', 'fr', 'rl', 3], ('fl', 'fr', 'rl', 'rr'),
    [['fl'], 'fr', 'rl', 'rr'], None])
def test_joint_names_other_than_a_list_of_strings_are_refused(value):
    with pytest.raises(ConfigError) as error:
        joint_names('~wheel_names', value)
    assert str(error.value) == '~wheel_names must be a list of joint names (strings), got %r' \
        % (value,)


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
    assert wheel_names_param() == list(WHEELS)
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


WHEEL_NAMES_MESSAGE = ('wheel_names must be four distinct joint names (of front_left, '
                       'front_right, rear_left, rear_right, in that order), got %r')


@pytest.mark.parametrize('name, value, message', [
    ('~slop', -0.01, '~slop must be a finite number of at least 0, got -0.01'),
    ('~queue_size', 0, '~queue_size must be a whole number of at least 1, got 0'),
    ('~queue_size', 2.5, '~queue_size must be a whole number of at least 1, got 2.5'),
    ('~print_period', 0.0, '~print_period must be a finite positive number, got 0.0'),
    ('~min_interval', 0.0, 'min_interval must be a finite positive number, got 0.0'),
    ('~wheel_names', ['a', 'b', 'a', 'c'], WHEEL_NAMES_MESSAGE % ['a', 'b', 'a', 'c']),
    ('~wheel_names', ['a', 'b', 'c'], WHEEL_NAMES_MESSAGE % ['a', 'b', 'c']),
])
def test_calibration_node_refuses_bad_parameters(params, name, value, message):
    from project1_calibration import node
    params[name] = value
    with pytest.raises(ConfigError) as error:
        node.CalibrationNode()
    assert str(error.value) == message


@pytest.mark.parametrize('name, value, message', [
    ('~warning_period', 0, '~warning_period must be a finite positive number, got 0'),
    ('~input_queue_size', 2.5, '~input_queue_size must be a whole number of at least 1, '
                               'got 2.5'),
    ('~input_queue_size', 0, '~input_queue_size must be a whole number of at least 1, got 0'),
    ('~max_rate', -1.0, '~max_rate must be a finite number of at least 0, got -1.0'),
    ('~diagnostics_period', 0.0, '~diagnostics_period must be a finite positive number, '
                                 'got 0.0'),
    ('~diagnostics_period', -1, '~diagnostics_period must be a finite positive number, got -1'),
    ('~master_check_period', -0.5, '~master_check_period must be a finite number of at '
                                   'least 0, got -0.5'),
    ('~max_dt', 0.0, 'max_dt must be a finite positive number, got 0.0'),
    ('~wheel_names', ['a', 'b', 'c', 'c'], WHEEL_NAMES_MESSAGE % ['a', 'b', 'c', 'c']),
])
def test_odometry_node_refuses_bad_parameters(params, name, value, message):
    from project1 import odometry_node
    params[name] = value
    with pytest.raises(ConfigError) as error:
        odometry_node.OdometryNode()
    assert str(error.value) == message


def test_odometry_node_parameters_with_their_documented_zero(params):
    from project1 import odometry_node
    params.update({'~max_rate': 0, '~master_check_period': 0, '~input_queue_size': 5.0})
    node = object.__new__(odometry_node.OdometryNode)  # the parameters alone, no topics
    node._read_parameters()
    assert (node._max_rate, node._master_check_period) == (0.0, 0.0)  # no limit, no checks
    assert node._input_limit == 5 and isinstance(node._input_limit, int)
    assert (node._warning_period, node._diagnostics_period) == (5.0, 1.0)
