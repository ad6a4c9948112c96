"""The odometry node's behaviour without ROS: input events in, plain output records out.

``OdometryPipeline`` holds every rule of the node between its subscriptions and its
publishers, so that the rospy node (project1.ros1.odometry_node) and ``odometry_from_bag``
(project1.offline.bag_odometry) both drive this one implementation and only translate messages:

- a wheel reading (stamp, names, positions, velocities) -> an ``OdometryOutput`` (odom pose
  and body twist, whether a TF is due, the world -> odom transform once it is settled) or
  None when the reading is skipped (counted, with a rate-limited warning);
- a cmd_vel of another node -> the ``WheelSpeedOutput`` of wheels_rpm; the node's own
  cmd_vel gets its wheels_rpm with the output itself (``OdometryOutput.wheel_speed``), as the
  original node's subscription to its own cmd_vel gave it;
- set_pose, a change of integration method, a ground-truth pose, an undecodable message;
- ``diagnostics`` -> the ``DiagnosticSummary`` the node publishes.

Stamps are integer nanoseconds (exact, like a ROS time); the odometry sees them as seconds
converted the way genpy's ``to_sec`` does, so live and offline integrate the same floats.
Not thread-safe: the node serialises the calls that change the odometry with one lock;
``cmd_vel`` touches only the kinematics and its own counter, and may run under another.
"""

import math
import threading
import time

from project1.core.alignment import FirstPoseAlignment
from project1.core.integration import IntegrationMethod
from project1.core.kinematics import MecanumKinematics
from project1.core.odometry import Event, Pose2D, Skip, WheelOdometry
from project1.core.odometry_noise import PoseCovariance
from project1.core.stamps import seconds

# A set_pose with the clock behind the data goes out this long after the last output: a
# listener that holds stamps as float seconds (tf2's Python buffer) must still tell it from
# that output's transform (docs/decisions.md).
SET_POSE_AFTER_NS = 1000


class RateLimitedWarnings:
    """One warning per reason per ``period`` seconds of ``clock``, with the count of those
    held back; ``emit(text)`` says it (rospy.logwarn in the node)."""

    def __init__(self, period=5.0, emit=None, clock=time.monotonic):
        self.period = period
        self.emit = emit
        self.clock = clock
        self._last = {}
        self._held = {}
        self._lock = threading.Lock()  # the node warns from several callback threads

    def warn(self, reason, text):
        """Emits ``text`` unless ``reason`` was warned less than ``period`` ago; the text
        emitted, or None when held back."""
        with self._lock:
            now = self.clock()
            last = self._last.get(reason)
            if last is not None and now - last < self.period:
                self._held[reason] = self._held.get(reason, 0) + 1
                return None
            held = self._held.pop(reason, 0)
            self._last[reason] = now
        if held:
            text = '%s (%d more since the last warning)' % (text, held)
        if self.emit is not None:
            self.emit(text)
        return text


class OdometryOutput:
    """One odometry update: the pose in odom and the body twist at ``stamp`` (ns), which go
    out as odom and cmd_vel; ``tf`` whether the odom -> base_link transform is due;
    ``wheel_speed`` the wheels_rpm of that cmd_vel; ``world_from_odom`` a ``WorldFromOdom``
    when this update settled the alignment, else None; ``covariance`` the
    ``PoseCovariance.snapshot`` of a configured noise model, else None (the fixed
    diagonals)."""

    __slots__ = ('stamp', 'x', 'y', 'theta', 'vx', 'vy', 'omega', 'tf', 'wheel_speed',
                 'world_from_odom', 'covariance')

    def __init__(self, stamp, x, y, theta, vx, vy, omega, tf, wheel_speed, covariance=None):
        self.stamp = stamp
        self.x, self.y, self.theta = x, y, theta
        self.vx, self.vy, self.omega = vx, vy, omega
        self.tf = tf
        self.wheel_speed = wheel_speed
        self.world_from_odom = None
        self.covariance = covariance


class WheelSpeedOutput:
    """wheels_rpm: the motor speeds (rad/min, as the bags' velocity field) a twist asks for."""

    __slots__ = ('stamp', 'rpm_fl', 'rpm_fr', 'rpm_rl', 'rpm_rr')

    def __init__(self, stamp, rpm_fl, rpm_fr, rpm_rl, rpm_rr):
        self.stamp = stamp
        self.rpm_fl, self.rpm_fr, self.rpm_rl, self.rpm_rr = rpm_fl, rpm_fr, rpm_rl, rpm_rr


class WorldFromOdom:
    """The static transform world -> odom, stamped and framed as the first ground truth."""

    def __init__(self, stamp, frame_id, child_frame_id, pose, alignment):
        self.stamp = stamp
        self.frame_id = frame_id
        self.child_frame_id = child_frame_id
        self.x, self.y, self.theta = pose
        self.odom_pose = alignment.odom_pose
        self.base_pose = alignment.base_pose
        self.warning = alignment.warning  # why it may be off, or None

    def description(self):
        return ('%s -> %s = (%.3f, %.3f, %.3f): the odometry pose (%.3f, %.3f, %.3f) at the '
                'first ground-truth stamp %.3f put on its pose (%.3f, %.3f, %.3f)'
                % ((self.frame_id, self.child_frame_id, self.x, self.y, self.theta)
                   + self.odom_pose + (seconds(self.stamp),) + self.base_pose))


