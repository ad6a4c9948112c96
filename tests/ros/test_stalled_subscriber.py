#!/usr/bin/env python3
"""A subscriber of /odom that connects and then reads nothing (a raw TCPROS connection with
a small receive buffer) does not stop the node: another subscriber gets every odom, in
order, while the stalled connection holds only what its socket buffers took (the node's bus
statistics); once the stalled subscriber goes, the node drops its connection and goes on.
Run by tests/ros/stalled_subscriber.test.
"""

import os
import socket
import struct
import sys
import time
import unittest
import xmlrpc.client

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import rosgraph  # noqa: E402
import rospy  # noqa: E402
import rostest  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402

from testsupport.ros_harness import NODE, TIMEOUT, Inbox, WheelFeeder, wait_until  # noqa: E402

MESSAGES = 20000  # odoms of ~700 bytes: 14 MB, several times what the stalled sockets hold
STALLED = '/subscriber_that_reads_nothing'  # not this test node's name: rospy keeps one
# connection per subscriber name


def tcpros_header(fields):
    encoded = [('%s=%s' % item).encode() for item in fields.items()]
    body = b''.join(struct.pack('<I', len(field)) + field for field in encoded)
    return struct.pack('<I', len(body)) + body


def connect_and_stall(topic, msg_class):
    """A TCPROS subscription to ``topic`` of the node under test that never reads after
    the handshake (receive buffer as small as the system allows)."""
    uri = rosgraph.Master(STALLED).lookupNode(NODE)
    code, message, protocol = xmlrpc.client.ServerProxy(uri).requestTopic(
        STALLED, topic, [['TCPROS']])
    assert code == 1, message
    _, host, port = protocol
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.connect((host, port))
    sock.sendall(tcpros_header({'callerid': STALLED, 'topic': topic,
                                'md5sum': msg_class._md5sum, 'type': msg_class._type}))
    length, = struct.unpack('<I', sock.recv(4, socket.MSG_WAITALL))
    sock.recv(length, socket.MSG_WAITALL)  # the publisher's header: connected
    return sock


def odom_connections():
    """{destination node: bytes the node has sent it} of the node's /odom connections."""
    uri = rosgraph.Master(rospy.get_caller_id()).lookupNode(NODE)
    proxy = xmlrpc.client.ServerProxy(uri)
    _, _, info = proxy.getBusInfo(rospy.get_caller_id())
    _, _, (publish_stats, _, _) = proxy.getBusStats(rospy.get_caller_id())
    sent = {connection_id: sent for topic, _, connections in publish_stats
            if topic == '/odom' for connection_id, sent, *_ in connections}
    return {destination: sent.get(connection_id, 0)
            for connection_id, destination, direction, _, topic, *_ in info
            if topic == '/odom' and direction == 'o'}


class StalledSubscriberTest(unittest.TestCase):

    def test_a_subscriber_that_reads_nothing_stalls_only_itself(self):
        odom = Inbox('odom', Odometry)
        odom.wait_connected(NODE)
        stalled = connect_and_stall('/odom', Odometry)
        wait_until(lambda: STALLED in odom_connections(), 'the node adding the stalled '
                   'connection', TIMEOUT, 0.05)
        feeder = WheelFeeder()
        feeder.wait_connected()
        for _ in range(MESSAGES):
            feeder.send((3.0, 3.0, 3.0, 3.0), 0.02)
        received = odom.wait_for_count(MESSAGES, timeout=120.0)
        seqs = [m.header.seq for m in received]
        self.assertEqual(seqs, sorted(seqs))
        connections = odom_connections()
        me = rospy.get_caller_id()
        print('odom bytes sent: %d to the reading subscriber, %d to the stalled one'
              % (connections[me], connections[STALLED]))
        self.assertLess(connections[STALLED], connections[me] / 2)
        stalled.close()
        # the node notices on its next sends, drops the connection and goes on
        before = len(odom)
        deadline = time.monotonic() + TIMEOUT
        while STALLED in odom_connections() and time.monotonic() < deadline:
            feeder.send((3.0, 3.0, 3.0, 3.0), 0.02)
            time.sleep(0.01)
        self.assertNotIn(STALLED, odom_connections())
        feeder.send((3.0, 3.0, 3.0, 3.0), 0.02)
        wait_until(lambda: len(odom) > before, 'odom after the stalled subscriber left')


if __name__ == '__main__':
    rospy.init_node('test_stalled_subscriber')
    rostest.rosrun('project1', 'stalled_subscriber', StalledSubscriberTest)
