"""Reading and writing bags in the course format (no master, no ROS packages at all).

The course format: ``/wheel_states`` sensor_msgs/JointState (cumulative encoder ticks in
``position``, motor rad/min in ``velocity``, joints found by name) and ``/robot/pose``
geometry_msgs/PoseStamped (the OptiTrack marker in ``world``). ``read_course_bag`` turns
such a bag into numpy arrays for offline work (calibration, evaluation, tests), reading it
through project1.bags.ros1_bag (the streaming reader; rosbag's API for the bags it leaves to it)
or project1.bags.ros2_bag; ``write_course_bag`` writes a simulated recording
(project1.sim.simulator) in that format. The messages are read and written in their wire
format by project1.bags.wire, byte for byte what genpy and rosbag read and write.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

from project1.bags.access import open_raw_bag
from project1.bags.message_types import JOINT_STATE, POSE_STAMPED
from project1.bags.records import Connection, CourseBagError, RawMessage, with_progress
from project1.bags.ros1_bag import ROSBAG_WRITER_LAYOUT, BagWriter
from project1.bags.ros2_bag import Rosbag2Writer
from project1.bags.wire import (
    JointStateReader,
    JointStateWriter,
    PoseStampedReader,
    PoseStampedWriter,
    WireError,
    stamp_from_seconds,
)
from project1.core.frames import yaw_from_quaternion
from project1.core.interface import POSE_TOPIC, WHEEL_TOPIC
from project1.core.kinematics import WHEELS
from project1.core.lazy_numpy import np
from project1.core.odometry import Skip, WheelReader
from project1.core.stamps import NANOSECONDS, seconds

WHEEL_TYPE = 'sensor_msgs/JointState'
POSE_TYPE = 'geometry_msgs/PoseStamped'
WHEEL_FRAME = 'base_link'
WORLD_FRAME = 'world'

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
    """PoseStamped messages in (the fields of wire.PoseStampedReader.read), a PoseSeries
    out (NaN poses left out and counted)."""

    def __init__(self):
        self.rows = []  # stamp, x, y, z, qx, qy, qz, qw
        self.frame_id = None
        self.non_finite = 0

    def add(self, stamp, frame_id, x, y, z, qx, qy, qz, qw):
        """One PoseStamped's fields, ``stamp`` in ns."""
        row = (seconds(stamp), x, y, z, qx, qy, qz, qw)
        if not all(math.isfinite(v) for v in row):
            self.non_finite += 1
            return
        if self.frame_id is None:
            self.frame_id = frame_id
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
    definition (md5sum; ``msg_type`` a message_types.MessageType): the messages are decoded
    as that definition lays them out."""
    for connection in bag.connections:
        md5sum = connection.header.get(b'md5sum', b'').decode()
        if connection.topic == topic and md5sum not in (msg_type._md5sum, '*'):
            raise CourseBagError('%s: topic %s was recorded with another definition of %s '
                                 '(md5sum %s, this installation has %s)'
                                 % (path, topic, msg_type._type, md5sum, msg_type._md5sum))


def decode_message(path, message, read):
    """``read(data)`` of a RawMessage's bytes (a project1.bags.wire reader's ``read``);
    CourseBagError if they do not deserialise."""
    try:
        return read(message.data)
    except WireError as error:
        raise CourseBagError('%s: a %s message cannot be decoded (%s)'
                             % (path, message.connection.topic, error))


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
        joint_states, read_pose = JointStateReader(), PoseStampedReader().read
        for message in bag.messages(wanted, progress):
            if message.connection.topic == wheel_topic:
                try:
                    wheels.add(*joint_states.read(message.data))
                except WireError:
                    wheels.skipped[UNDECODABLE] = wheels.skipped.get(UNDECODABLE, 0) + 1
            else:
                poses.add(*decode_message(path, message, read_pose))
    if not wheels.stamps:
        raise no_usable_messages(path, wheel_topic, wheels.skipped)
    skipped = dict(wheels.skipped)
    if poses.non_finite:
        skipped[NON_FINITE_POSE] = poses.non_finite
    ground_truth = poses.series() if has_pose and poses.rows else None
    return CourseData(str(path), wheels.series(), ground_truth, skipped)


def _connection(topic, msg_type):
    """The connection rosbag's writer records for a topic of a message class: its header
    fields, in rosbag's order."""
    return Connection(topic, {b'topic': topic.encode(), b'type': msg_type._type.encode(),
                              b'md5sum': msg_type._md5sum.encode(),
                              b'message_definition': msg_type._full_text.encode()})


def _course_messages(recording):
    """The RawMessages of a simulator.Recording in record-time order (at equal times the
    wheels first): ``/wheel_states`` JointStates and ``/robot/pose`` PoseStampeds, their
    header seq counting from 0, stamps and record times from float seconds as genpy's
    Time.from_sec makes them."""
    wheel_connection = _connection(WHEEL_TOPIC, JOINT_STATE)
    joint_state = JointStateWriter(WHEEL_FRAME, list(WHEELS))
    timed = []
    for seq, (stamp, ticks, rpm) in enumerate(zip(recording.wheel_stamps,
                                                  recording.wheel_position.tolist(),
                                                  recording.wheel_velocity.tolist())):
        timed.append((stamp + WHEEL_RECORD_LATENCY, wheel_connection,
                      joint_state.write(seq, stamp_from_seconds(stamp), ticks, rpm)))
    pose_connection = _connection(POSE_TOPIC, POSE_STAMPED)
    pose_stamped = PoseStampedWriter(WORLD_FRAME)
    for seq, (stamp, receive, position, orientation) in enumerate(zip(
            recording.gt_stamps, recording.gt_true_times, recording.gt_position.tolist(),
            recording.gt_orientation.tolist())):
        # Recorded on the wheel clock, when the sample reached the recorder.
        timed.append((receive + POSE_RECORD_LATENCY, pose_connection,
                      pose_stamped.write(seq, stamp_from_seconds(stamp), *position,
                                         *orientation)))
    timed.sort(key=lambda item: item[0])  # stable: wheels before poses at equal times
    messages = []
    for record_time, connection, data in timed:
        secs, nsecs = divmod(stamp_from_seconds(record_time), NANOSECONDS)
        messages.append(RawMessage(connection, secs, nsecs, data))
    return messages


def write_course_bag(path, recording, progress=None):
    """Writes a simulator.Recording as a course bag (ROS 1, project1.bags.ros1_bag's
    writer), messages in record-time order: byte for byte the bag rosbag's writer makes of
    the same genpy messages."""
    messages = _course_messages(recording)
    total = len(messages)
    try:
        with BagWriter(str(path), index_fields=ROSBAG_WRITER_LAYOUT) as bag:
            if progress:
                progress(0, total)
            for done, message in enumerate(messages, 1):
                bag.write(message)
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
    messages = _course_messages(recording)
    with Rosbag2Writer(path, storage) as writer:
        writer.write_all(with_progress(messages, len(messages), progress))
