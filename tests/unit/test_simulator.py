"""project1.sim.simulator: course-format recordings from true parameters, and simulate_bag."""

import dataclasses
import math
import shutil
import subprocess

import numpy as np
import pytest
import yaml
from conftest import needs_ros

from project1.bags import access
from project1.bags.course import read_course_bag, write_course_bag
from project1.core.frames import GroundTruthExtrinsics, compose
from project1.core.integration import IntegrationMethod
from project1.core.kinematics import WHEELS, MecanumKinematics, RobotGeometry
from project1.core.odometry import Event, WheelOdometry
from project1.core.params_file import load_params_file, write_params_file
from project1.sim.simulator import (
    TRAJECTORIES,
    Recording,
    SimulationConfig,
    simulate,
    true_params_path,
)
from project1.tools.simulate_bag import main
from testsupport import ros1_messages

try:  # ROS 1: the bags read through rosbag's own reader (else through ros1_messages')
    import rosbag
except ImportError:
    rosbag = None

TRUE_GEOMETRY = RobotGeometry(wheel_radius=0.0725, wheel_position_x=0.205,
                              wheel_position_y=0.165, encoder_cpr=38.0, gear_ratio=5.0)
TRUE_EXTRINSICS = GroundTruthExtrinsics(marker_x=0.06, marker_y=-0.03, yaw_offset=0.04,
                                        time_offset=-0.035)


def config(trajectory, **changes):
    # initial heading near pi, so that even the rotation-free line bag's yaw wraps
    values = dict(geometry=TRUE_GEOMETRY, extrinsics=TRUE_EXTRINSICS, trajectory=trajectory,
                  duration=30.0, seed=7, initial_pose=(0.8, -0.4, 3.1))
    values.update(changes)
    return SimulationConfig(**values)


@pytest.fixture(scope='module')
def recordings():
    return {trajectory: simulate(config(trajectory)) for trajectory in TRAJECTORIES}


@pytest.fixture(scope='module')
def bags(recordings, tmp_path_factory):
    directory = tmp_path_factory.mktemp('simulated')
    paths = {}
    for trajectory, recording in recordings.items():
        paths[trajectory] = directory / ('%s.bag' % trajectory)
        write_course_bag(paths[trajectory], recording)
    return paths


def assert_recordings_equal(a, b):
    for field in dataclasses.fields(Recording):
        if field.name != 'config':
            np.testing.assert_array_equal(getattr(a, field.name), getattr(b, field.name),
                                          err_msg=field.name)


def test_deterministic_for_a_seed(recordings):
    for trajectory in TRAJECTORIES:
        assert_recordings_equal(simulate(config(trajectory)), recordings[trajectory])
    other = simulate(config('line', seed=8))
    assert not np.array_equal(other.wheel_position[-1], recordings['line'].wheel_position[-1])


def bag_contents(path):
    """({topic: type}, [(topic, message, record time)]) of a bag, through rosbag's reader
    (with ROS) or testsupport.ros1_messages' (messages decoded from their definitions)."""
    if rosbag is not None:
        with rosbag.Bag(str(path)) as bag:
            return ({topic: t.msg_type for topic, t in
                     bag.get_type_and_topic_info().topics.items()}, list(bag.read_messages()))
    with access.open_raw_bag(path) as bag:
        types = bag.topic_types()
    return types, ros1_messages.read_messages(path)


