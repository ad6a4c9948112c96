"""project1.ros1.rospy_internals: what the node uses of rospy's private API is still there and
behaves as the node relies on (this fails when an update of rospy changes it)."""

import io
import itertools
import os
import struct
import time
import warnings

import genpy
import pytest
import rospy
import rospy.msg
import rospy.topics
from rosgraph.network import encode_ros_handshake_header
from rospy.impl.tcpros_base import TCPROS, TCPROSTransport
from rospy.impl.tcpros_pubsub import QueuedConnection, TCPROSPub
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from project1.ros1 import rospy_internals, socket_writer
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


# --- the publisher connections (3 of the module docstring), with rospy's own objects --------
#
# A real rospy publisher and subscriber of one topic in this process, connected over loopback
# TCP by rospy's own TCPROS code, without a master: rospy.init_node needs one (a rosmaster
# process takes seconds to start) and can run once per process only. So the connection is
# made as rospy makes it once the master has named the publisher to the subscriber
# (TCPROSHandler.init_publisher gives the publisher's address, create_transport connects
# the subscriber to it), the subscriber's one question to the master (whether to use TCP
# keepalive) is answered beforehand with rospy's default, and messages are published with
# what rospy.Publisher.publish runs once the node is initialised: _PublisherImpl.publish
# under the impl's lock.

PUBLISHER_URI = 'http://publisher-of-this-test:1/'  # only asked when a connection fails
TOPICS = itertools.count()


@pytest.fixture(scope='module')
def tcpros():
    import rospy.impl.tcpros as tcpros_handler
    import rospy.impl.tcpros_base as tcpros_base
    keepalive = getattr(tcpros_base, '_use_tcp_keepalive', None)
    if keepalive is None:
        tcpros_base._use_tcp_keepalive = True   # rospy's answer when the master has none
    tcpros_handler.init_tcpros(0)
    yield tcpros_handler.get_tcpros_handler()
    tcpros_base._use_tcp_keepalive = keepalive


def wait_until(condition, what, timeout=5.0):
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, 'no %s within %g s' % (what, timeout)
        time.sleep(0.002)


class Connected:
    """A rospy publisher of String, its connection to a rospy subscriber in this process, and
    what the subscriber received."""

    def __init__(self, handler, queue_size, share):
        name = '/test_rospy_internals_%d_%d' % (os.getpid(), next(TOPICS))
        with warnings.catch_warnings():  # rospy's warning for queue_size=None: deliberate
            warnings.simplefilter('ignore')
            self.publisher = rospy.Publisher(name, String, queue_size=queue_size)
        if share:
            rospy_internals.share_writer(self.publisher)
        self.impl = self.publisher.impl
        self.received = []
        self.subscriber = rospy.Subscriber(name, String, self.received.append)
        code, message, address = handler.init_publisher(self.impl.resolved_name, [TCPROS])
        assert code == 1, message
        self.header_bytes = len(encode_ros_handshake_header(
            TCPROSPub(self.impl.resolved_name, String).get_header_fields()))
        code, message, _ = handler.create_transport(self.impl.resolved_name, PUBLISHER_URI,
                                                    address)
        assert code == 1, message
        wait_until(lambda: self.impl.get_num_connections() == 1, 'publisher connection')
        self.connection = self.impl.connections[0]

    def publish(self, text):
        """What rospy.Publisher.publish does once the node is initialised."""
        self.impl.acquire()
        try:
            self.impl.publish(String(text))
        finally:
            self.impl.release()

    def wait_for(self, count):
        wait_until(lambda: len(self.received) >= count, '%d messages' % count)
        return [msg.data for msg in self.received]

    def close(self):
        self.subscriber.unregister()
        self.publisher.unregister()


@pytest.fixture
def connect(tcpros):
    made = []

    def connect(queue_size, share):
        made.append(Connected(tcpros, queue_size, share))
        return made[-1]

    yield connect
    for connected in made:
        connected.close()


def serialised_size(text):
    """Bytes of a String on the wire: its length, then the string's length and bytes."""
    return 4 + 4 + len(text.encode())


needs_shared_writer = pytest.mark.skipif(not socket_writer.AVAILABLE,
                                         reason='no shared writer on this system')


