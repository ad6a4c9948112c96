"""Reading and writing bags in the course format (rosbag API only: no master, no rospy).

The course format: ``/wheel_states`` sensor_msgs/JointState (cumulative encoder ticks in
``position``, motor rad/min in ``velocity``, joints found by name) and ``/robot/pose``
geometry_msgs/PoseStamped (the OptiTrack marker in ``world``). ``read_course_bag`` turns
such a bag into numpy arrays for offline work (calibration, evaluation, tests);
``write_course_bag`` writes a simulated recording (project1.simulator) in that format.
"""

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np
import genpy
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import JointState

from .frames import yaw_from_quaternion
from .kinematics import WHEELS
from .odometry import Skip, WheelReader

WHEEL_TOPIC = '/wheel_states'
POSE_TOPIC = '/robot/pose'
WHEEL_TYPE = 'sensor_msgs/JointState'
POSE_TYPE = 'geometry_msgs/PoseStamped'
WHEEL_FRAME = 'base_link'
WORLD_FRAME = 'world'

# rosbag is imported where it is used: it costs a tenth of a second at start-up, which
# tools that only need this module's names and errors (odometry_from_bag) do not pay.

NO_POSITION = 'position is empty'
NON_FINITE_POSE = 'ground truth: a pose is NaN or infinite'
PROGRESS_EVERY = 500  # messages between progress calls

# Bag record time = stamp + these latencies: the recorder sees a message shortly after it
# was stamped; the ground truth's record time follows the wheel clock (see the simulator).
WHEEL_RECORD_LATENCY = 0.001
POSE_RECORD_LATENCY = 0.002


class CourseBagError(ValueError):
    """A bag that cannot be used as a course bag; the message says why in one line."""


@dataclass
class WheelSeries:
    stamps: np.ndarray    # (n,) JointState header stamps, seconds, in bag order
    position: np.ndarray  # (n, 4) encoder ticks, columns in WHEELS order (mapped by name)
    velocity: np.ndarray  # (n, 4) motor rad/min, WHEELS order; NaN where the message had none


@dataclass
class PoseSeries:
    stamps: np.ndarray  # (m,) PoseStamped header stamps, seconds, in bag order
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    yaw: np.ndarray     # raw marker yaw in (-pi, pi] (roll and pitch ignored)
    frame_id: str


@dataclass
class CourseData:
    path: str
    wheels: WheelSeries
    ground_truth: Optional[PoseSeries]  # None when the bag has no pose topic
    skipped: dict                       # reason text -> number of messages skipped


def _stamp_seconds(header):
    return header.stamp.secs + 1e-9 * header.stamp.nsecs


class _WheelCollector:
    """Checks each JointState like WheelOdometry does and keeps the well-formed ones."""

    def __init__(self, wheel_names):
        self.reader = WheelReader(wheel_names)
        self.stamps, self.position, self.velocity = [], [], []
        self.skipped = {}

    def _skip(self, reason):
        text = getattr(reason, 'value', reason)  # a Skip or a text of this module
        self.skipped[text] = self.skipped.get(text, 0) + 1

    def add(self, msg):
        stamp = _stamp_seconds(msg.header)
        if stamp == 0.0:
            return self._skip(Skip.ZERO_STAMP)
        indices = self.reader.indices(msg.name)
        if indices is None:
            return self._skip(Skip.MISSING_WHEEL)
        count = len(msg.name)
        position, velocity = msg.position, msg.velocity
        if not position:
            return self._skip(NO_POSITION)
        if len(position) != count or (velocity and len(velocity) != count):
            return self._skip(Skip.LENGTH_MISMATCH)
        ticks = [position[i] for i in indices]
        rpm = [velocity[i] for i in indices] if velocity else [math.nan] * 4
        if not all(math.isfinite(v) for v in ticks) or \
                (velocity and not all(math.isfinite(v) for v in rpm)):
            return self._skip(Skip.NON_FINITE)
        self.stamps.append(stamp)
        self.position.append(ticks)
        self.velocity.append(rpm)

    def series(self):
        return WheelSeries(np.asarray(self.stamps, dtype=float),
                           np.asarray(self.position, dtype=float).reshape(-1, 4),
                           np.asarray(self.velocity, dtype=float).reshape(-1, 4))


class PoseCollector:
    """PoseStamped messages in, a PoseSeries out (NaN poses left out and counted)."""

    def __init__(self):
        self.rows = []  # stamp, x, y, z, qx, qy, qz, qw
        self.frame_id = None
        self.non_finite = 0

    def add(self, msg):
        p, q = msg.pose.position, msg.pose.orientation
        row = (_stamp_seconds(msg.header), p.x, p.y, p.z, q.x, q.y, q.z, q.w)
        if not all(math.isfinite(v) for v in row):
            self.non_finite += 1
            return
        if self.frame_id is None:
            self.frame_id = msg.header.frame_id
        self.rows.append(row)

    def series(self):
        rows = np.asarray(self.rows, dtype=float).reshape(-1, 8)
        yaw = yaw_from_quaternion(rows[:, 4], rows[:, 5], rows[:, 6], rows[:, 7])
        return PoseSeries(rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3], yaw,
                          self.frame_id or '')


