"""project1.bags.wire: the offline tools' own reading and writing of ROS 1 messages (the
JointState and PoseStamped of the course format, a recorded Odometry's pose, a TFMessage's
frames; the four outputs), byte for byte against genpy's serialisation and deserialisation
of the same messages where genpy is installed (those tests skip without ROS), and on
constructed bytes without it."""

import io
import math
import random
import struct

import pytest
from conftest import needs_ros

from project1.bags.wire import (
    JointStateReader,
    JointStateWriter,
    OdometryReader,
    OutputWriter,
    PoseStampedReader,
    PoseStampedWriter,
    WireError,
    stamp_from_seconds,
    transform_frames,
)
from project1.core.config import OdometryNodeConfig
from project1.core.pipeline import OdometryOutput, OdometryPipeline, WheelSpeedOutput

try:  # ROS 1: the references (without it, the tests that need them skip)
    import genpy
    from geometry_msgs.msg import PoseStamped, TransformStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState
    from tf2_msgs.msg import TFMessage
except ImportError:
    genpy = PoseStamped = TransformStamped = Odometry = JointState = TFMessage = None

FRAMES = ['', 'base_link', 'world', '\u00fcmlaut', 'robot1/odom']


def serialised(msg):
    buffer = io.BytesIO()
    msg.serialize(buffer)
    return buffer.getvalue()


def joint_state(rng, names):
    """A genpy JointState of random fields."""
    msg = JointState()
    msg.header.seq = rng.randrange(2 ** 32)
    msg.header.stamp = genpy.Time(rng.randrange(2 ** 31), rng.randrange(10 ** 9))
    msg.header.frame_id = rng.choice(['', 'base_link', 'ümlaut'])
    msg.name = list(names)
    msg.position = [rng.uniform(-1e6, 1e6) for _ in names]
    msg.velocity = rng.choice([[], [rng.uniform(-3e3, 3e3) for _ in names]])
    msg.effort = rng.choice([[], [1.0] * len(names)])
    return msg


@needs_ros
@pytest.mark.parametrize('seed', range(5))
def test_joint_states_read_as_genpy_reads_them(seed):
    rng = random.Random(seed)
    reader = JointStateReader()
    name_sets = [['front_left', 'front_right', 'rear_left', 'rear_right'],
                 ['rear_right', 'front_left', 'arm', 'front_right', 'rear_left'], [], ['x']]
    for _ in range(200):
        msg = joint_state(rng, rng.choice(name_sets))
        stamp, names, position, velocity = reader.read(serialised(msg))
        decoded = JointState().deserialize(serialised(msg))
        assert stamp == decoded.header.stamp.secs * 10 ** 9 + decoded.header.stamp.nsecs
        assert (names, position, velocity) == (decoded.name, decoded.position,
                                               decoded.velocity)


def joint_state_bytes(rng, names, seq=None):
    """(the bytes of a random JointState, its fields as JointStateReader gives them), made
    by JointStateWriter (which test_joint_states_written_as_genpy_writes_them checks)."""
    stamp = rng.randrange(2 ** 31) * 10 ** 9 + rng.randrange(10 ** 9)
    position = [rng.uniform(-1e6, 1e6) for _ in names]
    velocity = rng.choice([[], [rng.uniform(-3e3, 3e3) for _ in names]])
    effort = rng.choice([[], [1.0] * len(names)])
    writer = JointStateWriter(rng.choice(FRAMES), names)
    data = writer.write(rng.randrange(2 ** 32) if seq is None else seq, stamp, position,
                        velocity, effort)
    return data, (stamp, list(names), tuple(position), tuple(velocity))


def test_repeated_names_come_as_the_same_list():
    reader = JointStateReader()
    rng = random.Random(1)
    first = reader.read(joint_state_bytes(rng, ['a', 'b'])[0])[1]
    assert reader.read(joint_state_bytes(rng, ['a', 'b'])[0])[1] is first
    assert reader.read(joint_state_bytes(rng, ['a', 'c'])[0])[1] == ['a', 'c']


