"""The nodes' parameters, each defined once: name, type, default, allowed values, unit,
meaning and whether it may change at run time (no ROS imported).

A node's parameters are one tuple of ``Parameter`` (``ODOMETRY_NODE_PARAMETERS`` here,
project1_calibration.parameters' for the calibration node). Everything else follows from it:

- ``read_parameters(parameters, get_param)``: every value read through rospy-style
  ``get_param(name, default)`` and checked, or a ``ConfigError`` naming the first bad one in
  one line, ``~max_dt must be a finite positive number, got -1`` (the words after "must be"
  are ``requirement(parameter)``, the same in the docs);
- ``ros2_declarations(parameters)``: what an rclpy ParameterDescriptor needs, per parameter;
  ``get_param_from(parameters, values)`` reads a ROS 2 node's flat values through the same
  checks;
- ``markdown_table(parameters)``: the docs' table (scripts/parameter_tables.py writes it).

A ``Section`` is a mapping whose keys are parameters, as a params file writes it
(``ground_truth:``): its members are named ``section.name + '/' + key``.
"""

import math
import sys
from dataclasses import dataclass
from typing import Callable, Optional

from project1.core.frames import GroundTruthExtrinsics
from project1.core.integration import IntegrationMethod
from project1.core.kinematics import WHEELS, RobotGeometry
from project1.core.odometry import (
    DEFAULT_MAX_DT,
    DEFAULT_MAX_WHEEL_SPEED,
    DEFAULT_TIME_JUMP_THRESHOLD,
    VelocitySource,
)
from project1.core.odometry_noise import NOISE_SECTION, OdometryNoise

TYPES = ('bool', 'integer', 'double', 'string', 'double_array', 'string_array')
NUMBER_WORDS = {3: 'three', 4: 'four', 6: 'six'}


class ConfigError(ValueError):
    """A parameter a node cannot start with; the text is the one line to show."""


def refuse(name, what, value):
    raise ConfigError('%s must be %s, got %r' % (name, what, value))


# --- checks of single values: value in, checked value out, or ConfigError ---------------

def number_words(minimum=None, positive=False, whole=False):
    """What finite_number's options ask for, as its refusal says it."""
    words = ['a'] + ([] if whole else ['finite']) + (['positive'] if positive else []) + \
        ['whole number' if whole else 'number'] + \
        ([] if minimum is None else ['of at least %g' % minimum])
    return ' '.join(words)


def finite_number(name, value, minimum=None, positive=False, whole=False):
    """``value`` as a float (an int when ``whole``): ConfigError unless it is a finite int or
    float (not a bool), and also positive, at least ``minimum``, a whole number, as asked."""
    accepted = (not isinstance(value, bool) and isinstance(value, (int, float))
                and math.isfinite(value) and (not positive or value > 0)
                and (minimum is None or value >= minimum)
                and (not whole or value == int(value)))
    if not accepted:
        refuse(name, number_words(minimum, positive, whole), value)
    return int(value) if whole else float(value)


def boolean(name, value):
    """``value`` if it is a bool. A string is refused too: ``_publish_tf:='false'`` is the
    string 'false', which Python would take as true."""
    if not isinstance(value, bool):
        refuse(name, 'true or false', value)
    return value


def text(name, value):
    """A non-empty string (frame names, topics)."""
    if not isinstance(value, str) or not value.strip():
        refuse(name, 'a non-empty string', value)
    return value


def choice_words(choices):
    """The values of an enum with ``parse``: an IntEnum by number or name, else by value."""
    if issubclass(choices, int):
        return ' or '.join('%d (%s)' % (int(m), m.name.lower()) for m in choices) + \
            ', by number or name'
    return ' or '.join("'%s'" % m.value for m in choices)


# --- definitions ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Section:
    """A mapping parameter whose keys are parameters (their ``section`` is this one).

    ``complete``: all its keys or none (then each member is None); ``unknown`` and
    ``missing`` end the refusal of an unknown and of a missing key (``{known}``: the keys).
    """

    name: str
    description: str
    complete: bool = False
    unknown: str = 'is not a parameter (known: {known})'
    missing: str = ''


