"""The rospy node ``fw_omnidirectional_robot_node``: wheel_states -> odom, cmd_vel, TF;
cmd_vel -> wheels_rpm.

The wiring of rospy to project1.core.pipeline, which holds every rule: this module reads the
configuration (project1.core.config), translates messages to and from the pipeline's records
(project1.ros1.odometry_messages), and serialises the callbacks that rospy runs in different
threads with one lock around the odometry (other nodes' cmd_vel -> wheels_rpm has its own:
it shares nothing with the odometry state, and waiting for that lock would slow both).
"""

import threading
import time

import rospy
import tf2_ros
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from dynamic_reconfigure.server import Server as ReconfigureServer
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from project1.cfg import dynamic_recConfig
from project1.core.backlog import PacedBacklog
from project1.core.config import ConfigError, OdometryNodeConfig
from project1.core.frames import yaw_from_quaternion
from project1.core.interface import NODE_NAME
from project1.core.pipeline import OdometryPipeline
from project1.msg import WheelSpeed
from project1.ros1 import rospy_internals
from project1.ros1.master_watch import MasterWatch, wait_for_master
from project1.ros1.odometry_messages import (
    OdometryMessages,
    WheelSpeedMessage,
    stamp_ns,
    world_transform,
)
from project1.ros1.ros_params import construct_node
from project1.srv import SetPose, SetPoseResponse

SET_POSE_RESPONSE = 'a new pose has been set'
# Messages per subscriber connection: a bag played at 200x makes a backlog of thousands,
# and dropping any of them is what this node must not do (a full queue is a few tens of MB).
PUBLISHER_QUEUE = 100000
LazyTwistStamped = rospy_internals.lazy(TwistStamped)
DIAGNOSTIC_LEVELS = {'OK': DiagnosticStatus.OK, 'WARN': DiagnosticStatus.WARN}


