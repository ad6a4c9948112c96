#!/usr/bin/env python3
"""calibration_node through project1_calibration.launch: simulated wheel_states and
robot/pose of known parameters in, running estimates on ~save and at shutdown out.

Run by tests/ros/calibration_node.test.
"""

import os
import re
import subprocess
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import genpy  # noqa: E402
import rospy  # noqa: E402
import rostest  # noqa: E402
import yaml  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from project1.core.kinematics import WHEELS, RobotGeometry  # noqa: E402
from project1.core.params_file import load_params_file  # noqa: E402
from project1.sim.simulator import SimulationConfig, simulate  # noqa: E402
from testsupport.ros_harness import (
    TIMEOUT,
    LaunchingTestCase,
    Roslaunch,
    wait_until,  # noqa: E402
)

TRUE = RobotGeometry(wheel_radius=0.0674, wheel_position_x=0.195, wheel_position_y=0.165,
                     encoder_cpr=37.5)
SAVE = '/calibration_node/save'
SPEEDUP = 4.0  # faster than real time (pairing goes by stamps); a loaded machine keeps up


def wheel_message(recording, i, names=WHEELS):
    msg = JointState()
    msg.header.stamp = genpy.Time.from_sec(float(recording.wheel_stamps[i]))
    msg.header.frame_id = 'base_link'
    msg.name = list(names)
    msg.position = [float(v) for v in recording.wheel_position[i]][:len(names)]
    msg.velocity = [float(v) for v in recording.wheel_velocity[i]][:len(names)]
    return msg


def pose_message(recording, j):
    msg = PoseStamped()
    msg.header.stamp = genpy.Time.from_sec(float(recording.gt_stamps[j]))
    msg.header.frame_id = 'world'
    p, q = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z = (float(v) for v in recording.gt_position[j])
    q.x, q.y, q.z, q.w = (float(v) for v in recording.gt_orientation[j])
    return msg


def pairs_in(message):
    return int(re.search(r'after (\d+) synchronised pairs', message).group(1))