class SetPoseResult:
    """set_pose's answer: the output that publishes the new pose, or why it was refused."""

    def __init__(self, output=None, refusal=None):
        self.output = output
        self.refusal = refusal


class MethodChange:
    """A change of integration method: the method now in use, whether it changed, and the
    refusal when the value was not a method."""

    def __init__(self, method, changed, refusal=None):
        self.method = method
        self.changed = changed
        self.refusal = refusal


class DiagnosticSummary:
    """What /diagnostics says: ``level`` 'OK' or 'WARN', a message, (key, text) values."""

    def __init__(self, level, message, values):
        self.level = level
        self.message = message
        self.values = values


class Counts:
    """Everything counted since start-up."""

    def __init__(self):
        self.received = 0          # wheel messages, decodable or not
        self.published = 0         # odometry outputs (set_pose's included)
        self.malformed = 0         # not a sensor_msgs/JointState, or undecodable
        self.skipped = {reason: 0 for reason in Skip}
        self.events = {event: 0 for event in Event}
        self.cmd_vel_rejected = 0

    def problems(self):
        return (sum(self.skipped.values()) + self.malformed + self.cmd_vel_rejected
                + sum(n for event, n in self.events.items() if event is not Event.FIRST))


class OdometryPipeline:
    """The node's rules over an ``OdometryNodeConfig`` (project1.core.config); ``warn(text)``
    receives the rate-limited warnings, ``clock`` is the wall clock of their periods."""

    def __init__(self, config, warn=None, clock=time.monotonic):
        self.config = config
        self.odometry = WheelOdometry(
            MecanumKinematics(config.geometry), method=config.method,
            velocity_source=config.velocity_source, initial_pose=config.initial_pose,
            wheel_names=config.wheel_names, max_dt=config.max_dt,
            max_wheel_speed=config.max_wheel_speed,
            time_jump_threshold=config.time_jump_threshold,
            reset_on_time_jump=config.reset_on_time_jump)
        self.kinematics = self.odometry.kinematics
        self.covariance = None if config.noise is None else \
            PoseCovariance(config.noise, config.initial_pose_covariance)
        self.warnings = RateLimitedWarnings(config.warning_period, warn, clock)
        self.counts = Counts()
        self._publish_tf = config.publish_tf
        self._last_output_stamp = None
        self._alignment = FirstPoseAlignment(config.extrinsics) \
            if config.align_to_ground_truth else None
        self._ground_truth_header = None  # (stamp, frame) of the first ground truth
        self._diagnostics_window = (clock(), 0, 0)  # when, received, problems: last summary

    @property
    def method(self):
        return self.odometry.method

    @property
    def wants_ground_truth(self):
        """Whether a ground-truth pose would still be used (only the first finite one is)."""
        return self._alignment is not None and self._ground_truth_header is None

    # --- inputs ---------------------------------------------------------------------------

    def wheel_states(self, stamp, names, position, velocity):
        """One JointState's fields (stamp in ns): an ``OdometryOutput``, or None when the
        message is skipped (changing nothing)."""
        counts = self.counts
        counts.received += 1
        odometry, covariance = self.odometry, self.covariance
        if covariance is not None:
            before = (odometry.x, odometry.y, odometry.theta, odometry.last_stamp)
        result = odometry.update(seconds(stamp), names, position, velocity)
        if result.__class__ is Skip:
            counts.skipped[result] += 1
            self.warnings.warn(result, 'wheel_states message skipped: %s' % result.value)
            return None
        event = result.event
        if event is not None:
            counts.events[event] += 1
            if event is not Event.FIRST:
                self.warnings.warn(event, 'wheel_states: %s' % event.value)
        if covariance is not None:
            if event is None:
                x, y, theta, last = before
                covariance.step(result.x - x, result.y - y, result.theta - theta,
                                result.vx, result.vy, result.stamp - last)
            elif event is Event.TIME_JUMP_RESET:
                covariance.reset()
        output = self._output(stamp, result.x, result.y, result.theta,
                              result.vx, result.vy, result.omega)
        # On the wheel clock only: set_pose's outputs are not poses of the wheels' time line.
        if self._alignment is not None:
            world = self._alignment.add_odometry(result.stamp,
                                                 (result.x, result.y, result.theta))
            if world is not None:
                output.world_from_odom = self._settle(world)
        return output

    def malformed(self, problem):
        """A wheel_states message that is not a usable sensor_msgs/JointState."""
        self.counts.received += 1
        self.counts.malformed += 1
        self.warnings.warn('malformed', 'wheel_states message skipped: %s' % problem)

    def cmd_vel(self, stamp, vx, vy, omega):
        """The ``WheelSpeedOutput`` for a cmd_vel twist, or None for a non-finite one."""
        if not (math.isfinite(vx) and math.isfinite(vy) and math.isfinite(omega)):
            self.counts.cmd_vel_rejected += 1
            self.warnings.warn('cmd_vel', 'cmd_vel ignored: a velocity is NaN or infinite')
            return None
        return self._wheel_speed(stamp, vx, vy, omega)

    def _wheel_speed(self, stamp, vx, vy, omega):
        kin = self.kinematics
        u_fl, u_fr, u_rl, u_rr = kin.wheels_from_twist(vx, vy, omega)
        rpm = kin.rpm_from_wheel_speed
        return WheelSpeedOutput(stamp, rpm(u_fl), rpm(u_fr), rpm(u_rl), rpm(u_rr))

    def set_pose(self, x, y, theta, now):
        """Moves the pose (the tick baseline stays, so motion goes on smoothly) and publishes
        it at ``now`` (ns), or SET_POSE_AFTER_NS after the last output so that TF, which
        ignores a second transform at a stamp it has, carries it too."""
        try:
            pose = Pose2D(x, y, theta)
        except ValueError as error:
            return SetPoseResult(refusal=str(error))
        self.odometry.reset(pose)
        if self.covariance is not None:
            self.covariance.reset()
        if self._alignment is not None:
            # world -> odom not settled yet: the poses kept are not on odom's new path
            self._alignment.clear_history()
        last = self._last_output_stamp
        stamp = last + SET_POSE_AFTER_NS if last is not None and now <= last else now
        return SetPoseResult(self._output(stamp, pose.x, pose.y, pose.theta, 0.0, 0.0, 0.0))

    def set_method(self, value):
        """A new integration method from its number or name; a refusal keeps the current."""
        current = self.odometry.method
        try:
            method = IntegrationMethod.parse(value)
        except ValueError as error:
            return MethodChange(current, False, str(error))
        self.odometry.method = method
        return MethodChange(method, method is not current)

    def ground_truth(self, stamp, frame_id, x, y, yaw):
        """A ground-truth marker pose (stamp in ns): the first finite one fixes world ->
        odom, returned as a ``WorldFromOdom`` when the odometry has reached its stamp (else
        it comes with a later ``wheel_states`` output); later ones are ignored."""
        if not self.wants_ground_truth:
            return None
        marker = (float(x), float(y), float(yaw))
        if not all(math.isfinite(v) for v in marker):
            self.warnings.warn('ground_truth', 'ground truth pose with NaN ignored')
            return None
        self._ground_truth_header = (stamp, frame_id or self.config.world_frame)
        world = self._alignment.add_ground_truth(seconds(stamp), marker)
        return self._settle(world) if world is not None else None

    # --- outputs --------------------------------------------------------------------------

    def _output(self, stamp, x, y, theta, vx, vy, omega):
        # Two transforms never share a stamp (tf would drop the second as TF_REPEATED_DATA).
        tf = self._publish_tf and stamp != self._last_output_stamp
        self._last_output_stamp = stamp
        self.counts.published += 1
        covariance = self.covariance
        return OdometryOutput(stamp, x, y, theta, vx, vy, omega, tf,
                              self._wheel_speed(stamp, vx, vy, omega),
                              None if covariance is None else covariance.snapshot())

    def _settle(self, world):
        alignment, self._alignment = self._alignment, None
        stamp, frame = self._ground_truth_header
        return WorldFromOdom(stamp, frame, self.config.odom_frame, world, alignment)

    def diagnostics(self, now, backlog=0, dropped=0):
        """Counts since start-up (``dropped``: input lost before the pipeline, ``backlog``:
        waiting for it); WARN while something was skipped, re-anchored or dropped since the
        previous summary (``now``: seconds of a monotonic clock), OK once the input is clean."""
        counts = self.counts
        problems = counts.problems() + dropped
        start, start_received, start_problems = self._diagnostics_window
        self._diagnostics_window = (now, counts.received, problems)
        period = now - start
        rate = (counts.received - start_received) / period if period > 0 else 0.0
        recent = problems - start_problems
        if recent:
            level = 'WARN'
            message = ('%d messages skipped, re-anchored or dropped in the last %.1f s'
                       % (recent, period))
        else:
            level = 'OK'
            message = 'all input messages integrated in the last %.1f s' % period
        values = [('input messages', counts.received), ('odometry published', counts.published),
                  ('input rate (Hz)', '%.1f' % rate), ('input backlog', backlog),
                  ('input dropped (queue full)', dropped),
                  ('skipped: not a sensor_msgs/JointState', counts.malformed),
                  ('integration', self.odometry.method.name),
                  ('cmd_vel rejected', counts.cmd_vel_rejected)]
        values += [('skipped: %s' % reason.value, n) for reason, n in counts.skipped.items()]
        values += [('re-anchored: %s' % event.value, n) for event, n in counts.events.items()]
        return DiagnosticSummary(level, message, [(key, str(value)) for key, value in values])
