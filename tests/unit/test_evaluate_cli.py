"""The evaluate command (project1.tools.evaluate over project1.evaluation.bag_evaluation), its
plots (project1.evaluation.plotting), and the relative errors and TUM export of
project1.evaluation.metrics.

The TUM files are checked against the bag's own ground-truth messages, and the ATE they
imply (computed here with numpy, the way evo_ape computes its translation APE) against the
command's table; with evo installed, evo_ape itself must agree within 1e-6 (it is not a
dependency: the test says so and skips that comparison when evo_ape is missing). What each
option means is checked against evaluations made another way (the bag's /odom against the
same odometry computed from its input; the library with the options' values). The
relative errors are checked on constructed trajectories whose answer is known. The bags'
messages are read, and the hand-made ones written, by testsupport.ros1_messages (no ROS).
"""

import math
import os
import re
import shutil
import subprocess

import numpy as np
import pytest

from project1.bags import message_types
from project1.bags.course import write_course_bag
from project1.core.config import OdometryNodeConfig
from project1.core.frames import GroundTruthExtrinsics, compose
from project1.core.integration import IntegrationMethod
from project1.core.kinematics import RobotGeometry
from project1.core.odometry import Pose2D, VelocitySource
from project1.core.params_file import write_params_file
from project1.evaluation import bag_evaluation, plotting
from project1.evaluation.metrics import Evaluation, relative_error
from project1.offline import bag_odometry
from project1.sim.simulator import SimulationConfig, simulate
from project1.tools import evaluate
from testsupport import ros1_messages
from testsupport.ros1_messages import Time

PoseStamped = ros1_messages.message_class(message_types.POSE_STAMPED)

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
    bag_odometry.odometry_from_bag(in_bag, out_bag, OdometryNodeConfig(geometry=TRUE_GEOMETRY))
    return {'in': in_bag, 'out': out_bag, 'params': params}


def run_evaluate(arguments, capsys):
    evaluate.main(arguments)
    return capsys.readouterr().out


def table(output):
    """The printed table: {row label: {column label: value}} (columns 2+ spaces apart)."""
    lines = output.splitlines()
    header = next(k for k, line in enumerate(lines)
                  if line.startswith('error of the OptiTrack marker pose'))
    labels = re.split(r'\s{2,}', lines[header].strip())[1:]
    rows = {}
    for line in lines[header + 1:]:
        cells = re.split(r'\s{2,}', line.strip())
        if len(cells) != len(labels) + 1:
            break
        rows[cells[0]] = dict(zip(labels, (float(cell) for cell in cells[1:])))
    return rows


def table_value(output, label):
    """The value of a row of a one-column table."""
    (value,) = table(output)[label].values()
    return value


def load_tum(path):
    return np.loadtxt(path, comments='#')


def test_tum_files_hold_the_compared_poses(bags, tmp_path, capsys):
    output = run_evaluate([bags['out'], '--extrinsics', bags['params'], '-d', str(tmp_path)],
                          capsys)
    assert 'odometry: /odom of the bag' in output
    assert re.search(r'^ground truth: \d+ messages, \d+ samples compared.*; alignment on the '
                     r'first \d+ samples$', output, re.MULTILINE), output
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
    recorded = {msg.header.stamp.to_sec(): msg for _, msg, _ in
                ros1_messages.read_messages(bags['out'], ['/robot/pose'])}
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
    result = bag_evaluation.evaluate_bag(bags['out'], extrinsics=TRUE_EXTRINSICS)
    paths = bag_evaluation.output_paths(str(tmp_path), bags['out'])
    bag_evaluation.write_tum_files(paths, result.evaluation)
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
    from_in = bag_evaluation.evaluate_bag(bags['in'], odometry, TRUE_EXTRINSICS)
    from_out = bag_evaluation.evaluate_bag(bags['out'], extrinsics=TRUE_EXTRINSICS)
    assert from_in.source.startswith('/wheel_states integrated')
    assert from_out.source.startswith('/odom of the bag')
    assert from_in.evaluation.summary() == pytest.approx(from_out.evaluation.summary(),
                                                         abs=1e-12)


