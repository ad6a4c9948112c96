"""The evaluate command (project1.evaluate_bag) and the relative errors and TUM export of
project1.evaluation.

The TUM files are checked against the bag's own ground-truth messages, and the ATE they
imply (computed here with numpy, the way evo_ape computes its translation APE) against the
command's table; with evo installed, evo_ape itself must agree within 1e-6 (it is not a
dependency: the test says so and skips that comparison when evo_ape is missing). The
relative errors are checked on constructed trajectories whose answer is known.
"""

import math
import os
import re
import shutil
import subprocess

import numpy as np
import pytest
import rosbag
from geometry_msgs.msg import PoseStamped

from project1 import evaluate_bag, offline
from project1.bag_io import write_course_bag
from project1.evaluation import Evaluation, relative_error
from project1.frames import GroundTruthExtrinsics, compose
from project1.kinematics import MecanumKinematics, RobotGeometry
from project1.config import OdometryNodeConfig
from project1.params_file import write_params_file
from project1.simulator import SimulationConfig, simulate

TRUE_GEOMETRY = RobotGeometry(wheel_radius=0.0735, encoder_cpr=39.0)
TRUE_EXTRINSICS = GroundTruthExtrinsics(marker_x=0.05, marker_y=-0.02, yaw_offset=0.03,
                                        time_offset=0.01)
EVO_APE = os.environ.get('EVO_APE') or shutil.which('evo_ape')


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    """IN.bag (simulated), its true params file, and OUT.bag of odometry_from_bag."""
    directory = tmp_path_factory.mktemp('evaluate')
    recording = simulate(SimulationConfig(geometry=TRUE_GEOMETRY, extrinsics=TRUE_EXTRINSICS,
                                          trajectory='freestyle', duration=20.0, seed=11))
    in_bag, out_bag = str(directory / 'in.bag'), str(directory / 'out.bag')
    write_course_bag(in_bag, recording)
    params = str(directory / 'true.yaml')
    write_params_file(params, TRUE_GEOMETRY, TRUE_EXTRINSICS)
    offline.odometry_from_bag(in_bag, out_bag, OdometryNodeConfig(geometry=TRUE_GEOMETRY))
    return {'in': in_bag, 'out': out_bag, 'params': params}


def run_evaluate(arguments, capsys):
    evaluate_bag.main(arguments)
    return capsys.readouterr().out


def table_value(output, label):
    match = re.search(r'^%s\s+(\S+)$' % re.escape(label), output, re.MULTILINE)
    assert match, (label, output)
    return float(match.group(1))


def load_tum(path):
    return np.loadtxt(path, comments='#')


def test_tum_files_hold_the_compared_poses(bags, tmp_path, capsys):
    output = run_evaluate([bags['out'], '--params', bags['params'], '-d', str(tmp_path)],
                          capsys)
    assert 'odometry: /odom of the bag' in output
    truth = load_tum(tmp_path / 'out_groundtruth.tum')
    odometry = load_tum(tmp_path / 'out_odometry.tum')
    assert truth.shape == odometry.shape and truth.shape[1] == 8
    assert truth.shape[0] > 1000
    np.testing.assert_array_equal(truth[:, 0], odometry[:, 0])
    assert np.all(np.diff(truth[:, 0]) > 0)
    for poses in (truth, odometry):
        assert np.all(poses[:, 3:6] == 0.0)  # planar: z, qx, qy
        np.testing.assert_allclose(np.hypot(poses[:, 6], poses[:, 7]), 1.0, atol=1e-11)
    # The ground-truth file holds the bag's own marker poses, at stamp - time_offset.
    with rosbag.Bag(bags['out']) as bag:
        recorded = {msg.header.stamp.to_sec(): msg for _, msg, _ in
                    bag.read_messages(topics=['/robot/pose'])}
    stamps = np.array(sorted(recorded))
    for row in truth[::97]:
        nearest = stamps[np.argmin(np.abs(stamps - (row[0] + TRUE_EXTRINSICS.time_offset)))]
        assert abs(nearest - TRUE_EXTRINSICS.time_offset - row[0]) < 1e-6
        msg = recorded[nearest]
        assert (row[1], row[2]) == pytest.approx((msg.pose.position.x, msg.pose.position.y),
                                                 abs=1e-9)
        q = msg.pose.orientation
        yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))
        assert math.cos(2 * math.atan2(row[6], row[7]) - yaw) == pytest.approx(1.0, abs=1e-12)
    # evo_ape's translation APE: RMSE of the distances between associated positions.
    distances = np.linalg.norm(odometry[:, 1:4] - truth[:, 1:4], axis=1)
    rmse = math.sqrt(np.mean(distances ** 2))
    assert rmse == pytest.approx(table_value(output, 'ATE position RMSE (m)'), abs=5e-5)
    assert np.max(distances) == pytest.approx(table_value(output, 'ATE position max (m)'),
                                              abs=5e-5)
    assert np.median(distances) == pytest.approx(
        table_value(output, 'ATE position median (m)'), abs=5e-5)
    # with the true parameters the error is the noise's and the quantisation's: millimetres
    assert rmse < 0.01


