"""A rospy node and the ROS master's life cycle: waiting for it, and a restart under the node.

``wait_for_master`` is for before ``rospy.init_node``: rospy itself waits for a master that
is not up yet, except that with private parameters on the command line (``_name:=value``)
it tries to upload them at once and dies with a traceback.

rospy registers a node's topics and services once. When the master restarts under a
running node, the new master knows nothing of it: no publisher finds its subscriptions, no
client its services, and rospy says nothing. ``MasterWatch`` asks the master every
``period`` seconds whether it knows this node; when the master is back without it, it
registers every publisher, subscriber and service again (project1.ros1.rospy_internals, which
also connects the subscribers to the publishers the master names), so the node carries on
with its state. If that is impossible it shuts the node down with a message saying why,
for ``respawn``.
"""

import socket
import sys
import threading
import time
import xmlrpc.client

import rosgraph
import rospy

from project1.ros1.rospy_internals import register_again


def wait_for_master(node_name, poll_period=0.5):
    """Returns once the master answers, having said (once) that the node waits for it."""
    uri = rosgraph.get_master_uri()
    if rosgraph.is_master_online(uri):
        return
    sys.stderr.write('%s: waiting for the ROS master at %s\n' % (node_name, uri))
    sys.stderr.flush()
    while not rosgraph.is_master_online(uri):
        time.sleep(poll_period)


class MasterWatch:
    def __init__(self, period=1.0):
        self.period = period
        self._master_uri = rosgraph.get_master_uri()
        # Its own proxy: xmlrpc.client proxies are not for sharing between threads.
        self._master = xmlrpc.client.ServerProxy(self._master_uri)
        self._stop = threading.Event()
        self._reachable = True
        rospy.on_shutdown(self._stop.set)
        threading.Thread(target=self._run, name='master_watch', daemon=True).start()

    def _run(self):
        while not self._stop.wait(self.period):
            self.check()

    def check(self):
        name, uri = rospy.get_name(), rospy.get_node_uri()
        try:
            code, _, known_uri = self._master.lookupNode(name, name)
        except (OSError, socket.error, xmlrpc.client.Error):
            if self._reachable:
                self._reachable = False
                rospy.logwarn('ROS master at %s unreachable: carrying on, and registering '
                              'again when it is back', self._master_uri)
            return
        if code == 1 and known_uri == uri:
            if not self._reachable:
                self._reachable = True
                rospy.loginfo('ROS master at %s reachable again', self._master_uri)
            return
        if code == 1:
            rospy.logfatal('another node registered as %s (%s) while the ROS master was away: '
                           'shutting down', name, known_uri)
            rospy.signal_shutdown('node name taken over by %s' % known_uri)
            return
        self._register_again()

    def _register_again(self):
        rospy.logwarn('the ROS master restarted and does not know this node: registering '
                      'its topics and services again')
        registered = register_again()
        if registered is None:
            rospy.logfatal('the ROS master restarted and does not know this node, and rospy '
                           'offers no way to register again: shutting down')
            rospy.signal_shutdown('ROS master restarted')
            return
        self._reachable = True
        rospy.loginfo('registered again with the ROS master: %d publishers, subscribers and '
                      'services', registered)