def test_recompute_uses_the_given_parameters_beside_the_nominal(bags, capsys, tmp_path):
    nominal = run_evaluate([bags['out'], '--recompute', '--no-plots', '-d', str(tmp_path)],
                           capsys)
    assert 'r=0.070000' in nominal and '/wheel_states integrated' in nominal
    output = run_evaluate([bags['out'], '--recompute', '--params', bags['params'],
                           '--no-plots', '-d', str(tmp_path)], capsys)
    rmse = table(output)['ATE position RMSE (m)']
    assert list(rmse) == ['nominal, Euler', 'true.yaml, Euler']
    assert rmse['nominal, Euler'] == table_value(nominal, 'ATE position RMSE (m)')
    # the params column is the bag's /odom (made with the true parameters) through the true
    # extrinsics; the nominal one has none
    recorded = bag_evaluation.evaluate_bag(bags['out'], extrinsics=TRUE_EXTRINSICS)
    assert rmse['true.yaml, Euler'] == pytest.approx(recorded.evaluation.rmse, abs=5e-5)
    # nominal r and N are off by 5 % and 7 %: centimetres of error, against millimetres
    assert rmse['nominal, Euler'] > 5 * rmse['true.yaml, Euler']
    line = re.search(r'^true\.yaml, Euler: ATE RMSE %.4f m with the nominal parameters -> '
                     r'%.4f m \(([0-9.]+)x smaller\)$' % (rmse['nominal, Euler'],
                                                        rmse['true.yaml, Euler']),
                     output, re.MULTILINE)
    assert line, output
    assert float(line.group(1)) == pytest.approx(
        rmse['nominal, Euler'] / rmse['true.yaml, Euler'], rel=0.05)  # of rounded figures


def test_recorded_odometry_through_the_extrinsics_equals_it_computed(bags, capsys, tmp_path):
    """OUT.bag --extrinsics P.yaml: the bag's /odom (odometry_from_bag with P.yaml) through
    P.yaml's marker extrinsics, which is what IN.bag --params P.yaml computes."""
    recorded = run_evaluate([bags['out'], '--extrinsics', bags['params'], '--no-plots',
                             '-d', str(tmp_path)], capsys)
    computed = run_evaluate([bags['in'], '--params', bags['params'], '--no-plots',
                             '-d', str(tmp_path)], capsys)
    bare = run_evaluate([bags['out'], '--no-plots', '-d', str(tmp_path)], capsys)
    assert 'odometry: /odom of the bag' in recorded
    recorded_rows, computed_rows = table(recorded), table(computed)
    for row in recorded_rows:  # the same figures (to 1e-12, as printed)
        assert recorded_rows[row]['/odom of the bag'] == computed_rows[row]['true.yaml, Euler'], \
            row
    assert 'extrinsics: marker (0.0500, -0.0200) m in base_link, yaw offset 0.0300 rad, ' \
        'time offset 0.0100 s' in recorded
    # without them the marker's lever arm and yaw offset show as error
    assert table_value(bare, 'ATE position RMSE (m)') > \
        2 * table_value(recorded, 'ATE position RMSE (m)')


@pytest.mark.parametrize('options', [['--params', 'PARAMS'], ['--method', 'rk'],
                                     ['--velocity-source', 'rpm'],
                                     ['--params', 'PARAMS', '--method', 'exact']])
