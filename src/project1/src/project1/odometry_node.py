"""ROS node ``fw_omnidirectional_robot_node``: wheel_states -> odom, cmd_vel, TF; cmd_vel -> wheels_rpm.

A thin layer: it reads parameters, translates messages to and from the ROS-free
``WheelOdometry`` core, and owns the one lock that serialises the message, service and
reconfigure callbacks (rospy runs them in different threads).
"""

import math
import queue
import threading
import time

import genpy
import rospy
import tf2_ros
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from dynamic_reconfigure.server import Server as ReconfigureServer
from geometry_msgs.msg import PoseStamped, TransformStamped, TwistStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from project1.cfg import dynamic_recConfig
from project1.msg import WheelSpeed
from project1.srv import SetPose, SetPoseResponse

from .alignment import FirstPoseAlignment
from .frames import quaternion_from_yaw, yaw_from_quaternion
from .integration import IntegrationMethod
from .kinematics import MecanumKinematics
from .master_watch import MasterWatch, wait_for_master
from .odometry import DEFAULT_MAX_DT, DEFAULT_MAX_WHEEL_SPEED, DEFAULT_TIME_JUMP_THRESHOLD, \
    Event, Pose2D, Skip, WheelOdometry
from .odometry_messages import DEFAULT_POSE_COVARIANCE, DEFAULT_TWIST_COVARIANCE, \
    OdometryMessages, WheelSpeedMessage, covariance_matrix
from .ros_params import ConfigError, construct_node, number_param, robot_params, \
    wheel_names_param

NODE_NAME = 'fw_omnidirectional_robot_node'
SET_POSE_RESPONSE = 'a new pose has been set'
# Messages per subscriber connection: a bag played at 200x makes a backlog of thousands,
# and dropping any of them is what this node must not do (a full queue is a few tens of MB).
PUBLISHER_QUEUE = 100000
JOINT_STATE_MD5 = JointState._md5sum
PACING_SLEEP = 0.005  # s: the work thread sleeps when this far ahead of ~max_rate
# s of ~max_rate credit: a burst of input this long goes through at once (a bag played at
# 20x comes at ~1000 msg/s with bursts); only a longer backlog is paced. 0.1 s (bursts of
# 100) overflowed rosbag record's queues of 100 at 20x; 5 ms let the latency grow to 0.1 s.
PACING_CREDIT = 0.02
OWN_CMD_VEL_WAIT = 2.0  # s at start-up for cmd_vel to reach the node itself


def _covariance(name, default):
    try:
        return covariance_matrix(rospy.get_param(name, default), name)
    except ValueError as error:
        raise ConfigError(str(error))


class RateLimitedWarnings:
    """One warning per reason per period, with the count of those held back."""

    def __init__(self, period=5.0):
        self.period = period
        self._last = {}
        self._held = {}

    def warn(self, reason, text):
        now = time.monotonic()
        last = self._last.get(reason)
        if last is not None and now - last < self.period:
            self._held[reason] = self._held.get(reason, 0) + 1
            return
        held = self._held.pop(reason, 0)
        self._last[reason] = now
        suffix = ' (%d more since the last warning)' % held if held else ''
        rospy.logwarn('%s%s', text, suffix)


