"""The calibrate command, and project1's evaluate on its output, on bags (simulated ones
written with the rosbag API, and the course bags): output file, report, bad input."""

import os
import subprocess
import time

import numpy as np
import pytest
import rosbag
import yaml
from conftest import course_bag, run_main, split_progress
from test_calibration_batch import TRUE_EXTRINSICS, TRUE_GEOMETRY
from test_evaluate_cli import table

from project1.bags.course import read_course_bag, write_course_bag
from project1.core.frames import GroundTruthExtrinsics
from project1.core.integration import IntegrationMethod
from project1.core.kinematics import RobotGeometry
from project1.core.odometry_noise import OdometryNoise
from project1.core.params_file import load_params_file
from project1.sim.simulator import SimulationConfig, simulate
from project1.tools import evaluate
from project1_calibration import report
from project1_calibration.fit import CALIBRATED, NOMINAL, calibrate, comparison, prepare_course
from project1_calibration.holdout import RecordingSpread
from project1_calibration.noise import calibration_noise
from project1_calibration.tools.calibrate import calibrate_main


def run(main, argv, capsys):
    """(exit status, stdout, stderr without the progress lines, the reading progress lines)
    of a command's main()."""
    status = run_main(main, argv)
    out, err = capsys.readouterr()
    lines, progress = split_progress(err, ('reading ',))
    return status, out, '\n'.join(lines), progress


@pytest.fixture(scope='module')
def sim_bags(tmp_path_factory):
    """A line and a rotate bag of the same simulated robot."""
    directory = tmp_path_factory.mktemp('sim')
    paths = []
    for trajectory in ('line', 'rotate'):
        recording = simulate(SimulationConfig(geometry=TRUE_GEOMETRY, extrinsics=TRUE_EXTRINSICS,
                                              trajectory=trajectory, seed=21, duration=40.0))
        path = directory / ('%s.bag' % trajectory)
        write_course_bag(path, recording)
        paths.append(path)
    return paths


def rewrite(source, target, change):
    """Copies a bag; change(topic, msg) returns the message to write (or None to drop)."""
    with rosbag.Bag(str(source)) as inbag, rosbag.Bag(str(target), 'w') as outbag:
        for topic, msg, t in inbag.read_messages():
            msg = change(topic, msg)
            if msg is not None:
                outbag.write(topic, msg, t)
    return target


