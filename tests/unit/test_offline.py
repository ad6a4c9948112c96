"""odometry_from_bag (project1.bag_odometry.bag_odometry) and its bag I/O (project1.bags.ros1_bag).

The outputs are checked against independent computations: the original node's final poses
on the course bags (docs/robot_and_data.md, Final poses on the course bags), the vectorised
integration of project1.evaluation.metrics (another code path), the inverse kinematics written out
here; the bag files against rosbag's own reader and `rosbag reindex` (with ROS). The bags are
read, and the hand-made ones written, by testsupport.ros1_messages (messages decoded and
encoded from their definitions: no genpy, no rosbag), which is checked here against genpy
and rosbag. Bad input gives one line on stderr and exit status 2.
"""

import io
import math
import os
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest
from conftest import command_stderr, course_bag, needs_ros

from project1.bags import access, message_types, records, ros1_bag
from project1.bags.course import write_course_bag
from project1.bags.records import CourseBagError
from project1.core.config import OdometryNodeConfig
from project1.core.frames import GroundTruthExtrinsics
from project1.core.integration import IntegrationMethod
from project1.core.kinematics import WHEELS, RobotGeometry
from project1.core.params_file import write_params_file
from project1.evaluation.metrics import odometry_trajectory
from project1.offline import bag_odometry
from project1.sim.simulator import SimulationConfig, simulate
from project1.tools import odometry_from_bag
from testsupport import ros1_messages
from testsupport.course_bags import REPO_ROOT
from testsupport.ros1_messages import Time, messages_by_topic, raw_messages

try:  # ROS 1: rosbag's reader and writer, the references (their tests skip without)
    import genpy
    import rosbag
    from std_msgs.msg import String as GenpyString
except ImportError:
    genpy = rosbag = GenpyString = None

JointState = ros1_messages.message_class(message_types.JOINT_STATE)
PoseStamped = ros1_messages.message_class(message_types.POSE_STAMPED)
TFMessage = ros1_messages.message_class(message_types.TF_MESSAGE)
TransformStamped = ros1_messages.message_class(message_types.TF_MESSAGE,
                                               'geometry_msgs/TransformStamped')
String = ros1_messages.message_class(ros1_messages.STRING)

T0 = 1649348542.0
TRUE_GEOMETRY = RobotGeometry(wheel_radius=0.0745, wheel_position_x=0.21,
                              wheel_position_y=0.16, encoder_cpr=38.2)
# The original node's final poses with the nominal parameters, from (0, 0, 0)
# (docs/robot_and_data.md, Final poses on the course bags).
ORIGINAL_FINAL_POSES = {
    ('bag1', 'euler'): (-0.002273724, 0.086357377, 0.011351735),
    ('bag1', 'rk'): (-0.002332132, 0.086394690, 0.011351735),
    ('bag2', 'euler'): (0.639877189, 1.672805951, -0.131963919),
    ('bag2', 'rk'): (0.639789122, 1.672837061, -0.131963919),
}


@pytest.fixture(scope='module')
def recording():
    return simulate(SimulationConfig(geometry=TRUE_GEOMETRY, trajectory='freestyle',
                                     duration=12.0, seed=3))


@pytest.fixture(scope='module')
def sim_bag(recording, tmp_path_factory):
    path = tmp_path_factory.mktemp('sim') / 'sim.bag'
    write_course_bag(path, recording)
    return str(path)


def rosbag_messages(path, topics=None):
    """(topic, bytes, time, connection header) of a bag through rosbag's reader, time order."""
    with rosbag.Bag(str(path)) as bag:
        return [(topic, bytes(raw[1]), Time(t.secs, t.nsecs), dict(header))
                for topic, raw, t, header in
                bag.read_messages(topics=topics, raw=True, return_connection_header=True)]


def run_offline(sim_bag, tmp_path, method=IntegrationMethod.EULER, name='out.bag'):
    out = str(tmp_path / name)
    config = OdometryNodeConfig(geometry=TRUE_GEOMETRY, method=method)
    summary = bag_odometry.odometry_from_bag(sim_bag, out, config)
    return out, summary


# --- rawbag ---------------------------------------------------------------------------------