@pytest.mark.parametrize('seed', range(3))
def test_joint_states_read_back_as_written(seed):
    rng = random.Random(seed)
    reader = JointStateReader()
    for _ in range(100):
        names = rng.choice([['front_left', 'front_right', 'rear_left', 'rear_right'], [],
                            ['x'], ['\u00fcmlaut', 'b']])
        data, fields = joint_state_bytes(rng, names)
        assert reader.read(data) == fields
        assert reader.read(data + b'trailing bytes') == fields  # ignored, as genpy does


def test_truncated_or_garbled_bytes_are_wire_errors():
    # frame_id '' (its length at byte 12), the name count at 16, the first name's length at 20
    data = JointStateWriter('', ['front_left', 'front_right']).write(
        1, 10 ** 9, [1.0, 2.0], [3.0, 4.0], [5.0, 6.0])
    reader = JointStateReader()
    for cut in (0, 5, 12, 20, 40, len(data) - 9, len(data) - 1):
        with pytest.raises(WireError):
            reader.read(data[:cut])
    with pytest.raises(WireError):  # a name length far past the end
        reader.read(data[:20] + b'\xff\xff\xff\x7f' + data[24:])


def outputs(rng, count):
    for _ in range(count):
        stamp = rng.randrange(2 ** 31) * 10 ** 9 + rng.randrange(10 ** 9)
        values = [rng.uniform(-50, 50) for _ in range(6)] + [rng.choice([0.0, -0.0, 1e-300])]
        output = OdometryOutput(stamp, values[0], values[1], values[2] * math.pi, values[3],
                                values[4], values[5], True,
                                WheelSpeedOutput(stamp, *[rng.uniform(-9e3, 9e3)
                                                          for _ in range(4)]))
        yield output


@needs_ros
@pytest.mark.parametrize('frames, covariances', [
    (('odom', 'base_link'), ((1e-3, 1e-3, 1e6, 1e6, 1e6, 1e-2),) * 2),
    (('robot1/odom', 'robot1/base_footprint'), ((1, 2, 3, 4, 5, 6), (6, 5, 4, 3, 2, 1))),
])
def test_outputs_are_the_bytes_of_the_nodes_messages(frames, covariances):
    from project1.ros1.odometry_messages import OdometryMessages, WheelSpeedMessage
    rng = random.Random(3)
    wire = OutputWriter(*frames, *covariances)
    messages = OdometryMessages(*frames, *covariances)
    wheel_speed = WheelSpeedMessage(frames[1])
    for seq, output in enumerate(outputs(rng, 300), 1):
        messages.fill(output)
        messages.odom.header.seq = seq
        assert wire.odom(seq, output) == serialised(messages.odom)
        messages.fill_tf()
        assert wire.tf(output) == serialised(messages.tf)
        messages.twist.header.seq = seq
        assert wire.cmd_vel(seq, output) == serialised(messages.twist)
        msg = wheel_speed.fill(output.wheel_speed)
        msg.header.seq = seq
        assert wire.wheels_rpm(seq, output.wheel_speed) == serialised(msg)


@needs_ros
def test_a_pipelines_outputs_through_both_paths():
    from project1.ros1.odometry_messages import OdometryMessages
    pipeline = OdometryPipeline(OdometryNodeConfig())
    wire = OutputWriter('odom', 'base_link', *(OdometryNodeConfig().pose_covariance_diagonal,) * 2)
    messages = OdometryMessages()
    stamp = 1649348542 * 10 ** 9
    for k in range(50):
        output = pipeline.wheel_states(stamp + k * 20000000, ['front_left', 'front_right',
                                                              'rear_left', 'rear_right'],
                                       [10.0 * k, 11.0 * k, 9.0 * k, 10.5 * k], [])
        messages.fill(output)
        messages.odom.header.seq = k + 1
        assert wire.odom(k + 1, output) == serialised(messages.odom)


@needs_ros
def test_the_message_type_constants_are_the_installed_classes():
    from geometry_msgs.msg import TwistStamped

    from project1.bags import message_types
    from project1.msg import WheelSpeed
    for constant, cls in ((message_types.ODOMETRY, Odometry),
                          (message_types.TF_MESSAGE, TFMessage),
                          (message_types.TWIST_STAMPED, TwistStamped),
                          (message_types.WHEEL_SPEED, WheelSpeed),
                          (message_types.JOINT_STATE, JointState),
                          (message_types.POSE_STAMPED, PoseStamped)):
        assert (constant._type, constant._md5sum, constant._full_text) == \
            (cls._type, cls._md5sum, cls._full_text), \
            'regenerate with scripts/generate_message_types.py'