def open_bag(path):
    """rosbag.Bag opened for reading; CourseBagError saying in one line why it cannot be."""
    import rosbag
    try:
        return rosbag.Bag(str(path), 'r')
    except rosbag.ROSBagUnindexedException:
        raise CourseBagError('%s: the bag is not indexed (run: rosbag reindex %s)'
                             % (path, path))
    except (rosbag.ROSBagException, rosbag.ROSBagFormatException) as error:
        raise CourseBagError('%s: not a readable bag (%s)' % (path, error))
    except UnicodeDecodeError:  # rosbag decodes the first line as its version text
        raise CourseBagError('%s: not a readable bag (no rosbag version line)' % path)
    except OSError as error:
        raise CourseBagError('cannot open bag %s: %s' % (path, error.strerror or error))


def no_usable_messages(path, topic, skipped):
    """The CourseBagError for a bag none of whose ``topic`` messages could be used;
    ``skipped``: reason text -> count."""
    reasons = '; '.join('%d: %s' % (n, why) for why, n in skipped.items())
    return CourseBagError('%s: no usable %s message%s' % (
        path, topic, ' (skipped %s)' % reasons if reasons else ''))


def check_topic(path, types, topic, expected_type, required):
    """Whether ``topic`` is in ``types`` (topic -> message type name) with the expected type;
    CourseBagError when it has another type, or is absent and ``required``."""
    msg_type = types.get(topic)
    if msg_type is None:
        if required:
            raise CourseBagError('%s: no %s topic (the bag has: %s)'
                                 % (path, topic, ', '.join(sorted(types)) or 'no topics'))
        return False
    if msg_type != expected_type:
        raise CourseBagError('%s: topic %s has type %s, expected %s'
                             % (path, topic, msg_type, expected_type))
    return True


def read_course_bag(path, wheel_topic=WHEEL_TOPIC, pose_topic=POSE_TOPIC,
                    wheel_names=WHEELS, progress=None):
    """CourseData of a course bag; CourseBagError if it is not one.

    Malformed wheel messages are left out and counted in ``skipped``; ``progress`` is an
    optional callable(done, total) (e.g. progress.ProgressLine) called every few hundred
    messages.
    """
    import rosbag
    wheels = _WheelCollector(wheel_names)
    poses = PoseCollector()
    with open_bag(path) as bag:
        topics = bag.get_type_and_topic_info().topics
        types = {name: info.msg_type for name, info in topics.items()}
        check_topic(path, types, wheel_topic, WHEEL_TYPE, required=True)
        has_pose = check_topic(path, types, pose_topic, POSE_TYPE, required=False)
        wanted = [wheel_topic] + ([pose_topic] if has_pose else [])
        total = sum(topics[topic].message_count for topic in wanted)
        done = 0
        if progress:
            progress(0, total)
        try:
            for topic, msg, _ in bag.read_messages(topics=wanted):
                if topic == wheel_topic:
                    wheels.add(msg)
                else:
                    poses.add(msg)
                done += 1
                if progress and done % PROGRESS_EVERY == 0:
                    progress(done, total)
        except (rosbag.ROSBagException, rosbag.ROSBagFormatException) as error:
            raise CourseBagError('%s: the bag is damaged (%s)' % (path, error))
        if progress:
            progress(total, total)
    if not wheels.stamps:
        raise no_usable_messages(path, wheel_topic, wheels.skipped)
    skipped = dict(wheels.skipped)
    if poses.non_finite:
        skipped[NON_FINITE_POSE] = poses.non_finite
    ground_truth = poses.series() if has_pose and poses.rows else None
    return CourseData(str(path), wheels.series(), ground_truth, skipped)


def _time(seconds):
    return genpy.Time.from_sec(float(seconds))


def _wheel_messages(recording):
    for seq, (stamp, ticks, rpm) in enumerate(zip(recording.wheel_stamps,
                                                  recording.wheel_position,
                                                  recording.wheel_velocity)):
        msg = JointState()
        msg.header.seq = seq
        msg.header.stamp = _time(stamp)
        msg.header.frame_id = WHEEL_FRAME
        msg.name = list(WHEELS)
        msg.position = [float(v) for v in ticks]
        msg.velocity = [float(v) for v in rpm]
        yield stamp + WHEEL_RECORD_LATENCY, WHEEL_TOPIC, msg


def _pose_messages(recording):
    for seq, (stamp, receive, position, orientation) in enumerate(zip(
            recording.gt_stamps, recording.gt_true_times, recording.gt_position,
            recording.gt_orientation)):
        msg = PoseStamped()
        msg.header.seq = seq
        msg.header.stamp = _time(stamp)
        msg.header.frame_id = WORLD_FRAME
        p, q = msg.pose.position, msg.pose.orientation
        p.x, p.y, p.z = (float(v) for v in position)
        q.x, q.y, q.z, q.w = (float(v) for v in orientation)
        # Recorded on the wheel clock, when the sample reached the recorder.
        yield receive + POSE_RECORD_LATENCY, POSE_TOPIC, msg


def write_course_bag(path, recording, progress=None):
    """Writes a simulator.Recording as a course bag, messages in record-time order."""
    import rosbag
    wheel = list(_wheel_messages(recording))
    pose = list(_pose_messages(recording))
    messages = sorted(wheel + pose, key=lambda item: item[0])
    total = len(messages)
    try:
        with rosbag.Bag(str(path), 'w') as bag:
            if progress:
                progress(0, total)
            for done, (record_time, topic, msg) in enumerate(messages, 1):
                bag.write(topic, msg, _time(record_time))
                if progress and done % PROGRESS_EVERY == 0:
                    progress(done, total)
    except OSError as error:
        raise CourseBagError('cannot write bag %s: %s' % (path, error.strerror or error))
    if progress:
        progress(total, total)
