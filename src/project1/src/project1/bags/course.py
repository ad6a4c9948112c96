"""Reading and writing bags in the course format (no master, no rospy).

The course format: ``/wheel_states`` sensor_msgs/JointState (cumulative encoder ticks in
``position``, motor rad/min in ``velocity``, joints found by name) and ``/robot/pose``
geometry_msgs/PoseStamped (the OptiTrack marker in ``world``). ``read_course_bag`` turns
such a bag into numpy arrays for offline work (calibration, evaluation, tests), reading it
through project1.bags.ros1_bag (the streaming reader; rosbag's API for the bags it leaves to it);
``write_course_bag`` writes a simulated recording (project1.sim.simulator) in that format.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

from project1.core.interface import POSE_TOPIC, WHEEL_TOPIC
from project1.core.frames import yaw_from_quaternion
from project1.core.kinematics import WHEELS
from project1.core.lazy_numpy import np
from project1.bags.message_types import JOINT_STATE, POSE_STAMPED
from project1.core.odometry import Skip, WheelReader
from project1.core.stamps import seconds
from project1.bags.wire import JointStateReader, WireError
from project1.bags.access import open_raw_bag
from project1.bags.records import CourseBagError

WHEEL_TYPE = 'sensor_msgs/JointState'
POSE_TYPE = 'geometry_msgs/PoseStamped'
WHEEL_FRAME = 'base_link'
WORLD_FRAME = 'world'

# rosbag is imported where it is used: it costs a tenth of a second at start-up, which
# tools that only need this module's names and errors (odometry_from_bag) do not pay.

NON_FINITE_POSE = 'ground truth: a pose is NaN or infinite'
PROGRESS_EVERY = 500  # messages between progress calls while writing

# Bag record time = stamp + these latencies: the recorder sees a message shortly after it
# was stamped; the ground truth's record time follows the wheel clock (see the simulator).
WHEEL_RECORD_LATENCY = 0.001
POSE_RECORD_LATENCY = 0.002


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


_NO_RPM = (math.nan,) * 4
UNDECODABLE = 'it does not deserialise as sensor_msgs/JointState'


class _WheelCollector:
    """Checks each JointState with the odometry's own check (WheelReader.read, position
    required: the calibration counts ticks) and keeps the well-formed ones."""

    def __init__(self, wheel_names):
        self.reader = WheelReader(wheel_names)
        self.stamps, self.position, self.velocity = [], [], []
        self.skipped = {}

    def _skip(self, reason):
        self.skipped[reason.value] = self.skipped.get(reason.value, 0) + 1

    def add(self, stamp, names, position, velocity):
        """One JointState's fields, ``stamp`` in ns."""
        if stamp == 0:
            return self._skip(Skip.ZERO_STAMP)
        wheels = self.reader.read(names, position, velocity, require_position=True)
        if wheels.__class__ is Skip:
            return self._skip(wheels)
        ticks, rpm = wheels
        self.stamps.append(seconds(stamp))
        self.position.append(ticks)
        self.velocity.append(rpm if rpm is not None else _NO_RPM)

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
        row = (msg.header.stamp.to_sec(), p.x, p.y, p.z, q.x, q.y, q.z, q.w)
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


def check_definition(path, bag, topic, msg_type):
    """CourseBagError unless every connection of ``topic`` carries ``msg_type``'s own
    definition (md5sum): the messages are decoded with the installed class."""
    for connection in bag.connections:
        md5sum = connection.header.get(b'md5sum', b'').decode()
        if connection.topic == topic and md5sum not in (msg_type._md5sum, '*'):
            raise CourseBagError('%s: topic %s was recorded with another definition of %s '
                                 '(md5sum %s, this installation has %s)'
                                 % (path, topic, msg_type._type, md5sum, msg_type._md5sum))