@needs_shared_writer
def test_a_shared_connection_delivers_every_message_in_order_and_counts_what_it_sent(connect):
    connected = connect(queue_size=100000, share=True)
    connection = connected.connection
    # rospy added its transport unwrapped, and the shared writer sends it
    assert isinstance(connection, rospy_internals.SharedWriterConnection)
    assert type(connection._transport) is TCPROSTransport
    assert connection.socket is connection._transport.socket is not None
    texts = ['message %d %s' % (k, 'x' * (k % 500)) for k in range(3000)]
    for text in texts:
        connected.publish(text)
    assert connected.wait_for(len(texts)) == texts
    sent = connected.header_bytes + sum(serialised_size(text) for text in texts)
    wait_until(lambda: connection.stat_num_msg == len(texts), 'all counted as sent')
    # rospy's bus statistics (rosnode info, getBusStats) read these counters
    _, data_sent, [(_, stat_bytes, stat_num_msg, alive)] = connected.impl.get_stats()
    assert (stat_bytes, stat_num_msg, alive) == (sent, len(texts), True)
    assert data_sent == sent - connected.header_bytes   # the topic's own count
    subscriber_side, = connected.subscriber.impl.connections
    assert subscriber_side.stat_num_msg == len(texts)


def test_rospy_wraps_a_connection_in_its_queue_only_when_queue_size_is_set(connect):
    queued = connect(queue_size=10, share=False)
    assert isinstance(queued.connection, QueuedConnection)
    unqueued = connect(queue_size=None, share=True)  # share_writer leaves it to rospy
    assert type(unqueued.connection) is TCPROSTransport
    assert unqueued.impl.queue_size is None
    for connected in (queued, unqueued):
        connected.publish('one')
        assert connected.wait_for(1) == ['one']
    if socket_writer.AVAILABLE:
        shared = connect(queue_size=10, share=True)
        assert shared.impl.queue_size is None   # so rospy added the transport unwrapped
        assert type(shared.connection) is rospy_internals.SharedWriterConnection
        assert type(shared.connection._transport) is TCPROSTransport


@needs_shared_writer
def test_a_closed_subscriber_makes_the_publisher_drop_the_shared_connection(connect):
    connected = connect(queue_size=100000, share=True)
    connection = connected.connection
    transport = connection._transport
    connected.publish('before')
    assert connected.wait_for(1) == ['before']
    connected.subscriber.unregister()   # rospy closes the subscriber's socket
    # the publisher learns it from a failed send: the next publish raises to rospy, which
    # closes the connection, and the transport's cleanup chain runs rospy's callback: that
    # drops the connection from the topic
    deadline = time.monotonic() + 5
    while connected.impl.connections:
        assert time.monotonic() < deadline, 'the publisher kept the connection for 5 s'
        connected.publish('after')
        time.sleep(0.002)
    assert transport.done and transport.socket is None
    assert connection._channel.closed
    connected.publish('nobody')   # no connection left: nothing raised


@needs_shared_writer
def test_a_transport_closed_under_its_connection_runs_both_cleanup_callbacks(connect):
    connected = connect(queue_size=100000, share=True)
    connection = connected.connection
    # rospy's topic chained its callback (drop the connection) before the connection's
    # (end the channel), which it found set
    connection._transport.close()
    assert connected.impl.connections == []
    assert connection._channel.closed
    with pytest.raises(OSError):   # as rospy's own queue raises to the publisher
        connection.write_data(b'gone')


def test_the_connection_probe_sees_rospy_wrap_a_connection_without_queue_size(monkeypatch):
    add_connection = rospy.topics._PublisherImpl.add_connection

    class Wrapper:   # as rospy's QueuedConnection: the transport, behind another object
        def __init__(self, connection):
            self._connection = connection

        def __getattr__(self, name):
            return getattr(self._connection, name)

    def wraps_always(impl, connection):
        return add_connection(impl, Wrapper(connection))

    monkeypatch.setattr(rospy.topics._PublisherImpl, 'add_connection', wraps_always)
    assert any('queue_size is None' in problem for problem in rospy_internals.missing())


def test_the_connection_probe_sees_a_cleanup_callback_replaced(monkeypatch):
    add_connection = rospy.topics._TopicImpl.add_connection

    def replaces_callback(impl, connection):
        connection.cleanup_cb = None
        return add_connection(impl, connection)

    monkeypatch.setattr(rospy.topics._TopicImpl, 'add_connection', replaces_callback)
    assert any('cleanup callback' in problem for problem in rospy_internals.missing())
