#!/usr/bin/env python3
"""Under load: a simulated course-format bag (project1.sim.simulator, freestyle, 90 s) played
with ``rosbag play -r 20`` (~1000 wheel messages a second) through the real node
(project1.launch). Every input gives exactly one odom, cmd_vel, TF and wheels_rpm, none
lost, in the input's order, and each odom equals the equations computed from the bag
(tests/testsupport/reference_equations.py); /diagnostics reports the input rate it saw and an
empty backlog at the end. The 100x / 200x figures are bench/live_throughput.py's.
Run by tests/ros/load.test.
"""

import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
import unittest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import rosbag  # noqa: E402
import rospy  # noqa: E402
import rostest  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import TwistStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from tf2_msgs.msg import TFMessage  # noqa: E402

from project1.bags.course import write_course_bag  # noqa: E402
from project1.msg import WheelSpeed  # noqa: E402
from project1.sim.simulator import SimulationConfig, simulate  # noqa: E402
from testsupport import reference_equations as equations  # noqa: E402
from testsupport.fault_case import finite, pose_of, twist_of  # noqa: E402
from testsupport.ros_harness import NODE, Inbox, transforms_stamp, wait_until  # noqa: E402

RATE = 20.0
DURATION = 90.0  # s of simulated driving: ~4400 wheel messages
TIMEOUT = 300.0
TOLERANCE = 1e-9


class LoadTest(unittest.TestCase):

    @classmethod
    def setUpClass(cls):
        cls.directory = tempfile.mkdtemp(prefix='project1_load_')
        cls.bag = os.path.join(cls.directory, 'freestyle.bag')
        write_course_bag(cls.bag, simulate(SimulationConfig(trajectory='freestyle', seed=4,
                                                            duration=DURATION)))
        with rosbag.Bag(cls.bag) as bag:
            cls.inputs = [msg for _, msg, _ in bag.read_messages(topics=['/wheel_states'])]
        cls.odom = Inbox('odom', Odometry)
        cls.cmd_vel = Inbox('cmd_vel', TwistStamped)
        cls.rpm = Inbox('wheels_rpm', WheelSpeed)
        cls.tf = Inbox('/tf', TFMessage, transforms_stamp)
        cls.diagnostics = Inbox('/diagnostics', DiagnosticArray)
        for inbox in (cls.odom, cls.cmd_vel, cls.rpm, cls.tf, cls.diagnostics):
            inbox.wait_connected()
        started = time.monotonic()
        subprocess.run(['rosbag', 'play', '-q', '-r', str(RATE), '--topics', '/wheel_states',
                        '--wait-for-subscribers', cls.bag], check=True, timeout=TIMEOUT,
                       stdout=subprocess.DEVNULL)
        cls.play_seconds = time.monotonic() - started
        count = len(cls.inputs)
        cls.outputs = {inbox.topic: inbox.wait_for_count(count, TIMEOUT)
                       for inbox in (cls.odom, cls.cmd_vel, cls.rpm, cls.tf)}
        cls.all_out_seconds = time.monotonic() - started
        time.sleep(1.0)  # anything beyond one per input would be here by now

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.directory)

    def test_one_output_of_each_kind_per_input_none_lost_in_order(self):
        stamps = [msg.header.stamp for msg in self.inputs]
        print('%d wheel messages played at %gx in %.1f s; all outputs out after %.1f s'
              % (len(stamps), RATE, self.play_seconds, self.all_out_seconds))
        for inbox in (self.odom, self.cmd_vel, self.rpm):
            self.assertEqual(len(inbox), len(stamps), inbox.topic)
            self.assertEqual([m.header.stamp for m in inbox.messages], stamps, inbox.topic)
        self.assertEqual(len(self.tf), len(stamps))
        self.assertEqual([(t.child_frame_id, t.header.stamp) for m in self.tf.messages
                          for t in m.transforms], [('base_link', s) for s in stamps])

    def test_every_odom_as_the_equations_compute_it(self):
        reference = equations.ReferenceOdometry()
        travelled, previous = 0.0, (0.0, 0.0)
        index = {name: i for i, name in enumerate(self.inputs[0].name)}
        order = [index[joint] for joint in equations.WHEEL_JOINTS]
        for msg, odom, cmd_vel in zip(self.inputs, self.odom.messages, self.cmd_vel.messages):
            ticks = tuple(msg.position[i] for i in order)
            pose, twist = reference.update(msg.header.stamp.to_sec(), ticks, None)
            x, y, theta = pose_of(odom)
            self.assertAlmostEqual(x, pose[0], delta=TOLERANCE)
            self.assertAlmostEqual(y, pose[1], delta=TOLERANCE)
            self.assertLess(abs(equations.wrap(theta - pose[2])), TOLERANCE)
            for got, want in zip(twist_of(odom), twist):
                self.assertAlmostEqual(got, want, delta=TOLERANCE)
            self.assertTrue(finite(cmd_vel.twist.linear.x, cmd_vel.twist.linear.y,
                                   cmd_vel.twist.angular.z))
            travelled += math.dist(previous, (x, y))
            previous = (x, y)
        self.assertGreater(travelled, 2.0, 'the robot went somewhere')

    def statuses(self):
        """(stamp, values) of each of the node's diagnostics statuses so far."""
        return [(array.header.stamp, {kv.key: kv.value for kv in status.values})
                for array in list(self.diagnostics.messages) for status in array.status
                if status.name == '%s: odometry' % NODE.lstrip('/')]

    def test_diagnostics_saw_the_input_rate_and_no_backlog_remains(self):
        wait_until(lambda: int(self.statuses()[-1][1]['input messages']) == len(self.inputs),
                   'diagnostics counting every input', TIMEOUT)
        statuses = self.statuses()
        # Each reported rate is the count it reports over the period it reports on.
        checked = 0
        for (t0, before), (t1, after) in zip(statuses, statuses[1:]):
            received = int(after['input messages']) - int(before['input messages'])
            if received > 100:
                rate = received / (t1 - t0).to_sec()
                self.assertAlmostEqual(float(after['input rate (Hz)']), rate,
                                       delta=0.2 * rate)
                checked += 1
        self.assertGreater(checked, 0, 'a diagnostics period while the bag played')
        self.assertEqual(statuses[-1][1]['input backlog'], '0')
        self.assertEqual(statuses[-1][1]['input dropped (queue full)'], '0')
        self.assertEqual(int(statuses[-1][1]['input messages']), len(self.inputs))


if __name__ == '__main__':
    rospy.init_node('test_load')
    rostest.rosrun('project1', 'load', LoadTest)
