"""The nodes' parameter definitions (project1.core.parameters, project1_calibration.parameters)
are the one source: the configs read exactly them, refusals say their words, ROS 2
declarations and the docs' tables come from them, and the launch files' args and the
dynamic_reconfigure cfg agree with them."""

import ast
import dataclasses
import glob
import importlib.util
import inspect
import math
import os
import re
import subprocess
import sys
import types
import xml.etree.ElementTree as ElementTree

import pytest

from project1.core.config import OdometryNodeConfig
from project1.core.integration import IntegrationMethod
from project1.core.interface import NODE_NAME
from project1.core.odometry_noise import OdometryNoise
from project1.core.parameters import (
    ODOMETRY_NODE_PARAMETERS,
    TYPES,
    ConfigError,
    Parameter,
    Section,
    defaults,
    find,
    get_param_from,
    markdown_table,
    members,
    number_words,
    read_parameters,
    requirement,
    ros2_declarations,
    sections,
    validate,
)
from project1_calibration.parameters import (
    CALIBRATION_NODE_PARAMETERS,
    DEFAULT_OUTPUT,
    CalibrationNodeConfig,
)
from project1_calibration.running import RunningCalibration

INT64_MAX = 9223372036854775807          # ROS 2's integer parameters are int64
SMALLEST_POSITIVE = math.ldexp(1.0, -1074)  # the smallest positive (subnormal) double
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TABLES = {'odometry': ODOMETRY_NODE_PARAMETERS, 'calibration': CALIBRATION_NODE_PARAMETERS}
CONFIGS = {'odometry': OdometryNodeConfig, 'calibration': CalibrationNodeConfig}
NODE_TABLES = {NODE_NAME: ODOMETRY_NODE_PARAMETERS,
               'calibration_node': CALIBRATION_NODE_PARAMETERS}


def server(values):
    return lambda name, default=None: values.get(name, default)


@pytest.fixture(autouse=True)
def writable_cwd(tmp_path, monkeypatch):
    """The calibration node's ~output default is relative: checked in a writable directory."""
    monkeypatch.chdir(tmp_path)


def nested(parameters, values):
    """{name: value} of definitions as a ROS 1 parameter server holds them: a section's
    members in the section's mapping."""
    server_values = {}
    for name, value in values.items():
        p = find(parameters, name)
        if p.section is None:
            server_values[name] = value
        else:
            server_values.setdefault(p.section.name, {})[p.key] = value
    return server_values


def configured(table, values):
    return CONFIGS[table].from_params(server(nested(TABLES[table], values)))


# --- the definitions and the configs ---------------------------------------------------

@pytest.mark.parametrize('table', TABLES)
def test_the_definitions_are_complete(table):
    parameters = TABLES[table]
    assert len({p.name for p in parameters}) == len(parameters)
    for p in parameters:
        assert p.type in TYPES and p.description and requirement(p), p.name
        assert p.name.startswith('~') or p.name.startswith('initial_'), p.name


@pytest.mark.parametrize('table', TABLES)
def test_the_config_asks_for_exactly_the_defined_parameters(table):
    asked = []

    def get_param(name, default=None):
        asked.append(name)
        return default

    CONFIGS[table].from_params(get_param)
    expected = []
    for p in TABLES[table]:
        name = p.section.name if p.section else p.name
        if name not in expected:
            expected.append(name)
    assert asked == expected


def test_the_config_defaults_are_the_definitions():
    assert OdometryNodeConfig.from_params(server({})) == OdometryNodeConfig()
    assert CalibrationNodeConfig.from_params(server({})) == CalibrationNodeConfig(
        output=os.path.abspath(DEFAULT_OUTPUT))
    assert CalibrationNodeConfig().output == DEFAULT_OUTPUT
    assert defaults(ODOMETRY_NODE_PARAMETERS)['~odometry_integration_type'] is \
        IntegrationMethod.EULER


def test_the_running_calibration_has_the_nodes_defaults():
    signature = inspect.signature(RunningCalibration.__init__)
    config = CalibrationNodeConfig()
    for name, value in config.limits().items():
        assert signature.parameters[name].default == value, name