def test_calibrate_writes_a_params_file_and_the_report(sim_bags, tmp_path, capsys):
    output, plots = tmp_path / 'params.yaml', tmp_path / 'plots'
    status, out, err, progress = run(calibrate_main,
                                     list(sim_bags) + ['--output', output, '--plot', plots], capsys)
    assert status == 0, err
    geometry, extrinsics = load_params_file(output)
    assert geometry.encoder_cpr == pytest.approx(TRUE_GEOMETRY.encoder_cpr, rel=0.003)
    assert geometry.wheel_radius == pytest.approx(TRUE_GEOMETRY.wheel_radius, rel=0.003)
    assert geometry.half_size_sum == pytest.approx(TRUE_GEOMETRY.half_size_sum, rel=0.003)
    assert extrinsics.time_offset == pytest.approx(TRUE_EXTRINSICS.time_offset, abs=0.005)
    with open(output) as stream:  # exactly the keys of the params-file format
        document = yaml.safe_load(stream)
    assert set(document) == {'wheel_radius', 'wheel_position_x', 'wheel_position_y',
                             'encoder_cpr', 'gear_ratio', 'ground_truth', 'odometry_noise',
                             'amcl'}
    assert set(document['odometry_noise']) == set(OdometryNoise.keys())
    assert document['amcl'] == OdometryNoise(**document['odometry_noise']).amcl_alphas()
    assert set(document['ground_truth']) == {'marker_x', 'marker_y', 'yaw_offset',
                                             'time_offset'}
    for row in ('N  encoder_cpr', 'r  wheel_radius', 'l+w', 'ground_truth/time_offset'):
        assert row in out
    for bag in ('line.bag', 'rotate.bag'):
        for label in ('nominal', 'calibrated'):
            for method in ('Euler', 'RK'):
                assert any(line.split()[:3] == [bag, label, method] for line in out.splitlines())
    assert 'gear_ratio: held' in out
    for bag in ('line.bag', 'rotate.bag'):  # progress while reading, to the end
        assert any(line.startswith('reading %s: ' % bag) and line.endswith('(100%)')
                   for line in progress), progress
    assert sorted(os.listdir(plots)) == ['line_errors.png', 'line_noise.png',
                                         'line_trajectory.png', 'rotate_errors.png',
                                         'rotate_noise.png', 'rotate_trajectory.png']
    # the odometry's launch file loads the file into the node's parameters
    dumped = subprocess.run(['roslaunch', '--dump-params', 'project1', 'project1.launch',
                             'params_file:=%s' % output], capture_output=True, text=True,
                            check=True).stdout
    params = yaml.safe_load(dumped)
    node = '/fw_omnidirectional_robot_node/'
    assert params[node + 'wheel_radius'] == pytest.approx(geometry.wheel_radius, rel=1e-12)
    assert params[node + 'ground_truth/yaw_offset'] == pytest.approx(extrinsics.yaw_offset,
                                                                     rel=1e-12)

    # the user's names of l + w, nowhere the fit's internal one
    assert 'half_size_sum' not in out and 'half_size_sum' not in output.read_text()
    assert '# estimated: ' in output.read_text() and \
        'l+w (wheel_position_x, wheel_position_y)' in output.read_text()

    status, out, err, _ = run(evaluate.main, [sim_bags[1], '--params', output,
                                                   '--method', 'rk', '--no-plots',
                                                   '-d', tmp_path], capsys)
    assert status == 0, err
    rmse = table(out)['ATE position RMSE (m)']
    assert rmse['params.yaml, RK'] < 0.005 < rmse['nominal, RK']


def test_hold_takes_the_users_name_of_l_plus_w(sim_bags, tmp_path, capsys):
    output = tmp_path / 'held.yaml'
    status, out, err, _ = run(calibrate_main, [sim_bags[1], '--output', output, '--hold',
                                               'l+w'], capsys)
    assert status == 0, err
    nominal = RobotGeometry()
    geometry, _ = load_params_file(output)
    assert (geometry.wheel_position_x, geometry.wheel_position_y) == \
        (nominal.wheel_position_x, nominal.wheel_position_y)
    assert '  l+w (wheel_position_x, wheel_position_y): held: held on request (--hold)' in out
    assert '# held: gear_ratio, l+w (wheel_position_x, wheel_position_y)' in \
        output.read_text()
    assert 'half_size_sum' not in out + output.read_text()
    status, _, err, _ = run(calibrate_main, [sim_bags[1], '--output', output, '--hold',
                                             'half_size_sum'], capsys)
    assert status == 2 and "invalid choice: 'half_size_sum'" in err and "'l+w'" in err


def test_bag_without_ground_truth_gives_n_only(sim_bags, tmp_path, capsys):
    bag = rewrite(sim_bags[1], tmp_path / 'wheels_only.bag',
                  lambda topic, msg: msg if topic == '/wheel_states' else None)
    output = tmp_path / 'params.yaml'
    status, out, err, _ = run(calibrate_main, [bag, '--output', output], capsys)
    assert status == 0, err
    assert 'no ground truth (/robot/pose): used for N only' in out
    assert 'held: no bag has usable ground truth' in out
    geometry, _ = load_params_file(output)
    assert geometry.encoder_cpr == pytest.approx(TRUE_GEOMETRY.encoder_cpr, rel=0.003)
    assert geometry.wheel_radius == RobotGeometry().wheel_radius
    status, out, err, _ = run(evaluate.main, [bag, '--params', output, '-d', tmp_path],
                              capsys)
    assert status == 2 and 'no /robot/pose topic' in err and 'Traceback' not in err


