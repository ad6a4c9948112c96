"""Shared pytest fixtures: where the course bags are, and how to say they are absent; what
`make noetic-check`'s interpreter prints that the system's does not; which tests need ROS.

The tests run with ROS 1 (`make unit-test`, `make noetic-check`) and without it
(`make core-check`: the plain Python package, project1-core, installed in a venv with no
ROS package at all). Without ROS 1's Python packages, a test that needs them skips: one
marked ``needs_ros``, or one whose own code imports ROS (a ROS package, or a module of the
ROS-bound layers, which the plain package leaves out): its ModuleNotFoundError becomes a
skip. A test module that imports ROS at its top level is not collected there (the report's
header names them). A ROS-free layer that imports ROS stays a failure: the import must come
from the test itself (or a ROS-bound module), not from the layers under test. This file and
tests/testsupport's ROS-free helpers (course_bags, rosbags_support, reference_equations)
import without ROS; its other helpers are the rostest nodes' (rospy).
"""

import ast
import importlib.util
import os

import pytest

from testsupport.course_bags import CourseBagMissing, course_bag_path

# ROS 1's Python packages (the ones the tests use), and the project's modules that need
# them (not in the plain package).
ROS_PACKAGES = frozenset((
    'rospy', 'genpy', 'rosbag', 'roslib', 'rosgraph', 'rosgraph_msgs', 'rostest', 'roslaunch',
    'rosunit', 'genmsg', 'roslz4', 'tf2_ros', 'tf2_py', 'message_filters', 'dynamic_reconfigure',
    'std_msgs', 'std_srvs', 'sensor_msgs', 'geometry_msgs', 'nav_msgs', 'tf2_msgs',
    'diagnostic_msgs', 'rclpy', 'rosidl_runtime_py'))
ROS_BOUND_MODULES = ('project1.ros1', 'project1.ros2', 'project1_calibration.ros1',
                     'project1.msg', 'project1.srv', 'project1.cfg')


def _importable(name):
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


# True under ROS 1 (with_ros.sh, the noetic-check venv); False in make core-check's venv.
ROS_AVAILABLE = all(_importable(name) for name in ('genpy', 'rosbag', 'rospy'))

needs_ros = pytest.mark.needs_ros


def course_bag(name):
    """Path of a recorded course bag in ../shared/bags; skips (fails under CI) when absent."""
    try:
        return course_bag_path(name)
    except CourseBagMissing as missing:
        if missing.must_fail:
            pytest.fail(str(missing))
        pytest.skip(str(missing))


# `make noetic-check` runs the unit tests under Python 3.8, where the system's compiled ROS
# extensions (built for its own Python) cannot load. rosbag then says, on import, that its
# LZ4 extension (roslz4) is missing, on the stderr of every command that reads bags.
NOETIC_CHECK = os.environ.get('PROJECT1_NOETIC_CHECK') == '1'
ROSBAG_WITHOUT_ROSLZ4 = 'Failed to load Python extension for LZ4 support.'


def command_stderr(stderr):
    """A command's stderr without rosbag's roslz4 note under noetic-check (unchanged elsewhere,
    where that note would be a real fault of the installation)."""
    if not NOETIC_CHECK:
        return stderr
    return ''.join(line for line in stderr.splitlines(True)
                   if not line.startswith(ROSBAG_WITHOUT_ROSLZ4))


PROGRESS_PREFIXES = ('reading ', 'odometry ', 'writing ')


def run_main(main, argv):
    """(exit status) of a command's ``main(argv)``: 0, or its SystemExit code."""
    try:
        main([str(a) for a in argv])
        return 0
    except SystemExit as exit_:
        return exit_.code


def split_progress(err, prefixes=PROGRESS_PREFIXES):
    """(stderr lines that are not progress lines, the progress lines)."""
    lines = err.splitlines()
    progress = [line for line in lines if line.startswith(prefixes)]
    return [line for line in lines if not line.startswith(prefixes)], progress


# --- tests that need ROS, without ROS ----------------------------------------------------------

TESTS_DIR = os.path.dirname(os.path.abspath(__file__))
NO_ROS = 'needs ROS 1 (%s), not importable here (the plain package: make core-check)'