def changed(p, tmp_path):
    """A valid value of ``p`` other than its default."""
    if p.name == '~output':
        return str(tmp_path / 'elsewhere.yaml')
    if p.default is None:  # a complete section's member
        return 0.25
    if p.choices is not None:
        other = next(m for m in p.choices if m is not p.checked(p.default))
        return int(other) if p.type == 'integer' else other.value
    if p.type == 'bool':
        return not p.default
    if p.type == 'integer':
        return p.default + 1
    if p.type == 'double':  # halved: ~min_interval stays below ~max_interval
        return p.default / 2.0 if p.default else 0.5
    if p.type == 'string':
        return p.default + '_x'
    if p.type == 'double_array':
        return [v + 1.0 for v in p.default]
    return list(reversed(p.default))


@pytest.mark.parametrize('table', TABLES)
def test_every_definition_reaches_the_config(table, tmp_path):
    parameters = TABLES[table]
    plain = configured(table, {})
    for p in parameters:
        values = {p.name: changed(p, tmp_path)}
        if p.section is not None and p.section.complete:
            values = {m.name: 0.25 for m in members(parameters, p.section)}
            values[p.name] = 0.5
        assert configured(table, values) != plain, p.name


def bad(p):
    """A value ``p`` refuses with its requirement's words."""
    if p.choices is not None:
        return 'nonsense'
    if p.type == 'bool':
        return 'false'
    if p.type == 'integer':
        return 0.5
    if p.type == 'double':
        if p.positive:
            return 0.0
        return math.nan if p.minimum is None else p.minimum - 1
    if p.type == 'string':
        return ''
    if p.type == 'double_array':
        return [1.0] * (p.length - 1)
    return ['same'] * p.length


@pytest.mark.parametrize('table', TABLES)
def test_a_refusal_says_the_definitions_words(table):
    parameters = TABLES[table]
    for p in parameters:
        if p.check is not None:
            continue  # ~output: its own words (tests/unit/test_calibration_running.py)
        value = bad(p)
        values = {p.name: value}
        if p.section is not None and p.section.complete:
            values = {m.name: 0.0 for m in members(parameters, p.section)}
            values[p.name] = value
        with pytest.raises(ConfigError) as error:
            read_parameters(parameters, server(nested(parameters, values)))
        assert str(error.value) == '%s must be %s, got %r' % (p.name, requirement(p), value)


def test_a_section_is_all_or_nothing_when_complete():
    terms = {'~odometry_noise/' + key: 1e-4 for key in OdometryNoise.keys()}
    assert configured('odometry', terms).noise == OdometryNoise(*(1e-4,) * 5)
    del terms['~odometry_noise/heading_variance_per_radian']
    with pytest.raises(ConfigError, match='^~odometry_noise/heading_variance_per_radian is '
                                          'missing'):
        configured('odometry', terms)
    assert configured('odometry', {}).noise is None


# --- the definitions' own rules, on definitions made here -------------------------------

def double(name, default=1.0, **options):
    return Parameter(name, 'double', default, 'a number', **options)


@pytest.mark.parametrize('make, message', [
    (lambda: Parameter('~x', 'float', 1.0, 'd'),
     "~x: type 'float' is not one of ('bool', 'integer', 'double', 'string', 'double_array', "
     "'string_array')"),
    (lambda: double('~a/b', section=Section('~s', 'd')), '~a/b is not named in its section ~s'),
    (lambda: double('~c', check=lambda name, value: value),
     '~c: a check of its own needs its words (must_be)'),
])
def test_a_malformed_definition_is_refused_naming_it(make, message):
    with pytest.raises(ValueError) as error:
        make()
    assert str(error.value) == message


INCOMPLETE = Section('~s', 'd')