class OdometryNode:
    def __init__(self):
        self._lock = threading.Lock()
        # cmd_vel -> wheels_rpm has its own lock: it shares nothing with the odometry state,
        # and waiting for the odometry lock would slow both paths down under load.
        self._rpm_lock = threading.Lock()
        self._read_parameters()
        self._warnings = RateLimitedWarnings(self._warning_period)

        self._odom_pub = rospy.Publisher('odom', Odometry, queue_size=PUBLISHER_QUEUE)
        self._twist_pub = rospy.Publisher('cmd_vel', TwistStamped, queue_size=PUBLISHER_QUEUE)
        self._rpm_pub = rospy.Publisher('wheels_rpm', WheelSpeed, queue_size=PUBLISHER_QUEUE)
        self._diagnostics_pub = rospy.Publisher('/diagnostics', DiagnosticArray, queue_size=10)
        # Not tf2_ros.TransformBroadcaster: its queue of 100 drops transforms in a burst and
        # it wraps each transform in a new TFMessage; this one is prepared once.
        self._tf_pub = rospy.Publisher('/tf', TFMessage, queue_size=PUBLISHER_QUEUE) \
            if self._publish_tf else None
        self._last_output_stamp = None
        self._prepare_messages()

        self._received = 0
        self._published = 0
        self._skipped = {reason: 0 for reason in Skip}
        self._events = {event: 0 for event in Event}
        self._cmd_vel_rejected = 0
        self._diagnostics_window = (time.monotonic(), 0, 0)  # when, received, problems

        self._reconfigure = ReconfigureServer(dynamic_recConfig, self._on_reconfigure)
        self._service = rospy.Service('set_pose', SetPose, self._on_set_pose)
        # world -> odom once the first ground-truth pose and the odometry at its stamp are
        # both known (project1.alignment); None when not asked for or sent
        self._alignment = None
        if self._align_to_ground_truth:
            self._alignment = FirstPoseAlignment(self._extrinsics)
            self._alignment_header = None  # stamp and frame of the first ground truth
            self._static_tf = tf2_ros.StaticTransformBroadcaster()
            self._ground_truth_sub = rospy.Subscriber(
                self._ground_truth_topic, PoseStamped, self._on_first_ground_truth,
                queue_size=1)
        self._cmd_vel_sub = rospy.Subscriber('cmd_vel', TwistStamped, self._on_cmd_vel,
                                             queue_size=None)
        self._wait_for_own_cmd_vel()
        # rospy runs a subscriber's callback in the thread that reads its socket. This one only
        # queues the message, so the socket is drained as fast as the interpreter lets it and
        # the work thread catches up after (above ~50x rosbag play's default queue of 100
        # still overflows while this thread waits for the interpreter: play with --queue).
        self._input = queue.SimpleQueue()
        self._input_dropped = 0
        self._malformed = 0
        threading.Thread(target=self._work, name='odometry', daemon=True).start()
        # Raw messages (rospy.AnyMsg): the socket thread does not even deserialise them,
        # the work thread does, after checking the type.
        self._wheel_sub = rospy.Subscriber('wheel_states', rospy.AnyMsg,
                                           self._queue_wheel_states, queue_size=None,
                                           tcp_nodelay=True)
        threading.Thread(target=self._diagnostics_loop, daemon=True).start()
        # rospy does not register again with a restarted master; this does.
        if self._master_check_period > 0:
            self._master_watch = MasterWatch(self._master_check_period)
        rospy.loginfo('odometry ready: %s integration, velocities from %s, r=%.5f l=%.5f '
                      'w=%.5f N=%.3f T=%.3f, initial pose (%.3f, %.3f, %.3f)',
                      self._odometry.method.name, self._odometry.velocity_source.value,
                      *self._geometry_summary(), *self._initial_pose_summary())

    # --- start-up -------------------------------------------------------------------------

    def _read_parameters(self):
        """Every parameter, before anything is registered with the master: a bad one stops
        the node (ConfigError) before it has a topic."""
        geometry, self._extrinsics = robot_params()
        wheel_names = wheel_names_param()
        try:
            # Relative names: /initial_x at the top level (SPEC), the launch namespace's own
            # under ROS_NAMESPACE or a <group ns>, where project1.launch sets them.
            initial_pose = Pose2D(number_param('initial_x', 0.0),
                                  number_param('initial_y', 0.0),
                                  number_param('initial_theta', 0.0))
            method = IntegrationMethod.parse(rospy.get_param('~odometry_integration_type', 0))
            self._odometry = WheelOdometry(
                MecanumKinematics(geometry), method=method,
                velocity_source=rospy.get_param('~velocity_source', 'ticks'),
                initial_pose=initial_pose, wheel_names=wheel_names,
                max_dt=number_param('~max_dt', DEFAULT_MAX_DT),
                max_wheel_speed=number_param('~max_wheel_speed', DEFAULT_MAX_WHEEL_SPEED),
                time_jump_threshold=number_param('~time_jump_threshold',
                                                 DEFAULT_TIME_JUMP_THRESHOLD),
                reset_on_time_jump=bool(rospy.get_param('~reset_on_time_jump', True)))
        except ValueError as error:
            raise ConfigError(str(error))
        self._kinematics = self._odometry.kinematics
        self._odom_frame = rospy.get_param('~odom_frame', 'odom')
        self._base_frame = rospy.get_param('~base_frame', 'base_link')
        self._world_frame = rospy.get_param('~world_frame', 'world')
        self._publish_tf = bool(rospy.get_param('~publish_tf', True))
        self._align_to_ground_truth = bool(rospy.get_param('~align_to_ground_truth', False))
        self._ground_truth_topic = rospy.get_param('~ground_truth_topic', 'robot/pose')
        self._pose_covariance = _covariance('~pose_covariance_diagonal',
                                            DEFAULT_POSE_COVARIANCE)
        self._twist_covariance = _covariance('~twist_covariance_diagonal',
                                             DEFAULT_TWIST_COVARIANCE)
        self._warning_period = number_param('~warning_period', 5.0, positive=True)
        self._input_limit = number_param('~input_queue_size', 100000, minimum=1, whole=True)
        # Updates per second at most (0: no limit): a backlog (a bag played at 100x) goes out
        # at this pace, which subscribers such as rosbag record (a queue of 100 per topic)
        # keep up with, instead of in bursts they drop, and the node takes about half a core
        # for it, leaving the rest to the player and the recorder. 1000/s is 20 times the
        # wheels' 49 Hz.
        self._max_rate = number_param('~max_rate', 1000.0, minimum=0)
        # Wall-clock period: diagnostics keep coming while a bag's /clock is paused.
        self._diagnostics_period = number_param('~diagnostics_period', 1.0, positive=True)
        # s between the master checks of MasterWatch (0: off)
        self._master_check_period = number_param('~master_check_period', 1.0, minimum=0)

    def _wait_for_own_cmd_vel(self):
        """Up to OWN_CMD_VEL_WAIT s for cmd_vel to reach this node, or the first wheels_rpm
        can be lost; asked of the publisher (it has a connection only after the handshake)
        by this node's name, since another subscriber (rosbag record) may come first."""
        me, deadline = rospy.get_caller_id(), time.monotonic() + OWN_CMD_VEL_WAIT
        while not self._twist_pub.impl.has_connection(me) and not rospy.is_shutdown():
            if time.monotonic() > deadline:
                rospy.logwarn('cmd_vel not yet connected to this node after %.1f s; going on '
                              '(the first wheels_rpm may be lost)', OWN_CMD_VEL_WAIT)
                return
            time.sleep(0.01)

    def _geometry_summary(self):
        g = self._kinematics.geometry
        return (g.wheel_radius, g.wheel_position_x, g.wheel_position_y, g.encoder_cpr,
                g.gear_ratio)

    def _initial_pose_summary(self):
        pose = self._odometry.initial_pose
        return pose.x, pose.y, pose.theta

    def _prepare_messages(self):
        """Output messages are built once and refilled: rospy serialises on publish."""
        self._messages = OdometryMessages(self._odom_frame, self._base_frame,
                                          self._pose_covariance, self._twist_covariance)
        self._wheel_speed = WheelSpeedMessage(self._kinematics, self._base_frame)

    # --- callbacks ------------------------------------------------------------------------

    def _queue_wheel_states(self, msg):
        if self._input.qsize() < self._input_limit:
            self._input.put(msg)
            return
        self._input_dropped += 1
        self._warnings.warn('input queue', 'wheel_states message dropped: %d messages wait to '
                            'be processed (~input_queue_size)' % self._input_limit)

    def _work(self):
        get, handle = self._input.get, self._on_raw_wheel_states
        if not self._max_rate:
            while True:
                handle(get())
        period = 1.0 / self._max_rate
        clock, sleep = time.monotonic, time.sleep
        due = clock()
        while True:
            handle(get())
            # Not faster than max_rate: a backlog goes out at that pace, not in a burst.
            # Sleeps of a few ms at a time (a sleep per message would cost more than it).
            due += period
            now = clock()
            if due > now + PACING_SLEEP:
                sleep(due - now)
            elif due < now - PACING_CREDIT:
                due = now - PACING_CREDIT  # no more credit for time spent waiting for input

    def _on_raw_wheel_states(self, raw):
        header = raw._connection_header
        if header['md5sum'] == JOINT_STATE_MD5:
            try:
                self._on_wheel_states(JointState().deserialize(raw._buff))
                return
            except genpy.DeserializationError as error:
                problem = 'it does not deserialise as sensor_msgs/JointState (%s)' % error
        else:
            problem = 'it is a %s from %s, not a sensor_msgs/JointState' % (
                header.get('type'), header.get('callerid'))
        with self._lock:
            self._received += 1
            self._malformed += 1
        self._warnings.warn('malformed', 'wheel_states message skipped: %s' % problem)

    def _on_wheel_states(self, msg):
        stamp = msg.header.stamp
        with self._lock:
            self._received += 1
            result = self._odometry.update(stamp.to_sec(), msg.name, msg.position,
                                           msg.velocity)
            if result.__class__ is Skip:
                self._skipped[result] += 1
                self._warnings.warn(result, 'wheel_states message skipped: %s' % result.value)
                return
            if result.event is not None:
                self._events[result.event] += 1
                if result.event is not Event.FIRST:
                    self._warnings.warn(result.event, 'wheel_states: %s' % result.event.value)
            self._publish(stamp, result.x, result.y, result.theta,
                          result.vx, result.vy, result.omega)
            # On the wheel clock only: set_pose's outputs, stamped after the last output or
            # now, are not poses of the wheel messages' time line.
            if self._alignment is not None:
                world = self._alignment.add_odometry(result.stamp,
                                                     (result.x, result.y, result.theta))
                if world is not None:
                    self._send_alignment(world)

    def _publish(self, stamp, x, y, theta, vx, vy, omega):
        """odom, TF and cmd_vel for one pose; called with the lock held, so outputs keep order."""
        messages = self._messages
        messages.fill(stamp, x, y, theta, vx, vy, omega)
        self._odom_pub.publish(messages.odom)
        if self._tf_pub is not None and stamp != self._last_output_stamp:
            messages.fill_tf()
            self._tf_pub.publish(messages.tf)
        self._last_output_stamp = stamp
        self._twist_pub.publish(messages.twist)
        self._published += 1

    def _on_cmd_vel(self, msg):
        linear, angular = msg.twist.linear, msg.twist.angular
        vx, vy, omega = linear.x, linear.y, angular.z
        if not (math.isfinite(vx) and math.isfinite(vy) and math.isfinite(omega)):
            with self._rpm_lock:
                self._cmd_vel_rejected += 1
            self._warnings.warn('cmd_vel', 'cmd_vel ignored: a velocity is NaN or infinite')
            return
        # Each cmd_vel publisher has its own callback thread; the lock keeps the shared
        # message whole.
        with self._rpm_lock:
            self._rpm_pub.publish(self._wheel_speed.fill(msg.header.stamp, vx, vy, omega))

    def _on_set_pose(self, request):
        try:
            pose = Pose2D(request.x, request.y, request.theta)
        except ValueError as error:
            rospy.logwarn('set_pose refused: %s', error)
            return SetPoseResponse('refused: %s; the pose is unchanged' % error)
        with self._lock:
            self._odometry.reset(pose)
            if self._alignment is not None:
                # world -> odom not settled yet: the poses kept are not on odom's new path
                self._alignment.clear_history()
            # An instant after the last output, so that TF (which ignores a second transform
            # at a stamp it has) carries the new pose too; in rospy.Time, as float seconds
            # cannot hold nanoseconds at today's epoch.
            stamp = rospy.Time.now()
            last = self._last_output_stamp
            if last is not None and stamp <= last:
                stamp = last + rospy.Duration(0, 1)
            self._publish(stamp, pose.x, pose.y, pose.theta, 0.0, 0.0, 0.0)
        rospy.loginfo('set_pose: pose reset to (%.4f, %.4f, %.4f)', pose.x, pose.y, pose.theta)
        return SetPoseResponse(SET_POSE_RESPONSE)

    def _on_reconfigure(self, config, level):
        try:
            method = IntegrationMethod.parse(config.odometry_integration_type)
        except ValueError as error:
            # The server clamps to the cfg's range; anything else that gets through is
            # answered with the method in use.
            with self._lock:
                current = self._odometry.method
            rospy.logwarn('dynamic reconfigure refused: %s; kept %s', error, current.name)
            config.odometry_integration_type = int(current)
            return config
        with self._lock:
            changed = method is not self._odometry.method
            self._odometry.method = method
        if changed:
            rospy.loginfo('odometry integration method: %s', method.name)
        return config

    def _on_first_ground_truth(self, msg):
        """The first finite ground-truth pose: world -> odom goes out now, or once the
        odometry reaches its stamp."""
        p, q = msg.pose.position, msg.pose.orientation
        marker = (p.x, p.y, float(yaw_from_quaternion(q.x, q.y, q.z, q.w)))
        if not all(math.isfinite(v) for v in marker):
            self._warnings.warn('ground_truth', 'ground truth pose with NaN ignored')
            return
        # Each robot/pose publisher has its own callback thread: the first under the lock
        # wins, and only it unregisters (rospy's unregister is not for concurrent calls).
        with self._lock:
            if self._alignment is None or self._alignment_header is not None:
                return  # a message that came in while the winner unregisters
            self._alignment_header = (msg.header.stamp, msg.header.frame_id or self._world_frame)
            world = self._alignment.add_ground_truth(msg.header.stamp.to_sec(), marker)
            if world is not None:
                self._send_alignment(world)
        self._ground_truth_sub.unregister()

    def _send_alignment(self, world):
        """The static world -> odom; called with the lock held, once."""
        alignment, self._alignment = self._alignment, None
        stamp, frame = self._alignment_header
        wx, wy, wt = world
        transform = TransformStamped()
        transform.header.stamp = stamp
        transform.header.frame_id = frame
        transform.child_frame_id = self._odom_frame
        transform.transform.translation.x = wx
        transform.transform.translation.y = wy
        _, _, qz, qw = quaternion_from_yaw(wt)
        transform.transform.rotation.z, transform.transform.rotation.w = qz, qw
        self._static_tf.sendTransform(transform)
        rospy.loginfo('%s -> %s = (%.3f, %.3f, %.3f): the odometry pose (%.3f, %.3f, %.3f) at '
                      'the first ground-truth stamp %.3f put on its pose (%.3f, %.3f, %.3f)',
                      frame, self._odom_frame, wx, wy, wt, *alignment.odom_pose,
                      stamp.to_sec(), *alignment.base_pose)
        if alignment.warning is not None:
            rospy.logwarn('%s -> %s: %s', frame, self._odom_frame, alignment.warning)

    def _diagnostics_loop(self):
        while not rospy.is_shutdown():
            time.sleep(self._diagnostics_period)
            self._publish_diagnostics()

    def _publish_diagnostics(self):
        """Counts since start-up; WARN while messages were skipped, re-anchored or dropped
        in the last period, OK again once the input is clean."""
        with self._lock:
            received, published = self._received, self._published
            skipped = dict(self._skipped)
            events = dict(self._events)
            method = self._odometry.method.name
            malformed = self._malformed
        with self._rpm_lock:
            rejected = self._cmd_vel_rejected
        dropped, backlog = self._input_dropped, self._input.qsize()
        problems = sum(skipped.values()) + rejected + dropped + malformed + sum(
            count for event, count in events.items() if event is not Event.FIRST)
        now = time.monotonic()
        start, start_received, start_problems = self._diagnostics_window
        self._diagnostics_window = (now, received, problems)
        period = now - start
        rate = (received - start_received) / period if period > 0 else 0.0
        recent = problems - start_problems
        status = DiagnosticStatus()
        status.name = '%s: odometry' % rospy.get_name().lstrip('/')
        status.hardware_id = 'mecanum_base'
        if recent:
            status.level = DiagnosticStatus.WARN
            status.message = ('%d messages skipped, re-anchored or dropped in the last %.1f s'
                              % (recent, period))
        else:
            status.level = DiagnosticStatus.OK
            status.message = 'all input messages integrated in the last %.1f s' % period
        values = [('input messages', received), ('odometry published', published),
                  ('input rate (Hz)', '%.1f' % rate), ('input backlog', backlog),
                  ('input dropped (queue full)', dropped),
                  ('skipped: not a sensor_msgs/JointState', malformed), ('integration', method),
                  ('cmd_vel rejected', rejected)]
        values += [('skipped: %s' % reason.value, count) for reason, count in skipped.items()]
        values += [('re-anchored: %s' % event.value, count) for event, count in events.items()]
        status.values = [KeyValue(key, str(value)) for key, value in values]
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
    construct_node(NODE_NAME, OdometryNode)
    rospy.spin()