def test_odometry_from_bag_imports_neither_genpy_nor_numpy():
    """Its start-up is part of every run: the generated message classes (genpy, and numpy
    through it) are not on its path."""
    import subprocess
    import sys
    code = ('import sys, project1.offline.bag_odometry; '
            'print(sorted(m for m in ("genpy", "numpy", "yaml", "rospy") if m in sys.modules))')
    result = subprocess.run([sys.executable, '-c', code], stdout=subprocess.PIPE, check=True,
                            universal_newlines=True)
    assert result.stdout.strip() == '[]'


# --- the course format's messages written, the ground truth and recorded odometry read -------

def genpy_time(stamp):
    return genpy.Time(*divmod(stamp, 10 ** 9))


def random_stamp(rng):
    return rng.randrange(2 ** 31) * 10 ** 9 + rng.randrange(10 ** 9)


def random_pose(rng):
    return [rng.choice([rng.uniform(-1e3, 1e3), 0.0, -0.0, math.inf, math.nan, 1e-310])
            for _ in range(7)]


def same_floats(a, b):
    """Equal, NaN equal to NaN, as the bytes they pack to."""
    return struct.pack('<%dd' % len(a), *a) == struct.pack('<%dd' % len(b), *b)


@needs_ros
@pytest.mark.parametrize('seed', range(3))
def test_joint_states_written_as_genpy_writes_them(seed):
    rng = random.Random(seed)
    for _ in range(200):
        msg = joint_state(rng, rng.choice([['front_left', 'front_right', 'rear_left',
                                             'rear_right'], [], ['\u00fcmlaut']]))
        writer = JointStateWriter(msg.header.frame_id, msg.name)
        stamp = msg.header.stamp.secs * 10 ** 9 + msg.header.stamp.nsecs
        assert writer.write(msg.header.seq, stamp, msg.position, msg.velocity, msg.effort) \
            == serialised(msg)


@needs_ros
@pytest.mark.parametrize('seed', range(3))
def test_pose_stamped_written_and_read_as_genpy_does(seed):
    rng = random.Random(seed)
    reader = PoseStampedReader()
    for _ in range(300):
        msg = PoseStamped()
        msg.header.seq = rng.randrange(2 ** 32)
        stamp = random_stamp(rng)
        msg.header.stamp = genpy_time(stamp)
        msg.header.frame_id = rng.choice(FRAMES)
        pose = random_pose(rng)
        p, q = msg.pose.position, msg.pose.orientation
        p.x, p.y, p.z, q.x, q.y, q.z, q.w = pose
        data = PoseStampedWriter(msg.header.frame_id).write(msg.header.seq, stamp, *pose)
        assert data == serialised(msg)
        fields = reader.read(data)
        decoded = PoseStamped().deserialize(data)
        assert fields[:2] == (decoded.header.stamp.secs * 10 ** 9 + decoded.header.stamp.nsecs,
                              decoded.header.frame_id)
        p, q = decoded.pose.position, decoded.pose.orientation
        assert same_floats(fields[2:], (p.x, p.y, p.z, q.x, q.y, q.z, q.w))