@pytest.mark.parametrize('trajectory', TRAJECTORIES)
def test_course_format_messages(bags, trajectory):
    types, messages = bag_contents(bags[trajectory])
    assert types == {'/wheel_states': 'sensor_msgs/JointState',
                     '/robot/pose': 'geometry_msgs/PoseStamped'}
    seqs, last_record_time = {}, None
    for topic, msg, record_time in messages:
        if last_record_time is not None:
            assert record_time >= last_record_time
        last_record_time = record_time
        if topic == '/wheel_states':
            assert msg.name == list(WHEELS)
            assert msg.header.frame_id == 'base_link'
            assert len(msg.position) == len(msg.velocity) == 4 and len(msg.effort) == 0
        else:
            assert msg.header.frame_id == 'world'
            q = msg.pose.orientation
            assert math.isclose(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2, 1.0, rel_tol=1e-12)
        # the recorder sees a message within a few ms of its (wheel-clock) time
        stamp = msg.header.stamp.to_sec() - (
            TRUE_EXTRINSICS.time_offset if topic == '/robot/pose' else 0.0)
        assert 0.0 <= record_time.to_sec() - stamp < 0.005
        seqs.setdefault(topic, []).append(msg.header.seq)
    for seq in seqs.values():
        assert seq == list(range(seq[0], seq[0] + len(seq)))


@pytest.mark.parametrize('trajectory', TRAJECTORIES)
def test_course_format_values(bags, trajectory):
    data = read_course_bag(bags[trajectory])
    wheels, truth = data.wheels, data.ground_truth
    assert data.skipped == {}
    dt = np.diff(wheels.stamps)
    assert dt.min() >= 0.017 and dt.max() <= 0.041
    assert np.median(dt) == pytest.approx(1 / 49.0, abs=0.0005)
    # ticks: cumulative integer counts stored as floats, not starting at 0
    assert np.array_equal(wheels.position, np.round(wheels.position))
    assert np.all(np.abs(wheels.position[0]) >= 1000) and len(set(wheels.position[0])) == 4
    assert np.all(np.abs(np.diff(wheels.position, axis=0)).sum(axis=0) > 100)  # all wheels turn
    # velocity: integer-valued motor rad/min, exactly 0 while the robot stands at the start
    assert np.array_equal(wheels.velocity, np.round(wheels.velocity))
    assert np.all(wheels.velocity[wheels.stamps < wheels.stamps[0] + 0.9] == 0.0)
    # ground truth: ~170 Hz in world, marker about 0.37 m high, yaw wrapped into (-pi, pi]
    duration = truth.stamps[-1] - truth.stamps[0]
    assert 160 < len(truth.stamps) / duration < 180
    assert np.all(np.diff(truth.stamps) < 0.2 + 0.005)
    assert truth.frame_id == 'world'
    assert np.all(np.abs(truth.z - 0.37) < 0.006)
    assert np.all((truth.yaw > -math.pi) & (truth.yaw <= math.pi))
    assert np.any(np.abs(np.diff(truth.yaw)) > math.pi), 'expected a wrap through +-pi'


def test_ground_truth_is_the_marker_of_the_true_pose(recordings):
    """Marker pose = true pose through the true extrinsics, noise of the configured size."""
    for recording in recordings.values():
        cfg = recording.config
        assert np.allclose(recording.gt_stamps - recording.gt_true_times,
                           TRUE_EXTRINSICS.time_offset, atol=1e-6)
        x, y, yaw = TRUE_EXTRINSICS.marker_from_base(recording.gt_true_pose.T)
        position_error = recording.gt_position[:, :2] - np.stack([x, y], axis=1)
        yaw_error = np.angle(np.exp(1j * (recording.gt_yaw - yaw)))
        assert np.std(position_error) == pytest.approx(cfg.position_noise, rel=0.1)
        assert np.std(yaw_error) == pytest.approx(cfg.yaw_noise, rel=0.1)
        assert np.abs(np.mean(yaw_error)) < 0.001


def test_dropouts():
    with_gaps = simulate(config('freestyle', dropouts_per_minute=30.0))
    gaps = np.diff(with_gaps.gt_true_times)
    assert np.sum(gaps > 0.045) >= 5 and gaps.max() <= 0.2 + 0.005
    without = simulate(config('freestyle', dropouts_per_minute=0.0))
    assert np.diff(without.gt_true_times).max() < 0.015