def _is_ros(name):
    return bool(name) and (name.split('.')[0] in ROS_PACKAGES or any(
        name == module or name.startswith(module + '.') for module in ROS_BOUND_MODULES))


def _module_level_imports(path):
    """The modules a test file imports unconditionally at its top level (not in functions,
    nor in try: blocks, which are optional imports)."""
    with open(path) as stream:
        tree = ast.parse(stream.read(), path)
    names = []
    for node in tree.body:
        if isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and not node.level:
            names += [node.module] + ['%s.%s' % (node.module, alias.name)
                                      for alias in node.names]
    return names


def _ros_import(path, seen=()):
    """The ROS module a test file needs to be imported (through the test modules it imports
    too), or None."""
    folder = os.path.dirname(path)
    for name in _module_level_imports(path):
        if _is_ros(name):
            return name
        sibling = os.path.join(folder, name.split('.')[0] + '.py')
        if name.startswith('test') and os.path.isfile(sibling) and sibling not in seen:
            found = _ros_import(sibling, seen + (path,))
            if found:
                return found
    return None


def _ros_test_modules():
    """{path relative to this folder: the ROS module it imports} of the test modules that
    cannot be imported without ROS."""
    found = {}
    for folder in ('unit',):
        directory = os.path.join(TESTS_DIR, folder)
        for name in sorted(os.listdir(directory)):
            if name.startswith('test') and name.endswith('.py'):
                needed = _ros_import(os.path.join(directory, name))
                if needed:
                    found[os.path.join(folder, name)] = needed
    return found


# Without ROS, the test modules whose imports need it are not collected (pytest reads
# collect_ignore from here); the header says which.
ROS_TEST_MODULES = {} if ROS_AVAILABLE else _ros_test_modules()
collect_ignore = sorted(ROS_TEST_MODULES)


def pytest_configure(config):
    config.addinivalue_line('markers', 'needs_ros: needs ROS 1\'s Python packages (genpy, '
                                       'rosbag, the message classes); skipped without them')


def _not_collected():
    return ['ROS 1 not importable: the tests that need it skip; not collected, as their '
            'imports need ROS:'] + ['  %s (%s)' % item for item in sorted(ROS_TEST_MODULES.items())]


def pytest_report_header(config):
    return None if ROS_AVAILABLE else _not_collected()


def pytest_terminal_summary(terminalreporter):
    if not ROS_AVAILABLE:  # (the header does not show under -q)
        for line in _not_collected():
            terminalreporter.write_line(line)


def pytest_collection_modifyitems(config, items):
    if ROS_AVAILABLE:
        return
    skip = pytest.mark.skip(reason=NO_ROS % 'genpy, rosbag, the message packages')
    for item in items:
        if item.get_closest_marker('needs_ros'):
            item.add_marker(skip)


def _module_of(filename):
    """The dotted module name of a file of the project's packages (installed or not)."""
    parts = os.path.normpath(os.path.abspath(filename)).split(os.sep)
    for top in ('project1', 'project1_calibration'):
        if top in parts:
            names = parts[len(parts) - 1 - parts[::-1].index(top):]
            names[-1] = os.path.splitext(names[-1])[0]
            if names[-1] == '__init__':
                names.pop()
            return '.'.join(names)
    return None


def _asks_for_ros(error):
    """Whether a ModuleNotFoundError is a test's own need of ROS: a ROS module is missing,
    and the import statement that failed is the test's, or a ROS-bound module's (not one
    of the ROS-free layers', which would be the fault to report)."""
    if not isinstance(error, ModuleNotFoundError) or not _is_ros(error.name):
        return False
    files = []
    traceback = error.__traceback__
    while traceback is not None:
        files.append(traceback.tb_frame.f_code.co_filename)
        traceback = traceback.tb_next
    files = [name for name in files if not name.startswith('<')]  # not importlib's own
    if not files:
        return False
    importer = os.path.abspath(files[-1])
    return importer.startswith(TESTS_DIR + os.sep) or _is_ros(_module_of(importer))


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    if ROS_AVAILABLE or call.excinfo is None or call.when not in ('setup', 'call'):
        return
    error = call.excinfo.value
    if _asks_for_ros(error):
        report = outcome.get_result()
        report.outcome = 'skipped'
        report.longrepr = (str(item.fspath), item.location[1],
                           'Skipped: ' + NO_ROS % error.name)
