"""project1.rospy_internals: what the node uses of rospy's private API is still there and
behaves as the node relies on (this fails when an update of rospy changes it)."""

import io
import struct
import threading
import time
import types

import genpy
import pytest
import rospy.msg
from sensor_msgs.msg import JointState

from project1 import rospy_internals
from project1.rospy_internals import LazyJointState, decode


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
    """What rospy's QueuedConnection uses of a TCPROSTransport."""

    def __init__(self):
        self.done = False
        self.writes = []
        self.fail = None

    def set_cleanup_callback(self, callback):
        self.cleanup = callback

    def write_data(self, data):
        if self.fail:
            raise self.fail
        self.writes.append(data)


class FakePublisherImpl:
    """What batch_writes uses of a rospy _PublisherImpl."""

    def __init__(self, queue_size):
        self.queue_size = queue_size
        self.added = []

    def add_connection(self, connection):
        self.added.append(connection)
        return True


def batched_connection(transport, queue_size=0):
    publisher = types.SimpleNamespace(impl=FakePublisherImpl(queue_size))
    rospy_internals.batch_writes(publisher)
    assert publisher.impl.queue_size is None  # rospy adds the connections unwrapped
    assert publisher.impl.add_connection(transport)
    return publisher.impl.added[0]


def stop(connection, transport):
    transport.done = True
    with connection._lock:
        connection._cond_data_available.notify()
    connection._thread.join(timeout=5)
    assert not connection._thread.is_alive()


def wait_written(transport, size):
    deadline = time.monotonic() + 5
    while sum(len(w) for w in transport.writes) < size and time.monotonic() < deadline:
        time.sleep(0.001)


def test_batched_writes_keep_every_message_in_order():
    transport = FakeTransport()
    connection = batched_connection(transport)
    messages = [b'%04d' % k for k in range(2000)]
    for data in messages:
        assert connection.write_data(data)
    wait_written(transport, 8000)
    assert b''.join(transport.writes) == b''.join(messages)
    assert len(transport.writes) < len(messages)  # batched: fewer writes than messages
    connection.write_data(b'late')  # a writer that waits is woken for a single message
    wait_written(transport, 8004)
    assert transport.writes[-1] == b'late'
    time.sleep(0.01)
    stop(connection, transport)


def test_a_full_batched_queue_drops_the_oldest_and_errors_reach_the_publisher():
    transport = FakeTransport()
    gate = threading.Event()
    write = transport.write_data

    def blocked_write(data):
        gate.wait(5)
        write(data)

    transport.write_data = blocked_write
    connection = batched_connection(transport, queue_size=2)
    connection.write_data(b'x')
    deadline = time.monotonic() + 5
    while connection._queue and time.monotonic() < deadline:  # the writer has taken it
        time.sleep(0.001)
    for data in (b'a', b'b', b'c'):  # meanwhile the queue keeps its last two
        connection.write_data(data)
    with connection._lock:
        assert connection._queue == [b'b', b'c']
    transport.fail = OSError('broken pipe')
    gate.set()
    deadline = time.monotonic() + 5
    while connection._error is None and time.monotonic() < deadline:
        time.sleep(0.001)
    with pytest.raises(OSError, match='broken pipe'):
        connection.write_data(b'd')
    stop(connection, transport)