@dataclass(frozen=True)
class Parameter:
    """One parameter of a node.

    ``name`` as a ROS 1 node reads it: ``~max_dt`` private, ``initial_x`` relative, a
    section's ``~ground_truth/marker_x``. ``type`` is one of TYPES (ROS 2's names);
    ``default`` the value when it is not set (None: no value, only a complete section's
    members). The allowed values: ``minimum`` (inclusive), ``positive`` (> 0), ``exceeds``
    (the name of an earlier parameter this one must exceed), ``choices`` (an enum with
    ``parse``), for arrays ``length``, ``distinct``, ``item`` (what one is) and ``items``
    (what each is, in order), or a ``check(name, value)`` of its own with ``must_be`` its
    words. ``read_only``: False when it may change at run time (dynamic_reconfigure).
    """

    name: str
    type: str
    default: object
    description: str
    unit: str = ''
    minimum: Optional[float] = None
    positive: bool = False
    exceeds: str = ''
    choices: Optional[type] = None
    length: Optional[int] = None
    distinct: bool = False
    item: str = ''
    items: tuple = ()
    check: Optional[Callable] = None
    must_be: str = ''
    read_only: bool = True
    section: Optional[Section] = None

    def __post_init__(self):
        if self.type not in TYPES:
            raise ValueError('%s: type %r is not one of %s' % (self.name, self.type, TYPES))
        if self.section is not None and not self.name.startswith(self.section.name + '/'):
            raise ValueError('%s is not named in its section %s' % (self.name,
                                                                    self.section.name))
        if self.check is not None and not self.must_be:
            raise ValueError('%s: a check of its own needs its words (must_be)' % self.name)

    @property
    def key(self):
        """The name within its section (the name itself outside one)."""
        return self.name[len(self.section.name) + 1:] if self.section else self.name

    @property
    def ros2_name(self):
        """The name a ROS 2 node declares: no ``~``, a section's ``/`` a ``.``."""
        return self.name.lstrip('~').replace('/', '.')

    def checked(self, value, name=None):
        """``value`` checked against this definition (refusals name ``name`` or this one's)."""
        name = name or self.name
        if self.check is not None:
            return self.check(name, value)
        if self.choices is not None:
            try:
                return self.choices.parse(value)
            except ValueError:
                refuse(name, choice_words(self.choices), value)
        if self.type == 'bool':
            return boolean(name, value)
        if self.type in ('integer', 'double'):
            return finite_number(name, value, self.minimum, self.positive,
                                 whole=self.type == 'integer')
        if self.type == 'string':
            return text(name, value)
        if self.type == 'double_array':
            return self._numbers(name, value)
        return self._strings(name, value)

    def _numbers(self, name, value):
        def allowed(v):
            return math.isfinite(v) and (not self.positive or v > 0.0) and (
                self.minimum is None or v >= self.minimum)
        try:
            values = tuple(float(v) for v in value)
            accepted = (not isinstance(value, (str, bytes)) and len(values) == self.length
                        and all(allowed(v) for v in values))
        except (TypeError, ValueError):
            accepted = False
        if not accepted:
            refuse(name, requirement(self), value)
        return values

    def _strings(self, name, value):
        if not (isinstance(value, (list, tuple)) and len(value) == self.length
                and all(isinstance(item, str) and item for item in value)
                and (not self.distinct or len(set(value)) == len(value))):
            refuse(name, requirement(self), value)
        return tuple(value)


def requirement(parameter):
    """What a value of ``parameter`` must be: the words of its refusal (``exceeds`` apart)."""
    p = parameter
    if p.check is not None:
        return p.must_be
    if p.choices is not None:
        return choice_words(p.choices)
    if p.type == 'bool':
        return 'true or false'
    if p.type in ('integer', 'double'):
        return number_words(p.minimum, p.positive, whole=p.type == 'integer')
    if p.type == 'string':
        return 'a non-empty string'
    count = NUMBER_WORDS.get(p.length, str(p.length))
    if p.type == 'double_array':
        words = ['a list of', count, 'finite'] + (['positive'] if p.positive else []) + \
            [p.item + 's'] + ([] if p.minimum is None else ['of at least %g' % p.minimum]) + \
            (['(%s)' % ', '.join(p.items)] if p.items else [])
    else:
        words = [count] + (['distinct'] if p.distinct else []) + [p.item + 's'] + \
            (['(of %s, in that order)' % ', '.join(p.items)] if p.items else [])
    return ' '.join(words)


