"""The offline command (no master) ``calibrate``.

    rosrun project1_calibration calibrate BAG [BAG ...] --output params.yaml [--plot DIR]

It reads course bags (progress on stderr), calibrates them (project1_calibration.fit), makes
the 1-sigma between recordings (holdout) and the noise model (noise), prints the report
(project1_calibration.report) and writes the params file the odometry node loads. Exit
status 0 with a report (a check that cannot be made says why in it), 1 when nothing can be
estimated, 2 on a user error (one line on stderr). A params file is checked on another bag
with ``rosrun project1 evaluate BAG --params params.yaml``.
"""

import argparse
import os
import time

from project1.bags.access import bag_name
from project1.bags.course import read_course_bag
from project1.bags.records import CourseBagError
from project1.core.frames import GroundTruthExtrinsics
from project1.core.interface import POSE_TOPIC, WHEEL_TOPIC
from project1.core.kinematics import RobotGeometry
from project1.core.params_file import ParamsFileError, load_params_file, write_params_file
from project1.tools.progress import ProgressLine
from project1_calibration import holdout, report
from project1_calibration.fit import (
    HOLDABLE,
    CalibrationError,
    calibrate,
    comparison,
    prepare_course,
)
from project1_calibration.holdout import SPREAD_PARTS
from project1_calibration.noise import calibration_noise

HOLD_CHOICES = tuple(report.HOLD_NAMES.get(name, name) for name in HOLDABLE)


class CommandError(Exception):
    """A user error: printed as one line, exit status 2."""


def _one_line(error):
    return ' '.join(str(error).split())


def _check_writable(path):
    """CommandError now, rather than after the work, if ``path`` cannot be written."""
    directory = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(directory):
        raise CommandError('cannot write %s: no directory %s' % (path, directory))
    if not os.access(directory, os.W_OK) or (os.path.exists(path)
                                             and not os.access(path, os.W_OK)):
        raise CommandError('cannot write %s: permission denied' % path)


def _unique_names(paths):
    names = [bag_name(path) for path in paths]
    return [path if names.count(name) > 1 else name for path, name in zip(paths, names)]


def read_bags(paths, wheel_topic, pose_topic):
    """Courses of the bags (progress on stderr); CommandError naming a bag that fails."""
    courses = []
    for path, name in zip(paths, _unique_names(paths)):
        try:
            data = read_course_bag(path, wheel_topic=wheel_topic, pose_topic=pose_topic,
                                   progress=ProgressLine('reading %s' % name))
            courses.append(prepare_course(data, name))
        except (CourseBagError, CalibrationError) as error:
            raise CommandError(str(error))
    return courses


def _load_params(path):
    if not path:
        return RobotGeometry(), GroundTruthExtrinsics()
    try:
        return load_params_file(path)
    except ParamsFileError as error:
        raise CommandError(str(error))


def recording_spread(courses, parts, result, nominal, nominal_extrinsics, hold):
    """holdout.RecordingSpread of the calibration's estimates over ``parts`` cuts of each
    bag and the bags alone (progress on stderr; None for 0 parts); one that cannot be made
    is RecordingSpread.not_made with the reason (a bag that cannot be cut, a calibration of
    the rest that finds nothing to estimate or data it cannot evaluate)."""
    if not parts:
        return None
    try:
        return holdout.recording_spread(
            courses, parts, result.estimated,
            progress=ProgressLine('calibrating again for the 1-sigma between recordings'),
            nominal=nominal, nominal_extrinsics=nominal_extrinsics, hold=hold)
    except ValueError as error:  # CutError, CalibrationError, EvaluationError
        return holdout.RecordingSpread.not_made(parts, _one_line(error))


def _write_plots(directory, result, table, noise, params_name):
    """The report's PNGs in ``directory`` (made if need be): the paths written."""
    try:
        os.makedirs(directory, exist_ok=True)
    except OSError as error:
        raise CommandError('cannot create plot directory %s: %s'
                           % (directory, error.strerror or error))
    try:
        return report.write_plots(directory, table, params_name) + \
            report.write_noise_plots(directory, result, noise)
    except OSError as error:
        raise CommandError('cannot write plots in %s: %s' % (directory, error.strerror or error))


