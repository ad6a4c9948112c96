"""The offline command (no master) ``calibrate``.

    rosrun project1_calibration calibrate BAG [BAG ...] --output params.yaml [--plot DIR]

It reads course bags with project1.bags.course (progress on stderr), fits the parameters
(batch.calibrate), reports the errors against the ground truth through project1.evaluation.metrics
and writes the parameters in the params-file format the odometry node loads. A params file
is checked on another bag with ``rosrun project1 evaluate BAG --params params.yaml``
(project1.evaluation.bag_evaluation), which evaluates the odometry node's own core.
"""

import argparse
import math
import os
import time

import numpy as np

from project1.core.interface import POSE_TOPIC, WHEEL_TOPIC
from project1.evaluation import bag_evaluation
from project1.bags.course import read_course_bag
from project1.bags.records import CourseBagError
from project1.evaluation.bag_evaluation import METHOD_NAMES, odometry_label
from project1.core.frames import GroundTruthExtrinsics
from project1.core.integration import IntegrationMethod
from project1.core.kinematics import RobotGeometry
from project1.core.params_file import ParamsFileError, load_params_file, write_params_file
from project1.tools.progress import ProgressLine
from project1.bags.access import bag_name

from project1.core.config import DEFAULT_POSE_COVARIANCE
from project1.core.odometry_noise import AMCL_DEFAULT_ALPHAS

from project1_calibration.fit import (CALIBRATED, HOLDABLE, NOMINAL, REPORT_METHODS,
                    CalibrationError, calibrate, comparison, parameter_value,
                    prepare_course)
from project1_calibration import holdout
from project1_calibration.holdout import SPREAD_PARTS
from project1_calibration.noise import DEFAULT_NOISE, estimate_noise

# What users read for the fit's internal name of l + w (l and w are split by the nominal
# ratio): the --hold choice, and in the reports and the params file's header.
HOLD_NAMES = {'half_size_sum': 'l+w'}
LISTED_NAMES = {'half_size_sum': 'l+w (wheel_position_x, wheel_position_y)'}
HOLD_CHOICES = tuple(HOLD_NAMES.get(name, name) for name in HOLDABLE)


def _listed(name):
    return LISTED_NAMES.get(name, name)

# (estimate key, row label, unit, digits) in report order; l and w are derived from l+w.
REPORT_ROWS = (
    ('encoder_cpr', 'N  encoder_cpr', '', 4),
    ('wheel_radius', 'r  wheel_radius', 'm', 6),
    ('half_size_sum', 'l+w', 'm', 5),
    ('wheel_position_x', 'l  wheel_position_x', 'm', 5),
    ('wheel_position_y', 'w  wheel_position_y', 'm', 5),
    ('gear_ratio', 'T  gear_ratio', '', 3),
    ('marker_x', 'ground_truth/marker_x', 'm', 4),
    ('marker_y', 'ground_truth/marker_y', 'm', 4),
    ('yaw_offset', 'ground_truth/yaw_offset', 'rad', 4),
    ('time_offset', 'ground_truth/time_offset', 's', 4),
)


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


def _format_value(value, digits):
    return '%.*f' % (digits, value)


def parameter_table(result, nominal, nominal_extrinsics, spread=None):
    """Lines of the estimates table: nominal, estimate, the fit's 1-sigma, the 1-sigma
    between recordings (holdout.RecordingSpread), where it came from."""
    geometry = result.geometry
    estimates = dict(result.estimates)
    between = dict(spread.sigmas) if spread is not None else {}
    share = nominal.length_share
    size = estimates['half_size_sum']
    split = 'l+w split by the nominal ratio l/(l+w) = %.4f' % share
    for key, part in (('wheel_position_x', share), ('wheel_position_y', 1.0 - share)):
        estimates[key] = type(size)(getattr(geometry, key), part * size.sigma,
                                    size.source if size.held else split, size.held)
        if 'half_size_sum' in between:
            between[key] = part * between['half_size_sum']
    row = '%-30s %12s %12s %10s %12s  %s'
    lines = [row % ('parameter', 'nominal', 'estimate', 'fit 1-sigma', 'rec. 1-sigma', 'from')]
    for key, label, unit, digits in REPORT_ROWS:
        estimate = estimates[key]
        name = '%s (%s)' % (label, unit) if unit else label
        sigma = '-' if estimate.held else _format_value(estimate.sigma, digits)
        recordings = '-' if estimate.held or key not in between else \
            _format_value(between[key], digits)
        lines.append(row % (
            name, _format_value(parameter_value(nominal, nominal_extrinsics, key), digits),
            _format_value(estimate.value, digits), sigma, recordings, estimate.source))
    return lines


