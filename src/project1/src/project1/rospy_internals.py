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
3. Write each publisher connection's messages in batches. rospy gives each subscriber
   connection of a publisher with a queue its own writer thread (``QueuedConnection``), and
   every publish notifies that thread and yields the interpreter to it (``time.sleep(0)``):
   per wheel message the node pays four forced thread switches and four socket writes per
   subscriber. ``batch_writes`` gives its publishers connections that wake the writer only
   when it waits for data, and write what has queued up in one ``sendall``; the order per
   connection, the queue bound and the error handling are rospy's own.
4. Register a node's topics and services again with a master that restarted under it:
   rospy registers once, at creation; its registration manager (``rospy.impl.registration``)
   is what would do it again.

``missing()`` lists what of this has gone from the installed rospy; a unit test fails on it,
and the node refuses to start without it rather than misbehave.
"""

import struct

import genpy
from sensor_msgs.msg import JointState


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


def _batched_connection_class():
    from rospy.impl.tcpros_pubsub import QueuedConnection

    class BatchedConnection(QueuedConnection):
        """rospy's QueuedConnection, without a thread switch per message."""

        def write_data(self, data):
            with self._lock:
                if self._error:  # from the writer thread: raised to the publisher, as rospy
                    error, self._error = self._error, None
                    raise error
                queue = self._queue
                if self._queue_size > 0 and len(queue) == self._queue_size:
                    del queue[0]
                queue.append(data)
                if len(queue) == 1:  # the writer waits only on an empty queue
                    self._cond_data_available.notify()
            return True

        def _run(self):
            connection = self._connection
            while not connection.done:
                with self._lock:
                    while not self._queue and not connection.done:
                        self._cond_data_available.wait()
                    queue, self._queue = self._queue, []
                if queue:
                    try:
                        # TCPROS is a stream of length-prefixed messages: one write for all
                        connection.write_data(queue[0] if len(queue) == 1 else b''.join(queue))
                    except Exception as error:
                        with self._lock:
                            self._error = error

    return BatchedConnection


_BATCHED_CONNECTION = None


def batch_writes(publisher):
    """Gives ``publisher`` (a rospy.Publisher with a queue_size) batched connections."""
    global _BATCHED_CONNECTION
    if _BATCHED_CONNECTION is None:
        _BATCHED_CONNECTION = _batched_connection_class()
    impl = publisher.impl
    queue_size, impl.queue_size = impl.queue_size, None  # rospy then adds them unwrapped
    add_connection = impl.add_connection

    def add_batched_connection(connection):
        return add_connection(_BATCHED_CONNECTION(connection, queue_size))

    impl.add_connection = add_batched_connection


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
        (getattr(tcpros_pubsub, 'QueuedConnection', None), ('write_data', '_run')),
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
    return absent