@pytest.mark.parametrize('parameters, message', [
    ((double('~x'), double('~x')), '~x is defined twice'),
    ((double('~b', exceeds='~a'), double('~a')), '~b exceeds ~a, which is not defined before it'),
    ((double('~x', None),), '~x has no default'),
    ((double('~s/x', None, section=INCOMPLETE),), '~s/x has no default'),  # not all-or-nothing
    ((double('~x', -1.0, positive=True),), '~x must be a finite positive number, got -1.0'),
])
def test_definitions_that_do_not_hang_together_are_refused(parameters, message):
    with pytest.raises(ValueError) as error:
        validate(parameters)
    assert str(error.value) == message


def test_a_default_with_a_check_of_its_own_is_not_checked_in_advance():
    calls = []
    p = double('~out', 'here', check=lambda name, value: calls.append(value) or value,
               must_be='somewhere writable')
    assert validate((p,)) == (p,) and calls == []


def test_definitions_are_not_changed_in_place():
    """Sections are compared and looked up as values (sections(), members()); a change would
    go unseen where a copy was taken."""
    declaration = ros2_declarations((double('~x'),))[0]
    for value, field in ((Section('~s', 'd'), 'complete'), (double('~x'), 'default'),
                         (declaration, 'default')):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(value, field, None)


def test_number_words_without_options():
    assert number_words() == 'a finite number'


def test_an_exceeding_parameter_must_be_strictly_more():
    parameters = (double('~a'), double('~b', 2.0, exceeds='~a'))
    assert read_parameters(parameters, server({'~b': 1.5}))['~b'] == 1.5
    with pytest.raises(ConfigError) as error:
        read_parameters(parameters, server({'~b': 1.0}))
    assert str(error.value) == '~b must be more than ~a (1), got 1.0'
    seconds = (double('~a', unit='s'), double('~b', 2.0, unit='s', exceeds='~a'))
    with pytest.raises(ConfigError, match=r'^~b must be longer than ~a \(1\), got 0.5$'):
        read_parameters(seconds, server({'~b': 0.5}))


def test_a_string_list_holds_non_empty_strings_and_repeats_only_if_allowed():
    names = Parameter('~names', 'string_array', ('a', 'b'), 'names', length=2, item='name')
    assert names.checked(['a', 'a']) == ('a', 'a')
    for value in (['a', 5], ['a', ''], ['a']):
        with pytest.raises(ConfigError, match=r'^~names must be 2 names, got '):
            names.checked(value)
    distinct = dataclasses.replace(names, distinct=True)
    with pytest.raises(ConfigError, match=r'^~names must be 2 distinct names, got '):
        distinct.checked(['a', 'a'])


def test_refusals_of_a_complete_sections_keys_list_them():
    keys = ', '.join(OdometryNoise.keys())
    terms = {key: 1e-4 for key in OdometryNoise.keys()}
    del terms['along_variance_per_metre']
    with pytest.raises(ConfigError) as error:
        OdometryNodeConfig.from_params(server({'~odometry_noise': terms}))
    assert str(error.value) == ('~odometry_noise/along_variance_per_metre is missing (a noise '
                                'model needs all of %s)' % keys)
    terms.update(along_variance_per_metre=1e-4, sideways=1e-4)
    with pytest.raises(ConfigError) as error:
        OdometryNodeConfig.from_params(server({'~odometry_noise': terms}))
    assert str(error.value) == ('~odometry_noise/sideways is not a noise model term (the '
                                'terms: %s)' % keys)


def test_ros2_ranges_and_words_of_definitions_made_here():
    section = Section('~s', 'd')
    declared = {d.name: d for d in ros2_declarations((
        Parameter('~count', 'integer', 3, 'a count', positive=True),
        Parameter('~at_least', 'integer', 3, 'a count', minimum=2.5),
        double('~rate', unit='Hz', positive=True),
        double('~s/low', 1.0, section=section),
        double('~high', 2.0, exceeds='~s/low'),
        double('~free'),
    ))}
    assert declared['count'].integer_range == (1, INT64_MAX, 1)
    assert declared['at_least'].integer_range == (3, INT64_MAX, 1)
    assert declared['rate'].floating_point_range == (SMALLEST_POSITIVE, sys.float_info.max, 0.0)
    assert declared['rate'].description == 'a number [Hz]'
    assert declared['free'].description == 'a number'
    assert declared['free'].floating_point_range is None
    assert declared['high'].additional_constraints == 'a finite number, more than s.low'