def recording_spread(courses, parts, result, nominal, nominal_extrinsics, hold):
    """holdout.RecordingSpread of the calibration's estimates over ``parts`` cuts of each
    bag and the bags alone (None for 0 parts); a bag that cannot be cut gives a note."""
    if not parts:
        return None
    try:
        return holdout.recording_spread(
            courses, parts, result.estimated,
            progress=ProgressLine('calibrating again for the 1-sigma between recordings'),
            nominal=nominal, nominal_extrinsics=nominal_extrinsics, hold=hold)
    except (ValueError, CalibrationError) as error:
        return holdout.RecordingSpread(parts, 0, 0, {}, {}, {}, [
            'no 1-sigma between recordings: %s' % _one_line(error)])


def error_table(table):
    """Lines of the per-bag error figures: {bag: {params label: {method: Evaluation}}}."""
    bag_width = max([14] + [len(bag) for bag in table])
    label_width = max([11] + [len(label) for rows in table.values() for label in rows])
    row = '%%-%ds %%-%ds %%-6s' % (bag_width, label_width)
    lines = [row % ('bag', 'parameters', 'method') + ' %9s %9s %9s %9s %13s %9s' % (
        'RMSE (m)', 'mean (m)', 'max (m)', 'final (m)', 'heading (deg)', 'final/m')]
    for bag, rows in table.items():
        for label, evaluations in rows.items():
            for method, evaluation in evaluations.items():
                lines.append(row % (bag, label, METHOD_NAMES[method]) +
                             ' %9.4f %9.4f %9.4f %9.4f %13.2f %8.2f%%' % (
                                 evaluation.rmse, evaluation.mean, evaluation.max,
                                 evaluation.final, math.degrees(evaluation.heading_rmse),
                                 100.0 * evaluation.final_per_metre))
    return lines


def _improvement_lines(table):
    lines = []
    for bag, rows in table.items():
        if NOMINAL in rows and CALIBRATED in rows:
            for method in REPORT_METHODS:
                before, after = rows[NOMINAL][method].rmse, rows[CALIBRATED][method].rmse
                if after > 0:
                    lines.append('%s, %s: RMSE %.4f m -> %.4f m (%.1fx smaller)'
                                 % (bag, METHOD_NAMES[method], before, after, before / after))
    return lines


def write_plots(directory, table, params_name):
    """Trajectory and error PNGs per bag (RK), named as project1's evaluate command names
    them, the calibrated odometry labelled with ``params_name``: the paths written."""
    try:
        os.makedirs(directory, exist_ok=True)
    except OSError as error:
        raise CommandError('cannot create plot directory %s: %s'
                           % (directory, error.strerror or error))
    written = []
    names = {NOMINAL: NOMINAL, CALIBRATED: '%s (%s)' % (CALIBRATED, params_name)}
    for bag, rows in table.items():
        chosen = {odometry_label(names[label], IntegrationMethod.RK):
                  evaluations[IntegrationMethod.RK] for label, evaluations in rows.items()}
        try:
            written += bag_evaluation.write_plots(bag_evaluation.output_paths(directory, bag),
                                                chosen, bag)
        except OSError as error:
            raise CommandError('cannot write plots in %s: %s'
                               % (directory, error.strerror or error))
    return written


def _course_line(course):
    samples = len(course.ground_truth.stamps) if course.ground_truth is not None else 0
    return '  %s: %.1f s, %d wheel messages, %d usable ground-truth samples' % (
        course.name, course.duration, len(course.stamps), samples)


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
        hold = [name for name in HOLDABLE if HOLD_NAMES.get(name, name) in args.hold]
        result = calibrate(courses, nominal, nominal_extrinsics, hold=hold)
        spread_began = time.monotonic()
        spread = recording_spread(courses, args.spread_parts, result, nominal,
                                  nominal_extrinsics, hold)
        spread_seconds = time.monotonic() - spread_began
        table = comparison(result, nominal, nominal_extrinsics)
        noise = odometry_noise(result)
        report = calibration_report(result, table, nominal, nominal_extrinsics, spread) + \
            noise_report(noise)
        _write_output(args.output, result, noise, spread)
        plots = write_plots(args.plot, table, os.path.basename(args.output)) \
            + write_noise_plots(args.plot, result, noise) if args.plot else []
    except CommandError as error:
        parser.exit(2, 'calibrate: error: %s\n' % _one_line(error))
    except CalibrationError as error:
        parser.exit(1, 'calibrate: %s\n' % _one_line(error))
    total = time.monotonic() - began
    print('\n'.join(report))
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