class CalibrationNodeTest(LaunchingTestCase):

    @classmethod
    def setUpClass(cls):
        cls.output = os.path.join(cls.scratch(), 'calibration.yaml')
        cls.wheels = rospy.Publisher('wheel_states', JointState, queue_size=100000)
        cls.poses = rospy.Publisher('robot/pose', PoseStamped, queue_size=100000)
        cls.launch(['project1_calibration', 'project1_calibration.launch',
                    'output:=%s' % cls.output, 'print_period:=0.5'],
                   lambda: rospy.wait_for_service(SAVE, TIMEOUT))
        wait_until(lambda: cls.wheels.get_num_connections() > 0
                   and cls.poses.get_num_connections() > 0, 'the node subscribing')

    def publish(self, recording, malformed_every=0):
        """Both topics in stamp order, SPEEDUP times faster than recorded; every
        ``malformed_every``-th wheel message lacks a joint. Returns the wheel messages sent."""
        events = sorted([(t, 0, i) for i, t in enumerate(recording.wheel_stamps)] +
                        [(t, 1, j) for j, t in enumerate(recording.gt_stamps)])
        start, began = events[0][0], time.monotonic()
        for stamp, topic, index in events:
            ahead = (stamp - start) / SPEEDUP - (time.monotonic() - began)
            if ahead > 0:
                time.sleep(ahead)
            if topic == 0:
                broken = malformed_every and index % malformed_every == malformed_every - 1
                self.wheels.publish(wheel_message(recording, index,
                                                  WHEELS[:3] if broken else WHEELS))
            else:
                self.poses.publish(pose_message(recording, index))
        return len(recording.wheel_stamps)

    def save_when_settled(self, expected_pairs):
        """The ~save answer once the node has paired (nearly) everything it was sent."""
        save = rospy.ServiceProxy(SAVE, Trigger)
        answers = []

        def settled():
            answers.append(save())
            return pairs_in(answers[-1].message) >= expected_pairs
        wait_until(settled, '%d pairs in the node' % expected_pairs)
        return answers[-1]

    def test_estimates_on_save_and_at_shutdown(self):
        recording = simulate(SimulationConfig(geometry=TRUE, trajectory='rotate', seed=3,
                                              duration=40.0))
        sent = self.publish(recording, malformed_every=97)
        answer = self.save_when_settled(int(0.9 * sent))
        self.assertTrue(answer.success, answer.message)
        self.assertIn('saved to %s' % self.output, answer.message)
        self.assertRegex(answer.message, r'\d+ malformed JointState')
        geometry, extrinsics = load_params_file(self.output)
        self.assertAlmostEqual(geometry.encoder_cpr / TRUE.encoder_cpr, 1.0, delta=0.01)
        self.assertAlmostEqual(geometry.wheel_radius / TRUE.wheel_radius, 1.0, delta=0.01)
        self.assertAlmostEqual(geometry.half_size_sum / TRUE.half_size_sum, 1.0, delta=0.01)
        nominal = RobotGeometry()
        self.assertAlmostEqual(geometry.wheel_position_x / geometry.half_size_sum,
                               nominal.wheel_position_x / nominal.half_size_sum, places=12)
        self.assertEqual(geometry.gear_ratio, nominal.gear_ratio)
        self.assertEqual(extrinsics.as_dict(), {'marker_x': 0.0, 'marker_y': 0.0,
                                                'yaw_offset': 0.0, 'time_offset': 0.0})
        # at shutdown the node writes the file again
        os.remove(self.output)
        self.launched.stop()
        self.assertTrue(os.path.isfile(self.output), self.launched.output())
        again, _ = load_params_file(self.output)
        self.assertEqual(again, geometry)
        self.assertIn('calibration saved to %s at shutdown' % self.output,
                      self.launched.output())
        self.assertRegex(self.launched.output(), r'calibration after \d+ pairs: N = ')

    def test_unwritable_output_stops_the_node_at_start(self):
        """Not only at shutdown, when the estimates would be lost."""
        missing = os.path.join(self.directory, 'nonexistent_dir', 'x.yaml')
        # Its own name, so that the node under test keeps running.
        result = subprocess.run(['rosrun', 'project1_calibration', 'calibration_node',
                                 '__name:=unwritable_calibration_node', '_output:=' + missing],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                universal_newlines=True, timeout=TIMEOUT)
        self.assertEqual(result.returncode, 2, result.stdout)
        fatal = [line for line in result.stdout.splitlines() if 'FATAL' in line]
        self.assertEqual(len(fatal), 1, result.stdout)
        self.assertIn("~output must be a file in an existing directory, got '%s'" % missing,
                      fatal[0])
        self.assertNotIn('Traceback', result.stdout)
        self.assertNotIn('calibration ready', result.stdout)

    def ready_line(self, namespace, arguments, log_name):
        """The node's 'calibration ready' log line when launched under ``namespace``."""
        launch = Roslaunch(['project1_calibration', 'project1_calibration.launch'] + arguments,
                           os.path.join(self.directory, log_name), namespace=namespace)
        try:
            wait_until(lambda: 'calibration ready' in launch.output(),
                       'calibration_node in %s to start' % namespace)
        finally:
            launch.stop()
        return [line for line in launch.output().splitlines() if 'calibration ready' in line][0]

    def test_a_plain_launch_after_a_params_file_launch_starts_from_the_nominal_values(self):
        """The parameters a params_file loaded do not stay on the master for the next launch."""
        params_file = os.path.join(self.directory, 'start_values.yaml')
        with open(params_file, 'w') as stream:
            yaml.safe_dump({'wheel_radius': 0.0812, 'encoder_cpr': 39.5}, stream)
        output = 'output:=' + os.path.join(self.directory, 'stale.yaml')
        first = self.ready_line('/stale', ['params_file:=' + params_file, output], 'first.log')
        self.assertIn('nominal r=0.0812 l=0.2000 w=0.1690 N=39.50 T=5.00', first)
        again = self.ready_line('/stale', [output], 'again.log')
        self.assertIn('nominal r=0.0700 l=0.2000 w=0.1690 N=42.00 T=5.00', again)


if __name__ == '__main__':
    rospy.init_node('test_calibration_node')
    rostest.rosrun('project1', 'calibration_node_test', CalibrationNodeTest)