def _write_output(path, result, noise=None, spread=None):
    try:
        write_params_file(path, result.geometry, result.extrinsics,
                          comment=report.params_comment(result, noise, spread),
                          noise=report.params_noise(noise))
    except OSError as error:
        raise CommandError('cannot write %s: %s' % (path, error.strerror or error))


def _common_arguments(parser):
    parser.add_argument('--plot', metavar='DIR', help='write PNG plots into DIR')
    parser.add_argument('--wheel-topic', default=WHEEL_TOPIC)
    parser.add_argument('--pose-topic', default=POSE_TOPIC)


def _calibrate_parser():
    parser = argparse.ArgumentParser(
        prog='calibrate',
        description='Calibrate the mecanum robot from one or more course bags and write a '
                    'params file: N from the rad/min field; the ground-truth extrinsics from '
                    'a fit of the odometry to the ground truth over 2 s windows; r and l+w '
                    'from a fit over overlapping 16 s windows (one every 2 s).')
    parser.add_argument('bags', nargs='+', metavar='BAG',
                        help='course bags: ROS 1, or ROS 2 (a rosbag2 directory, a .mcap or '
                             '.db3), in any mix')
    parser.add_argument('--output', '-o', required=True, metavar='PARAMS.yaml',
                        help='params file to write (the odometry launch file loads it)')
    parser.add_argument('--initial', metavar='PARAMS.yaml',
                        help='nominal values (held parameters keep them; default: the '
                             "assignment's r=0.07, l=0.2, w=0.169, N=42, T=5, no marker offset)")
    parser.add_argument('--hold', action='append', default=[], choices=HOLD_CHOICES,
                        help='keep this parameter at its nominal value (repeatable; l+w '
                             'holds wheel_position_x and wheel_position_y)')
    parser.add_argument('--spread-parts', type=int, default=SPREAD_PARTS,
                        metavar='K',
                        help='for the 1-sigma between recordings, cut each bag at standstills '
                             'into K parts and calibrate again without each in turn '
                             '(jackknife; default %d; 0: skip)' % SPREAD_PARTS)
    _common_arguments(parser)
    return parser


def calibrate_main(argv=None):
    parser = _calibrate_parser()
    args = parser.parse_args(argv)
    began = time.monotonic()
    try:
        _check_writable(args.output)
        if args.spread_parts != 0 and args.spread_parts < 2:
            raise CommandError('--spread-parts must be 0 or a whole number of 2 or more, got %d'
                               % args.spread_parts)
        nominal, nominal_extrinsics = _load_params(args.initial)
        courses = read_bags(args.bags, args.wheel_topic, args.pose_topic)
        read_seconds = time.monotonic() - began
        hold = [name for name in HOLDABLE if report.HOLD_NAMES.get(name, name) in args.hold]
        result = calibrate(courses, nominal, nominal_extrinsics, hold=hold)
        spread_began = time.monotonic()
        spread = recording_spread(courses, args.spread_parts, result, nominal,
                                  nominal_extrinsics, hold)
        spread_seconds = time.monotonic() - spread_began
        table = comparison(result, nominal, nominal_extrinsics)
        noise = calibration_noise(result)
        lines = report.calibration_report(result, table, nominal, nominal_extrinsics, spread) \
            + report.noise_report(noise)
        _write_output(args.output, result, noise, spread)
        plots = _write_plots(args.plot, result, table, noise, os.path.basename(args.output)) \
            if args.plot else []
    except CommandError as error:
        parser.exit(2, 'calibrate: error: %s\n' % _one_line(error))
    except CalibrationError as error:
        parser.exit(1, 'calibrate: %s\n' % _one_line(error))
    total = time.monotonic() - began
    print('\n'.join(lines))
    print()
    print('calibrated %d bag(s) in %.2f s (reading %.2f s, trajectory fit %.2f s: %d '
          'iterations, %d residual evaluations; %d calibrations for the 1-sigma between '
          'recordings %.2f s)' % (len(courses), total, read_seconds, result.fit_seconds,
                                  result.fit_iterations, result.fit_evaluations,
                                  spread.calibrations + spread.bags if spread else 0,
                                  spread_seconds))
    print('wrote %s' % args.output)
    for path in plots:
        print('wrote %s' % path)