def _longer(parameter):
    return 'longer than' if parameter.unit == 's' else 'more than'


def sections(parameters):
    """The sections of ``parameters``, in the order of their first member."""
    found = []
    for p in parameters:
        if p.section is not None and p.section not in found:
            found.append(p.section)
    return tuple(found)


def members(parameters, section):
    return tuple(p for p in parameters if p.section is section)


def find(parameters, name):
    """The definition named ``name``; KeyError if there is none."""
    for p in parameters:
        if p.name == name:
            return p
    raise KeyError(name)


def defaults(parameters):
    """{name: the checked default}: None for no default, the default itself for a parameter
    with a check of its own (it may look at the world, e.g. whether a file can be written)."""
    return {p.name: p.default if p.default is None or p.check is not None
            else p.checked(p.default) for p in parameters}


def validate(parameters):
    """ValueError unless the definitions hang together: unique names, checkable defaults,
    ``exceeds`` naming an earlier parameter. Returns ``parameters``."""
    seen = set()
    for p in parameters:
        if p.name in seen:
            raise ValueError('%s is defined twice' % p.name)
        if p.exceeds and p.exceeds not in seen:
            raise ValueError('%s exceeds %s, which is not defined before it'
                             % (p.name, p.exceeds))
        if p.default is None and not (p.section and p.section.complete):
            raise ValueError('%s has no default' % p.name)
        if p.default is not None and p.check is None:
            p.checked(p.default)
        seen.add(p.name)
    return parameters


# --- reading --------------------------------------------------------------------------

def _read_section(section, keys, get_param):
    """The section's mapping (None: a complete section not set); ConfigError if it is not a
    mapping or has a key that is not a parameter."""
    raw = get_param(section.name, None if section.complete else {})
    if raw is None and section.complete:
        return None
    if not isinstance(raw, dict):
        refuse(section.name, 'a mapping of ' + ', '.join(keys), raw)
    for key in sorted(set(raw) - set(keys), key=str):
        raise ConfigError('%s/%s %s' % (section.name, key,
                                        section.unknown.format(known=', '.join(keys))))
    return raw


def read_parameters(parameters, get_param):
    """{name: checked value} of every parameter, read in order through ``get_param(name,
    default)`` (a section once, by its name); ConfigError naming the first bad one."""
    values = {}
    mappings = {}
    for p in parameters:
        if p.section is None:
            value = p.checked(get_param(p.name, p.default))
        else:
            s = p.section
            keys = [m.key for m in members(parameters, s)]
            if s.name not in mappings:
                mappings[s.name] = _read_section(s, keys, get_param)
            mapping = mappings[s.name]
            if mapping is None:
                value = None
            elif p.key in mapping:
                value = p.checked(mapping[p.key])
            elif s.complete:
                raise ConfigError('%s %s' % (p.name, s.missing.format(known=', '.join(keys))))
            else:
                value = None if p.default is None else p.checked(p.default)
        if p.exceeds and not value > values[p.exceeds]:
            raise ConfigError('%s must be %s %s (%g), got %r' % (
                p.name, _longer(p), p.exceeds, values[p.exceeds], value))
        values[p.name] = value
    return values


# --- ROS 2 ----------------------------------------------------------------------------

ROS2_TYPES = {name: 'PARAMETER_' + name.upper() for name in TYPES}
INT64_MAX = 2 ** 63 - 1
SMALLEST_POSITIVE = 5e-324


@dataclass(frozen=True)
class Ros2Declaration:
    """What ``node.declare_parameter(name, default, ParameterDescriptor(...))`` needs:
    ``type`` a rcl_interfaces/ParameterType constant's name, ``default`` None to declare by
    type alone, a range ``(from_value, to_value, step)`` or None (ranges are inclusive: a
    positive double's starts at the smallest positive one); ``additional_constraints`` the
    words the node's check refuses with."""

    name: str
    type: str
    default: object
    description: str
    read_only: bool
    additional_constraints: str
    floating_point_range: Optional[tuple] = None
    integer_range: Optional[tuple] = None