def test_the_docs_table_writes_numbers_and_cells_as_read():
    table = markdown_table((
        double('~tiny', 1e-05), double('~seven', 1.234567), double('~long', 12345.6789),
        double('~big', 12345678.0), double('~plain', 0.5),
        Parameter('~odd', 'string', 'x', 'one | two\nthree'),
    )).splitlines()
    rows = {row.split(' | ')[0][3:-1]: row for row in table[2:]}
    assert '| `1e-5` |' in rows['~tiny']
    assert '| `1.234567` |' in rows['~seven']
    assert '| `12345.7` |' in rows['~long']
    assert '| `1.23457e7` |' in rows['~big']
    assert '| `0.5` |' in rows['~plain']
    assert rows['~odd'].endswith('| one \\| two three |')


# --- ROS 2 -------------------------------------------------------------------------------

@pytest.mark.parametrize('table', TABLES)
def test_ros2_declarations(table):
    parameters = TABLES[table]
    declarations = {d.name: d for d in ros2_declarations(parameters)}
    assert len(declarations) == len(parameters)  # sections flattened, not declared
    for p in parameters:
        d = declarations[p.name.lstrip('~').replace('/', '.')]
        assert d.type == 'PARAMETER_' + p.type.upper()
        assert d.read_only == p.read_only and p.description in d.description
        assert d.additional_constraints.startswith(requirement(p))
        assert d.default == (list(p.default) if isinstance(p.default, tuple) else p.default)
        if p.type == 'double' and p.positive:
            assert d.floating_point_range[0] == SMALLEST_POSITIVE
        if p.type == 'double' and p.minimum is not None:
            assert d.floating_point_range[0] == p.minimum
        if p.type == 'double' and not (p.positive or p.minimum is not None):
            assert d.floating_point_range is None
        if p.type != 'double':
            assert d.floating_point_range is None
        if p.type != 'integer':
            assert d.integer_range is None
    assert [d.name for d in declarations.values() if not d.read_only] == (
        ['odometry_integration_type'] if table == 'odometry' else [])


def test_ros2_ranges():
    declarations = {d.name: d for d in ros2_declarations(ODOMETRY_NODE_PARAMETERS)}
    assert declarations['odometry_integration_type'].integer_range == (0, 2, 1)
    assert declarations['input_queue_size'].integer_range == (1, INT64_MAX, 1)
    assert declarations['max_rate'].floating_point_range == (0.0, sys.float_info.max, 0.0)
    assert declarations['odometry_noise.along_variance_per_metre'].default is None
    calibration = {d.name: d for d in ros2_declarations(CALIBRATION_NODE_PARAMETERS)}
    assert calibration['max_interval'].additional_constraints == (
        'a finite positive number, longer than min_interval')


def test_a_ros2_nodes_flat_values_read_as_the_ros1_nodes():
    flat = {'max_dt': 2.0, 'initial_x': 1.5, 'ground_truth.marker_x': 0.03,
            'odometry_integration_type': 2, 'wheel_names': ['a', 'b', 'c', 'd']}
    flat.update({'odometry_noise.' + key: 1e-4 for key in OdometryNoise.keys()})
    ros1 = {'~max_dt': 2.0, 'initial_x': 1.5, '~ground_truth': {'marker_x': 0.03},
            '~odometry_integration_type': 2, '~wheel_names': ['a', 'b', 'c', 'd'],
            '~odometry_noise': {key: 1e-4 for key in OdometryNoise.keys()}}
    config = OdometryNodeConfig.from_params(get_param_from(ODOMETRY_NODE_PARAMETERS, flat))
    assert config == OdometryNodeConfig.from_params(server(ros1))
    assert config.noise is not None and config.method is IntegrationMethod.EXACT
    del flat['odometry_noise.across_variance_per_metre']
    with pytest.raises(ConfigError, match='across_variance_per_metre is missing'):
        OdometryNodeConfig.from_params(get_param_from(ODOMETRY_NODE_PARAMETERS, flat))
    assert OdometryNodeConfig.from_params(get_param_from(ODOMETRY_NODE_PARAMETERS, {})) == \
        OdometryNodeConfig()