def mixed_messages():
    """Two topics, each in time order, but one topic after the other (so that the file
    order is not the time order): [(topic, message, Time)]."""
    times = [T0 + 0.01 * k for k in range(60)]
    messages = []
    for k in range(0, 60, 3):
        msg = JointState()
        msg.header.stamp = Time.from_sec(times[k])
        msg.name, msg.position = list(WHEELS), [float(k)] * 4
        messages.append(('/wheel_states', msg, Time.from_sec(times[k])))
    for k in range(60):
        if k % 3:
            messages.append(('/chatter', String('message %d' % k), Time.from_sec(times[k])))
    return messages


def write_mixed_bag(path, compression='none', chunk_threshold=2000):
    """mixed_messages over several chunks: by rosbag's writer (needs ROS), or, uncompressed
    and without ROS, by project1.bags.ros1_bag's."""
    if rosbag is None and compression == 'none':
        ros1_messages.write_bag(path, mixed_messages(), chunk_threshold)
        return
    from sensor_msgs.msg import JointState as GenpyJointState
    classes = {'/wheel_states': GenpyJointState, '/chatter': GenpyString}
    with rosbag.Bag(str(path), 'w', compression=compression,
                    chunk_threshold=chunk_threshold) as bag:
        for topic, msg, time in mixed_messages():
            bag.write(topic, classes[topic]().deserialize(ros1_messages.encode(msg)),
                      genpy.Time(*time))


@needs_ros
@pytest.mark.parametrize('compression', ['none', 'bz2'])
def test_read_bag_equals_rosbags_reader(tmp_path, compression):
    path = tmp_path / 'mixed.bag'
    write_mixed_bag(path, compression)
    connections, messages = access.read_bag(str(path))
    expected = rosbag_messages(path)
    assert [(m.connection.topic, bytes(m.data), Time(m.secs, m.nsecs)) for m in messages] \
        == [(topic, data, t) for topic, data, t, _ in expected]
    headers = {topic: header for topic, _, _, header in expected}
    for connection in connections:
        assert connection.header == {key.encode(): value for key, value in
                                     headers[connection.topic].items()}


@needs_ros
def test_written_bag_reads_back_and_reindexes_to_the_same_bytes(tmp_path):
    source = tmp_path / 'mixed.bag'
    write_mixed_bag(source)
    _, messages = access.read_bag(str(source))
    out = tmp_path / 'copy.bag'
    ros1_bag.write_bag(str(out), messages, chunk_threshold=1500)
    assert rosbag_messages(out) == rosbag_messages(source)
    with rosbag.Bag(str(out)) as bag:
        assert bag.get_message_count() == 60 and len(bag._chunks) > 3
    # rosbag reindex rebuilds every index and chunk-info record from the chunks' contents.
    reindexed = tmp_path / 'reindexed.bag'
    shutil.copy(out, reindexed)
    subprocess.run(['rosbag', 'reindex', '-q', str(reindexed)], check=True,
                   stdout=subprocess.DEVNULL)
    assert reindexed.read_bytes() == out.read_bytes()


def test_unreadable_bags_are_course_bag_errors(tmp_path):
    garbage = tmp_path / 'garbage.bag'
    garbage.write_bytes(bytes(range(256)) * 8)
    truncated = tmp_path / 'truncated.bag'
    write_mixed_bag(tmp_path / 'whole.bag')
    truncated.write_bytes((tmp_path / 'whole.bag').read_bytes()[:3000])
    for path, reason in ((garbage, 'not a readable bag'), (truncated, 'not indexed'),
                         (tmp_path / 'absent.bag', 'No such file'),
                         (tmp_path, 'a directory without metadata.yaml')):  # not a rosbag2
        with pytest.raises(CourseBagError, match=reason):
            access.read_bag(str(path))


# --- odometry_from_bag ------------------------------------------------------------------------

