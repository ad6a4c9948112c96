"""Every use of rospy's private API in this project, in one place, and why it is needed.

rospy offers no public way to do these three things, which the odometry node needs:

1. Read a typed subscription's messages without deserialising them in the socket thread.
   rospy deserialises in the thread that reads the socket, and a message that does not
   deserialise makes rospy close the connection to its publisher. ``LazyJointState`` is a
   sensor_msgs/JointState to rospy (same type and md5sum: ``rostopic info`` shows the type,
   and rospy refuses a publisher of another type at the handshake) whose ``deserialize``
   only keeps the bytes: the work thread decodes them (``decode``) and skips a bad one.
   This relies on rospy calling ``deserialize(bytes)`` on a fresh ``data_class()``.
2. Ask a publisher whether a given subscriber has completed its connection (the node waits
   for its own cmd_vel subscription, or its first wheels_rpm is lost):
   ``Publisher.impl.has_connection``.
3. Register a node's topics and services again with a master that restarted under it:
   rospy registers once, at creation; its registration manager (``rospy.impl.registration``)
   is what would do it again.

``missing()`` lists what of this has gone from the installed rospy; a unit test fails on it,
and the node refuses to start without it rather than misbehave.
"""

import genpy
from sensor_msgs.msg import JointState


class LazyJointState(JointState):
    __slots__ = ('_buff', '_connection_header')

    def __init__(self):  # rospy makes one per message: no field defaults to build
        pass

    def deserialize(self, buff):
        self._buff = buff
        return self


def decode(lazy):
    """(JointState, None), or (None, why it cannot be used)."""
    try:
        return JointState().deserialize(lazy._buff), None
    except (genpy.DeserializationError, ValueError, TypeError) as error:
        return None, 'it does not deserialise as sensor_msgs/JointState (%s)' % error


def publisher_has_subscriber(publisher, caller_id):
    """Whether ``publisher`` has a completed connection to the node ``caller_id``."""
    return publisher.impl.has_connection(caller_id)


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
    import rospy.msg as rospy_msg
    import rospy.topics as topics
    wanted = [
        (registration, ('Registration', 'RegManager', 'get_registration_listeners',
                        'get_service_manager', 'get_topic_manager')),
        (getattr(registration, 'RegManager', None), ('reg_added',)),
        (getattr(registration, 'Registration', None), ('PUB', 'SUB', 'SRV')),
        (registration.get_registration_listeners()
         if hasattr(registration, 'get_registration_listeners') else None, ('listeners',)),
        (getattr(topics, '_PublisherImpl', None), ('has_connection',)),
        (getattr(topics, '_TopicManager', None), ('get_publications', 'get_subscriptions')),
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