def test_malformed_and_unordered_wheel_messages_are_named(sim_bags, tmp_path, capsys):
    count = {'n': 0}

    def damage(topic, msg):
        if topic != '/wheel_states':
            return msg
        count['n'] += 1
        if count['n'] % 50 == 0:
            msg.name = msg.name[:3]                 # a joint missing
        elif count['n'] % 50 == 10:
            msg.position = msg.position[:2]         # lengths differ
        elif count['n'] % 50 == 20:
            msg.position = [float('nan')] * 4
        elif count['n'] == 301:
            msg.header.stamp -= rosbag.bag.genpy.Duration(0.1)  # older than the last
        return msg

    bag = rewrite(sim_bags[1], tmp_path / 'damaged.bag', damage)
    status, out, err, _ = run(calibrate_main, [bag, '--output', tmp_path / 'p.yaml'], capsys)
    assert status == 0, err
    assert 'wheel message(s) skipped: a wheel joint is missing from name' in out
    assert 'wheel message(s) skipped: name, position and velocity have different lengths' in out
    assert 'wheel message(s) skipped: a wheel reading is NaN or infinite' in out
    assert 'non-monotonic stamps' in out
    assert 'nan' not in out.lower().replace('nan or', '')


def test_too_little_motion(sim_bags, tmp_path, capsys):
    first = {}

    def freeze(topic, msg):  # wheels and marker at rest where they started
        key = topic
        if key not in first:
            first[key] = msg
        if topic == '/wheel_states':
            msg.position, msg.velocity = first[key].position, [0.0] * 4
        else:
            msg.pose = first[key].pose
        return msg

    bag = rewrite(sim_bags[0], tmp_path / 'still.bag', freeze)
    output = tmp_path / 'p.yaml'
    status, out, err, _ = run(calibrate_main, [bag, '--output', output], capsys)
    assert status == 1
    assert err.startswith('calibrate: nothing could be estimated')
    assert 'too little wheel motion' in err and 'Traceback' not in err
    assert not output.exists()


def test_the_report_is_lines_from_the_library(sim_bags, tmp_path, capsys):
    """project1_calibration.report returns the report's lines and the params file's header,
    printing nothing itself; the command prints exactly them."""
    bag = sim_bags[1]
    result = calibrate([prepare_course(read_course_bag(bag), bag.name)])
    noise = calibration_noise(result)
    lines = report.calibration_report(result, comparison(result), RobotGeometry(),
                                      GroundTruthExtrinsics()) + report.noise_report(noise)
    comment = report.params_comment(result, noise)
    assert comment.startswith('robot parameters calibrated by: rosrun project1_calibration '
                              'calibrate rotate.bag\nestimated: ')
    assert 'half_size_sum' not in comment and report.params_noise(noise) == noise.fit.noise
    not_made = RecordingSpread.not_made(2, 'rotate.bag: cannot be cut (why)')
    assert report.spread_lines(not_made) == [
        'rec. 1-sigma (between recordings): not computed: rotate.bag: cannot be cut (why)']
    assert '1-sigma between recordings' not in report.params_comment(result, noise, not_made)
    assert capsys.readouterr().out == ''
    output = tmp_path / 'p.yaml'
    status = run_main(calibrate_main, [bag, '--output', output, '--spread-parts', '0'])
    out = capsys.readouterr().out
    assert status == 0
    assert out.startswith('\n'.join(lines) + '\n\ncalibrated 1 bag(s) in ')
    assert ''.join('# %s\n' % line for line in comment.splitlines()) in output.read_text()