def calibration_report(result, table, nominal, nominal_extrinsics, spread=None):
    lines = ['bags:'] + [_course_line(course) for course in result.courses]
    notes = ['  %s: %s' % (course.name, note) for course in result.courses
             for note in course.notes]
    if notes:
        lines += ['', 'input notes:'] + notes
    lines += ['', 'estimates:'] + parameter_table(result, nominal, nominal_extrinsics, spread)
    held = [(key, estimate.source) for key, estimate in result.estimates.items()
            if estimate.held]
    if held:
        lines += ['', 'held at nominal (or --initial) values:']
        lines += ['  %s: %s' % (_listed(key), source) for key, source in held]
    lines += ['', 'motion in the fit: %.2f m travelled, %.2f rad turned; fit 1-sigma: from the '
              "fit's Jacobian, scaled for residuals correlated over %.0f ground-truth samples"
              % (result.distance, result.rotation, result.correlation_time)]
    if spread is not None and spread.calibrations:
        jackknife = ('the jackknife over %d calibrations, each without one part of a bag cut '
                     'at standstills into %d' % (spread.calibrations, spread.parts))
        lines.append('rec. 1-sigma (between recordings): ' + (
            'the larger of %s, and the spread of the %d bags calibrated each alone (where two '
            'or more show the parameter)' % (jackknife, spread.bags) if spread.bags else
            jackknife + ' (one bag: no spread between bags)'))
    if spread is not None:
        lines += ['  ' + note for note in spread.notes]
    if result.warnings:
        lines += ['', 'warnings:'] + ['  ' + warning for warning in result.warnings]
    if table:
        lines += ['', 'errors against the ground truth (OptiTrack marker position; nominal = '
                  'nominal parameters without marker extrinsics):']
        lines += error_table(table)
        lines += [''] + _improvement_lines(table)
    return lines


# What the noise model is checked against, side by side with it.
ALTERNATIVES = (("amcl's default alphas (0.2)", AMCL_DEFAULT_ALPHAS, None),
                ('fixed diagonal (1e-3 m^2, 1e-2 rad^2)', None, DEFAULT_POSE_COVARIANCE))
NOISE_UNITS = {'along_variance_per_metre': 'm^2/m', 'across_variance_per_metre': 'm^2/m',
               'heading_variance_per_metre': 'rad^2/m', 'heading_variance_per_radian': 'rad^2/rad',
               'position_variance_per_radian': 'm^2/rad'}


def odometry_noise(result):
    """The NoiseEstimate of the calibrated odometry, or None without ground truth."""
    if not any(course.ground_truth is not None for course in result.courses):
        return None
    return estimate_noise(result.courses, result.geometry, result.extrinsics, ALTERNATIVES)


def noise_report(estimate):
    """Lines of the noise model: its terms, each bag's, the held-out checks."""
    if estimate is None:
        return ['', 'odometry noise: no ground truth; the params file gets the default model '
                '(%s)' % ', '.join('%s %.3g' % item for item in DEFAULT_NOISE.as_dict().items())]
    fit = estimate.fit
    bags = list(estimate.per_bag)
    lines = ['', 'odometry noise (variance growth; errors at amcl updates of 0.2 m or pi/6 '
             'rad, %d updates, the ground truth\'s own noise taken out):' % fit.updates]
    lines.append('%-30s %-9s %11s %11s  %s' % ('term', 'unit', 'estimate', '1-sigma',
                                               '  '.join('%11s' % b for b in bags)))
    for term, value in fit.noise.as_dict().items():
        spread = estimate.spread.get(term)
        alone = ['%11s' % ('held' if term in estimate.per_bag[b].held
                           else '%.3g' % getattr(estimate.per_bag[b].noise, term)) for b in bags]
        lines.append('%-30s %-9s %11.3g %11s  %s%s' % (
            term, NOISE_UNITS[term], value, '-' if spread is None else '%.2g' % spread,
            '  '.join(alone), ('  held: ' + fit.held[term]) if term in fit.held else ''))
    lines.append('(1-sigma: the spread of the bags\' own estimates, where two or more show '
                 'the term)')
    alphas = fit.noise.amcl_alphas()
    lines.append('amcl (omni-corrected): ' + ', '.join('%s %.3g' % (key, alphas[key])
                                                       for key in sorted(alphas)
                                                       if key.startswith('odom_alpha')))
    for parts, checks in estimate.holdout.items():
        lines += ['', 'held out: each bag cut at standstills into %d, each part checked with the '
                  'model of all the others (%d amcl updates):' % (parts,
                                                                 estimate.holdout_updates[parts]),
                  '%-40s %23s %12s %12s' % ('noise figures', 'normalised RMS a/c/h',
                                            'in 95% ell.', 'sigma/error')]
        for check in checks:
            lines.append('%-40s %23s %11.1f%% %12.2f' % (
                check.label, '%.2f / %.2f / %.2f' % check.normalised_rms, 100 * check.inside,
                check.sigma_ratio))
    lines += ['  ' + note for note in estimate.notes]
    return lines