def ros2_declarations(parameters):
    """One Ros2Declaration per parameter (sections are flattened: ``ground_truth.marker_x``)."""
    declarations = []
    for p in parameters:
        floating = integer = None
        if p.type == 'double' and (p.positive or p.minimum is not None):
            low = SMALLEST_POSITIVE if p.positive else float(p.minimum)
            if p.minimum is not None:
                low = max(low, float(p.minimum))
            floating = (low, sys.float_info.max, 0.0)
        elif p.type == 'integer' and p.choices is not None:
            numbers = [int(m) for m in p.choices]
            integer = (min(numbers), max(numbers), 1)
        elif p.type == 'integer' and (p.positive or p.minimum is not None):
            low = 1 if p.positive else int(math.ceil(p.minimum))
            if p.minimum is not None:
                low = max(low, int(math.ceil(p.minimum)))
            integer = (low, INT64_MAX, 1)
        constraints = requirement(p)
        if p.exceeds:
            constraints += ', %s %s' % (_longer(p), p.exceeds.lstrip('~').replace('/', '.'))
        default = list(p.default) if isinstance(p.default, tuple) else p.default
        description = p.description + (' [%s]' % p.unit if p.unit else '')
        declarations.append(Ros2Declaration(p.ros2_name, ROS2_TYPES[p.type], default,
                                            description, p.read_only, constraints,
                                            floating, integer))
    return tuple(declarations)


def get_param_from(parameters, values):
    """A ``get_param(name, default)`` for read_parameters over ``values``, a mapping of ROS 2
    names (``max_dt``, ``ground_truth.marker_x``) to the values set: a section is the mapping
    of its members in ``values`` (``default`` when none is)."""
    by_name = {p.name: p for p in parameters}
    by_section = {s.name: members(parameters, s) for s in sections(parameters)}

    def get_param(name, default=None):
        if name in by_section:
            mapping = {m.key: values[m.ros2_name] for m in by_section[name]
                       if m.ros2_name in values}
            return mapping if mapping else default
        ros2_name = by_name[name].ros2_name if name in by_name else name
        return values.get(ros2_name, default)
    return get_param


# --- docs -----------------------------------------------------------------------------

def _number(value):
    if isinstance(value, int):
        return '%d' % value
    words = repr(value)
    if 'e' in words or len(words) > 8:
        mantissa, _, exponent = ('%g' % value).partition('e')
        words = mantissa + ('e%d' % int(exponent) if exponent else '')
    return words


def _literal(value):
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (int, float)):
        return _number(value)
    if isinstance(value, (list, tuple)):
        return '[%s]' % ', '.join(_literal(v) for v in value)
    return str(value)


def _cell(words):
    return words.replace('|', '\\|').replace('\n', ' ')


def markdown_table(parameters):
    """The Markdown table of ``parameters`` (a section's row before its members'), one line
    per row, ending in a newline."""
    lines = ['| parameter | type | default | unit | must be | at run time | meaning |',
             '|---|---|---|---|---|---|---|']
    done = set()
    for p in parameters:
        s = p.section
        if s is not None and s.name not in done:
            done.add(s.name)
            keys = ', '.join(m.key for m in members(parameters, s))
            lines.append('| `%s` | mapping | %s |  | %s | read-only | %s |' % (
                s.name, 'none' if s.complete else '`{}`',
                _cell('a mapping of ' + keys), _cell(s.description)))
        must_be = requirement(p)
        if p.exceeds:
            must_be += ', %s `%s`' % (_longer(p), p.exceeds)
        lines.append('| `%s` | %s | %s | %s | %s | %s | %s |' % (
            p.name, p.type, 'none' if p.default is None else '`%s`' % _cell(_literal(p.default)),
            _cell(p.unit), _cell(must_be), 'read-only' if p.read_only else 'reconfigurable',
            _cell(p.description)))
    return '\n'.join(lines) + '\n'


# --- the parameters shared by the nodes ----------------------------------------------------