def test_outputs_one_per_wheel_message_stamped_and_numbered_like_the_node(sim_bag, tmp_path,
                                                                          recording):
    out, summary = run_offline(sim_bag, tmp_path)
    n = len(recording.wheel_stamps)
    assert summary.wheel_messages == n and summary.skipped == {}
    assert summary.written == {'/odom': n, '/tf': n, '/cmd_vel': n, '/wheels_rpm': n}
    topics = ['/wheel_states', '/odom', '/tf', '/cmd_vel', '/wheels_rpm']
    got = messages_by_topic(out, topics)
    input_stamps = [msg.header.stamp for msg, _ in got['/wheel_states']]
    for topic in topics[1:]:
        entries = got[topic]
        assert len(entries) == n
        headers = [msg.transforms[0].header if topic == '/tf' else msg.header
                   for msg, _ in entries]
        assert [h.stamp for h in headers] == input_stamps
        assert [t for _, t in entries] == input_stamps  # bag time = header stamp
        expected_seq = [0] * n if topic == '/tf' else list(range(1, n + 1))
        assert [h.seq for h in headers] == expected_seq
    odom = got['/odom'][0][0]
    assert (odom.header.frame_id, odom.child_frame_id) == ('odom', 'base_link')
    transform = got['/tf'][0][0].transforms[0]
    assert (transform.header.frame_id, transform.child_frame_id) == ('odom', 'base_link')
    assert got['/cmd_vel'][0][0].header.frame_id == 'base_link'