def test_the_definitions_need_no_ros():
    code = ('import sys; import project1.core.parameters, project1_calibration.parameters; '
            'print(sorted({m.split(".")[0] for m in sys.modules} & {"rospy", "rclpy", '
            '"roslaunch", "genpy", "rosgraph"}))')
    result = subprocess.run([sys.executable, '-c', code], stdout=subprocess.PIPE,
                            universal_newlines=True, check=True)
    assert result.stdout.strip() == '[]'


# --- docs --------------------------------------------------------------------------------

def parameter_tables():
    spec = importlib.util.spec_from_file_location(
        'parameter_tables', os.path.join(ROOT, 'scripts', 'parameter_tables.py'))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_docs_tables_are_the_definitions():
    """Each table between <!-- parameters:KEY --> markers in README.md or docs/*.md is what
    the definitions give (scripts/parameter_tables.py --write rewrites them); each node's
    stands somewhere."""
    tables = parameter_tables()
    found = []
    for path in tables.doc_files(ROOT):
        with open(path) as stream:
            text = stream.read()
        found += tables.marked_keys(text)
        marked = [match.group(0) for match in tables.MARKED.finditer(text)]
        generated = [match.group(0) for match in tables.MARKED.finditer(tables.rewrite(text))]
        assert marked == generated, (
            '%s: a parameter table differs from its definitions; run '
            '/usr/bin/python3 scripts/parameter_tables.py --write' % os.path.relpath(path, ROOT))
    assert sorted(set(found)) == sorted(tables.TABLES)


def test_the_table_rewrite():
    tables = parameter_tables()
    text = 'before\n<!-- parameters:calibration_node any note -->\nold\n' \
           '<!-- /parameters:calibration_node -->\nafter\n'
    new = tables.rewrite(text)
    assert new.startswith('before\n<!-- parameters:calibration_node any note -->\n| parameter |')
    assert new.endswith('|\n<!-- /parameters:calibration_node -->\nafter\n')
    assert '| `~min_rpm` | double | `100.0` | rad/min | a finite positive number |' in new
    assert tables.rewrite(new) == new
    assert tables.rewrite(text, keys=['odometry_node']) == text
    with pytest.raises(ValueError, match='names no table'):
        tables.rewrite('<!-- parameters:nobody -->\n<!-- /parameters:nobody -->\n')


# --- the launch files and the dynamic_reconfigure cfg ------------------------------------

LAUNCH_FILES = sorted(glob.glob(os.path.join(ROOT, 'src', '*', 'launch', '*.launch')))
# Launch args that set a node parameter to something else than its definition's default.
NOT_THE_DEFAULT = {
    ('project1_calibration.launch', '~output'):
        "roslaunch starts a node in ROS_HOME, so the node's relative default lands in "
        "~/.ros too; the arg says that place outright, for the README's command lines",
}


def launch_parameters(path):
    """[(definitions, parameter name, the value the launch file gives it)]: <param>s at the
    top level (relative names, beside the node) and in the file's one node of ours."""
    root = ElementTree.parse(path).getroot()
    args = {arg.get('name'): arg.get('default') for arg in root.iter('arg')}
    nodes = [node for node in root.iter('node') if node.get('type') in NODE_TABLES]
    assert len(nodes) == 1, path
    node = nodes[0]
    parameters = NODE_TABLES[node.get('type')]
    placed = [(param, param.get('name')) for param in root.findall('param')] + \
        [(param, '~' + param.get('name')) for param in node.findall('param')]
    assert len(placed) == len(list(root.iter('param'))), '%s: a <param> elsewhere' % path
    found = []
    for param, name in placed:
        value = param.get('value')
        argument = re.fullmatch(r'\$\(arg (\w+)\)', value)
        found.append((parameters, name, args[argument.group(1)] if argument else value))
    return found


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=os.path.basename)
def test_launch_args_default_to_the_definitions(path):
    from roslaunch.loader import convert_value
    launch = os.path.basename(path)
    for parameters, name, value in launch_parameters(path):
        p = find(parameters, name)  # KeyError: the launch file sets an undefined parameter
        if (launch, name) in NOT_THE_DEFAULT:
            assert value != p.default, '%s: %s is the default now' % (launch, name)
            continue
        assert '$(' not in value, '%s: %s is %r' % (launch, name, value)
        assert p.checked(convert_value(value, 'auto')) == p.checked(p.default), (
            '%s: %s defaults to %r, its definition to %r' % (launch, name, value, p.default))


