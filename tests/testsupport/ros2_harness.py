"""The ROS 2 tests' machinery (rclpy; run in scripts/with_ros2.sh's environment): the node
started as a process, and a test node in the pytest process that publishes wheel messages,
records every output as it arrives (bytes, decoded when asked), calls set_pose and the
parameter services (rclpy's parameter client standing in for `ros2 param`).

Also the references: the course bags' wheel messages read with the ROS-free bag reader, and
what the ROS 1 node publishes for them, from the offline tool (odometry_from_bag, proven
byte-identical to the live ROS 1 node by tests/ros/test_offline_matches_live.py) read back
with testsupport.ros1_messages; ``differences`` compares a ROS 1 message with a ROS 2 one
field by field (ROS 2 headers have no seq).
"""

import math
import os
import signal
import subprocess
import threading
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from project1.bags import message_types
from project1.bags.access import open_raw_bag
from project1.bags.wire import JointStateReader
from project1.core.interface import NODE_NAME, WHEEL_TOPIC
from project1.msg import WheelSpeed
from project1.offline.bag_odometry import odometry_from_bag
from project1.ros2.odometry_node import TakenByOwnThread, TakeThread, taken_here
from project1.srv import SetPose
from testsupport import ros1_messages

NODE = '/' + NODE_NAME
DEEP = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100000,
                  reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
OUTPUTS = {'/odom': Odometry, '/tf': TFMessage, '/cmd_vel': TwistStamped,
           '/wheels_rpm': WheelSpeed}
RECORDED = dict({topic: (msg_type, DEEP) for topic, msg_type in OUTPUTS.items()},
                **{'/diagnostics': (DiagnosticArray, DEEP), '/tf_static': (TFMessage, LATCHED)})
TIMEOUT = 60.0


def wait_until(condition, what, timeout=TIMEOUT):
    end = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > end:
            raise AssertionError('timed out after %.0f s waiting for %s' % (timeout, what))
        time.sleep(0.02)


# --- the node's process -------------------------------------------------------------------

