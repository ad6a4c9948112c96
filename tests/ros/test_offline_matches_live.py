#!/usr/bin/env python3
"""odometry_from_bag's outputs equal the live node's on the same bag, message by message.

tests/ros/offline_matches_live.test starts two nodes from project1.launch (bag1 with RK,
bag2 with Euler). Each course bag's /wheel_states messages are published to its node in
bag order, in bursts (waiting for the outputs to catch up, so nothing queues up without
bound); the node's /odom, /cmd_vel, /wheels_rpm and /tf are received raw (rospy.AnyMsg, the
bytes as the node serialised them, header seq included) and compared with the same topics
of the bag that project1.offline.bag_odometry writes for that bag and method: the same number of
messages, and each equal byte for byte. /tf is shared by the two nodes: its messages are
told apart by the publisher's caller id. Absent course bags skip (fail under CI=true).
"""

import os
import sys
import tempfile
import time
import unittest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import rosbag  # noqa: E402
import rospkg  # noqa: E402
import rospy  # noqa: E402
import rostest  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from project1.core.integration import IntegrationMethod  # noqa: E402
from project1.offline.bag_odometry import odometry_for, odometry_from_bag  # noqa: E402
from testsupport.ros_harness import (
    Inbox,
    course_bag_or_skip,
    wait_until,  # noqa: E402
)

BURST = 250  # wheel messages published before waiting for the node to catch up
NODE = 'fw_omnidirectional_robot_node'
# bag2's node loads the shipped calibration, whose noise model sets every message's
# covariances (the .test file gives it the same params_file)
SHIPPED_PARAMS = os.path.join(rospkg.RosPack().get_path('project1'), '..', '..', 'docs',
                              'calibration', 'params_bag1_bag2.yaml')
CASES = {'bag1': ('bag1_rk', IntegrationMethod.RK, None),
         'bag2': ('bag2_euler', IntegrationMethod.EULER, SHIPPED_PARAMS)}
TOPICS = ('odom', 'cmd_vel', 'wheels_rpm')  # in the node's namespace; /tf is global


def wheel_messages(path):
    with rosbag.Bag(path) as bag:
        return [msg for _, msg, _ in bag.read_messages(topics=['/wheel_states'])]


def offline_outputs(path, method, namespace, params=None):
    """{topic as the live node names it: [serialised messages]} of odometry_from_bag."""
    out = os.path.join(tempfile.mkdtemp(prefix='offline_matches_live_'), 'out.bag')
    odometry, _ = odometry_for(params, method)
    odometry_from_bag(path, out, odometry)
    outputs = {}
    with rosbag.Bag(out) as bag:
        for topic, raw, _ in bag.read_messages(topics=['/odom', '/cmd_vel', '/wheels_rpm', '/tf'],
                                               raw=True):
            name = '/tf' if topic == '/tf' else '/%s%s' % (namespace, topic)
            outputs.setdefault(name, []).append(bytes(raw[1]))
    return outputs


class OfflineMatchesLiveTest(unittest.TestCase):

    @classmethod
    def setUpClass(cls):
        cls.inboxes = {}
        for namespace, _, _ in CASES.values():
            for topic in TOPICS:
                name = '/%s/%s' % (namespace, topic)
                cls.inboxes[name] = Inbox(name, rospy.AnyMsg)
        cls.tf = Inbox('/tf', rospy.AnyMsg)
        cls.publishers = {bag: rospy.Publisher('/%s/wheel_states' % bag, JointState,
                                               queue_size=10000) for bag in CASES}
        for bag, publisher in cls.publishers.items():
            wait_until(lambda: publisher.get_num_connections() >= 1,
                       'the node of %s subscribing' % bag)
        for inbox in cls.inboxes.values():
            inbox.wait_connected()
        # Both nodes publish /tf, and each must be connected.
        for namespace, _, _ in CASES.values():
            cls.tf.wait_connected('/%s/%s' % (namespace, NODE))

    def live_tf(self, namespace):
        caller = '/%s/%s' % (namespace, NODE)
        return [msg._buff for msg in self.tf.messages
                if msg._connection_header['callerid'] == caller]

    def feed(self, bag, namespace, messages):
        odom = self.inboxes['/%s/odom' % namespace]
        rpm = self.inboxes['/%s/wheels_rpm' % namespace]
        started = time.monotonic()
        for start in range(0, len(messages), BURST):
            for msg in messages[start:start + BURST]:
                self.publishers[bag].publish(msg)
            sent = min(start + BURST, len(messages))
            odom.wait_for_count(sent)
            rpm.wait_for_count(sent)
        return time.monotonic() - started

    def check_bag(self, bag):
        path = course_bag_or_skip(self, bag)
        namespace, method, params = CASES[bag]
        expected = offline_outputs(path, method, namespace, params)
        messages = wheel_messages(path)
        seconds = self.feed(bag, namespace, messages)
        # Every topic has its own connection: wait for each to deliver all it should.
        for name, offline in expected.items():
            if name != '/tf':
                self.inboxes[name].wait_for_count(len(offline))
        wait_until(lambda: len(self.live_tf(namespace)) >= len(expected['/tf']),
                   'the /tf messages of %s' % namespace)
        live = {name: [msg._buff for msg in self.inboxes[name].messages]
                for name in expected if name != '/tf'}
        live['/tf'] = self.live_tf(namespace)
        for name, offline in expected.items():
            self.assertEqual(len(live[name]), len(offline),
                             '%s %s: live and offline message counts' % (bag, name))
            for index, (got, want) in enumerate(zip(live[name], offline)):
                self.assertEqual(got, want, '%s %s message %d: live and offline bytes differ'
                                 % (bag, name, index))
        print('%s (%s): %d wheel messages fed in %.1f s; %s equal byte for byte to '
              'odometry_from_bag' % (bag, method.name, len(messages), seconds,
                                     ', '.join('%d %s' % (len(v), k) for k, v in expected.items())))

    def test_bag1_rk(self):
        self.check_bag('bag1')

    def test_bag2_euler(self):
        self.check_bag('bag2')


if __name__ == '__main__':
    rospy.init_node('test_offline_matches_live')
    rostest.rosrun('project1', 'offline_matches_live', OfflineMatchesLiveTest)