def test_velocity_field_is_motor_rad_per_minute(recordings):
    # N from the velocity field as a calibration would do it (docs/robot_and_data.md, What
    # the data determine):
    # N = dticks/dt * 2 pi * 60 / rpm, here over 0.5 s windows (the field lags by ~60 ms)
    recording = recordings['freestyle']
    dt = np.diff(recording.wheel_stamps)
    ticks = np.diff(recording.wheel_position, axis=0)
    motor_turn = recording.wheel_velocity[1:] * dt[:, None] / 60.0  # rad at the motor
    windows = len(dt) // 25
    tick_sums = ticks[:windows * 25].reshape(windows, 25, 4).sum(axis=1).ravel()
    turn_sums = motor_turn[:windows * 25].reshape(windows, 25, 4).sum(axis=1).ravel()
    counts_per_radian = np.sum(tick_sums * turn_sums) / np.sum(turn_sums ** 2)
    assert counts_per_radian * 2 * math.pi == pytest.approx(TRUE_GEOMETRY.encoder_cpr, rel=0.01)


def initial_robot_pose(data, extrinsics):
    """Robot pose at the start from the ground truth of the first 0.9 s (at rest there),
    and the number of samples averaged."""
    truth = data.ground_truth
    at_rest = truth.stamps - extrinsics.time_offset < data.wheels.stamps[0] + 0.9
    x, y, theta = extrinsics.base_from_marker((truth.x[at_rest], truth.y[at_rest],
                                               truth.yaw[at_rest]))
    mean_heading = math.atan2(np.mean(np.sin(theta)), np.mean(np.cos(theta)))
    return (np.mean(x), np.mean(y), mean_heading), int(np.sum(at_rest))


@pytest.mark.parametrize('method', [IntegrationMethod.EXACT, IntegrationMethod.RK,
                                    IntegrationMethod.EULER])
@pytest.mark.parametrize('trajectory', TRAJECTORIES)
def test_odometry_with_true_parameters_tracks_the_ground_truth(bags, recordings, trajectory,
                                                               method):
    """A simulated bag through WheelOdometry with the TRUE parameters follows its own truth.

    The bound: the encoders count whole ticks, so each wheel's counted angle lags the true
    one by less than one tick, 2 pi / (N T); that error does not accumulate (the counts
    are cumulative). Through the forward kinematics it is at most one tick arc
    r 2 pi / (N T) (2.4 mm here) in position and r 2 pi / (N T) / (2 (l + w)) (3.2 mrad)
    in heading. The twist is held constant over each ~20 ms message interval: Exact and
    RK lose O(dt^2) to that (well under 0.1 mm here), Euler O(dt) on curved paths
    (allowed 1.5 mm; these slow runs do not reach it). The start pose is the mean of the
    n ground-truth samples of the first 0.9 s at rest: its heading is off by up to
    ~4 yaw_noise / sqrt(n) (~1.6 mrad for n ~ 150), which also rotates the whole path
    about the start. (The margin the bounds leave: docs/benchmarks.md, History.)
    """
    data = read_course_bag(bags[trajectory])
    recording = recordings[trajectory]
    odometry = WheelOdometry(MecanumKinematics(TRUE_GEOMETRY), method=method)
    poses = []
    for stamp, position, velocity in zip(data.wheels.stamps, data.wheels.position.tolist(),
                                         data.wheels.velocity.tolist()):
        update = odometry.update(stamp, list(WHEELS), position, velocity)
        assert update.event in (None, Event.FIRST)
        poses.append((update.x, update.y, update.theta))
    start, samples = initial_robot_pose(data, TRUE_EXTRINSICS)
    x, y, theta = compose(start, tuple(np.array(poses).T))
    truth = recording.true_pose
    position_error = np.hypot(x - truth[:, 0], y - truth[:, 1])
    heading_error = np.abs(np.angle(np.exp(1j * (theta - truth[:, 2]))))

    radians_per_tick = 2 * math.pi / (TRUE_GEOMETRY.encoder_cpr * TRUE_GEOMETRY.gear_ratio)
    tick_arc = TRUE_GEOMETRY.wheel_radius * radians_per_tick
    heading_bound = tick_arc / (2 * TRUE_GEOMETRY.half_size_sum)
    start_heading_error = 4 * recording.config.yaw_noise / math.sqrt(samples)
    start_position_error = 4 * recording.config.position_noise / math.sqrt(samples) + \
        start_heading_error * (np.hypot(TRUE_EXTRINSICS.marker_x, TRUE_EXTRINSICS.marker_y)
                               + np.hypot(*(truth[:, :2] - truth[0, :2]).T).max())
    integration_error = 0.0015 if method is IntegrationMethod.EULER else 0.0002
    assert position_error.max() < tick_arc + integration_error + start_position_error
    assert heading_error.max() < heading_bound + start_heading_error
    path_length = np.sum(np.hypot(*np.diff(truth[:, :2], axis=0).T))
    assert path_length > 1.0  # the bound means something: the robot went somewhere


