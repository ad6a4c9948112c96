"""project1.bags.course: course bags to numpy series and back; project1.tools.progress.

The series are checked against the recording they were simulated from, and on the course
bags against a plain reading through rosbag's own API (rosbag decodes the messages itself).
The hand-made bags are written by rosbag's writer (with ROS) and by project1.bags.ros1_bag's
(testsupport.ros1_messages: no ROS); the simulated ones are byte for byte what rosbag's writer
makes of genpy's messages.
"""

import io
import math

import numpy as np
import pytest
from conftest import course_bag, needs_ros

from project1.bags import access, message_types, ros1_bag
from project1.bags.course import NON_FINITE_POSE, read_course_bag, write_course_bag
from project1.bags.records import Connection, CourseBagError, RawMessage
from project1.core.frames import GroundTruthExtrinsics
from project1.core.kinematics import WHEELS
from project1.core.odometry import Skip
from project1.sim.simulator import SimulationConfig, simulate
from project1.tools.progress import ProgressLine
from testsupport import ros1_messages
from testsupport.ros1_messages import Time

try:  # ROS 1: rosbag's reader and writer, the references (their tests skip without)
    import genpy
    import rosbag
    from geometry_msgs.msg import PoseStamped as GenpyPoseStamped
    from sensor_msgs.msg import JointState as GenpyJointState
except ImportError:
    genpy = rosbag = GenpyPoseStamped = GenpyJointState = None

JointState = ros1_messages.message_class(message_types.JOINT_STATE)
PoseStamped = ros1_messages.message_class(message_types.POSE_STAMPED)
WRITERS = ['project1', pytest.param('rosbag', marks=needs_ros)]

T0 = 1649348542.0


@pytest.fixture(scope='module')
def recording():
    return simulate(SimulationConfig(trajectory='rotate', duration=8.0, seed=5,
                                     extrinsics=GroundTruthExtrinsics(time_offset=-0.02)))