def test_agrees_with_evo_ape(bags, tmp_path):
    if not EVO_APE:
        print('SKIPPED: evo_ape not installed (pip install evo into a Python other than '
              "the system's, or set EVO_APE): the TUM files' ATE was checked with numpy only")
        pytest.skip('evo_ape not installed; set EVO_APE or put evo_ape on PATH')
    result = evaluate_bag.evaluate_bag(bags['out'], extrinsics=TRUE_EXTRINSICS)
    paths = evaluate_bag.output_paths(str(tmp_path), bags['out'])
    evaluate_bag.write_tum_files(paths, result.evaluation)
    run = subprocess.run([EVO_APE, 'tum', paths['groundtruth'], paths['odometry']],
                         capture_output=True, text=True, env=dict(os.environ, MPLBACKEND='Agg'))
    assert run.returncode == 0, run.stderr
    figures = dict(re.findall(r'^\s*(rmse|mean|median|max)\s+([-0-9.e]+)\s*$', run.stdout,
                              re.MULTILINE))
    e = result.evaluation
    for name, ours in (('rmse', e.rmse), ('mean', e.mean), ('median', e.median),
                       ('max', e.max)):
        assert float(figures[name]) == pytest.approx(ours, abs=1e-6), (name, run.stdout)


def test_odometry_computed_from_the_input_bag_equals_the_output_bags(bags, tmp_path):
    odometry = OdometryNodeConfig(geometry=TRUE_GEOMETRY)
    from_in = evaluate_bag.evaluate_bag(bags['in'], odometry, TRUE_EXTRINSICS)
    from_out = evaluate_bag.evaluate_bag(bags['out'], extrinsics=TRUE_EXTRINSICS)
    assert from_in.source.startswith('/wheel_states integrated')
    assert from_out.source.startswith('/odom of the bag')
    assert from_in.evaluation.summary() == pytest.approx(from_out.evaluation.summary(),
                                                         abs=1e-12)


def test_recompute_uses_the_given_parameters(bags, capsys, tmp_path):
    nominal = run_evaluate([bags['out'], '--recompute', '--no-plots', '-d', str(tmp_path)],
                           capsys)
    true = run_evaluate([bags['out'], '--params', bags['params'], '--no-plots',
                         '-d', str(tmp_path)], capsys)
    assert 'r=0.070000' in nominal and '/wheel_states integrated' in nominal
    # nominal r and N are off by 5 % and 7 %: centimetres of error, against millimetres
    assert table_value(nominal, 'ATE position RMSE (m)') > \
        5 * table_value(true, 'ATE position RMSE (m)')


def test_plots_are_written(bags, tmp_path, capsys):
    output = run_evaluate([bags['in'], '--params', bags['params'], '-d', str(tmp_path)],
                          capsys)
    for name in ('in_trajectory.png', 'in_errors.png'):
        path = tmp_path / name
        assert 'wrote %s' % path in output
        assert path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and path.stat().st_size > 10000


# --- relative errors on constructed trajectories ---------------------------------------------

def constructed(truth, predicted, times):
    """An Evaluation holding given measured and predicted (x, y, yaw) at ``times``."""
    tx, ty, tyaw = (np.asarray(v, float) for v in truth)
    px, py, pyaw = (np.asarray(v, float) for v in predicted)
    zeros = np.zeros(len(times))
    return Evaluation(times=np.asarray(times, float), error_x=px - tx, error_y=py - ty,
                      position_error=np.hypot(px - tx, py - ty), heading_error=pyaw - tyaw,
                      truth_x=tx, truth_y=ty, path_x=px, path_y=py, distance=0.0,
                      excluded={}, anchor_samples=1, truth_yaw=tyaw + zeros)