def test_true_parameters_file_and_summary(tmp_path, capsys):
    out = tmp_path / 'run.bag'
    main([str(out), '--trajectory', 'rotate', '--seed', '3', '--duration', '8',
          '--wheel-radius', '0.08', '--encoder-cpr', '39', '--marker-x', '0.1',
          '--yaw-offset', '-0.2', '--time-offset', '-0.05'])
    summary = capsys.readouterr().out.strip().splitlines()
    assert len(summary) == 1
    assert summary[0].startswith('wrote %s: rotate trajectory, seed 3' % out)
    assert true_params_path(str(out)) == str(tmp_path / 'run.true.yaml')
    geometry, extrinsics = load_params_file(tmp_path / 'run.true.yaml')
    assert geometry == RobotGeometry(wheel_radius=0.08, encoder_cpr=39.0)
    assert extrinsics == GroundTruthExtrinsics(marker_x=0.1, yaw_offset=-0.2, time_offset=-0.05)
    data = read_course_bag(out)
    assert 7.5 < data.wheels.stamps[-1] - data.wheels.stamps[0] <= 8.0
    # the bag is the simulation of exactly those parameters
    expected = simulate(SimulationConfig(geometry=geometry, extrinsics=extrinsics,
                                         trajectory='rotate', duration=8.0, seed=3))
    np.testing.assert_array_equal(data.wheels.position, expected.wheel_position)


def test_true_parameters_file_records_the_unseen_yaw(tmp_path, capsys):
    out = tmp_path / 'slip.bag'
    main([str(out), '--trajectory', 'freestyle', '--seed', '4', '--duration', '8',
          '--unseen-yaw', '0.004', '-0.017'])
    with open(str(tmp_path / 'slip.true.yaml')) as stream:
        recorded = yaml.safe_load(stream)['simulation']
    assert recorded == {'unseen_yaw_per_metre_forward': 0.004,
                        'unseen_yaw_per_metre_left': -0.017}
    # the file is still a complete params file for the odometry and the calibration
    assert load_params_file(tmp_path / 'slip.true.yaml', complete=True) == (
        RobotGeometry(), GroundTruthExtrinsics())
    # and the bag is the simulation with that unseen yaw, which the ground truth shows
    data = read_course_bag(out)
    slipping = simulate(SimulationConfig(trajectory='freestyle', duration=8.0, seed=4,
                                         unseen_yaw_per_metre=(0.004, -0.017)))
    plain = simulate(SimulationConfig(trajectory='freestyle', duration=8.0, seed=4))
    np.testing.assert_array_equal(data.ground_truth.x, slipping.gt_position[:, 0])
    assert np.abs(slipping.gt_position[:, 0] - plain.gt_position[:, 0]).max() > 1e-4
    main([str(tmp_path / 'plain.bag'), '--duration', '5'])
    with open(str(tmp_path / 'plain.true.yaml')) as stream:
        assert yaml.safe_load(stream)['simulation'] == {
            'unseen_yaw_per_metre_forward': 0.0, 'unseen_yaw_per_metre_left': 0.0}