def test_every_documented_exception_is_a_launch_parameter():
    placed = {(os.path.basename(path), name)
              for path in LAUNCH_FILES for _, name, _ in launch_parameters(path)}
    assert set(NOT_THE_DEFAULT) <= placed


class FakeParameterGenerator:
    """dynamic_reconfigure's ParameterGenerator as a cfg script calls it, recording."""

    def __init__(self):
        self.added = []

    def const(self, name, type, value, description):
        return {'name': name, 'type': type, 'value': value, 'description': description}

    def enum(self, constants, description):
        return {'enum': constants, 'enum_description': description}

    def add(self, name, type, level, description, default=None, min=None, max=None,
            edit_method=''):
        self.added.append({'name': name, 'type': type, 'default': default, 'min': min,
                           'max': max, 'edit_method': edit_method})

    def generate(self, *args):
        return 0


def cfg_parameters(monkeypatch, path):
    generators = []
    generator = types.ModuleType('dynamic_reconfigure.parameter_generator_catkin')
    generator.ParameterGenerator = lambda: generators.append(FakeParameterGenerator()) or \
        generators[-1]
    for name in ('int_t', 'double_t', 'str_t', 'bool_t'):
        setattr(generator, name, name[:-2])
    monkeypatch.setitem(sys.modules, 'dynamic_reconfigure.parameter_generator_catkin',
                        generator)
    with open(path) as stream:
        source = stream.read()
    exec(compile(source, path, 'exec'), {'__name__': '__main__', 'exit': lambda status: None})
    return generators[0].added


def assert_agrees_with_the_definition(added):
    assert [entry['name'] for entry in added] == [
        p.name.lstrip('~') for p in ODOMETRY_NODE_PARAMETERS if not p.read_only]
    p = find(ODOMETRY_NODE_PARAMETERS, '~odometry_integration_type')
    entry = added[0]
    methods = list(p.choices)
    assert entry['type'] == 'int' and p.type == 'integer'
    assert p.checked(entry['default']) is p.checked(p.default)
    assert (entry['min'], entry['max']) == (int(min(methods)), int(max(methods)))
    assert [(c['value'], c['name'].lower()) for c in entry['edit_method']['enum']] == [
        (int(m), m.name.lower()) for m in methods]


def test_the_dynamic_reconfigure_cfg_has_the_definitions_values(monkeypatch):
    assert_agrees_with_the_definition(cfg_parameters(
        monkeypatch, os.path.join(ROOT, 'src', 'project1', 'cfg', 'dynamic_rec.cfg')))


def test_the_built_dynamic_reconfigure_config_has_them_too():
    generated = pytest.importorskip(
        'project1.cfg.dynamic_recConfig',
        reason='the generated dynamic_reconfigure module is not importable (no ROS 1, or the '
               'workspace is not built)')
    added = [dict(entry, edit_method=ast.literal_eval(entry['edit_method']))
             for entry in generated.config_description['parameters']]
    assert_agrees_with_the_definition(added)


def test_sections_are_listed_in_order():
    assert [s.name for s in sections(ODOMETRY_NODE_PARAMETERS)] == ['~ground_truth',
                                                                   '~odometry_noise']
    assert [s.name for s in sections(CALIBRATION_NODE_PARAMETERS)] == ['~ground_truth']
