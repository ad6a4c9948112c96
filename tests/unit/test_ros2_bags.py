"""ROS 2 bags (rosbag2, project1.bags.ros2_bag) in calibrate, evaluate, odometry_from_bag and
simulate_bag: the same results as the same data in ROS 1 form.

The ROS 2 forms of a simulated recording are the project's own (simulate_bag --format ros2,
sqlite3 and MCAP, as directories and as bare files) and rosbags-convert's copies of its ROS
1 bag, compressed the ways rosbag2 compresses (zstd per file and per message, MCAP chunks in
zstd and lz4). odometry_from_bag's ROS 2 outputs are read back without rosbags: MCAP with
the `mcap` package, sqlite3 with Python's sqlite3, both decoded by mcap_ros2's own CDR
decoder from the definitions stored in the bag. The course bags are checked once,
converted at test time with rosbags-convert. Tests that need rosbags skip without it
(they fail under CI=true, where the install step has run), except on a Python older than
rosbags' 3.10, where ROS 2 bags cannot be supported. No ROS 1 package is needed: the ROS 1
bags are read, and the hand-made messages built, by testsupport.ros1_messages.
"""

import io
import os
import shutil
import sqlite3
import subprocess
import sys

import numpy as np
import pytest
import yaml
from conftest import course_bag, run_main, split_progress

from project1.bags import message_types
from project1.bags.course import read_course_bag, write_course_bag, write_course_rosbag2
from project1.bags.records import Connection, RawMessage
from project1.core.config import OdometryNodeConfig
from project1.core.frames import GroundTruthExtrinsics
from project1.core.integration import IntegrationMethod
from project1.core.kinematics import RobotGeometry
from project1.core.params_file import load_params_file, write_params_file
from project1.offline import bag_odometry
from project1.sim.simulator import SimulationConfig, simulate
from project1.tools import evaluate, odometry_from_bag, simulate_bag
from project1_calibration.fit import calibrate, prepare_course
from project1_calibration.tools.calibrate import calibrate_main
from testsupport.course_bags import REPO_ROOT
from testsupport.ros1_messages import Message, Time, message_class, read_messages
from testsupport.rosbags_support import RosbagsMissing, require_rosbags

JointState = message_class(message_types.JOINT_STATE)
PoseStamped = message_class(message_types.POSE_STAMPED)
TFMessage = message_class(message_types.TF_MESSAGE)
TransformStamped = message_class(message_types.TF_MESSAGE, 'geometry_msgs/TransformStamped')

TRUE_GEOMETRY = RobotGeometry(wheel_radius=0.0728, wheel_position_x=0.205,
                              wheel_position_y=0.162, encoder_cpr=38.6)
TRUE_EXTRINSICS = GroundTruthExtrinsics(marker_x=0.04, marker_y=-0.03, yaw_offset=0.02,
                                        time_offset=0.008)
OUTPUT_TOPICS = ('/odom', '/tf', '/cmd_vel', '/wheels_rpm')
INPUT_TOPICS = ('/wheel_states', '/robot/pose')
ROSBAGS_CONVERT = [sys.executable, '-m', 'rosbags.convert']  # rosbags-convert, PATH or not


@pytest.fixture(scope='module')
def rosbags_installed():
    try:
        require_rosbags()
    except RosbagsMissing as missing:
        if missing.must_fail:
            pytest.fail(str(missing))
        pytest.skip(str(missing))