def decode_message(path, message, msg_type):
    """The ``msg_type`` message of a rawbag.RawMessage; CourseBagError if it does not
    deserialise."""
    msg = msg_type()
    try:
        msg.deserialize(bytes(message.data))
    except Exception as error:  # genpy raises struct.error, DeserializationError, ...
        raise CourseBagError('%s: a %s message cannot be decoded (%s)'
                             % (path, message.connection.topic, error))
    return msg


def read_course_bag(path, wheel_topic=WHEEL_TOPIC, pose_topic=POSE_TOPIC,
                    wheel_names=WHEELS, progress=None, rosbag_api=False):
    """CourseData of a course bag; CourseBagError if it is not one.

    Malformed wheel messages are left out and counted in ``skipped``; ``progress`` is an
    optional callable(done, total) (e.g. progress.ProgressLine) called every few hundred
    messages. ``rosbag_api``: read through rosbag's Python API (for comparisons).
    """
    wheels = _WheelCollector(wheel_names)
    poses = PoseCollector()
    with open_raw_bag(path, rosbag_api) as bag:
        types = bag.topic_types()
        check_topic(path, types, wheel_topic, WHEEL_TYPE, required=True)
        has_pose = check_topic(path, types, pose_topic, POSE_TYPE, required=False)
        check_definition(path, bag, wheel_topic, JOINT_STATE)
        if has_pose:
            check_definition(path, bag, pose_topic, POSE_STAMPED)
        wanted = [wheel_topic] + ([pose_topic] if has_pose else [])
        joint_states = JointStateReader()
        for message in bag.messages(wanted, progress):
            if message.connection.topic == wheel_topic:
                try:
                    wheels.add(*joint_states.read(message.data))
                except WireError:
                    wheels.skipped[UNDECODABLE] = wheels.skipped.get(UNDECODABLE, 0) + 1
            else:
                poses.add(decode_message(path, message, _pose_stamped()))
    if not wheels.stamps:
        raise no_usable_messages(path, wheel_topic, wheels.skipped)
    skipped = dict(wheels.skipped)
    if poses.non_finite:
        skipped[NON_FINITE_POSE] = poses.non_finite
    ground_truth = poses.series() if has_pose and poses.rows else None
    return CourseData(str(path), wheels.series(), ground_truth, skipped)


def _pose_stamped():
    # genpy's message classes, imported where messages are decoded or built: their import
    # (genpy, numpy) is not for tools that only need this module's names and checks
    from geometry_msgs.msg import PoseStamped
    return PoseStamped


def _time(seconds):
    import genpy
    return genpy.Time.from_sec(float(seconds))


def _wheel_messages(recording):
    from sensor_msgs.msg import JointState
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
    PoseStamped = _pose_stamped()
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


def write_course_rosbag2(path, recording, storage='mcap', progress=None):
    """Writes a simulator.Recording as a ROS 2 bag (a new rosbag2 directory in ``storage``,
    'sqlite3' or 'mcap', through project1.bags.ros2_bag): the messages and record times of
    ``write_course_bag``, in CDR."""
    import io
    from project1.bags.records import Connection, RawMessage, with_progress
    from project1.bags.ros2_bag import Rosbag2Writer
    connections = {}

    def raw_messages(messages):
        for record_time, topic, msg in messages:
            connection = connections.get(topic)
            if connection is None:
                connection = connections[topic] = Connection(topic, {
                    b'topic': topic.encode(), b'type': msg._type.encode(),
                    b'md5sum': msg._md5sum.encode(),
                    b'message_definition': msg._full_text.encode()})
            buffer = io.BytesIO()
            msg.serialize(buffer)
            time = _time(record_time)
            yield RawMessage(connection, time.secs, time.nsecs, buffer.getvalue())

    messages = sorted(list(_wheel_messages(recording)) + list(_pose_messages(recording)),
                      key=lambda item: item[0])
    with Rosbag2Writer(path, storage) as writer:
        writer.write_all(with_progress(raw_messages(messages), len(messages), progress))
