"""Every use of rospy's private API in this project, in one place, and why it is needed.

rospy offers no public way to do these things, which the odometry node needs:

1. Read a typed subscription's messages without deserialising them in the socket thread.
   rospy deserialises in the thread that reads the socket, and a message that does not
   deserialise makes rospy close the connection to its publisher. ``lazy(JointState)`` is a
   sensor_msgs/JointState to rospy (same type and md5sum: ``rostopic info`` shows the type,
   and rospy refuses a publisher of another type at the handshake) whose ``deserialize``
   only keeps the bytes: the work thread decodes them (``decode``) and skips a bad one.
   This relies on rospy calling ``deserialize(bytes)`` on a fresh ``data_class()``.
2. Keep a subscription from connecting to the node's own publisher of the same topic
   (``refuse_own_publisher``). The node subscribes to cmd_vel, which it also publishes, as
   the original does; the wheels_rpm of its own cmd_vel go out with it, so a connection to
   itself would only carry every cmd_vel back to be dropped, at the cost of a socket write,
   a read and two thread switches per message. rospy connects a subscription to every
   publisher the master names, itself included, through ``_SubscriberImpl.add_connection``,
   whose refusal rospy handles by closing the connection before it is opened.
   ``sender`` (the callerid of the connection header rospy attaches to each message) drops
   anything of its own that would still come.
3. Send every publisher connection's messages from one writer thread. rospy gives each
   subscriber connection of a publisher a queue with its own writer thread
   (``QueuedConnection``), and every publish notifies that thread and yields the
   interpreter to it (``time.sleep(0)``): per wheel message the node pays four forced
   thread switches and four socket writes per subscriber. ``share_writer`` gives its
   publishers connections that project1.ros1.socket_writer sends: one thread for all, woken
   once for the four messages, which never blocks on a subscriber that does not read. The
   order per connection, the queue bound, the errors raised to the publisher and the bus
   statistics are as rospy's. This relies on ``_PublisherImpl.add_connection`` wrapping a
   connection in a QueuedConnection only when its ``queue_size`` is set, on
   ``TCPROSTransport.socket``, on rospy's topic chaining its cleanup callback before one
   already set, and on the topic's statistics reading ``stat_bytes`` and ``stat_num_msg``.
4. Register a node's topics and services again with a master that restarted under it:
   rospy registers once, at creation; its registration manager (``rospy.impl.registration``)
   is what would do it again.

``missing()`` lists what of this has gone from the installed rospy or no longer behaves so
(3 is tried on a connection without a socket); a unit test fails on it, and the node refuses
to start without it rather than misbehave.
"""

import struct
import threading

import genpy
from sensor_msgs.msg import JointState

from project1.ros1 import socket_writer


def lazy(message_class):
    """A subclass of ``message_class`` that rospy fills with the serialised bytes only."""

    def __init__(self):  # rospy makes one per message: no field defaults to build
        pass

    def deserialize(self, buff):
        self._buff = buff
        return self

    return type('Lazy' + message_class.__name__, (message_class,), {
        '__slots__': ('_buff', '_connection_header'), '__init__': __init__,
        'deserialize': deserialize})


LazyJointState = lazy(JointState)


def decode(lazy_message, into):
    """Deserialises a lazy message's bytes into the message ``into`` (reused: no fields to
    build); (into, None), or (None, why it cannot be used)."""
    try:
        return into.deserialize(lazy_message._buff), None
    except (genpy.DeserializationError, ValueError, TypeError, struct.error) as error:
        return None, 'it does not deserialise as %s (%s)' % (into._type, error)


def sender(message):
    """The caller id of the node that published a message rospy delivered."""
    return message._connection_header.get('callerid')


def refuse_own_publisher(subscriber):
    """Keeps ``subscriber`` (a rospy.Subscriber) from connecting to this node's publisher."""
    import rospy
    impl = subscriber.impl
    add_connection = impl.add_connection
    own_uri = rospy.get_node_uri()

    def add_connection_unless_own(connection):
        if connection.endpoint_id == own_uri:
            return False
        return add_connection(connection)

    impl.add_connection = add_connection_unless_own


class SharedWriterConnection:
    """A publisher connection whose messages the process's one SocketWriter sends; else it
    is its TCPROSTransport, as rospy's QueuedConnection is."""

    def __init__(self, transport, queue_size):
        self._transport = transport
        self._channel = _shared_writer().channel(lambda: transport.socket, queue_size)
        # rospy's topic then keeps it (it does not replace a callback that is set)
        transport.set_cleanup_callback(lambda closed: self._channel.close())

    def __getattr__(self, name):
        if name.startswith('__'):
            raise AttributeError(name)
        return getattr(self._transport, name)

    def write_data(self, data):
        self._channel.write(data)  # a failed send's error, as rospy's queue raises it
        return True

    def close(self):
        self._channel.close()
        self._transport.close()

    @property
    def stat_bytes(self):   # what rospy's bus statistics report (rosnode info): the
        # handshake header the transport wrote, then what the writer sent
        return self._transport.stat_bytes + self._channel.sent_bytes

    @property
    def stat_num_msg(self):
        return self._channel.sent_messages


_SHARED_WRITER = None
_SHARED_WRITER_LOCK = threading.Lock()


