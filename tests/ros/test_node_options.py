#!/usr/bin/env python3
"""The real node launched with velocity_source:=rpm and publish_tf:=false: velocities come
from the JointState velocity field (motor rad/min), not from the ticks, and no transform is
published at all. Run by tests/ros/node_options.test."""

import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import rospy  # noqa: E402
import rostest  # noqa: E402
from tf2_msgs.msg import TFMessage  # noqa: E402

from testsupport import reference_equations as equations  # noqa: E402
from testsupport.odometry_case import OdometryNodeCase  # noqa: E402
from testsupport.ros_harness import NODE, Inbox, publishers_of, transforms_stamp  # noqa: E402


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
            u = equations.wheel_speeds_from_ticks(self.ROBOT, (0,) * 4, deltas, dt)
            script.append((tuple(reversed(deltas)), dt, equations.motor_rpm(self.ROBOT, u)))
        state = self.state()
        expected, outputs, _ = self.drive(script=script)
        for e, (odom, cmd_vel, rpm) in zip(expected, outputs):
            self.assert_odometry(e, odom)
            self.assert_twist_and_rpm(e, cmd_vel, rpm)
        self.assert_distinguishable(state, expected, 'ticks from rpm', source='ticks')

    def test_no_tf(self):
        # The node creates its publishers before it subscribes to wheel_states, which
        # connect() waited for: a /tf publisher of it would be on the master by now.
        self.assertNotIn(NODE, publishers_of('/tf'), 'a /tf publisher with publish_tf false')
        # Whatever does publish /tf (nothing in node_options.test) is connected to this test
        # before the readings go in, like the node's odom (connect() waited for that).
        for publisher in publishers_of('/tf'):
            self.tf_messages.wait_connected(publisher)
        self.drive(20)  # returns once the odom of each reading has arrived
        from_node = [msg for msg in self.tf_messages.messages
                     if msg._connection_header['callerid'] == NODE]
        self.assertEqual(from_node, [], 'transforms on /tf with publish_tf false')
        # Nor one made when the node first publishes, whose transforms could reach nobody.
        self.assertNotIn(NODE, publishers_of('/tf'), 'a /tf publisher with publish_tf false')


if __name__ == '__main__':
    rospy.init_node('test_node_options')
    rostest.rosrun('project1', 'node_options', NodeOptionsTest)