@needs_ros
def test_odometry_pose_read_as_genpy_reads_it():
    rng = random.Random(4)
    reader = OdometryReader()
    for _ in range(300):
        msg = Odometry()
        msg.header.seq = rng.randrange(2 ** 32)
        msg.header.stamp = genpy_time(random_stamp(rng))
        msg.header.frame_id, msg.child_frame_id = rng.choice(FRAMES), rng.choice(FRAMES)
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        p.x, p.y, p.z, q.x, q.y, q.z, q.w = random_pose(rng)
        msg.pose.covariance = [rng.uniform(-1, 1) for _ in range(36)]
        t = msg.twist.twist
        t.linear.x, t.linear.y, t.angular.z = (rng.uniform(-1, 1) for _ in range(3))
        msg.twist.covariance = [rng.uniform(-1, 1) for _ in range(36)]
        data = serialised(msg)
        stamp, frame, child, *pose = reader.read(data)
        assert (stamp, frame, child) == (msg.header.stamp.secs * 10 ** 9
                                         + msg.header.stamp.nsecs, msg.header.frame_id,
                                         msg.child_frame_id)
        assert same_floats(pose, (p.x, p.y, p.z, q.x, q.y, q.z, q.w))
        for cut in (len(data) - 1, len(data) - 8 * 36, 20):  # genpy fails on each
            with pytest.raises(genpy.DeserializationError):
                Odometry().deserialize(data[:cut])
            with pytest.raises(WireError):
                reader.read(data[:cut])


@needs_ros
def test_transform_frames_read_as_genpy_reads_them():
    rng = random.Random(5)
    for _ in range(200):
        msg = TFMessage()
        for _ in range(rng.choice([0, 1, 1, 2, 5])):
            t = TransformStamped()
            t.header.stamp = genpy_time(random_stamp(rng))
            t.header.frame_id, t.child_frame_id = rng.choice(FRAMES), rng.choice(FRAMES)
            t.transform.translation.x, t.transform.rotation.w = rng.uniform(-9, 9), 1.0
            msg.transforms.append(t)
        data = serialised(msg)
        assert transform_frames(data) == [(t.header.frame_id, t.child_frame_id)
                                          for t in msg.transforms]
        if msg.transforms:
            for cut in (len(data) - 1, len(data) - 56, 4, 10):
                with pytest.raises(genpy.DeserializationError):
                    TFMessage().deserialize(data[:cut])
                with pytest.raises(WireError):
                    transform_frames(data[:cut])


@needs_ros
def test_undecodable_text_is_replaced_as_genpy_replaces_it():
    data = PoseStampedWriter('x').write(1, 5 * 10 ** 9, *[0.0] * 7)
    garbled = data[:12] + struct.pack('<I', 4) + b'a\xff\xfeb' + data[17:]
    assert PoseStampedReader().read(garbled)[1] == \
        PoseStamped().deserialize(garbled).header.frame_id == 'a\ufffd\ufffdb'


@needs_ros
def test_stamps_from_seconds_as_genpy_makes_them():
    rng = random.Random(6)
    values = [1649348542.0, 1649348542.0 + 0.001, 0.5, 1e-9, 0.999999999, 12.3456789] + \
        [rng.uniform(1.6e9, 1.7e9) for _ in range(2000)] + [rng.uniform(0, 10) for _ in range(2000)]
    for value in values:
        time = genpy.Time.from_sec(value)
        assert stamp_from_seconds(value) == time.secs * 10 ** 9 + time.nsecs, value


def test_stamps_from_seconds_truncate_to_nanoseconds():
    assert stamp_from_seconds(0.5) == 500000000
    assert stamp_from_seconds(2) == 2 * 10 ** 9
    assert stamp_from_seconds(1649348542.25) == 1649348542250000000
    # float seconds near 1.6e9 resolve 2.4e-7 s: the nanoseconds of the float, truncated
    value = 1649348542.0 + 0.001
    assert stamp_from_seconds(value) == 1649348542 * 10 ** 9 + int((value - 1649348542) * 1e9)


def test_pose_stamped_bytes_and_fields():
    data = PoseStampedWriter('world').write(7, 1649348542 * 10 ** 9 + 250,
                                            1.0, -2.0, 0.37, 0.0, 0.0, 0.5, 0.75)
    # header seq, secs, nsecs; frame_id behind its length; seven float64
    assert data == struct.pack('<3I', 7, 1649348542, 250) + struct.pack('<I', 5) + b'world' + \
        struct.pack('<7d', 1.0, -2.0, 0.37, 0.0, 0.0, 0.5, 0.75)
    reader = PoseStampedReader()
    assert reader.read(data) == (1649348542 * 10 ** 9 + 250, 'world', 1.0, -2.0, 0.37, 0.0,
                                 0.0, 0.5, 0.75)
    assert reader.read(data + b'\0' * 9) == reader.read(data)
    for cut in (0, 11, 15, 20, len(data) - 1):
        with pytest.raises(WireError):
            reader.read(data[:cut])
    with pytest.raises(WireError):  # a frame_id length past the end
        reader.read(data[:12] + b'\xff\xff\xff\x7f' + data[16:])