@pytest.mark.parametrize('method', list(IntegrationMethod))
def test_poses_equal_an_independent_integration(sim_bag, tmp_path, recording, method):
    out, _ = run_offline(sim_bag, tmp_path, method)
    reference = odometry_trajectory(recording.wheel_stamps, recording.wheel_position,
                                    TRUE_GEOMETRY, method)
    got = messages_by_topic(out, ['/odom', '/tf', '/cmd_vel', '/wheels_rpm'])
    odom = [msg for msg, _ in got['/odom']]
    x = np.array([m.pose.pose.position.x for m in odom])
    y = np.array([m.pose.pose.position.y for m in odom])
    yaw = np.array([2 * math.atan2(m.pose.pose.orientation.z, m.pose.pose.orientation.w)
                    for m in odom])
    np.testing.assert_allclose(x, reference.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(y, reference.y, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.angle(np.exp(1j * (yaw - reference.theta))), 0, atol=1e-9)
    for (tf, _), m in zip(got['/tf'], odom):
        t = tf.transforms[0].transform
        assert (t.translation.x, t.translation.y, t.rotation.z, t.rotation.w) == (
            m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.orientation.z,
            m.pose.pose.orientation.w)
    g = TRUE_GEOMETRY
    lever = g.wheel_position_x + g.wheel_position_y
    for (twist, _), (rpm, _), m in zip(got['/cmd_vel'], got['/wheels_rpm'], odom):
        vx, vy, wz = twist.twist.linear.x, twist.twist.linear.y, twist.twist.angular.z
        assert (vx, vy, wz) == (m.twist.twist.linear.x, m.twist.twist.linear.y,
                                m.twist.twist.angular.z)
        to_rpm = 60.0 * g.gear_ratio / g.wheel_radius  # inverse kinematics, physical labels
        expected = ((vx - vy - lever * wz) * to_rpm, (vx + vy + lever * wz) * to_rpm,
                    (vx + vy - lever * wz) * to_rpm, (vx - vy + lever * wz) * to_rpm)
        np.testing.assert_allclose((rpm.rpm_fl, rpm.rpm_fr, rpm.rpm_rl, rpm.rpm_rr),
                                   expected, rtol=1e-12, atol=1e-9)


def test_input_topics_copied_unchanged_and_output_topics_replaced(sim_bag, tmp_path):
    # An input that already has /odom (e.g. a previous output): its /odom is replaced.
    first_out, _ = run_offline(sim_bag, tmp_path)
    again, summary = run_offline(first_out, tmp_path, name='again.bag')
    assert summary.replaced == 4 * summary.wheel_messages
    assert raw_messages(again) == raw_messages(first_out)
    inputs = ['/wheel_states', '/robot/pose']
    assert raw_messages(first_out, inputs) == raw_messages(sim_bag, inputs)
    if rosbag is not None:  # and through rosbag's reader (its own order at equal times)
        assert rosbag_messages(again) == rosbag_messages(first_out)
        assert rosbag_messages(first_out, inputs) == rosbag_messages(sim_bag, inputs)


def laser_transform():
    transform = TransformStamped()
    transform.header.stamp = Time.from_sec(T0 + 1.0)
    transform.header.frame_id, transform.child_frame_id = 'base_link', 'laser'
    transform.transform.rotation.w = 1.0
    return transform


def test_other_tf_publishers_are_kept(sim_bag, tmp_path):
    with_tf = tmp_path / 'with_tf.bag'
    transform = laser_transform()
    _, messages = access.read_bag(sim_bag)
    laser = ros1_messages.connection('/tf', TFMessage, callerid='/laser_tf_publisher')
    messages.append(records.RawMessage(laser, *transform.header.stamp,
                                       ros1_messages.encode(TFMessage([transform]))))
    ros1_bag.write_bag(str(with_tf), messages)
    out, summary = run_offline(str(with_tf), tmp_path)
    assert summary.replaced == 0
    frames = [msg.transforms[0].child_frame_id for msg, _ in
              messages_by_topic(out, ['/tf'])['/tf']]
    assert frames.count('laser') == 1 and frames.count('base_link') == summary.wheel_messages


@needs_ros
def test_other_tf_publishers_are_kept_in_a_bag_rosbag_appended_to(sim_bag, tmp_path):
    from tf2_msgs.msg import TFMessage as GenpyTFMessage
    with_tf = tmp_path / 'with_tf.bag'
    shutil.copy(sim_bag, with_tf)
    msg = GenpyTFMessage().deserialize(ros1_messages.encode(TFMessage([laser_transform()])))
    with rosbag.Bag(str(with_tf), 'a') as bag:
        bag.write('/tf', msg, msg.transforms[0].header.stamp,
                  connection_header={'callerid': '/laser_tf_publisher', 'topic': '/tf',
                                     'type': msg._type, 'md5sum': msg._md5sum,
                                     'message_definition': msg._full_text})
    out, summary = run_offline(str(with_tf), tmp_path)
    assert summary.replaced == 0
    frames = [msg.transforms[0].child_frame_id for _, msg, _ in
              rosbag.Bag(out).read_messages(topics=['/tf'])]
    assert frames.count('laser') == 1 and frames.count('base_link') == summary.wheel_messages


@pytest.mark.parametrize('bag, method', sorted(ORIGINAL_FINAL_POSES))
def test_course_bags_final_pose_is_the_original_nodes(bag, method, tmp_path):
    path = str(course_bag(bag))
    out = str(tmp_path / 'out.bag')
    odometry, _ = bag_odometry.odometry_for(None, IntegrationMethod.parse(method))
    summary = bag_odometry.odometry_from_bag(path, out, odometry)
    np.testing.assert_allclose(summary.final_pose, ORIGINAL_FINAL_POSES[bag, method],
                               atol=1e-9)
    last, _ = messages_by_topic(out, ['/odom'])['/odom'][-1]
    assert (last.pose.pose.position.x, last.pose.pose.position.y) == summary.final_pose[:2]


def test_params_file_and_initial_pose_are_used(sim_bag, tmp_path, recording):
    params = tmp_path / 'true.yaml'
    write_params_file(params, TRUE_GEOMETRY, GroundTruthExtrinsics())
    out = tmp_path / 'out.bag'
    odometry_from_bag.main([sim_bag, '--output', str(out), '--params', str(params),
                            '--method', 'rk', '--initial-pose', '1', '2', '0.5'])
    first, _ = messages_by_topic(out, ['/odom'])['/odom'][0]
    assert (first.pose.pose.position.x, first.pose.pose.position.y) == (1.0, 2.0)
    reference = odometry_trajectory(recording.wheel_stamps, recording.wheel_position,
                                    TRUE_GEOMETRY, IntegrationMethod.RK)
    last, _ = messages_by_topic(out, ['/odom'])['/odom'][-1]
    # the reference starts at (0, 0, 0): move it onto the initial pose (1, 2, 0.5)
    c, s = math.cos(0.5), math.sin(0.5)
    expected = (1 + c * reference.x[-1] - s * reference.y[-1],
                2 + s * reference.x[-1] + c * reference.y[-1])
    np.testing.assert_allclose((last.pose.pose.position.x, last.pose.pose.position.y),
                               expected, atol=1e-9)


def test_progress_is_reported(sim_bag, tmp_path):
    calls = {}

    def progress(label):
        return lambda done, total: calls.setdefault(label, []).append((done, total))
    odometry, _ = bag_odometry.odometry_for()
    out = str(tmp_path / 'out.bag')
    bag_odometry.odometry_from_bag(sim_bag, out, odometry, progress=progress)
    # one pass, streamed: the bytes of the input read so far
    assert set(calls) == {'odometry %s' % sim_bag}
    size = os.path.getsize(sim_bag)
    reading = calls['odometry %s' % sim_bag]
    assert reading[0][0] == 0 and 0.9 * size < reading[-1][0] == reading[-1][1] <= size
    assert [done for done, _ in reading] == sorted(done for done, _ in reading)
    assert len(reading) >= 2


# --- bad input ------------------------------------------------------------------------------

def bad_inputs(tmp_path, sim_bag):
    no_wheels = tmp_path / 'no_wheels.bag'
    msg = PoseStamped()
    msg.header.stamp = Time.from_sec(T0)
    ros1_messages.write_bag(no_wheels, [('/robot/pose', msg, msg.header.stamp)])
    wrong_type = tmp_path / 'wrong_type.bag'
    ros1_messages.write_bag(wrong_type, [('/wheel_states', String('x'), Time.from_sec(T0))])
    unusable = tmp_path / 'unusable.bag'
    msg = JointState()
    msg.header.stamp = Time.from_sec(T0)
    msg.name, msg.position = ['a', 'b', 'c', 'd'], [0.0] * 4
    ros1_messages.write_bag(unusable, [('/wheel_states', msg, msg.header.stamp)])
    garbage = tmp_path / 'garbage.bag'
    garbage.write_bytes(os.urandom(3000))
    missing_key = tmp_path / 'missing.yaml'
    missing_key.write_text('wheel_radius: 0.07\nwheel_position_x: 0.2\nwheel_position_y: 0.169\n'
                           'encoder_cpr: 42\n')
    not_numeric = tmp_path / 'not_numeric.yaml'
    not_numeric.write_text('wheel_radius: 0.07\nwheel_position_x: 0.2\nwheel_position_y: wide\n'
                           'encoder_cpr: 42\ngear_ratio: 5\n')
    return [
        ([str(no_wheels)], 'no /wheel_states topic'),
        ([str(wrong_type)], 'has type std_msgs/String, expected sensor_msgs/JointState'),
        ([str(unusable)], r'no usable /wheel_states message \(skipped 1: a wheel joint is missing'),
        ([str(garbage)], 'not a readable bag'),
        ([str(tmp_path / 'absent.bag')], 'cannot open bag .*absent.bag: No such file'),
        ([sim_bag, '--params', str(missing_key)], 'missing key\\(s\\) gear_ratio'),
        ([sim_bag, '--params', str(not_numeric)], 'wheel_position_y must be a number'),
        ([sim_bag, '--params', str(tmp_path / 'absent.yaml')], 'cannot read params file'),
    ]


def test_bad_input_one_line_error_and_exit_2(tmp_path, sim_bag, capsys):
    for arguments, reason in bad_inputs(tmp_path, sim_bag):
        out = tmp_path / 'out.bag'
        with pytest.raises(SystemExit) as exit_info:
            odometry_from_bag.main(arguments + ['--output', str(out)])
        err = capsys.readouterr().err
        assert exit_info.value.code == 2, arguments
        # the error is the last line, the only one from the command itself (progress lines
        # of the reading may come before it)
        errors = [line for line in err.strip().splitlines()
                  if line.startswith('odometry_from_bag')]
        assert len(errors) == 1 and err.strip().endswith(errors[0]), err
        assert errors[0].startswith('odometry_from_bag: error: '), err
        assert re.search(reason, errors[0]), (reason, errors[0])
        assert 'Traceback' not in err
        assert not out.exists()


def test_command_line_script_without_traceback(tmp_path, sim_bag):
    script = REPO_ROOT / 'src' / 'project1' / 'nodes' / 'odometry_from_bag'
    result = subprocess.run([sys.executable, str(script), str(tmp_path / 'absent.bag'),
                             '--output', str(tmp_path / 'out.bag')],
                            capture_output=True, text=True)
    assert result.returncode == 2 and 'Traceback' not in result.stderr
    assert command_stderr(result.stderr).strip().count('\n') == 0
    result = subprocess.run([sys.executable, str(script), sim_bag,
                             '--output', str(tmp_path / 'out.bag')],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert 'wrote %s' % (tmp_path / 'out.bag') in result.stdout
    assert 'odometry %s: ' % sim_bag in result.stderr  # the progress line


def test_output_may_not_overwrite_input(sim_bag):
    odometry, _ = bag_odometry.odometry_for()
    with pytest.raises(CourseBagError, match='overwrite the input'):
        bag_odometry.odometry_from_bag(sim_bag, sim_bag, odometry)


def test_a_wheel_message_that_does_not_decode_is_skipped_as_the_node_skips_it(sim_bag,
                                                                              tmp_path):
    """Counted, not fatal: the outputs are those of the bag without that message."""
    with access.open_raw_bag(sim_bag) as bag:
        messages = list(bag.messages())
    wheel = [k for k, m in enumerate(messages) if m.connection.topic == '/wheel_states']
    broken_index = wheel[len(wheel) // 2]
    broken = list(messages)
    m = broken[broken_index]
    broken[broken_index] = records.RawMessage(m.connection, m.secs, m.nsecs, bytes(m.data)[:30])
    without = messages[:broken_index] + messages[broken_index + 1:]
    paths = {}
    for name, content in (('broken', broken), ('without', without)):
        paths[name] = str(tmp_path / (name + '.bag'))
        ros1_bag.write_bag(paths[name], content)
    config = OdometryNodeConfig(geometry=TRUE_GEOMETRY)
    summaries = {name: bag_odometry.odometry_from_bag(path, str(tmp_path / (name + '_out.bag')),
                                                 config) for name, path in paths.items()}
    assert summaries['broken'].malformed == 1 and summaries['without'].malformed == 0
    assert summaries['broken'].written == summaries['without'].written
    assert summaries['broken'].final_pose == summaries['without'].final_pose
    outputs = {name: messages_by_topic(str(tmp_path / (name + '_out.bag')), ['/odom'])['/odom']
               for name in paths}
    assert [m.pose.pose for m, _ in outputs['broken']] == \
        [m.pose.pose for m, _ in outputs['without']]


# --- the tests' own reading and writing, against genpy and rosbag ---------------------------

def genpy_fields(value):
    """A genpy message, or a ros1_messages one, as nested lists and tuples of its values."""
    if hasattr(value, '__slots__') and hasattr(value, '_type'):  # genpy
        return tuple(genpy_fields(getattr(value, name)) for name in value.__slots__)
    if isinstance(value, ros1_messages.Message):
        return tuple(genpy_fields(getattr(value, name)) for _, name in value._fields)
    if genpy is not None and isinstance(value, genpy.Time):
        return (value.secs, value.nsecs)
    if isinstance(value, (list, tuple)) and not isinstance(value, Time):
        return [genpy_fields(item) for item in value]
    return value


@needs_ros
def test_the_tests_reader_decodes_every_output_as_rosbag_does(sim_bag, tmp_path):
    out, _ = run_offline(sim_bag, tmp_path)
    ours = ros1_messages.read_messages(out)
    with rosbag.Bag(out) as bag:
        theirs = list(bag.read_messages())
    assert len(ours) == len(theirs) > 1000
    assert {topic for topic, _, _ in ours} == {'/wheel_states', '/robot/pose', '/odom', '/tf',
                                               '/cmd_vel', '/wheels_rpm'}
    for (topic, msg, time), (their_topic, their_msg, their_time) in zip(ours, theirs):
        assert (topic, time) == (their_topic, (their_time.secs, their_time.nsecs))
        assert genpy_fields(msg) == genpy_fields(their_msg), topic
    # and encodes them as genpy serialises them
    for (_, msg, _), (_, their_msg, _) in zip(ours, theirs):
        assert ros1_messages.encode(msg) == serialised(their_msg)


@needs_ros
def test_the_tests_message_types_are_genpys():
    from geometry_msgs.msg import PoseStamped as GenpyPoseStamped
    from sensor_msgs.msg import JointState as GenpyJointState
    from tf2_msgs.msg import TFMessage as GenpyTFMessage
    for ours, theirs in ((JointState, GenpyJointState), (PoseStamped, GenpyPoseStamped),
                         (TFMessage, GenpyTFMessage), (String, GenpyString)):
        assert (ours._type, ours._md5sum, ours._full_text) == \
            (theirs._type, theirs._md5sum, theirs._full_text)
        assert ros1_messages.encode(ours()) == serialised(theirs())
    for value in (T0, T0 + 0.001, 0.5, 12.3456789):
        assert Time.from_sec(value) == tuple(genpy_fields(genpy.Time.from_sec(value)))
        assert Time.from_sec(value).to_sec() == genpy.Time.from_sec(value).to_sec()


def serialised(msg):
    buffer = io.BytesIO()
    msg.serialize(buffer)
    return buffer.getvalue()