class NodeProcess:
    """``odometry_node --ros-args ARGS`` (on PATH in the ROS 2 environment), its stdout and
    stderr in ``log_path``."""

    def __init__(self, log_path, *ros_args):
        self.log_path = str(log_path)
        self._log = open(self.log_path, 'wb')
        self.process = subprocess.Popen(['odometry_node', '--ros-args'] + list(ros_args),
                                        stdout=self._log, stderr=subprocess.STDOUT)

    @property
    def pid(self):
        return self.process.pid

    def wait(self, timeout=30):
        """The exit status of a node that stops by itself."""
        try:
            return self.process.wait(timeout)
        finally:
            self._log.close()

    def stop(self, timeout=15):
        """SIGINT (Ctrl-C), then the exit status (killed after ``timeout`` s)."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
        try:
            return self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            self.process.kill()
            return self.process.wait()
        finally:
            self._log.close()

    def log(self):
        with open(self.log_path, encoding='utf-8', errors='replace') as stream:
            return stream.read()


# --- the test node ------------------------------------------------------------------------

class Harness:
    """The pytest process's node: a wheel_states publisher, every output recorded."""

    def __init__(self, name='ros2_test_harness'):
        self.node = rclpy.create_node(name)
        self._lock = threading.Lock()
        self.received = {topic: [] for topic in RECORDED}
        # taken by a thread of their own, as the node takes its input: the executor could
        # not keep up with the node's outputs
        group = TakenByOwnThread()
        self._subscriptions = [
            self.node.create_subscription(msg_type, topic, taken_here, qos, raw=True,
                                          callback_group=group)
            for topic, (msg_type, qos) in RECORDED.items()]
        self._taker = TakeThread(self.node, self._subscriptions,
                                 [self._recorder(topic) for topic in RECORDED], 'recorder')
        self._taker.start()
        self.wheels = self.node.create_publisher(JointState, WHEEL_TOPIC, DEEP)
        self.cmd_vel = self.node.create_publisher(TwistStamped, '/cmd_vel', DEEP)
        self.set_pose_client = self.node.create_client(SetPose, '/set_pose')
        self._executor = SingleThreadedExecutor()
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        try:
            self._executor.spin()
        except Exception:  # the context shut down under it at the end of the session
            pass

    def _recorder(self, topic):
        messages = self.received[topic]
        lock = self._lock

        def record(data):
            with lock:
                messages.append(data)
        return record

    def close(self):
        self._taker.stop()
        self._executor.shutdown(1.0)
        self._thread.join(10)  # a thread left in rclpy's wait aborts the interpreter's exit
        self.node.destroy_node()

    # --- connections ----------------------------------------------------------------------

    def wait_connected(self, outputs=OUTPUTS):
        """Until the node's ``outputs`` reach the recorder, the wheel messages the node and
        the graph knows its endpoints' node."""
        wait_until(lambda: self.wheels.get_subscription_count() >= 1
                   and all(s.get_publisher_count() >= 1 for s in self._subscriptions
                           if s.topic_name in outputs), 'the node to connect')
        wait_until(lambda: self.set_pose_client.service_is_ready(), 'the set_pose service')
        wait_until(lambda: NODE_NAME in {info.node_name for info in
                                         self.node.get_subscriptions_info_by_topic(WHEEL_TOPIC)},
                   "the graph to know the node's endpoints")

    def clear(self):
        with self._lock:
            for messages in self.received.values():
                del messages[:]

    def count(self, topic):
        with self._lock:
            return len(self.received[topic])

    def wait_count(self, topic, count, timeout=TIMEOUT):
        wait_until(lambda: self.count(topic) >= count,
                   '%d messages on %s (%d so far)' % (count, topic, self.count(topic)), timeout)

    def messages(self, topic):
        msg_type = RECORDED[topic][0]
        with self._lock:
            raw = list(self.received[topic])
        return [deserialize_message(data, msg_type) for data in raw]

    def diagnostics(self):
        """The node's last /diagnostics values as {key: text} (waits for one after now)."""
        before = self.count('/diagnostics')
        self.wait_count('/diagnostics', before + 1, timeout=10)
        status = self.messages('/diagnostics')[-1].status[0]
        return status, {kv.key: kv.value for kv in status.values}

    # --- input --------------------------------------------------------------------------

    def publish_wheels(self, readings, rate=None):
        """Publishes (stamp ns, names, position, velocity) readings; ``rate``: at that
        multiple of their own pace (None: as fast as the publisher goes)."""
        start_wall = start_stamp = None
        for stamp, names, position, velocity in readings:
            if rate is not None:
                if start_wall is None:
                    start_wall, start_stamp = time.monotonic(), stamp
                delay = start_wall + (stamp - start_stamp) / 1e9 / rate - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
            self.wheels.publish(joint_state(stamp, names, position, velocity))

    # --- services -------------------------------------------------------------------------

    def call(self, client, request, timeout=10.0):
        wait_until(client.service_is_ready, 'the service %s' % client.srv_name)
        future = client.call_async(request)
        wait_until(future.done, 'an answer of %s' % client.srv_name, timeout)
        return future.result()

    def set_pose(self, x, y, theta):
        return self.call(self.set_pose_client, SetPose.Request(x=x, y=y, theta=theta)).response

    def _parameter_client(self, service_type, service, node=NODE):
        return self.node.create_client(service_type, '%s/%s' % (node, service))

    def set_parameters(self, node=NODE, **values):
        """The SetParametersResult of each (``ros2 param set``)."""
        client = self._parameter_client(SetParameters, 'set_parameters', node)
        request = SetParameters.Request(parameters=[
            Parameter(name, value=value).to_parameter_msg() for name, value in values.items()])
        return self.call(client, request).results

    def get_parameters(self, *names, node=NODE):
        client = self._parameter_client(GetParameters, 'get_parameters', node)
        values = self.call(client, GetParameters.Request(names=list(names))).values
        return {name: Parameter.from_parameter_msg(ParameterMsg(name=name, value=value)).value
                for name, value in zip(names, values)}

    def describe_parameters(self, *names, node=NODE):
        client = self._parameter_client(DescribeParameters, 'describe_parameters', node)
        return self.call(client, DescribeParameters.Request(names=list(names))).descriptors


WHEELS = ['front_left', 'front_right', 'rear_left', 'rear_right']
T0 = 1000 * 1000000000  # ns