def test_relative_error_of_a_scaled_straight_line():
    times = np.arange(0.0, 10.0, 0.1)
    x = 0.5 * times  # 0.5 m/s along x; the odometry reads 10 % more distance
    zeros = np.zeros_like(times)
    evaluation = constructed((x, zeros, zeros), (1.1 * x, zeros, zeros), times)
    per_second = relative_error(evaluation, 1.0, 's')
    # every pair is the first sample at least 1 s later: 10 samples later (up to rounding)
    expected_pairs = [(i, next(j for j in range(i, len(times)) if times[j] >= times[i] + 1.0))
                      for i in range(len(times)) if times[i] + 1.0 <= times[-1]]
    assert per_second.pairs == len(expected_pairs)
    expected = np.array([0.1 * (x[j] - x[i]) for i, j in expected_pairs])
    np.testing.assert_allclose(per_second.translation, expected, atol=1e-12)
    assert per_second.rmse == pytest.approx(math.sqrt(np.mean(expected ** 2)))
    np.testing.assert_allclose(per_second.rotation, 0.0, atol=1e-12)
    per_metre = relative_error(evaluation, 1.0, 'm')
    # pairs 1 m of measured path apart: 2 s of motion; the error is 10 % of each
    np.testing.assert_allclose(per_metre.translation, 0.1, atol=0.006)
    assert per_metre.pairs == pytest.approx(len(times) - 20, abs=1)


def test_relative_error_ignores_a_rigid_offset_and_sees_a_turn():
    times = np.arange(320) / 16.0  # 1/16 s: sample times are exact binary fractions
    truth = (np.cos(0.3 * times), np.sin(0.3 * times), 0.3 * times + math.pi / 2)
    # the same motion seen from a shifted, rotated frame: no relative error at all
    shifted = compose((2.0, -1.0, 0.7), truth)
    evaluation = constructed(truth, shifted, times)
    for unit in ('s', 'm'):
        result = relative_error(evaluation, 1.0, unit)
        assert result.pairs > 0
        np.testing.assert_allclose(result.translation, 0.0, atol=1e-9)
        np.testing.assert_allclose(result.rotation, 0.0, atol=1e-9)
    # a heading that drifts by 0.01 rad/s: over 1 s the relative rotation error is 0.01 rad
    drifting = (truth[0], truth[1], truth[2] + 0.01 * times)
    result = relative_error(constructed(truth, drifting, times), 1.0, 's')
    np.testing.assert_allclose(result.rotation, 0.01, atol=1e-9)


def test_relative_error_rejects_a_bad_delta_or_unit():
    times = np.arange(0.0, 2.0, 0.1)
    zeros = np.zeros_like(times)
    evaluation = constructed((times, zeros, zeros), (times, zeros, zeros), times)
    with pytest.raises(ValueError, match='unit'):
        relative_error(evaluation, 1.0, 'km')
    with pytest.raises(ValueError, match='positive'):
        relative_error(evaluation, 0.0, 's')


# --- bad input ------------------------------------------------------------------------------

def test_bad_input_one_line_error_and_exit_2(bags, tmp_path, capsys):
    no_pose = tmp_path / 'no_pose.bag'
    with rosbag.Bag(bags['in']) as source, rosbag.Bag(str(no_pose), 'w') as bag:
        for topic, msg, t in source.read_messages(topics=['/wheel_states']):
            bag.write(topic, msg, t)
    only_pose = tmp_path / 'only_pose.bag'
    with rosbag.Bag(str(only_pose), 'w') as bag:
        msg = PoseStamped()
        msg.header.stamp.secs = 100
        bag.write('/robot/pose', msg, msg.header.stamp)
    missing_key = tmp_path / 'missing.yaml'
    missing_key.write_text('wheel_radius: 0.07\n')
    garbage = tmp_path / 'garbage.bag'
    garbage.write_bytes(os.urandom(2000))
    cases = [
        ([str(no_pose)], 'no /robot/pose topic'),
        ([str(only_pose)], 'no /wheel_states topic'),
        ([bags['out'], '--params', str(missing_key)], r'missing key\(s\) wheel_position_x'),
        ([str(garbage)], 'not a readable bag'),
        ([str(tmp_path / 'absent.bag')], 'No such file'),
    ]
    for arguments, reason in cases:
        with pytest.raises(SystemExit) as exit_info:
            evaluate_bag.main(arguments + ['-d', str(tmp_path / 'out')])
        err = capsys.readouterr().err
        assert exit_info.value.code == 2, arguments
        errors = [line for line in err.splitlines() if line.startswith('evaluate')]
        assert len(errors) == 1 and err.strip().endswith(errors[0]), err
        assert re.search(reason, errors[0]), (reason, errors[0])
        assert 'Traceback' not in err