# The robot's parameters: the keys of a params file (project1.core.params_file).
_NOMINAL = RobotGeometry()
GROUND_TRUTH = Section(
    '~ground_truth', "where the ground truth's marker sits on the robot and how its clock "
    "relates to the wheels' (a params file's `ground_truth:`); each key optional, any other "
    'refused')


def _double(name, default, description, unit='', **options):
    return Parameter(name, 'double', default, description, unit, **options)


ROBOT_PARAMETERS = (
    _double('~wheel_radius', _NOMINAL.wheel_radius, "r, the wheels' radius", 'm',
            positive=True),
    _double('~wheel_position_x', _NOMINAL.wheel_position_x,
            'l, half the wheel base (along x)', 'm', positive=True),
    _double('~wheel_position_y', _NOMINAL.wheel_position_y, 'w, half the track (along y)',
            'm', positive=True),
    _double('~encoder_cpr', _NOMINAL.encoder_cpr, 'N, encoder counts per motor revolution',
            'counts', positive=True),
    _double('~gear_ratio', _NOMINAL.gear_ratio, 'T, motor revolutions per wheel revolution',
            positive=True),
) + tuple(
    _double('~ground_truth/' + key, default, description, unit, section=GROUND_TRUTH)
    for (key, default), (description, unit) in zip(GroundTruthExtrinsics().as_dict().items(), (
        ("the marker's x in `base_link`", 'm'),
        ("the marker's y in `base_link`", 'm'),
        ("the marker's yaw minus the robot's heading", 'rad'),
        ('ground-truth time minus wheel time (a ground-truth stamp minus this is the wheel '
         'time it shows)', 's'))))

WHEEL_NAMES = Parameter(
    '~wheel_names', 'string_array', WHEELS, 'the JointState names of the four wheels',
    length=4, distinct=True, item='joint name', items=WHEELS)

# --- fw_omnidirectional_robot_node ---------------------------------------------------------

# Planar odometry: x, y and yaw are estimated; z, roll and pitch are not (a large variance,
# not 1e308, which breaks filters that invert it).
DEFAULT_POSE_COVARIANCE = (1e-3, 1e-3, 1e6, 1e6, 1e6, 1e-2)
DEFAULT_TWIST_COVARIANCE = (1e-3, 1e-3, 1e6, 1e6, 1e6, 1e-2)
# With a noise model the x, y, yaw variances start here (the odom frame's origin is where
# the odometry starts: known exactly) and grow; z, roll, pitch keep the diagonal's.
DEFAULT_INITIAL_POSE_COVARIANCE = (0.0, 0.0, 0.0)

NOISE = Section(
    '~' + NOISE_SECTION, "the odometry's noise model (a params file's `odometry_noise:`, as "
    "`calibrate` writes it): with it `odom`'s x, y, yaw covariance is propagated and its "
    'twist covariance follows the motion; all five terms or none',
    complete=True, unknown='is not a noise model term (the terms: {known})',
    missing='is missing (a noise model needs all of {known})')
_NOISE_TERMS = {
    'along_variance_per_metre': ('m^2/m', 'variance along the direction of travel, per '
                                          'metre travelled'),
    'across_variance_per_metre': ('m^2/m', 'variance across it (sideways), per metre '
                                           'travelled'),
    'heading_variance_per_metre': ('rad^2/m', 'heading variance per metre travelled'),
    'heading_variance_per_radian': ('rad^2/rad', 'heading variance per radian turned'),
    'position_variance_per_radian': ('m^2/rad', 'variance along and across alike, per '
                                                'radian turned'),
}
assert tuple(_NOISE_TERMS) == OdometryNoise.keys()