def _shared_writer():
    global _SHARED_WRITER
    with _SHARED_WRITER_LOCK:
        if _SHARED_WRITER is None:
            _SHARED_WRITER = socket_writer.SocketWriter('publisher writes')
        return _SHARED_WRITER


def share_writer(publisher):
    """Gives ``publisher`` (a rospy.Publisher) connections that the one shared writer sends,
    when it has a queue_size (else its publish() sends, as rospy's does) and where the
    system has non-blocking sends (else rospy's own queues)."""
    impl = publisher.impl
    if not socket_writer.AVAILABLE or impl.queue_size is None:
        return
    queue_size, impl.queue_size = impl.queue_size, None  # rospy then adds them unwrapped
    add_connection = impl.add_connection

    def add_shared_connection(transport):
        return add_connection(SharedWriterConnection(transport, queue_size))

    impl.add_connection = add_shared_connection


def _registration_manager():
    from rospy.impl.registration import RegManager, get_registration_listeners
    for listener in get_registration_listeners().listeners:
        if isinstance(listener, RegManager):
            return listener
    return None


def register_again():
    """Registers every publisher, subscriber and service of this process with the master
    again (which also connects the subscribers to the publishers it names); the number
    registered, or None when rospy has no registration manager to do it."""
    from rospy.impl.registration import Registration, get_service_manager, get_topic_manager
    manager = _registration_manager()
    if manager is None:
        return None
    topics, services = get_topic_manager(), get_service_manager()
    registrations = (
        [(topic, type_, Registration.PUB) for topic, type_ in topics.get_publications()]
        + [(topic, type_, Registration.SUB) for topic, type_ in topics.get_subscriptions()]
        + [(service, uri, Registration.SRV) for service, uri in services.get_services()])
    for name, type_or_uri, kind in registrations:
        manager.reg_added(name, type_or_uri, kind)
    return len(registrations)


def missing():
    """The private names used here that the installed rospy lacks (empty: all there)."""
    import rospy.impl.registration as registration
    import rospy.impl.tcpros_base as tcpros_base
    import rospy.impl.tcpros_pubsub as tcpros_pubsub
    import rospy.msg as rospy_msg
    import rospy.topics as topics  # noqa: F401
    wanted = [
        (registration, ('Registration', 'RegManager', 'get_registration_listeners',
                        'get_service_manager', 'get_topic_manager')),
        (getattr(registration, 'RegManager', None), ('reg_added',)),
        (getattr(registration, 'Registration', None), ('PUB', 'SUB', 'SRV')),
        (registration.get_registration_listeners()
         if hasattr(registration, 'get_registration_listeners') else None, ('listeners',)),
        (getattr(topics, '_TopicManager', None), ('get_publications', 'get_subscriptions')),
        (getattr(topics, '_SubscriberImpl', None), ('add_connection',)),
        (getattr(tcpros_pubsub, 'TCPROSHandler', None), ('create_transport',)),
        (getattr(tcpros_base, 'TCPROSTransport', None), ('close', 'set_cleanup_callback',
                                                          'fileno')),
        (getattr(topics, '_PublisherImpl', None), ('add_connection', 'set_queue_size')),
        (rospy_msg, ('deserialize_messages',)),
        (getattr(tcpros_base, 'TCPROSTransport', None), ('receive_once',)),
    ]
    absent = []
    for owner, names in wanted:
        for name in names:
            if owner is None or not hasattr(owner, name):
                absent.append('%s.%s' % (getattr(owner, '__name__', type(owner).__name__),
                                         name))
    if not absent:
        try:
            absent.extend(_publisher_connection_problems())
        except Exception as error:  # rospy changed in a way the probe does not foresee
            absent.append('a publisher connection as rospy makes it (%r)' % (error,))
    return absent


PROBE_TOPIC = '/project1_rospy_internals_probe'


def _publisher_connection_problems():
    """What of 3 (above) rospy no longer does, tried on a publisher that no one knows of
    (not registered) and a connection without a socket."""
    from rospy.impl.tcpros_base import TCPROSTransport
    from rospy.impl.tcpros_pubsub import TCPROSPub
    from rospy.topics import _PublisherImpl
    problems = []
    impl = _PublisherImpl(PROBE_TOPIC, JointState)
    try:
        transport = TCPROSTransport(TCPROSPub(impl.resolved_name, JointState), PROBE_TOPIC)
        transport.set_endpoint_id(PROBE_TOPIC)
        if getattr(transport, 'socket', False) is not None:
            problems.append('TCPROSTransport.socket (None until connected)')
        closed = []
        transport.set_cleanup_callback(closed.append)   # as SharedWriterConnection does
        impl.queue_size = None
        impl.add_connection(transport)
        if impl.connections != [transport]:
            problems.append('_PublisherImpl.add_connection adding a connection unwrapped '
                            'when queue_size is None')
        transport.stat_bytes, transport.stat_num_msg = 12345, 67
        if [stats[1:3] for stats in impl.get_stats()[2]] != [(12345, 67)]:
            problems.append("_PublisherImpl.get_stats reading its connections' stat_bytes "
                            'and stat_num_msg')
        transport.close()
        if impl.connections or closed != [transport]:
            problems.append('TCPROSTransport.close running the topic\'s cleanup callback '
                            'and the one set before')
    finally:
        impl.close()
    return problems