@pytest.mark.parametrize('problem, argv, message', [
    ('missing bag', ['/nonexistent/x.bag', '--output', 'OUT'], 'cannot open bag'),
    ('not a bag', ['NOTABAG', '--output', 'OUT'], 'not a readable bag'),
    ('unwritable output', ['BAG', '--output', '/nonexistent/dir/p.yaml'], 'cannot write'),
    ('bad initial file', ['BAG', '--output', 'OUT', '--initial', 'NOTABAG'], 'not valid YAML'),
    ('one part', ['BAG', '--output', 'OUT', '--spread-parts', '1'],
     '--spread-parts must be 0 or a whole number of 2 or more, got 1'),
])
def test_user_errors_are_one_line(sim_bags, tmp_path, capsys, problem, argv, message):
    junk = tmp_path / 'junk.bag'
    junk.write_bytes(b'{{{ not a bag: [')
    values = {'OUT': tmp_path / 'p.yaml', 'NOTABAG': junk, 'BAG': sim_bags[1]}
    status, out, err, _ = run(calibrate_main, [values.get(a, a) for a in argv], capsys)
    assert status == 2, problem
    assert err.startswith('calibrate: error: ') and message in err, err
    assert len(err.splitlines()) == 1 and 'Traceback' not in err


def test_course_bags_calibrate_quickly_and_cut_the_error(tmp_path, capsys):
    bags = [course_bag('bag1'), course_bag('bag2')]
    began = time.monotonic()
    status, out, err, _ = run(calibrate_main, bags + ['--output', tmp_path / 'p.yaml'], capsys)
    seconds = time.monotonic() - began
    assert status == 0, err
    print('two course bags calibrated in %.2f s' % seconds)  # shown, not asserted: no test times
    courses = [prepare_course(read_course_bag(bag), bag.name) for bag in bags]
    result = calibrate(courses)
    # what is left is the yaw the wheels miss (bag1: 0.093 m, bag2: 0.235 m)
    bounds = {'bag1.bag': 0.12, 'bag2.bag': 0.27}
    for bag, rows in comparison(result).items():
        for method in (IntegrationMethod.EULER, IntegrationMethod.RK):
            nominal, calibrated = rows[NOMINAL][method].rmse, rows[CALIBRATED][method].rmse
            assert calibrated < 0.5 * nominal and calibrated < bounds[bag], (bag, method)
    # physical, not bent to one bag's path: each bag alone gives the same radius (fits over
    # whole trajectories do not: docs/benchmarks.md, History)
    radius = [calibrate([course]).geometry.wheel_radius for course in courses]
    assert radius[0] == pytest.approx(radius[1], rel=0.003)
    assert result.geometry.wheel_radius == pytest.approx(np.mean(radius), rel=0.003)
    # The 1-sigma between recordings covers how far the radius moves from one recording to
    # the next: each bag alone lands within 2 of it from both, and the fit's own 1-sigma is
    # not the figure reported as that.
    rows = {line[:30].strip(): line[30:].split() for line in out.splitlines()
            if line.startswith(('r  wheel_radius', 'l+w (m)'))}
    estimate, fit_sigma, recording_sigma = (float(v) for v in rows['r  wheel_radius (m)'][1:4])
    assert estimate == pytest.approx(result.geometry.wheel_radius, abs=1e-6)
    assert recording_sigma > fit_sigma
    for alone in radius:
        assert abs(alone - estimate) < 2.0 * recording_sigma
    assert float(rows['l+w (m)'][3]) > 0
    assert '# 1-sigma between recordings: ' in (tmp_path / 'p.yaml').read_text()
    # The noise model meets its targets on held-out cuts (halves, thirds): normalised RMS
    # within 0.5 to 2, at least 80 % inside the 95 % ellipse, sigma/error at most 3.
    checks = [line.split() for line in out.splitlines() if line.startswith('model  ')]
    assert len(checks) == 2
    for check in checks:
        along, across, heading = (float(check[k]) for k in (1, 3, 5))
        inside, ratio = float(check[6].rstrip('%')), float(check[7])
        assert all(0.5 <= value <= 2.0 for value in (along, across, heading)), check
        assert inside >= 80.0 and ratio <= 3.0, check
    geometry, _ = load_params_file(tmp_path / 'p.yaml')
    # N from the rad/min field: about 37.5, not 42 (the original's estimates: 38.0-38.5)
    assert 37.3 < geometry.encoder_cpr < 37.8
    assert np.isfinite(geometry.wheel_radius)