# fw_omnidirectional_robot_node's, read by project1.core.config.OdometryNodeConfig.
ODOMETRY_NODE_PARAMETERS = validate((
    _double('initial_x', 0.0, 'initial x in `odom`; in the node\'s namespace, not private '
            '(`/initial_x` at the top level), set by the launch file\'s arg of that name', 'm'),
    _double('initial_y', 0.0, 'initial y in `odom`; as `initial_x`', 'm'),
    _double('initial_theta', 0.0, 'initial heading in `odom`; as `initial_x`', 'rad'),
) + ROBOT_PARAMETERS + (
    Parameter('~velocity_source', 'string', VelocitySource.TICKS.value,
              'where the wheel speeds come from: `ticks`, differences of the encoder counts '
              '(as the original), or `rpm`, the JointState velocity field',
              choices=VelocitySource),
    Parameter('~odometry_integration_type', 'integer', int(IntegrationMethod.EULER),
              'the integration method at start-up; dynamic_reconfigure changes it at run time '
              '(from the next message)', choices=IntegrationMethod, read_only=False),
    WHEEL_NAMES,
    Parameter('~odom_frame', 'string', 'odom', "the odometry's frame"),
    Parameter('~base_frame', 'string', 'base_link', "the robot's frame"),
    Parameter('~world_frame', 'string', 'world', "the ground truth's frame"),
    Parameter('~publish_tf', 'bool', True, 'broadcast `odom` -> `base_link`'),
    Parameter('~align_to_ground_truth', 'bool', False,
              'static `world` -> `odom` that puts the odometry pose at the first ground-truth '
              'stamp (minus `ground_truth/time_offset`) on the robot pose under that marker '
              'pose (right also when the robot moved before it, up to 10 s of odometry back; '
              'an older ground-truth stamp gets the oldest pose kept and a warning saying how '
              'much older; a `set_pose` before it forgets the poses before the `set_pose`); '
              'the demo sets it'),
    Parameter('~ground_truth_topic', 'string', 'robot/pose',
              'where the ground-truth pose (geometry_msgs/PoseStamped) comes from'),
    Parameter('~pose_covariance_diagonal', 'double_array', DEFAULT_POSE_COVARIANCE,
              "x, y, z, roll, pitch, yaw variances of `odom`'s pose (with a noise model only "
              'z, roll, pitch)', 'm^2, rad^2', positive=True, length=6, item='variance'),
    Parameter('~twist_covariance_diagonal', 'double_array', DEFAULT_TWIST_COVARIANCE,
              'the same for the body twist (with a noise model only z, roll, pitch)',
              '(m/s)^2, (rad/s)^2', positive=True, length=6, item='variance'),
) + tuple(
    _double('%s/%s' % (NOISE.name, key), None, description, unit, minimum=0, section=NOISE)
    for key, (unit, description) in _NOISE_TERMS.items()
) + (
    Parameter('~initial_pose_covariance', 'double_array', DEFAULT_INITIAL_POSE_COVARIANCE,
              'x, y, yaw variances the propagated covariance starts from, at start-up, on '
              '`set_pose` and on a time-jump reset', 'm^2, rad^2', minimum=0, length=3,
              item='variance', items=('x', 'y', 'yaw')),
    _double('~max_dt', DEFAULT_MAX_DT,
            'a longer gap between messages is not integrated (re-anchored)', 's',
            positive=True),
    _double('~max_wheel_speed', DEFAULT_MAX_WHEEL_SPEED,
            'a faster apparent wheel speed (counter reset, encoder jump) is not integrated',
            'rad/s', positive=True),
    _double('~time_jump_threshold', DEFAULT_TIME_JUMP_THRESHOLD,
            'a stamp further back than this is a time jump (bag loop, clock reset)', 's',
            positive=True),
    Parameter('~reset_on_time_jump', 'bool', True,
              'after a time jump also reset the pose to the initial pose'),
    _double('~warning_period', 5.0,
            'at most one warning per reason in this time (with the count held back)', 's',
            positive=True),
    Parameter('~input_queue_size', 'integer', 100000,
              'wheel_states messages waiting for the work thread; beyond this they are '
              'dropped (counted)', 'messages', minimum=1),
    # 20 times the wheels' rate: a backlog goes out at a pace that subscribers with small
    # queues (rosbag record's 100 per topic) keep up with.
    _double('~max_rate', 1000.0,
            'odometry updates per second at most, so a backlog goes out at a pace '
            'subscribers keep up with (0: no limit)', '1/s', minimum=0),
    _double('~diagnostics_period', 1.0,
            'wall-clock period of `/diagnostics` (it goes on while /clock pauses)', 's',
            positive=True),
    _double('~master_check_period', 1.0,
            'how often the node checks that the master still knows it (0: off)', 's',
            minimum=0),
))