class OdometryNode:
    def __init__(self, config):
        missing = rospy_internals.missing()
        if missing:
            raise ConfigError('this rospy lacks what the node relies on: %s'
                              % ', '.join(missing))
        self.config = config
        self._lock = threading.Lock()
        self._rpm_lock = threading.Lock()
        self.pipeline = OdometryPipeline(config, warn=rospy.logwarn)
        self._messages = OdometryMessages(config.odom_frame, config.base_frame,
                                          config.pose_covariance_diagonal,
                                          config.twist_covariance_diagonal)
        self._wheel_speed = WheelSpeedMessage(config.base_frame)        # own cmd_vel
        self._other_wheel_speed = WheelSpeedMessage(config.base_frame)  # other nodes'
        self._joint_state = JointState()  # decoded into, by the work thread only
        self._twist = TwistStamped()      # decoded into, under _rpm_lock

        self._odom_pub = rospy.Publisher('odom', Odometry, queue_size=PUBLISHER_QUEUE)
        self._twist_pub = rospy.Publisher('cmd_vel', TwistStamped, queue_size=PUBLISHER_QUEUE)
        self._rpm_pub = rospy.Publisher('wheels_rpm', WheelSpeed, queue_size=PUBLISHER_QUEUE)
        self._diagnostics_pub = rospy.Publisher('/diagnostics', DiagnosticArray, queue_size=10)
        # Not tf2_ros.TransformBroadcaster: its queue of 100 drops transforms in a burst and
        # it wraps each transform in a new TFMessage; this one is prepared once.
        self._tf_pub = rospy.Publisher('/tf', TFMessage, queue_size=PUBLISHER_QUEUE) \
            if config.publish_tf else None
        for publisher in (self._odom_pub, self._twist_pub, self._rpm_pub, self._tf_pub):
            if publisher is not None:
                rospy_internals.share_writer(publisher)
        self._reconfigure = ReconfigureServer(dynamic_recConfig, self._on_reconfigure)
        self._service = rospy.Service('set_pose', SetPose, self._on_set_pose)
        if config.align_to_ground_truth:
            self._static_tf = tf2_ros.StaticTransformBroadcaster()
            self._ground_truth_sub = rospy.Subscriber(
                config.ground_truth_topic, PoseStamped, self._on_ground_truth, queue_size=1)
        # cmd_vel of other nodes -> wheels_rpm, as the original's subscription to cmd_vel;
        # the wheels_rpm of the node's own cmd_vel go out with it (_publish), so the
        # subscription does not connect to the node itself.
        self._own_name = rospy.get_caller_id()
        self._cmd_vel_sub = rospy.Subscriber('cmd_vel', LazyTwistStamped, self._on_cmd_vel,
                                             queue_size=None)
        rospy_internals.refuse_own_publisher(self._cmd_vel_sub)
        self._backlog = PacedBacklog(config.input_queue_size, config.max_rate)
        threading.Thread(target=self._backlog.run, name='odometry', daemon=True,
                         args=(self._on_wheel_states, lambda: not rospy.is_shutdown())).start()
        self._wheel_sub = rospy.Subscriber('wheel_states', rospy_internals.LazyJointState,
                                           self._queue_wheel_states, queue_size=None,
                                           tcp_nodelay=True)
        threading.Thread(target=self._diagnostics_loop, daemon=True).start()
        if config.master_check_period > 0:
            self._master_watch = MasterWatch(config.master_check_period)
        g, pose = config.geometry, config.initial_pose
        rospy.loginfo('odometry ready: %s integration, velocities from %s, r=%.5f l=%.5f '
                      'w=%.5f N=%.3f T=%.3f, initial pose (%.3f, %.3f, %.3f)',
                      config.method.name, config.velocity_source.value, g.wheel_radius,
                      g.wheel_position_x, g.wheel_position_y, g.encoder_cpr, g.gear_ratio,
                      pose.x, pose.y, pose.theta)

    # --- callbacks ------------------------------------------------------------------------

    def _queue_wheel_states(self, lazy):
        # the socket thread: only queue
        if not self._backlog.put(lazy):
            self.pipeline.warnings.warn(
                'input queue', 'wheel_states message dropped: %d messages wait to be '
                'processed (~input_queue_size)' % self.config.input_queue_size)

    def _on_wheel_states(self, lazy):
        msg, problem = rospy_internals.decode(lazy, self._joint_state)
        with self._lock:
            if msg is None:
                self.pipeline.malformed(problem)
                return
            output = self.pipeline.wheel_states(stamp_ns(msg.header.stamp), msg.name,
                                                msg.position, msg.velocity)
            if output is not None:
                self._publish(output)
                if output.world_from_odom is not None:
                    self._send_alignment(output.world_from_odom)

    def _publish(self, output):
        """odom, TF, cmd_vel and its wheels_rpm of one output; called with the lock held, so
        they keep order."""
        messages = self._messages
        messages.fill(output)
        self._odom_pub.publish(messages.odom)
        if output.tf and self._tf_pub is not None:
            messages.fill_tf()
            self._tf_pub.publish(messages.tf)
        self._twist_pub.publish(messages.twist)
        self._rpm_pub.publish(self._wheel_speed.fill(output.wheel_speed))

    def _on_cmd_vel(self, lazy):
        if rospy_internals.sender(lazy) == self._own_name:
            return
        # Each cmd_vel publisher has its own callback thread; the lock keeps the shared
        # messages whole.
        with self._rpm_lock:
            msg, problem = rospy_internals.decode(lazy, self._twist)
            if msg is None:
                self.pipeline.warnings.warn('cmd_vel decode', 'cmd_vel ignored: %s' % problem)
                return
            linear, angular = msg.twist.linear, msg.twist.angular
            output = self.pipeline.cmd_vel(stamp_ns(msg.header.stamp), linear.x, linear.y,
                                           angular.z)
            if output is not None:
                self._rpm_pub.publish(self._other_wheel_speed.fill(output))

    def _on_set_pose(self, request):
        with self._lock:
            result = self.pipeline.set_pose(request.x, request.y, request.theta,
                                            stamp_ns(rospy.Time.now()))
            if result.output is not None:
                self._publish(result.output)
        if result.refusal is not None:
            rospy.logwarn('set_pose refused: %s', result.refusal)
            return SetPoseResponse('refused: %s; the pose is unchanged' % result.refusal)
        output = result.output
        rospy.loginfo('set_pose: pose reset to (%.4f, %.4f, %.4f)', output.x, output.y,
                      output.theta)
        return SetPoseResponse(SET_POSE_RESPONSE)

    def _on_reconfigure(self, config, level):
        with self._lock:
            change = self.pipeline.set_method(config.odometry_integration_type)
        if change.refusal is not None:
            # The server clamps to the cfg's range; anything else that gets through is
            # answered with the method in use.
            rospy.logwarn('dynamic reconfigure refused: %s; kept %s', change.refusal,
                          change.method.name)
            config.odometry_integration_type = int(change.method)
        elif change.changed:
            rospy.loginfo('odometry integration method: %s', change.method.name)
        return config

    def _on_ground_truth(self, msg):
        p, q = msg.pose.position, msg.pose.orientation
        # Each robot/pose publisher has its own callback thread: the first under the lock
        # wins, and only it unregisters (rospy's unregister is not for concurrent calls).
        with self._lock:
            if not self.pipeline.wants_ground_truth:
                return
            world = self.pipeline.ground_truth(
                stamp_ns(msg.header.stamp), msg.header.frame_id, p.x, p.y,
                yaw_from_quaternion(q.x, q.y, q.z, q.w))
            if world is not None:
                self._send_alignment(world)
            done = not self.pipeline.wants_ground_truth
        if done:
            self._ground_truth_sub.unregister()

    def _send_alignment(self, world):
        self._static_tf.sendTransform(world_transform(world))
        rospy.loginfo('%s', world.description())
        if world.warning is not None:
            rospy.logwarn('%s -> %s: %s', world.frame_id, world.child_frame_id, world.warning)

    # --- diagnostics ----------------------------------------------------------------------

    def _diagnostics_loop(self):
        while not rospy.is_shutdown():
            time.sleep(self.config.diagnostics_period)
            self._publish_diagnostics()

    def _publish_diagnostics(self):
        with self._lock, self._rpm_lock:
            summary = self.pipeline.diagnostics(time.monotonic(), len(self._backlog),
                                                self._backlog.dropped)
        status = DiagnosticStatus()
        status.name = '%s: odometry' % rospy.get_name().lstrip('/')
        status.hardware_id = 'mecanum_base'
        status.level = DIAGNOSTIC_LEVELS[summary.level]
        status.message = summary.message
        status.values = [KeyValue(key, value) for key, value in summary.values]
        array = DiagnosticArray()
        array.header.stamp = rospy.Time.now()
        array.status = [status]
        self._diagnostics_pub.publish(array)


def main():
    try:
        wait_for_master(NODE_NAME)
    except KeyboardInterrupt:
        raise SystemExit(1)
    rospy.init_node(NODE_NAME)
    config = construct_node(NODE_NAME, OdometryNodeConfig.from_params, rospy.get_param)
    construct_node(NODE_NAME, OdometryNode, config)
    rospy.spin()