def test_round_trip(recording, tmp_path):
    path = tmp_path / 'sim.bag'
    write_course_bag(path, recording)
    data = read_course_bag(path)
    assert data.path == str(path) and data.skipped == {}
    wheels, truth = data.wheels, data.ground_truth
    # stamps go through secs/nsecs; float seconds near 1.6e9 resolve 2.4e-7 s
    np.testing.assert_allclose(wheels.stamps, recording.wheel_stamps, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(wheels.position, recording.wheel_position)
    np.testing.assert_array_equal(wheels.velocity, recording.wheel_velocity)
    np.testing.assert_allclose(truth.stamps, recording.gt_stamps, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(np.stack([truth.x, truth.y, truth.z], axis=1),
                                  recording.gt_position)
    np.testing.assert_allclose(truth.yaw, recording.gt_yaw, rtol=0, atol=1e-12)
    assert truth.frame_id == 'world'
    assert wheels.position.shape == (len(recording.wheel_stamps), 4)


class MessageWriter:
    """Writes a hand-made bag, one JointState or PoseStamped at a time: with rosbag's writer
    and genpy's messages, or ros1_messages' through project1.bags.ros1_bag (``writer``)."""

    def __init__(self, path, writer='project1'):
        self.path, self.writer = path, writer
        self.messages = []
        self.t = T0

    def wheels(self, names=WHEELS, position=(1.0, 2.0, 3.0, 4.0),
               velocity=(10.0, 20.0, 30.0, 40.0), stamp=None):
        self.t += 0.02
        msg = JointState()
        msg.header.stamp = Time.from_sec(self.t if stamp is None else stamp)
        msg.name, msg.position, msg.velocity = list(names), list(position), list(velocity)
        self.messages.append(('/wheel_states', msg, Time.from_sec(self.t)))

    def pose(self, x=1.0, yaw=0.5, frame='world'):
        self.t += 0.005
        msg = PoseStamped()
        msg.header.stamp = Time.from_sec(self.t)
        msg.header.frame_id = frame
        msg.pose.position.x, msg.pose.position.z = x, 0.37
        msg.pose.orientation.z, msg.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        self.messages.append(('/robot/pose', msg, Time.from_sec(self.t)))

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self.writer == 'project1':
            ros1_messages.write_bag(self.path, self.messages)
            return
        classes = {'/wheel_states': GenpyJointState, '/robot/pose': GenpyPoseStamped}
        with rosbag.Bag(str(self.path), 'w') as bag:
            for topic, msg, time in self.messages:
                bag.write(topic, classes[topic]().deserialize(ros1_messages.encode(msg)),
                          genpy.Time(*time))


@pytest.fixture(params=WRITERS)
def writer(request):
    return request.param


def test_wheels_by_name_and_malformed_messages_skipped(tmp_path, writer):
    path = tmp_path / 'hand.bag'
    with MessageWriter(path, writer) as bag:
        bag.wheels()
        # permuted, with an extra joint: mapped by name
        bag.wheels(names=('rear_right', 'caster', 'front_left', 'rear_left', 'front_right'),
                   position=(4.0, 99.0, 1.0, 3.0, 2.0), velocity=(40.0, 0.0, 10.0, 30.0, 20.0))
        # no velocity at all: kept, velocity NaN
        bag.wheels(velocity=())
        bag.wheels(names=('front_left', 'front_right', 'rear_left'), position=(1, 2, 3),
                   velocity=(1, 2, 3))
        bag.wheels(position=(1.0, 2.0, 3.0))
        bag.wheels(velocity=(1.0, 2.0))
        bag.wheels(position=())
        bag.wheels(position=(1.0, math.nan, 3.0, 4.0))
        bag.wheels(velocity=(1.0, 2.0, math.inf, 4.0))
        bag.wheels(stamp=0.0)
        bag.pose(yaw=3.0)
        bag.pose(x=math.nan)
        bag.pose(yaw=-2.5)
    data = read_course_bag(path)
    assert data.skipped == {Skip.MISSING_WHEEL.value: 1, Skip.LENGTH_MISMATCH.value: 2,
                            Skip.NO_POSITION.value: 1, Skip.NON_FINITE.value: 2,
                            Skip.ZERO_STAMP.value: 1,
                            NON_FINITE_POSE: 1}
    wheels = data.wheels
    np.testing.assert_array_equal(wheels.position, [[1, 2, 3, 4]] * 3)
    np.testing.assert_array_equal(wheels.velocity[:2], [[10, 20, 30, 40]] * 2)
    assert np.all(np.isnan(wheels.velocity[2]))
    np.testing.assert_allclose(wheels.stamps - T0, [0.02, 0.04, 0.06], atol=1e-6)
    np.testing.assert_allclose(data.ground_truth.yaw, [3.0, -2.5], atol=1e-12)
    np.testing.assert_array_equal(data.ground_truth.x, [1.0, 1.0])


def test_other_wheel_names(tmp_path, writer):
    path = tmp_path / 'names.bag'
    with MessageWriter(path, writer) as bag:
        bag.wheels(names=('fl', 'fr', 'rl', 'rr'))
    data = read_course_bag(path, wheel_names=('rr', 'rl', 'fr', 'fl'))
    np.testing.assert_array_equal(data.wheels.position, [[4, 3, 2, 1]])
    with pytest.raises(CourseBagError, match='no usable /wheel_states message.*1: a wheel'):
        read_course_bag(path)


def test_no_pose_topic_means_no_ground_truth(tmp_path, writer):
    path = tmp_path / 'wheels_only.bag'
    with MessageWriter(path, writer) as bag:
        bag.wheels()
    assert read_course_bag(path).ground_truth is None


def test_not_a_bag(tmp_path):
    path = tmp_path / 'text.bag'
    path.write_text('this is not a bag\n')
    with pytest.raises(CourseBagError, match='text.bag: not a readable bag'):
        read_course_bag(path)
    with pytest.raises(CourseBagError, match='cannot open bag .*No such file'):
        read_course_bag(tmp_path / 'missing.bag')


def test_bag_without_the_wheel_topic(tmp_path, writer):
    path = tmp_path / 'poses.bag'
    with MessageWriter(path, writer) as bag:
        bag.pose()
    with pytest.raises(CourseBagError,
                       match=r'no /wheel_states topic \(the bag has: /robot/pose\)'):
        read_course_bag(path)


def test_topic_of_the_wrong_type(tmp_path, writer):
    path = tmp_path / 'wrong.bag'
    with MessageWriter(path, writer) as bag:
        bag.wheels()
        bag.pose()
    with pytest.raises(CourseBagError, match='topic /robot/pose has type '
                       'geometry_msgs/PoseStamped, expected sensor_msgs/JointState'):
        read_course_bag(path, wheel_topic='/robot/pose')


def test_unwritable_bag(recording, tmp_path):
    with pytest.raises(CourseBagError, match='cannot write bag'):
        write_course_bag(tmp_path / 'no_dir' / 'x.bag', recording)


@pytest.mark.parametrize('writer', WRITERS)
def test_progress_is_reported(recording, tmp_path, writer):
    write_course_bag(tmp_path / 'one_chunk.bag', recording)
    path = tmp_path / 'sim.bag'
    if writer == 'rosbag':
        with rosbag.Bag(str(tmp_path / 'one_chunk.bag')) as source, \
                rosbag.Bag(str(path), 'w', chunk_threshold=20000) as bag:  # several chunks
            for topic, msg, t in source.read_messages():
                bag.write(topic, msg, t)
    else:
        _, messages = access.read_bag(tmp_path / 'one_chunk.bag')
        ros1_bag.write_bag(path, messages, chunk_threshold=20000)
    calls = []
    read_course_bag(path, progress=lambda done, total: calls.append((done, total)))
    total = calls[-1][1]  # bytes of the chunks read: nearly the whole file
    assert 0.9 * path.stat().st_size < total < path.stat().st_size
    assert calls[0] == (0, total) and calls[-1] == (total, total)
    assert len(calls) >= 5 and all(a[0] <= b[0] for a, b in zip(calls, calls[1:]))


def same_course_data(a, b):
    assert (a.path, a.skipped) == (b.path, b.skipped)
    for name in ('stamps', 'position', 'velocity'):
        np.testing.assert_array_equal(getattr(a.wheels, name), getattr(b.wheels, name))
    assert (a.ground_truth is None) == (b.ground_truth is None)
    if a.ground_truth is not None:
        for name in ('stamps', 'x', 'y', 'z', 'yaw'):
            np.testing.assert_array_equal(getattr(a.ground_truth, name),
                                          getattr(b.ground_truth, name))
        assert a.ground_truth.frame_id == b.ground_truth.frame_id


@needs_ros
def test_the_streaming_reader_and_rosbags_give_the_same_data(recording, tmp_path):
    path = tmp_path / 'sim.bag'
    write_course_bag(path, recording)
    same_course_data(read_course_bag(path), read_course_bag(path, rosbag_api=True))
    compressed = tmp_path / 'bz2.bag'  # the streaming reader leaves these to rosbag
    with rosbag.Bag(str(path)) as source, \
            rosbag.Bag(str(compressed), 'w', compression='bz2') as bag:
        for topic, msg, t in source.read_messages():
            bag.write(topic, msg, t)
    data = read_course_bag(compressed)
    data.path = str(path)
    same_course_data(data, read_course_bag(path))


@needs_ros
@pytest.mark.parametrize('name', ['bag1', 'bag2'])
def test_course_bags_read_as_rosbag_decodes_them(name):
    path = course_bag(name)
    data = read_course_bag(path)
    same_course_data(data, read_course_bag(path, rosbag_api=True))
    # independently: rosbag's decoded messages, the joints by name, the yaw of the quaternion
    wheels, poses = [], []
    with rosbag.Bag(str(path)) as bag:
        for topic, msg, _ in bag.read_messages(topics=['/wheel_states', '/robot/pose']):
            stamp = msg.header.stamp.secs + 1e-9 * msg.header.stamp.nsecs
            if topic == '/wheel_states':
                order = [msg.name.index(joint) for joint in WHEELS]
                wheels.append([stamp] + [msg.position[i] for i in order] +
                              [msg.velocity[i] for i in order])
            else:
                q = msg.pose.orientation
                poses.append((stamp, msg.pose.position.x, msg.pose.position.y,
                              math.atan2(2 * (q.w * q.z + q.x * q.y),
                                         1 - 2 * (q.y * q.y + q.z * q.z))))
    wheels, poses = np.array(wheels), np.array(poses)
    assert data.skipped == {}
    np.testing.assert_array_equal(data.wheels.stamps, wheels[:, 0])
    np.testing.assert_array_equal(data.wheels.position, wheels[:, 1:5])
    np.testing.assert_array_equal(data.wheels.velocity, wheels[:, 5:9])
    np.testing.assert_array_equal(data.ground_truth.stamps, poses[:, 0])
    np.testing.assert_array_equal(np.stack([data.ground_truth.x, data.ground_truth.y], 1),
                                  poses[:, 1:3])
    np.testing.assert_allclose(data.ground_truth.yaw, poses[:, 3], rtol=0, atol=1e-12)


def test_another_definition_of_the_message_type_is_named(tmp_path, writer):
    path = tmp_path / 'other.bag'
    with MessageWriter(path, writer) as bag:
        bag.wheels()
    other = tmp_path / 'other_definition.bag'
    if writer == 'rosbag':
        with rosbag.Bag(str(path)) as source:
            (topic, raw, t), = source.read_messages(raw=True)
        with rosbag.Bag(str(other), 'w') as bag:
            bag.write(topic, (raw[0], raw[1], '0123456789abcdef0123456789abcdef', raw[3],
                              raw[4]), t, raw=True)
    else:
        (connection,), (message,) = access.read_bag(path)
        header = dict(connection.header)
        header[b'md5sum'] = b'0123456789abcdef0123456789abcdef'
        changed = Connection(connection.topic, header)
        ros1_bag.write_bag(other, [RawMessage(changed, message.secs, message.nsecs,
                                              message.data)])
    with pytest.raises(CourseBagError, match='/wheel_states was recorded with another '
                       'definition of sensor_msgs/JointState'):
        read_course_bag(other)


class FakeTerminal(io.StringIO):
    def isatty(self):
        return True


def test_progress_line_in_a_log_writes_start_and_end_only():
    stream = io.StringIO()
    progress = ProgressLine('reading x.bag', stream=stream)
    for done in range(0, 1001, 100):
        progress(done, 1000)
    progress(1000, 1000)  # a repeated final call adds nothing
    assert stream.getvalue() == 'reading x.bag: 0/1000 (0%)\nreading x.bag: 1000/1000 (100%)\n'


def test_progress_line_on_a_terminal_redraws_one_line():
    stream = FakeTerminal()
    progress = ProgressLine('writing', stream=stream, min_interval=0.0)
    for done in (0, 50, 100):
        progress(done, 100)
    text = stream.getvalue()
    # \r returns to the line start, ESC [K erases what a longer earlier text left
    assert text.count('\n') == 1 and text.endswith('\rwriting: 100/100 (100%)\x1b[K\n')
    assert text.count('\r') == 3 and 'writing: 50/100 (50%)' in text


def test_a_wheel_message_that_does_not_decode_is_skipped_and_counted(recording, tmp_path):
    from project1.bags import records
    from project1.bags.course import UNDECODABLE
    good = tmp_path / 'good.bag'
    write_course_bag(good, recording)
    with access.open_raw_bag(good) as bag:
        messages = list(bag.messages())
    wheel = [k for k, m in enumerate(messages) if m.connection.topic == '/wheel_states']
    m = messages[wheel[5]]
    messages[wheel[5]] = records.RawMessage(m.connection, m.secs, m.nsecs, bytes(m.data)[:25])
    broken = tmp_path / 'broken.bag'
    ros1_bag.write_bag(broken, messages)
    clean, damaged = read_course_bag(good), read_course_bag(broken)
    assert damaged.skipped == {UNDECODABLE: 1}
    assert len(damaged.wheels.stamps) == len(clean.wheels.stamps) - 1
    np.testing.assert_array_equal(np.delete(clean.wheels.position, 5, axis=0),
                                  damaged.wheels.position)


def test_a_pose_message_that_does_not_decode_is_one_line(recording, tmp_path):
    good = tmp_path / 'good.bag'
    write_course_bag(good, recording)
    _, messages = access.read_bag(good)
    k = next(k for k, m in enumerate(messages) if m.connection.topic == '/robot/pose')
    m = messages[k]
    messages[k] = RawMessage(m.connection, m.secs, m.nsecs, bytes(m.data)[:40])
    broken = tmp_path / 'broken.bag'
    ros1_bag.write_bag(broken, messages)
    with pytest.raises(CourseBagError, match=r'broken.bag: a /robot/pose message cannot be '
                                             r'decoded \(the message ends early'):
        read_course_bag(broken)


def test_simulated_bags_are_what_rosbags_writer_makes_of_genpys_messages(recording, tmp_path):
    """The messages decoded from their definitions (not through project1.bags.wire) and
    written again by rosbag's writer (with ROS: the bytes of the file), or compared field by
    field with the recording (without)."""
    path = tmp_path / 'sim.bag'
    write_course_bag(path, recording)
    messages = ros1_messages.read_messages(path)
    wheels = [msg for topic, msg, _ in messages if topic == '/wheel_states']
    poses = [msg for topic, msg, _ in messages if topic == '/robot/pose']
    assert [msg.header.seq for msg in wheels] == list(range(len(recording.wheel_stamps)))
    assert [msg.header.seq for msg in poses] == list(range(len(recording.gt_stamps)))
    assert {msg.header.frame_id for msg in wheels} == {'base_link'}
    assert {msg.header.frame_id for msg in poses} == {'world'}
    assert all(msg.name == list(WHEELS) and msg.effort == [] for msg in wheels)
    assert [msg.header.stamp for msg in wheels] == [Time.from_sec(t)
                                                    for t in recording.wheel_stamps]
    assert [msg.position for msg in wheels] == recording.wheel_position.tolist()
    assert [msg.velocity for msg in wheels] == recording.wheel_velocity.tolist()
    assert [msg.header.stamp for msg in poses] == [Time.from_sec(t) for t in recording.gt_stamps]
    assert [[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in poses] == \
        recording.gt_position.tolist()
    assert [[p.pose.orientation.x, p.pose.orientation.y, p.pose.orientation.z,
             p.pose.orientation.w] for p in poses] == recording.gt_orientation.tolist()
    # record times: the stamps plus the recorder's latencies, in time order
    times = [time for _, _, time in messages]
    assert times == sorted(times)
    if rosbag is None:
        return
    again = tmp_path / 'rosbag.bag'
    classes = {'/wheel_states': GenpyJointState, '/robot/pose': GenpyPoseStamped}
    with rosbag.Bag(str(again), 'w') as bag:
        for topic, msg, time in messages:
            bag.write(topic, classes[topic]().deserialize(ros1_messages.encode(msg)),
                      genpy.Time(*time))
    assert again.read_bytes() == path.read_bytes()
