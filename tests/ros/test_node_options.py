#!/usr/bin/env python3
"""The real node launched with velocity_source:=rpm and publish_tf:=false: velocities come
from the JointState velocity field (motor rad/min), not from the ticks, and no transform is
published at all. Run by tests/ros/node_options.test."""

import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import rosgraph  # noqa: E402
import rospy  # noqa: E402
import rostest  # noqa: E402
from tf2_msgs.msg import TFMessage  # noqa: E402

from testsupport import spec_reference as spec  # noqa: E402
from testsupport.odometry_case import OdometryNodeCase  # noqa: E402
from testsupport.ros_harness import NODE, Inbox, transforms_stamp  # noqa: E402


class NodeOptionsTest(OdometryNodeCase):
    SOURCE = 'rpm'

    @classmethod
    def setUpClass(cls):
        cls.tf_messages = Inbox('/tf', TFMessage, transforms_stamp)
        cls.connect()

    def test_velocities_from_the_rpm_field(self):
        # Motor speeds of a rigid-body motion; the ticks say something else entirely
        # (a step of their own), so the outputs show which one the node used.
        script = []
        for deltas, dt in self.random_script(30):
            u = spec.wheel_speeds_from_ticks(self.ROBOT, (0,) * 4, deltas, dt)
            script.append((tuple(reversed(deltas)), dt, spec.motor_rpm(self.ROBOT, u)))
        state = self.state()
        expected, outputs, _ = self.drive(script=script)
        for e, (odom, cmd_vel, rpm) in zip(expected, outputs):
            self.assert_odometry(e, odom)
            self.assert_twist_and_rpm(e, cmd_vel, rpm)
        self.assert_distinguishable(state, expected, 'ticks from rpm', source='ticks')

    def test_no_tf(self):
        self.drive(20)
        self.assertEqual(len(self.tf_messages), 0, 'transforms on /tf with publish_tf false')
        _, publishers_of, _ = rosgraph.Master('/test_node_options').getSystemState()
        tf_publishers = [nodes for topic, nodes in publishers_of if topic == '/tf']
        self.assertNotIn(NODE, sum(tf_publishers, []))


if __name__ == '__main__':
    rospy.init_node('test_node_options')
    rostest.rosrun('project1', 'node_options', NodeOptionsTest)