def test_params_file_option_with_overrides(tmp_path, capsys):
    base = tmp_path / 'base.yaml'
    write_params_file(base, RobotGeometry(wheel_radius=0.066, gear_ratio=4.0),
                      GroundTruthExtrinsics(marker_y=0.02, time_offset=0.1))
    main([str(tmp_path / 'out.bag'), '--params-file', str(base), '--gear-ratio', '6',
          '--time-offset', '0.0', '--duration', '5'])
    geometry, extrinsics = load_params_file(tmp_path / 'out.true.yaml')
    assert geometry == RobotGeometry(wheel_radius=0.066, gear_ratio=6.0)
    assert extrinsics == GroundTruthExtrinsics(marker_y=0.02)


@pytest.mark.parametrize('arguments, message', [
    (['--wheel-radius', '-1'], 'wheel_radius must be finite and positive'),
    (['--duration', '1'], 'duration must be at least'),
    (['--marker-x', 'nan'], 'ground_truth/marker_x must be a finite number'),
    (['--params-file', '/nonexistent/true.yaml'], 'cannot read params file'),
])
def test_bad_arguments_give_one_line_errors(tmp_path, capsys, arguments, message):
    with pytest.raises(SystemExit) as exit_info:
        main([str(tmp_path / 'x.bag')] + arguments)
    assert exit_info.value.code == 2
    error = capsys.readouterr().err
    assert error.startswith('simulate_bag: error: ') and message in error
    assert 'Traceback' not in error
    assert not (tmp_path / 'x.bag').exists() and not (tmp_path / 'x.true.yaml').exists()


def test_unwritable_output(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([str(tmp_path / 'missing_dir' / 'x.bag'), '--duration', '5'])
    assert exit_info.value.code == 2
    assert 'cannot write bag' in capsys.readouterr().err


def test_config_validation():
    with pytest.raises(ValueError, match='trajectory must be one of'):
        SimulationConfig(trajectory='spiral')
    with pytest.raises(ValueError, match='initial_pose'):
        SimulationConfig(initial_pose=(0.0, math.inf, 0.0))
    with pytest.raises(ValueError, match='unseen_yaw_per_metre'):
        SimulationConfig(unseen_yaw_per_metre=(0.01,))


@pytest.mark.parametrize('trajectory', ['line', 'freestyle'])
def test_unseen_yaw_turns_the_robot_and_not_its_wheels(trajectory):
    per_forward, per_left = 0.01, -0.04
    plain = simulate(config(trajectory))
    slipping = simulate(config(trajectory, unseen_yaw_per_metre=(per_forward, per_left)))
    np.testing.assert_array_equal(slipping.wheel_position, plain.wheel_position)
    # The extra heading is the rates times the body-frame distances the wheels show.
    kinematics = MecanumKinematics(TRUE_GEOMETRY)
    angles = kinematics.wheel_angle_from_ticks(plain.wheel_position[-1] - plain.wheel_position[0])
    forward, left, _ = kinematics.twist_from_wheels(*angles)
    assert abs(forward) + abs(left) > 0.05
    extra = (slipping.true_pose[-1, 2] - slipping.true_pose[0, 2]) \
        - (plain.true_pose[-1, 2] - plain.true_pose[0, 2])
    assert extra == pytest.approx(per_forward * forward + per_left * left, abs=2e-4)


@needs_ros
@pytest.mark.skipif(shutil.which('rosrun') is None, reason='needs the ROS environment')
def test_rosrun_simulate_bag(tmp_path):
    out = tmp_path / 'cli.bag'
    result = subprocess.run(['rosrun', 'project1', 'simulate_bag', str(out), '--duration', '5',
                             '--trajectory', 'freestyle'], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    assert 'freestyle trajectory' in result.stdout
    assert out.is_file() and (tmp_path / 'cli.true.yaml').is_file()