def readings(count, start=T0, step=20000000, first_ticks=0):
    """Valid wheel readings (stamp ns, names, position, velocity) ``step`` ns apart, the
    wheels turning at different speeds."""
    return [(start + i * step, WHEELS, [(first_ticks + i) * t for t in (37.0, 41.0, 29.0, 49.0)],
             [100.0, 110.0, 120.0, 130.0]) for i in range(count)]


def joint_state(stamp, names, position, velocity=(), frame_id=''):
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1000000000)
    msg.header.frame_id = frame_id
    msg.name, msg.position, msg.velocity = list(names), list(position), list(velocity)
    return msg


# --- the course bags and the ROS 1 reference -------------------------------------------------

def wheel_readings(bag_path):
    """The bag's wheel messages as (stamp ns, names, position, velocity), in bag order."""
    reader = JointStateReader()
    with open_raw_bag(str(bag_path)) as bag:
        return [tuple(list(v) if isinstance(v, (list, tuple)) else v
                      for v in reader.read(message.data))
                for message in bag.messages([WHEEL_TOPIC])]


def ros1_outputs(bag_path, config, work_dir):
    """{topic: [ROS 1 message]} the ROS 1 node publishes for the bag's wheel messages with
    ``config`` (an OdometryNodeConfig), from odometry_from_bag."""
    out = os.path.join(str(work_dir), 'ros1_%s.bag' % os.path.basename(str(bag_path)))
    odometry_from_bag(str(bag_path), out, config)
    return {topic: [msg for msg, _ in found] for topic, found in
            ros1_messages.messages_by_topic(out, list(OUTPUTS)).items()}


ROS1_CLASSES = {topic: ros1_messages.message_class(msg_type) for topic, msg_type in (
    ('/odom', message_types.ODOMETRY), ('/tf', message_types.TF_MESSAGE),
    ('/cmd_vel', message_types.TWIST_STAMPED), ('/wheels_rpm', message_types.WHEEL_SPEED))}


def ros1_messages_of(records):
    """{topic: [ROS 1 message]} of the offline writer's RawMessages (BagOutputs.update)."""
    found = {topic: [] for topic in OUTPUTS}
    for record in records:
        topic = record.connection.topic
        found[topic].append(ROS1_CLASSES[topic]().deserialize(record.data))
    return found


def differences(ros1, ros2, path=''):
    """Where a ROS 1 message (testsupport.ros1_messages) and a ROS 2 one differ: a list of
    'path: ros1 != ros2' (header seq, which ROS 2 has not, left out; floats compared
    exactly)."""
    if isinstance(ros1, ros1_messages.Time):
        ros2 = (ros2.sec, ros2.nanosec)
        return [] if tuple(ros1) == ros2 else ['%s: %s != %s' % (path, tuple(ros1), ros2)]
    if isinstance(ros1, ros1_messages.Message):
        found = []
        for _, name in type(ros1)._fields:
            if name != 'seq':
                found += differences(getattr(ros1, name), getattr(ros2, name),
                                     '%s.%s' % (path, name))
        return found
    if isinstance(ros1, list):
        ros2 = list(ros2)
        if len(ros1) != len(ros2):
            return ['%s: %d != %d items' % (path, len(ros1), len(ros2))]
        found = []
        for index, (a, b) in enumerate(zip(ros1, ros2)):
            found += differences(a, b, '%s[%d]' % (path, index))
        return found
    same = ros1 == ros2 or (isinstance(ros1, float) and math.isnan(ros1) and math.isnan(ros2))
    return [] if same else ['%s: %r != %r' % (path, ros1, ros2)]


def all_finite(msg):
    """Whether every float of a ROS 2 message is finite."""
    for name in msg.get_fields_and_field_types():
        value = getattr(msg, name)
        if hasattr(value, 'get_fields_and_field_types'):
            if not all_finite(value):
                return False
        elif isinstance(value, float) and not math.isfinite(value):
            return False
        elif hasattr(value, '__len__') and not isinstance(value, str) and value is not None:
            items = list(value)
            if items and hasattr(items[0], 'get_fields_and_field_types'):
                if not all(all_finite(item) for item in items):
                    return False
            elif any(isinstance(v, float) and not math.isfinite(v) for v in items):
                return False
    return True