def test_joint_state_bytes():
    data = JointStateWriter('base_link', ['a', 'bc']).write(3, 10 * 10 ** 9 + 5, [1.0, 2.0],
                                                            [3.0, 4.0])
    assert data == (struct.pack('<3I', 3, 10, 5) + struct.pack('<I', 9) + b'base_link' +
                    struct.pack('<II', 2, 1) + b'a' + struct.pack('<I', 2) + b'bc' +
                    struct.pack('<I2d', 2, 1.0, 2.0) + struct.pack('<I2d', 2, 3.0, 4.0) +
                    struct.pack('<I', 0))
    assert JointStateReader().read(data) == (10 * 10 ** 9 + 5, ['a', 'bc'], (1.0, 2.0),
                                             (3.0, 4.0))


def odometry_bytes(frame, child, stamp, pose):
    """nav_msgs/Odometry laid out here field by field (the covariances and twist: zeros)."""
    def string(text):
        data = text.encode()
        return struct.pack('<I', len(data)) + data
    return (struct.pack('<3I', 0, *divmod(stamp, 10 ** 9)) + string(frame) + string(child)
            + struct.pack('<7d', *pose) + bytes(8 * (36 + 6 + 36)))


def test_odometry_pose_fields():
    pose = (1.5, -0.5, 0.0, 0.0, 0.0, math.sin(0.3), math.cos(0.3))
    data = odometry_bytes('odom', 'base_link', 42 * 10 ** 9 + 7, pose)
    reader = OdometryReader()
    assert reader.read(data) == (42 * 10 ** 9 + 7, 'odom', 'base_link') + pose
    other = odometry_bytes('map', 'robot', 43 * 10 ** 9, pose)
    assert reader.read(other)[1:3] == ('map', 'robot')  # the frames are read again
    # the same bytes as the node's odom message (OutputWriter, checked against genpy)
    output = OdometryOutput(42 * 10 ** 9 + 7, 1.5, -0.5, 0.6, 0.1, 0.2, 0.3, True,
                            WheelSpeedOutput(0, 0.0, 0.0, 0.0, 0.0))
    written = OutputWriter('odom', 'base_link', (1.0,) * 6, (1.0,) * 6).odom(1, output)
    stamp, frame, child, x, y, z, qx, qy, qz, qw = reader.read(written)
    assert (stamp, frame, child, x, y, z, qx, qy) == (42 * 10 ** 9 + 7, 'odom', 'base_link',
                                                      1.5, -0.5, 0.0, 0.0, 0.0)
    assert 2 * math.atan2(qz, qw) == pytest.approx(0.6, abs=1e-15)
    for cut in (len(data) - 1, len(data) - 8 * 78, 30, 3):
        with pytest.raises(WireError):
            reader.read(data[:cut])


def test_transform_frames_of_the_nodes_tf():
    output = OdometryOutput(42 * 10 ** 9 + 7, 1.5, -0.5, 0.6, 0.1, 0.2, 0.3, True,
                            WheelSpeedOutput(0, 0.0, 0.0, 0.0, 0.0))
    wire = OutputWriter('robot1/odom', 'robot1/base_link', (1.0,) * 6, (1.0,) * 6)
    wire.odom(1, output)
    data = wire.tf(output)
    assert transform_frames(data) == [('robot1/odom', 'robot1/base_link')]
    assert transform_frames(struct.pack('<I', 0)) == []
    two = struct.pack('<I', 2) + data[4:] + data[4:]
    assert transform_frames(two) == [('robot1/odom', 'robot1/base_link')] * 2
    for cut in (0, 3, 20, len(data) - 1):
        with pytest.raises(WireError):
            transform_frames(data[:cut])
    with pytest.raises(WireError):  # says two, holds one
        transform_frames(struct.pack('<I', 2) + data[4:])