def test_options_of_a_computation_are_refused_on_a_recorded_odom(bags, tmp_path, capsys,
                                                                 options):
    options = [bags['params'] if option == 'PARAMS' else option for option in options]
    with pytest.raises(SystemExit) as exit_info:
        evaluate.main([bags['out'], '-d', str(tmp_path)] + options)
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and len(err.strip().splitlines()) == 1, err
    assert err.startswith('evaluate: error: %s has /odom, which is evaluated as recorded: '
                          % bags['out'])
    assert 'add --recompute' in err and '--extrinsics PARAMS.yaml alone' in err
    for option in options[::2]:
        assert option in err
    assert not os.listdir(tmp_path)  # refused before anything was written


def test_initial_pose_is_refused_because_the_alignment_takes_it_away(bags, tmp_path, capsys):
    for bag in (bags['in'], bags['out']):
        with pytest.raises(SystemExit) as exit_info:
            evaluate.main([bag, '--initial-pose', '1', '2', '0.5', '-d', str(tmp_path)])
        err = capsys.readouterr().err
        assert exit_info.value.code == 2 and len(err.strip().splitlines()) == 1, err
        assert 'aligned to the first ground-truth pose' in err
    # what the refusal says: a start pose changes no figure
    moved = OdometryNodeConfig(geometry=TRUE_GEOMETRY, initial_pose=Pose2D(1.0, 2.0, 0.5))
    at_zero = OdometryNodeConfig(geometry=TRUE_GEOMETRY)
    results = [bag_evaluation.evaluate_bag(bags['in'], config, TRUE_EXTRINSICS)
               for config in (moved, at_zero)]
    assert results[0].evaluation.summary() == pytest.approx(results[1].evaluation.summary(),
                                                            abs=1e-9)


def test_methods_and_velocity_source_are_each_computed(bags, tmp_path, capsys):
    output = run_evaluate([bags['in'], '--params', bags['params'], '--method', 'euler',
                           '--method', 'exact', '--velocity-source', 'rpm', '-d',
                           str(tmp_path), '--no-plots'], capsys)
    rmse = table(output)['ATE position RMSE (m)']
    assert list(rmse) == ['nominal, Euler', 'nominal, Exact', 'true.yaml, Euler',
                          'true.yaml, Exact']
    assert output.count('velocities from rpm') == 4
    ticks = bag_evaluation.evaluate_bag(bags['in'], OdometryNodeConfig(geometry=TRUE_GEOMETRY),
                                      TRUE_EXTRINSICS)
    assert abs(rmse['true.yaml, Euler'] - ticks.evaluation.rmse) > 1e-4  # rpm is not ticks
    for method in (IntegrationMethod.EULER, IntegrationMethod.EXACT):
        config = OdometryNodeConfig(geometry=TRUE_GEOMETRY, method=method,
                                    velocity_source=VelocitySource.RPM)
        expected = bag_evaluation.evaluate_bag(bags['in'], config, TRUE_EXTRINSICS)
        label = 'true.yaml, %s' % bag_evaluation.METHOD_NAMES[method]
        assert rmse[label] == pytest.approx(expected.evaluation.rmse, abs=5e-5)
        # one TUM file per method; its ATE is the column's
        tum = load_tum(tmp_path / ('in_odometry_%s.tum' % method.name.lower()))
        truth = load_tum(tmp_path / 'in_groundtruth.tum')
        distances = np.linalg.norm(tum[:, 1:3] - truth[:, 1:3], axis=1)
        assert math.sqrt(np.mean(distances ** 2)) == pytest.approx(rmse[label], abs=5e-5)
    assert not (tmp_path / 'in_odometry.tum').exists()


def test_plots_are_written_and_name_what_they_show(bags, tmp_path, capsys, monkeypatch):
    shown = []
    write_plots = bag_evaluation.write_plots
    monkeypatch.setattr(evaluate, 'write_plots', lambda paths, evaluations, *args: (
        shown.append(list(evaluations)) or write_plots(paths, evaluations, *args)))
    output = run_evaluate([bags['in'], '--params', bags['params'], '--method', 'rk',
                           '-d', str(tmp_path)], capsys)
    assert shown == [['nominal, RK', 'true.yaml, RK']]  # the legends' labels
    for name in ('in_trajectory.png', 'in_errors.png'):
        path = tmp_path / name
        assert 'wrote %s' % path in output
        assert path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and path.stat().st_size > 10000


