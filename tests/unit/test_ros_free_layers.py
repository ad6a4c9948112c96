"""The layers that stand without ROS (project1.core, bags, evaluation, sim, offline, tools but
demo_report; project1_calibration's estimators and its calibrate command) import and work
with no ROS package at all, as the plain package project1-core (pyproject.toml) installs
them.

In a subprocess with a clean environment: this interpreter where it has no ROS (make
core-check's), else the interpreter of that venv (build/core-venv, no ROS in it) over the
packages under test when the venv is made, else this one; either way an import blocker on
sys.meta_path makes every ROS 1 module (rospy, genpy, rosbag, the message packages, ...)
raise ImportError and records each attempt. It imports every module of those layers, and
makes a bag round trip: a short simulated bag written, read back, odometry computed from it
(odometry_from_bag), evaluated, calibrated. No ROS import may
have been attempted, even one caught.
"""

import ast
import json
import os
import re
import subprocess
import sys

from conftest import ROS_AVAILABLE

import project1.core
import project1_calibration
from testsupport.course_bags import REPO_ROOT

CORE_VENV_PYTHON = REPO_ROOT / 'build' / 'core-venv' / 'bin' / 'python'
ROS_MODULES = ('rospy', 'genpy', 'rosbag', 'roslib', 'rosgraph', 'rospkg', 'catkin',
               'catkin_pkg', 'genmsg', 'roslz4', 'std_msgs', 'sensor_msgs', 'geometry_msgs',
               'nav_msgs', 'tf2_msgs', 'tf2_ros', 'tf2_py', 'diagnostic_msgs',
               'dynamic_reconfigure', 'message_filters', 'rclpy')
ROS_FREE_LAYERS = ('project1.core', 'project1.bags', 'project1.evaluation', 'project1.sim',
                   'project1.offline', 'project1.tools', 'project1_calibration',
                   'project1_calibration.tools')
# what those packages hold that needs ROS: left out of the imports here (nothing now)
ROS_BOUND = ()
# the subpackages that are not in the plain package (pyproject.toml)
ROS_PACKAGES = ('project1.ros1', 'project1.ros2', 'project1_calibration.ros1')

CHECK = r'''
import importlib, importlib.abc, json, os, pkgutil, sys

BLOCKED = set(json.loads(sys.argv[1]))
attempts = []


class RosBlocker(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in BLOCKED:
            attempts.append(name)
            raise ImportError('%s is blocked: this check runs without ROS' % name)
        return None


sys.meta_path.insert(0, RosBlocker())
layers, left_out, work = json.loads(sys.argv[2]), json.loads(sys.argv[3]), sys.argv[4]
imported = []
for layer in layers:
    package = importlib.import_module(layer)
    imported.append(layer)
    for info in pkgutil.iter_modules(package.__path__, layer + '.'):
        if info.name not in left_out and not info.ispkg:
            importlib.import_module(info.name)
            imported.append(info.name)

from project1.bags.course import read_course_bag
from project1.evaluation.bag_evaluation import evaluate_bag
from project1.tools import evaluate, odometry_from_bag, simulate_bag
from project1_calibration.fit import calibrate, prepare_course
from project1.core.frames import GroundTruthExtrinsics
from project1.core.kinematics import RobotGeometry

bag, out = os.path.join(work, 'sim.bag'), os.path.join(work, 'out.bag')
simulate_bag.main([bag, '--trajectory', 'freestyle', '--duration', '12', '--seed', '2',
                   '--wheel-radius', '0.072'])
data = read_course_bag(bag)
odometry_from_bag.main([bag, '--output', out])
evaluate.main([out, '--output-dir', os.path.join(work, 'evaluation')])
recorded = evaluate_bag(out)
result = calibrate([prepare_course(data, 'sim')], RobotGeometry(), GroundTruthExtrinsics())
print(json.dumps({
    'imported': imported, 'attempts': attempts,
    'ros_loaded': sorted(m for m in sys.modules if m.split('.')[0] in BLOCKED),
    'wheel_messages': len(data.wheels.stamps), 'poses': len(data.ground_truth.stamps),
    'odom_poses': len(recorded.evaluation.times), 'rmse': recorded.evaluation.rmse,
    'wheel_radius': result.estimates['wheel_radius'].value,
    'project1': list(sys.modules['project1'].__path__),
    'outputs': sorted(os.listdir(os.path.join(work, 'evaluation')))}))
'''