def write_noise_plots(directory, result, estimate, every=10.0):
    """``BAG_noise.png`` per bag with ground truth: the noise model's normalised errors and
    the odometry with its 95 % ellipses every ``every`` s; the paths written."""
    if estimate is None:
        return []
    from project1.evaluation.plotting import plot_noise_consistency
    from project1.evaluation.metrics import evaluate, odometry_trajectory
    from project1_calibration.noise import METHOD, amcl_updates, ellipse_consistency, model_sigmas
    written = []
    for course in result.courses:
        if course.ground_truth is None:
            continue
        model = estimate.fit.noise
        truth_noise = estimate.truth[course.name]
        updates = amcl_updates(course, result.geometry, result.extrinsics, truth_noise)
        sigmas = model_sigmas(model, updates)
        normalised = [error / (sigma ** 2 + truth) ** 0.5 for error, sigma, truth in zip(
            (updates.along, updates.across, updates.heading), sigmas,
            (updates.truth_position, updates.truth_across, updates.truth_heading))]
        check = ellipse_consistency(course, result.geometry, result.extrinsics, model,
                                    truth=truth_noise)
        evaluation = evaluate(odometry_trajectory(course.stamps, course.ticks, result.geometry,
                                                  METHOD), course.ground_truth,
                              result.extrinsics)
        marks = np.unique(np.searchsorted(check.times, np.arange(check.times[0],
                                                                 check.times[-1], every)))
        centres = np.stack([evaluation.truth_x + evaluation.error_x,
                            evaluation.truth_y + evaluation.error_y], axis=1)[marks]
        name = os.path.splitext(os.path.basename(course.name))[0]
        try:
            written.append(plot_noise_consistency(
                os.path.join(directory, '%s_noise.png' % name), course.name, updates.stamps,
                normalised, check.times, evaluation.truth_x, evaluation.truth_y,
                evaluation.path_x, evaluation.path_y, check.covariances[marks], centres))
        except OSError as error:
            raise CommandError('cannot write plots in %s: %s'
                               % (directory, error.strerror or error))
    return written


def _write_output(path, result, noise=None, spread=None):
    estimated = ', '.join(_listed(name) for name in result.estimated)
    sigmas = '' if spread is None or not spread.sigmas else \
        '\n1-sigma between recordings: %s' % ', '.join(
            '%s %.3g' % (_listed(name), sigma) for name, sigma in spread.sigmas.items())
    held = ', '.join(_listed(name) for name, e in result.estimates.items() if e.held)
    model = DEFAULT_NOISE if noise is None else noise.fit.noise
    try:
        write_params_file(path, result.geometry, result.extrinsics, comment=(
            'robot parameters calibrated by: rosrun project1_calibration calibrate %s\n'
            'estimated: %s%s\nheld: %s\nodometry_noise: %s; amcl: its omni-corrected alphas '
            'at update_min_d 0.2 m, update_min_a pi/6' % (
                ' '.join(c.name for c in result.courses), estimated, sigmas, held,
                'the default model (no ground truth)' if noise is None else
                'estimated from the ground truth' + (
                    '' if not noise.fit.held else ' (held at the default: %s)'
                    % ', '.join(sorted(noise.fit.held))))), noise=model)
    except OSError as error:
        raise CommandError('cannot write %s: %s' % (path, error.strerror or error))