def convert(source, target, *options):
    """rosbags-convert SOURCE -> TARGET (its own converter: independent of project1's)."""
    result = subprocess.run(ROSBAGS_CONVERT + ['--src', str(source), '--dst', str(target)]
                            + list(options), capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    return target


def the_file(directory, suffix):
    (name,) = [n for n in os.listdir(str(directory)) if n.endswith(suffix)]
    return os.path.join(str(directory), name)


def recompressed_mcap(source, target, compression):
    """A copy of an MCAP file with its chunks compressed by the `mcap` package's writer."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer
    with open(source, 'rb') as inp, open(target, 'wb') as out:
        reader = make_reader(inp)
        writer = Writer(out, compression=getattr(CompressionType, compression.upper()))
        writer.start(profile='ros2', library='test')
        schemas, channels = {}, {}
        for schema, channel, message in reader.iter_messages():
            if schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(schema.name, schema.encoding,
                                                            schema.data)
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding, schemas[schema.id],
                    channel.metadata)
            writer.add_message(channels[channel.id], message.log_time, message.data,
                               message.publish_time, message.sequence)
        writer.finish()
    return target


def write_rosbag2(path, messages, storage='mcap'):
    """A ROS 2 bag of messages [(topic, msg, time ns)] (ros1_messages', genpy's alike)
    through project1.bags.ros2_bag."""
    from project1.bags.ros2_bag import Rosbag2Writer
    connections = {}

    def raw():
        for topic, msg, time_ns in messages:
            key = (topic, msg._type)
            if key not in connections:
                connections[key] = Connection(topic, {
                    b'topic': topic.encode(), b'type': msg._type.encode(),
                    b'md5sum': msg._md5sum.encode(),
                    b'message_definition': msg._full_text.encode()})
            buffer = io.BytesIO()
            msg.serialize(buffer)
            secs, nsecs = divmod(time_ns, 1000000000)
            yield RawMessage(connections[key], secs, nsecs, buffer.getvalue())
    with Rosbag2Writer(str(path), storage) as writer:
        writer.write_all(raw())
    return str(path)


@pytest.fixture(scope='module')
def recordings():
    return {name: simulate(SimulationConfig(geometry=TRUE_GEOMETRY, extrinsics=TRUE_EXTRINSICS,
                                            trajectory=trajectory, seed=seed, duration=30.0))
            for name, trajectory, seed in (('a', 'freestyle', 5), ('b', 'line', 6))}


@pytest.fixture(scope='module')
def bags(recordings, rosbags_installed, tmp_path_factory):
    """{name: path}: each recording as a ROS 1 bag ('a.bag') and a ROS 2 bag per storage
    ('a_mcap', 'a_sqlite3'), and ROS 2 forms of 'a' (the keys of FORMS)."""
    directory = tmp_path_factory.mktemp('ros2')
    paths = {}
    for name, recording in recordings.items():
        paths[name + '.bag'] = str(directory / (name + '.bag'))
        write_course_bag(paths[name + '.bag'], recording)
        for storage in ('mcap', 'sqlite3'):
            key = '%s_%s' % (name, storage)
            paths[key] = str(directory / key)
            write_course_rosbag2(paths[key], recording, storage)
    a = paths['a.bag']
    paths['bare .mcap'] = the_file(paths['a_mcap'], '.mcap')
    paths['bare .db3'] = the_file(paths['a_sqlite3'], '.db3')
    paths['metadata.yaml'] = os.path.join(paths['a_sqlite3'], 'metadata.yaml')
    for key, options in (
            ('converted sqlite3', ()),
            ('converted sqlite3, zstd per file', ('--compress', 'zstd', '--compress-mode', 'file')),
            ('converted sqlite3, zstd per message', ('--compress', 'zstd', '--compress-mode',
                                                     'message')),
            ('converted mcap', ('--dst-storage', 'mcap')),
            ('converted mcap, zstd per file', ('--dst-storage', 'mcap', '--compress', 'zstd',
                                               '--compress-mode', 'file')),
            ('converted mcap, zstd per message', ('--dst-storage', 'mcap', '--compress', 'zstd',
                                                  '--compress-mode', 'message')),
            ('converted mcap, zstd chunks', ('--dst-storage', 'mcap', '--compress', 'zstd',
                                             '--compress-mode', 'storage'))):
        paths[key] = str(convert(a, directory / key.replace(' ', '_').replace(',', ''),
                                 *options))
    paths['mcap, lz4 chunks'] = recompressed_mcap(paths['bare .mcap'],
                                                  str(directory / 'lz4_chunks.mcap'), 'lz4')
    # as ROS 2 Humble records: no definitions in the bag (rosbags' Humble ones are used)
    paths['.db3 without definitions'] = str(directory / 'no_definitions.db3')
    shutil.copy(paths['bare .db3'], paths['.db3 without definitions'])
    database = sqlite3.connect(paths['.db3 without definitions'])
    database.execute('DELETE FROM message_definitions')
    database.commit()
    database.close()
    return paths


FORMS = ('a_mcap', 'a_sqlite3', 'bare .mcap', 'bare .db3', 'metadata.yaml', 'converted sqlite3',
         'converted sqlite3, zstd per file', 'converted sqlite3, zstd per message',
         'converted mcap', 'converted mcap, zstd per file', 'converted mcap, zstd per message',
         'converted mcap, zstd chunks',
         'mcap, lz4 chunks', '.db3 without definitions')


def assert_same_course_data(got, expected):
    for series in ('wheels', 'ground_truth'):
        for name, value in vars(getattr(expected, series)).items():
            other = getattr(getattr(got, series), name)
            if isinstance(value, np.ndarray):
                np.testing.assert_array_equal(other, value, err_msg='%s.%s' % (series, name))
            else:
                assert other == value, name
    assert got.skipped == expected.skipped


@pytest.mark.parametrize('form', FORMS)
def test_read_course_bag_of_every_ros2_form_equals_the_ros1_bag(bags, form):
    expected = read_course_bag(bags['a.bag'])
    assert len(expected.wheels.stamps) > 1000 and len(expected.ground_truth.stamps) > 4000
    assert_same_course_data(read_course_bag(bags[form]), expected)


def test_calibration_estimates_equal_the_ros1_ones(bags):
    def estimates(paths):
        courses = [prepare_course(read_course_bag(path), os.path.basename(path))
                   for path in paths]
        return calibrate(courses, RobotGeometry(), GroundTruthExtrinsics()).estimates
    ros1 = estimates([bags['a.bag'], bags['b.bag']])
    ros2 = estimates([bags['a_mcap'], bags['b_sqlite3']])
    assert set(ros2) == set(ros1)
    assert sum(not e.held for e in ros1.values()) >= 6  # a fit, not held values compared
    for name, estimate in ros1.items():
        assert ros2[name].value == pytest.approx(estimate.value, rel=1e-9, abs=1e-15), name
        assert ros2[name].sigma == pytest.approx(estimate.sigma, rel=1e-9, abs=1e-15), name
    assert ros1['wheel_radius'].value == pytest.approx(TRUE_GEOMETRY.wheel_radius, rel=0.005)


def figures(report):
    """An evaluate report without its first line (the bag's path) and 'wrote' lines."""
    return [line for line in report.splitlines()[1:] if not line.startswith('wrote ')]


def run(main, argv, capsys):
    """(exit status, stdout, stderr lines without progress lines) of a command's main()."""
    status = run_main(main, argv)
    out, err = capsys.readouterr()
    return status, out, split_progress(err)[0]


def test_calibrate_takes_ros1_and_ros2_bags_in_one_call(bags, tmp_path, capsys):
    status, mixed_report, err = run(calibrate_main, [bags['a.bag'], bags['b_mcap'] + '/',
                                                     '-o', tmp_path / 'mixed.yaml'], capsys)
    assert status == 0, err
    status, ros1_report, err = run(calibrate_main, [bags['a.bag'], bags['b.bag'],
                                                    '-o', tmp_path / 'ros1.yaml'], capsys)
    assert status == 0, err
    geometry, extrinsics = load_params_file(str(tmp_path / 'mixed.yaml'))
    expected_geometry, expected_extrinsics = load_params_file(str(tmp_path / 'ros1.yaml'))
    for got, expected in ((geometry, expected_geometry), (extrinsics, expected_extrinsics)):
        for name, value in vars(expected).items():
            assert getattr(got, name) == pytest.approx(value, rel=1e-9, abs=1e-15), name
    assert '\n  b_mcap: ' in mixed_report  # the directory named without its '/'

    def figures(report):  # without the timing and 'wrote' lines; b_mcap is b.bag's data
        return [' '.join(line.replace('b_mcap', 'b.bag').split())
                for line in report.splitlines()
                if not line.startswith(('calibrated ', 'wrote '))]
    assert len(figures(mixed_report)) > 20
    assert figures(mixed_report) == figures(ros1_report)


def test_every_evaluate_figure_and_tum_file_equals_the_ros1_ones(bags, tmp_path, capsys):
    params = str(tmp_path / 'true.yaml')
    write_params_file(params, TRUE_GEOMETRY, TRUE_EXTRINSICS)
    reports = {}
    stems = {'a.bag': 'a', 'a_sqlite3': 'a_sqlite3', 'metadata.yaml': 'a_sqlite3',
             'converted mcap, zstd chunks': 'converted_mcap_zstd_chunks'}
    for k, (name, stem) in enumerate(stems.items()):
        out_dir = tmp_path / ('evaluation%d' % k)
        status, report, err = run(evaluate.main, [
            bags[name], '--params', params, '--method', 'euler', '--method', 'rk',
            '--no-plots', '-d', out_dir], capsys)
        assert status == 0, err
        assert all(path.startswith(stem + '_') for path in os.listdir(str(out_dir)))
        reports[name] = (figures(report),
                         {path[len(stem):]: open(str(out_dir / path)).read()
                          for path in sorted(os.listdir(str(out_dir)))})
    expected_report, expected_files = reports.pop('a.bag')
    assert any('ATE position RMSE (m)' in line for line in expected_report)
    assert len(expected_files) == 3  # the ground truth and two methods' odometry
    for report, files in reports.values():
        assert report == expected_report
        assert files == expected_files


# --- odometry_from_bag ------------------------------------------------------------------------

def plain(value):
    """A message as nested dicts and lists, from ros1_messages' decoding or mcap_ros2's
    alike: times as (sec, nanosec), std_msgs/Header without ROS 1's seq."""
    if isinstance(value, Time):
        return (value.secs, value.nsecs)
    if isinstance(value, Message):
        return {name: plain(getattr(value, name)) for _, name in value._fields
                if not (name == 'seq' and value._type == 'std_msgs/Header')}
    slots = getattr(type(value), '__slots__', None)
    if slots == ['sec', 'nanosec']:
        return (value.sec, value.nanosec)
    if slots is not None and not isinstance(value, (str, bytes)):
        return {name: plain(getattr(value, name)) for name in slots}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if hasattr(value, 'tolist'):  # an array.array or numpy array of numbers
        return value.tolist()
    return value


def ros1_messages(path, topics):
    """{topic: [(bag time ns, plain message)]} of a ROS 1 bag, decoded from the definitions
    it holds (testsupport.ros1_messages, checked against rosbag's reading in test_offline)."""
    result = {topic: [] for topic in topics}
    for topic, msg, time in read_messages(path, list(topics)):
        result[topic].append((time.to_nsec(), plain(msg)))
    return result


def mcap_messages(path, topics):
    """{topic: [(log time ns, plain message)]} of an MCAP file, through the `mcap` package
    and mcap_ros2's decoder of the schemas stored in it (no rosbags)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    result = {topic: [] for topic in topics}
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, message, msg in reader.iter_decoded_messages(topics=list(topics)):
            result[channel.topic].append((message.log_time, plain(msg)))
    return result


def sqlite3_messages(path, topics):
    """{topic: [(timestamp ns, plain message)]} of a rosbag2 .db3, through Python's sqlite3
    and mcap_ros2's decoder of the definitions stored in it (no rosbags)."""
    from mcap_ros2._dynamic import generate_dynamic
    result = {topic: [] for topic in topics}
    database = sqlite3.connect(path)
    try:
        definitions = {name: (encoding, text) for name, encoding, text in database.execute(
            'SELECT topic_type, encoding, encoded_message_definition FROM message_definitions')}
        decoders = {}
        for topic_id, topic, type_name in database.execute('SELECT id, name, type FROM topics'):
            if topic in topics:
                encoding, text = definitions[type_name]
                assert encoding == 'ros2msg'
                decoders[topic_id] = (topic, generate_dynamic(type_name, text)[type_name])
        for topic_id, timestamp, data in database.execute(
                'SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp, id'):
            if topic_id in decoders:
                topic, decode = decoders[topic_id]
                result[topic].append((timestamp, plain(decode(data))))
    finally:
        database.close()
    return result


def rosbag2_messages(directory, topics):
    """{topic: [(time ns, plain message)]} of a rosbag2 directory, by its storage."""
    with open(os.path.join(directory, 'metadata.yaml')) as stream:
        metadata = yaml.safe_load(stream)['rosbag2_bagfile_information']
    (name,) = metadata['relative_file_paths']
    read = mcap_messages if metadata['storage_identifier'] == 'mcap' else sqlite3_messages
    return read(os.path.join(directory, name), topics), metadata


@pytest.fixture(scope='module')
def ros1_outputs(bags, tmp_path_factory):
    out = str(tmp_path_factory.mktemp('out') / 'a_out.bag')
    config = OdometryNodeConfig(geometry=TRUE_GEOMETRY, method=IntegrationMethod.RK)
    summary = bag_odometry.odometry_from_bag(bags['a.bag'], out, config)
    return out, summary, ros1_messages(out, OUTPUT_TOPICS)


@pytest.mark.parametrize('source, storage, expected_storage', [
    ('a_mcap', None, 'mcap'), ('a_sqlite3', None, 'sqlite3'), ('a_sqlite3', 'mcap', 'mcap'),
    ('bare .mcap', 'sqlite3', 'sqlite3'), ('converted mcap, zstd chunks', None, 'mcap')])
def test_odometry_from_bag_writes_a_rosbag2_with_the_ros1_outputs_content(
        bags, ros1_outputs, tmp_path, source, storage, expected_storage):
    ros1_out, ros1_summary, expected = ros1_outputs
    out = str(tmp_path / 'out')
    config = OdometryNodeConfig(geometry=TRUE_GEOMETRY, method=IntegrationMethod.RK)
    summary = bag_odometry.odometry_from_bag(bags[source], out, config, storage=storage)
    assert summary.written == ros1_summary.written
    assert summary.final_pose == ros1_summary.final_pose
    assert summary.copied == ros1_summary.copied and summary.replaced == 0
    got, metadata = rosbag2_messages(out, OUTPUT_TOPICS + INPUT_TOPICS)
    assert metadata['storage_identifier'] == expected_storage
    types = {t['topic_metadata']['name']: t['topic_metadata']['type']
             for t in metadata['topics_with_message_count']}
    assert types == {'/odom': 'nav_msgs/msg/Odometry', '/tf': 'tf2_msgs/msg/TFMessage',
                     '/cmd_vel': 'geometry_msgs/msg/TwistStamped',
                     '/wheels_rpm': 'project1/msg/WheelSpeed',
                     '/wheel_states': 'sensor_msgs/msg/JointState',
                     '/robot/pose': 'geometry_msgs/msg/PoseStamped'}
    for topic in OUTPUT_TOPICS:
        assert len(got[topic]) == ros1_summary.written[topic] > 1000
        assert got[topic] == expected[topic], topic  # stamps, bag times and every field
    for time_ns, msg in got['/odom'] + got['/wheels_rpm']:
        assert time_ns == msg['header']['stamp'][0] * 1000000000 + msg['header']['stamp'][1]
    # the input topics copied, as the ROS 1 output copies them
    inputs = ros1_messages(bags['a.bag'], INPUT_TOPICS)
    for topic in INPUT_TOPICS:
        assert got[topic] == inputs[topic], topic


def test_the_ros2_output_evaluates_like_the_ros1_output(bags, ros1_outputs, tmp_path, capsys):
    ros1_out = ros1_outputs[0]
    out = str(tmp_path / 'out_ros2')
    bag_odometry.odometry_from_bag(bags['a_mcap'], out, OdometryNodeConfig(
        geometry=TRUE_GEOMETRY, method=IntegrationMethod.RK))
    reports = []
    for path in (ros1_out, out):
        status, report, err = run(evaluate.main, [path, '--no-plots', '-d', tmp_path],
                                  capsys)
        assert status == 0, err
        assert '/odom of the bag' in report
        reports.append(figures(report))
    assert len(reports[0]) > 20 and reports[0] == reports[1]


def transform(parent, child, stamp_ns, x):
    msg = TFMessage()
    t = TransformStamped()
    t.header.stamp = Time.from_sec(stamp_ns * 1e-9)
    t.header.frame_id, t.child_frame_id = parent, child
    t.transform.translation.x = x
    t.transform.rotation.w = 1.0
    msg.transforms.append(t)
    return msg


def test_an_input_odometry_transform_is_replaced_other_transforms_stay(bags, tmp_path):
    recording_start = int(read_course_bag(bags['a.bag']).wheels.stamps[0] * 1e9)
    extra = []
    for k in range(20):
        time_ns = recording_start + k * 100000000
        extra.append(('/tf', transform('map', 'odom', time_ns, 1.0), time_ns))
        extra.append(('/tf', transform('odom', 'base_link', time_ns, 5.0), time_ns + 1))
    inputs = [(topic, msg, time.to_nsec()) for topic, msg, time in read_messages(bags['a.bag'])]
    source = write_rosbag2(tmp_path / 'with_tf', sorted(inputs + extra, key=lambda m: m[2]))
    out = str(tmp_path / 'out')
    summary = bag_odometry.odometry_from_bag(source, out,
                                             OdometryNodeConfig(geometry=TRUE_GEOMETRY))
    assert summary.replaced == 20
    got, _ = rosbag2_messages(out, ('/tf',))
    frames = [[(t['header']['frame_id'], t['child_frame_id'], t['transform']['translation']['x'])
               for t in msg['transforms']] for _, msg in got['/tf']]
    assert frames.count([('map', 'odom', 1.0)]) == 20
    assert len(frames) == 20 + summary.written['/tf']
    assert all(f == [('map', 'odom', 1.0)] or (f[0][:2] == ('odom', 'base_link')
                                                and f[0][2] != 5.0) for f in frames)


def test_an_output_that_exists_is_refused_and_left_alone(bags, tmp_path, capsys):
    existing = tmp_path / 'existing'
    existing.mkdir()
    (existing / 'keep.txt').write_text('mine')
    status, out, err = run(odometry_from_bag.main, [bags['a_mcap'], '-o', existing], capsys)
    assert status == 2 and len(err) == 1, err
    assert str(existing) in err[0] and 'exists already' in err[0]
    assert os.listdir(str(existing)) == ['keep.txt']
    # a ROS 1 input is written as a ROS 1 bag: --storage is refused, nothing written
    status, out, err = run(odometry_from_bag.main, [bags['a.bag'], '-o', tmp_path / 'x.bag',
                                          '--storage', 'mcap'], capsys)
    assert status == 2 and len(err) == 1 and 'ROS 1 bag' in err[0], err
    assert not os.path.exists(str(tmp_path / 'x.bag'))


def test_a_failed_run_leaves_no_output_directory(bags, tmp_path, capsys):
    messages = []
    for k in range(50):  # wheel messages, all with a zero stamp: none usable
        msg = JointState()
        msg.name = ['front_left', 'front_right', 'rear_left', 'rear_right']
        msg.position = [float(k)] * 4
        messages.append(('/wheel_states', msg, 1000000000 + k * 20000000))
    source = write_rosbag2(tmp_path / 'zero_stamps', messages, 'sqlite3')
    status, out, err = run(odometry_from_bag.main, [source, '-o', tmp_path / 'out'], capsys)
    assert status == 2 and len(err) == 1 and 'no usable /wheel_states' in err[0], err
    assert not os.path.exists(str(tmp_path / 'out'))


# --- simulate_bag --format ros2 -----------------------------------------------------------------

def test_simulate_bag_writes_the_same_recording_as_a_ros2_bag(rosbags_installed, tmp_path,
                                                               capsys):
    common = ['--trajectory', 'rotate', '--seed', '4', '--duration', '8']
    status, _, err = run(simulate_bag.main, [tmp_path / 'sim.bag'] + common, capsys)
    assert status == 0, err
    status, out, err = run(simulate_bag.main, [tmp_path / 'sim2', '--format', 'ros2',
                                            '--storage', 'sqlite3'] + common, capsys)
    assert status == 0, err
    with open(str(tmp_path / 'sim2' / 'metadata.yaml')) as stream:
        assert yaml.safe_load(stream)['rosbag2_bagfile_information'][
            'storage_identifier'] == 'sqlite3'
    assert os.path.isfile(str(tmp_path / 'sim2.true.yaml'))
    assert_same_course_data(read_course_bag(str(tmp_path / 'sim2')),
                            read_course_bag(str(tmp_path / 'sim.bag')))
    status, out, err = run(simulate_bag.main, [tmp_path / 'sim3', '--storage', 'mcap'], capsys)
    assert status == 2 and '--storage is for --format ros2' in err[-1]


# --- bad input --------------------------------------------------------------------------------

def _no_metadata(bags, directory):
    path = directory / 'no_metadata'
    path.mkdir()
    shutil.copy(bags['bare .mcap'], str(path))
    return path


def _truncated_mcap(bags, directory):
    path = directory / 'truncated.mcap'
    with open(bags['bare .mcap'], 'rb') as stream:
        path.write_bytes(stream.read()[:200000])
    return path


def _truncated_mcap_in_directory(bags, directory):
    path = directory / 'truncated_dir'
    shutil.copytree(bags['a_mcap'], str(path))
    name = the_file(path, '.mcap')
    with open(name, 'rb') as stream:
        data = stream.read()
    with open(name, 'wb') as stream:
        stream.write(data[:len(data) // 2])
    return path


def _not_a_database(bags, directory):
    path = directory / 'notes.db3'
    path.write_text('not a database\n')
    return path


def _another_database(bags, directory):
    path = directory / 'other.db3'
    database = sqlite3.connect(str(path))
    database.execute('CREATE TABLE readings (t REAL, value REAL)')
    database.commit()
    database.close()
    return path


def _wheel_topic_of_another_type(bags, directory):
    msg = PoseStamped()
    msg.header.stamp = Time(100, 0)
    return write_rosbag2(directory / 'wrong_type', [('/wheel_states', msg, 100000000000),
                                                    ('/robot/pose', msg, 100000000001)])


def _pose_topic_of_another_type(bags, directory):
    msg = JointState()
    msg.header.stamp = Time(100, 0)
    msg.name = ['front_left', 'front_right', 'rear_left', 'rear_right']
    msg.position = [0.0] * 4
    return write_rosbag2(directory / 'wrong_pose_type', [('/wheel_states', msg, 100000000000),
                                                         ('/robot/pose', msg, 100000000001)])


def _unknown_file_compression(bags, directory):
    path = directory / 'lz4_files'
    shutil.copytree(bags['a_sqlite3'], str(path))
    metadata_path = path / 'metadata.yaml'
    metadata = yaml.safe_load(metadata_path.read_text())
    metadata['rosbag2_bagfile_information'].update(compression_format='lz4',
                                                   compression_mode='file')
    metadata_path.write_text(yaml.safe_dump(metadata))
    return path


def _unknown_chunk_compression(bags, directory):
    path = directory / 'odd_chunks.mcap'
    with open(the_file(bags['converted mcap, zstd chunks'], '.mcap'), 'rb') as stream:
        data = stream.read()
    name = b'\x04\x00\x00\x00zstd'  # the chunks' (and chunk indexes') compression field
    assert data.count(name) >= 2  # a chunk record and its index entry, at least
    path.write_bytes(data.replace(name, b'\x04\x00\x00\x00zst9'))
    return path


ALL = ('calibrate', 'evaluate', 'odometry_from_bag')
BAD_INPUTS = [
    (_no_metadata, 'a directory without metadata.yaml, not a rosbag2', ALL),
    (_truncated_mcap, 'the MCAP file is cut short or damaged', ALL),
    (_truncated_mcap_in_directory, 'the MCAP file is cut short or damaged', ALL),
    (_not_a_database, 'not a rosbag2 sqlite3 database', ALL),
    (_another_database, 'not a rosbag2 sqlite3 database', ALL),
    (_wheel_topic_of_another_type,
     'topic /wheel_states has type geometry_msgs/PoseStamped, expected sensor_msgs/JointState',
     ALL),
    (_pose_topic_of_another_type,  # (odometry_from_bag does not read the ground truth)
     'topic /robot/pose has type sensor_msgs/JointState, expected geometry_msgs/PoseStamped',
     ('calibrate', 'evaluate')),
    (_unknown_file_compression, 'a compression this reader does not know', ALL),
    (_unknown_chunk_compression, 'a compression this reader does not know', ALL),
]


@pytest.mark.parametrize('make, message, commands', BAD_INPUTS,
                         ids=[make.__name__.strip('_') for make, _, _ in BAD_INPUTS])
def test_bad_input_is_one_line_naming_the_file(bags, tmp_path, capsys, make, message,
                                               commands):
    path = str(make(bags, tmp_path))
    argvs = {'calibrate': (calibrate_main, [path, '-o', tmp_path / 'p.yaml']),
             'evaluate': (evaluate.main, [path, '--no-plots', '-d', tmp_path / 'ev']),
             'odometry_from_bag': (odometry_from_bag.main, [path, '-o', tmp_path / 'out'])}
    for main, argv in (argvs[name] for name in commands):
        status, out, err = run(main, argv, capsys)
        assert status == 2, (main.__module__, out, err)
        assert len(err) == 1, (main.__module__, err)
        assert path in err[0] and message in err[0], (main.__module__, err[0])
        assert not os.path.exists(str(tmp_path / 'out'))


def test_without_rosbags_a_ros2_bag_gets_one_line_saying_what_to_install(tmp_path, capsys,
                                                                        monkeypatch):
    bag = tmp_path / 'ros2_bag'
    bag.mkdir()
    (bag / 'metadata.yaml').write_text('rosbag2_bagfile_information: {}\n')
    for module in ('rosbags', 'rosbags.rosbag2', 'rosbags.typesys', 'rosbags.interfaces'):
        monkeypatch.setitem(sys.modules, module, None)  # import fails as if not installed
    for main, argv in ((calibrate_main, [bag, '-o', tmp_path / 'p.yaml']),
                       (evaluate.main, [bag, '--no-plots']),
                       (odometry_from_bag.main, [bag, '-o', tmp_path / 'out']),
                       (simulate_bag.main, [tmp_path / 'sim', '--format', 'ros2',
                                         '--duration', '4'])):
        status, out, err = run(main, argv, capsys)
        assert status == 2 and len(err) == 1, err
        assert 'needs the rosbags package' in err[0] and 'scripts/install_rosbags.sh' in err[0]
    assert not os.path.exists(str(tmp_path / 'sim'))


def test_the_ros1_paths_never_import_rosbags(tmp_path):
    code = '''
import sys
from project1.evaluation import bag_evaluation
from project1.offline import bag_odometry
from project1.bags.course import read_course_bag, write_course_bag
from project1.core.config import OdometryNodeConfig
from project1.sim.simulator import SimulationConfig, simulate
write_course_bag(sys.argv[1], simulate(SimulationConfig(trajectory='rotate', duration=4.0)))
read_course_bag(sys.argv[1])
bag_odometry.odometry_from_bag(sys.argv[1], sys.argv[2], OdometryNodeConfig())
bag_evaluation.evaluate_bag(sys.argv[2])
assert not [m for m in sys.modules if m.startswith(('rosbags', 'mcap'))], sorted(sys.modules)
'''
    result = subprocess.run([sys.executable, '-c', code, str(tmp_path / 'in.bag'),
                             str(tmp_path / 'out.bag')], capture_output=True, text=True,
                            cwd=str(REPO_ROOT))
    assert result.returncode == 0, result.stderr


# --- the course bags, converted at test time ------------------------------------------------

def test_a_course_bag_converted_with_rosbags_convert_gives_the_same_results(
        rosbags_installed, tmp_path):
    bag = str(course_bag('bag1'))
    converted = str(convert(bag, tmp_path / 'bag1', '--dst-storage', 'mcap'))
    expected = read_course_bag(bag)
    got = read_course_bag(converted)
    assert_same_course_data(got, expected)
    estimates = [calibrate([prepare_course(data, 'bag1')], RobotGeometry(),
                           GroundTruthExtrinsics()).estimates for data in (expected, got)]
    for name, estimate in estimates[0].items():
        assert estimates[1][name].value == pytest.approx(estimate.value, rel=1e-9,
                                                         abs=1e-15), name
    config = OdometryNodeConfig()
    bag_odometry.odometry_from_bag(bag, str(tmp_path / 'out.bag'), config)
    bag_odometry.odometry_from_bag(converted, str(tmp_path / 'out2'), config)
    outputs, _ = rosbag2_messages(str(tmp_path / 'out2'), OUTPUT_TOPICS)
    assert outputs == ros1_messages(str(tmp_path / 'out.bag'), OUTPUT_TOPICS)
    assert len(outputs['/odom']) == 2871  # every wheel message of bag1
