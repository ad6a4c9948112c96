"""project1.ros1.rospy_internals: what the node uses of rospy's private API is still there and
behaves as the node relies on (this fails when an update of rospy changes it)."""

import io
import socket
import struct
import time
import types

import genpy
import pytest
import rospy.msg
from sensor_msgs.msg import JointState

from project1.ros1 import rospy_internals
from project1.ros1.rospy_internals import LazyJointState, decode


def test_every_private_name_used_is_there():
    assert rospy_internals.missing() == []


def wire(*messages):
    """Serialised messages as on a TCPROS connection: each behind its 4-byte length."""
    buffer = io.BytesIO()
    for msg in messages:
        body = io.BytesIO()
        msg.serialize(body)
        buffer.write(struct.pack('<I', len(body.getvalue())) + body.getvalue())
    return buffer


def test_rospy_hands_the_lazy_message_its_bytes_and_the_work_thread_decodes_them():
    msg = JointState()
    msg.header.stamp = genpy.Time(1649348542, 123456789)
    msg.name = ['front_left', 'front_right', 'rear_left', 'rear_right']
    msg.position = [1.0, 2.0, 3.0, 4.0]
    buffer = wire(msg, msg)
    received = []
    # rospy's own receive step, as its socket thread runs it for a subscription
    rospy.msg.deserialize_messages(buffer, received, LazyJointState)
    assert len(received) == 2 and all(isinstance(m, LazyJointState) for m in received)
    decoded, problem = decode(received[0], JointState())
    assert problem is None and decoded == msg


def test_a_reused_message_decodes_each_message_whole():
    into = JointState()
    for names in (['a', 'b', 'c', 'd', 'e'], ['a']):
        msg = JointState(name=names, position=[1.0] * len(names))
        received = []
        rospy.msg.deserialize_messages(wire(msg), received, LazyJointState)
        decoded, _ = decode(received[0], into)
        assert decoded is into and decoded == msg


def test_the_sender_is_the_connection_header_callerid():
    lazy = LazyJointState()
    lazy._connection_header = {'callerid': '/fw_omnidirectional_robot_node', 'type': 'x'}
    assert rospy_internals.sender(lazy) == '/fw_omnidirectional_robot_node'


def test_the_lazy_message_is_a_joint_state_to_rospy():
    assert LazyJointState._type == JointState._type == 'sensor_msgs/JointState'
    assert LazyJointState._md5sum == JointState._md5sum


def test_bytes_that_are_no_joint_state_are_a_problem_not_an_exception():
    lazy = LazyJointState().deserialize(b'\x01\x02\x03')
    msg, problem = decode(lazy, JointState())
    assert msg is None
    assert problem.startswith('it does not deserialise as sensor_msgs/JointState')


class FakeTransport:
    """What SharedWriterConnection uses of a TCPROSTransport, over a real socket."""

    def __init__(self, sock):
        self.socket = sock
        self.done = False
        self.cleanup_cb = None
        self.endpoint_id = 'http://subscriber:12345/'

    def set_cleanup_callback(self, callback):
        self.cleanup_cb = callback

    def fileno(self):
        return self.socket.fileno() if self.socket else None

    def close(self):  # as rospy's: the socket goes, then the cleanup callback runs
        if not self.done:
            self.done = True
            self.socket.close()
            self.socket = None
            if self.cleanup_cb:
                self.cleanup_cb(self)


class FakePublisherImpl:
    """What share_writer uses of a rospy _PublisherImpl."""

    def __init__(self, queue_size):
        self.queue_size = queue_size
        self.added = []

    def add_connection(self, connection):
        self.added.append(connection)
        return True


@pytest.mark.skipif(not hasattr(socket, 'MSG_DONTWAIT'), reason='no non-blocking sends')
def test_a_shared_writer_connection_sends_reports_and_lets_its_publisher_drop_it():
    near, far = socket.socketpair()
    transport = FakeTransport(near)
    publisher = types.SimpleNamespace(impl=FakePublisherImpl(100))
    rospy_internals.share_writer(publisher)
    assert publisher.impl.queue_size is None  # rospy adds the connections unwrapped
    assert publisher.impl.add_connection(transport)
    connection = publisher.impl.added[0]
    # rospy's topic keeps the cleanup callback the connection set, and reads the transport
    assert connection.cleanup_cb is transport.cleanup_cb is not None
    assert connection.endpoint_id == transport.endpoint_id
    assert connection.fileno() == near.fileno()
    for k in range(100):
        assert connection.write_data(b'%04d' % k)
    far.settimeout(5)
    data = b''
    while len(data) < 400:
        data += far.recv(400)
    assert data == b''.join(b'%04d' % k for k in range(100))
    deadline = time.monotonic() + 5
    while connection.stat_num_msg < 100 and time.monotonic() < deadline:
        time.sleep(0.001)
    assert (connection.stat_num_msg, connection.stat_bytes) == (100, 400)  # bus statistics
    transport.close()  # the subscriber went: the next publish raises, so rospy drops it
    with pytest.raises(OSError):
        connection.write_data(b'gone')