def figure_of(plot, monkeypatch, *args):
    """The matplotlib figure a plotting function would save."""
    figures = []
    monkeypatch.setattr(plotting, '_save', lambda figure, path: figures.append(figure) or path)
    plot('unused.png', *args)
    return figures[0]


def test_plots_show_every_series_and_explain_the_dropouts(monkeypatch):
    times = np.concatenate([np.arange(0.0, 2.0, 0.01), np.arange(2.5, 4.0, 0.01)])
    zeros = np.zeros_like(times)
    same = constructed((times, zeros, zeros), (times + 0.01, zeros, zeros), times)
    evaluations = {'nominal, RK': same, 'calibrated (p.yaml), RK': same}
    (start, end), = plotting.dropouts(times)
    assert (start, end) == (pytest.approx(1.99), pytest.approx(2.5))
    for figure in (figure_of(plotting.plot_errors, monkeypatch, evaluations, 'errors'),
                   figure_of(plotting.plot_trajectories, monkeypatch, evaluations, 'paths')):
        legend = [text.get_text() for axes in figure.axes if axes.get_legend()
                  for text in axes.get_legend().get_texts()]
        assert any(text.startswith('ground-truth dropout: no sample for over 0.1 s, marker '
                                   'lost (1, 0.5 s in all)') for text in legend), legend
        for label in evaluations:
            assert sum(text.startswith(label + ':') for text in legend) == 1, legend
        # equal series: the first is drawn wider and under the second, so both show
        for axes in figure.axes:
            first, second = [line for line in axes.get_lines()
                             if len(line.get_xdata()) >= len(times)][-2:]
            assert first.get_linewidth() > second.get_linewidth() + 1.0
            assert first.get_zorder() < second.get_zorder()
    # no error line bridges the dropout: a NaN breaks each between its two sides
    errors = figure_of(plotting.plot_errors, monkeypatch, evaluations, 'errors')
    for axes in errors.axes:
        for line in axes.get_lines():
            x = np.asarray(line.get_xdata(), float)
            assert np.isnan(x[np.searchsorted(times, 2.0)]), 'a line spans the dropout'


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
    ros1_messages.write_bag(no_pose, ros1_messages.read_messages(bags['in'], ['/wheel_states']))
    only_pose = tmp_path / 'only_pose.bag'
    msg = PoseStamped()
    msg.header.stamp = Time(100, 0)
    ros1_messages.write_bag(only_pose, [('/robot/pose', msg, msg.header.stamp)])
    missing_key = tmp_path / 'missing.yaml'
    missing_key.write_text('wheel_radius: 0.07\n')
    garbage = tmp_path / 'garbage.bag'
    garbage.write_bytes(os.urandom(2000))
    cases = [
        ([str(no_pose)], 'no /robot/pose topic'),
        ([str(only_pose)], 'no /wheel_states topic'),
        ([bags['in'], '--params', str(missing_key)], r'missing key\(s\) wheel_position_x'),
        ([bags['out'], '--extrinsics', str(missing_key)], 'has no ground_truth: section'),
        ([str(garbage)], 'not a readable bag'),
        ([str(tmp_path / 'absent.bag')], 'No such file'),
    ]
    for arguments, reason in cases:
        with pytest.raises(SystemExit) as exit_info:
            evaluate.main(arguments + ['-d', str(tmp_path / 'out')])
        err = capsys.readouterr().err
        assert exit_info.value.code == 2, arguments
        errors = [line for line in err.splitlines() if line.startswith('evaluate')]
        assert len(errors) == 1 and err.strip().endswith(errors[0]), err
        assert re.search(reason, errors[0]), (reason, errors[0])
        assert 'Traceback' not in err