def source_path():
    """The sys.path entries the packages under test come from (the source tree under catkin,
    the venv's site-packages under make core-check)."""
    return os.pathsep.join(sorted({os.path.dirname(os.path.dirname(project1.core.__file__)),
                                   os.path.dirname(os.path.dirname(
                                       project1_calibration.__file__))}))


def interpreter():
    """This Python where ROS is not importable; else the core venv's once the venv is
    complete (its stamp is written last), else this one."""
    if ROS_AVAILABLE and CORE_VENV_PYTHON.is_file() and \
            (CORE_VENV_PYTHON.parent.parent / '.stamp').is_file():
        return str(CORE_VENV_PYTHON)
    return sys.executable


def test_the_layers_import_and_make_a_bag_round_trip_without_ros(tmp_path):
    environment = {'PATH': '/usr/bin:/bin', 'HOME': str(tmp_path), 'MPLBACKEND': 'Agg',
                   'PYTHONPATH': source_path(), 'PYTHONDONTWRITEBYTECODE': '1',
                   'PYTHONNOUSERSITE': '1', 'LC_ALL': 'C.UTF-8'}
    result = subprocess.run(
        [interpreter(), '-c', CHECK, json.dumps(ROS_MODULES), json.dumps(ROS_FREE_LAYERS),
         json.dumps(ROS_BOUND), str(tmp_path)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, universal_newlines=True,
        env=environment, cwd=str(tmp_path), timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report['attempts'] == [] and report['ros_loaded'] == [], report
    for module in ('project1.core.pipeline', 'project1.bags.wire', 'project1.bags.course',
                   'project1.bags.ros1_bag', 'project1.bags.ros2_bag',
                   'project1.evaluation.bag_evaluation', 'project1.evaluation.plotting',
                   'project1.sim.simulator', 'project1.offline.bag_odometry',
                   'project1.tools.evaluate', 'project1.tools.odometry_from_bag',
                   'project1.tools.simulate_bag', 'project1.tools.demo_report',
                   'project1_calibration.fit',
                   'project1_calibration.tools.calibrate'):
        assert module in report['imported']
    assert not [m for m in report['imported'] if m in ROS_BOUND or m.startswith(ROS_PACKAGES)]
    assert report['wheel_messages'] > 500 and report['poses'] > 1500
    assert report['odom_poses'] > 1000 and report['rmse'] < 0.5
    assert abs(report['wheel_radius'] - 0.072) < 0.002
    assert report['outputs'] == ['out_errors.png', 'out_groundtruth.tum', 'out_odometry.tum',
                                 'out_trajectory.png']


def test_the_plain_package_holds_the_ros_free_layers():
    """pyproject.toml lists exactly the ROS-free packages: every package of the source tree
    is either one of them or one of the ROS-bound ones."""
    with open(str(REPO_ROOT / 'pyproject.toml')) as stream:
        text = stream.read()
    listed = ast.literal_eval(re.search(r'^packages = (\[.*?\])', text,
                                        re.MULTILINE | re.DOTALL).group(1))
    assert sorted(listed) == sorted(('project1',) + ROS_FREE_LAYERS)
    found = set()
    for top, root in (('project1', REPO_ROOT / 'src' / 'project1' / 'src' / 'project1'),
                      ('project1_calibration', REPO_ROOT / 'src' / 'project1_calibration' /
                       'src' / 'project1_calibration')):
        for folder, _, files in os.walk(str(root)):
            if '__init__.py' in files:
                relative = os.path.relpath(folder, str(root))
                found.add(top if relative == '.' else
                          top + '.' + relative.replace(os.sep, '.'))
    assert sorted(found - set(ROS_PACKAGES)) == sorted(listed)
