"""What the calibrate command reports, as text and figures (no ROS, no argparse).

- ``calibration_report`` and ``noise_report``: the report's lines, from a
  fit.CalibrationResult, its fit.comparison table, a holdout.RecordingSpread and a
  noise.NoiseEstimate; a check that was not made is a line that says why.
- ``params_comment`` and ``params_noise``: the params file's header comment and the noise
  model it gets.
- ``write_plots`` and ``write_noise_plots``: the PNG figures, into an existing directory
  (OSError as it comes).
The user's names of the parameters (``HOLD_NAMES``, ``LISTED_NAMES``) are used throughout,
never the fit's internal name of l + w.
"""

import math
import os

import numpy as np

from project1.core.integration import IntegrationMethod
from project1.evaluation import bag_evaluation
from project1.evaluation.bag_evaluation import METHOD_NAMES, odometry_label
from project1.evaluation.metrics import evaluate, odometry_trajectory
from project1_calibration.fit import CALIBRATED, NOMINAL, REPORT_METHODS, parameter_value
from project1_calibration.noise import (
    DEFAULT_NOISE,
    METHOD,
    amcl_updates,
    ellipse_consistency,
    model_sigmas,
)

# What users read for the fit's internal name of l + w (l and w are split by the nominal
# ratio): the --hold choice, and in the reports and the params file's header.
HOLD_NAMES = {'half_size_sum': 'l+w'}
LISTED_NAMES = {'half_size_sum': 'l+w (wheel_position_x, wheel_position_y)'}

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
NOISE_UNITS = {'along_variance_per_metre': 'm^2/m', 'across_variance_per_metre': 'm^2/m',
               'heading_variance_per_metre': 'rad^2/m', 'heading_variance_per_radian': 'rad^2/rad',
               'position_variance_per_radian': 'm^2/rad'}


def listed(name):
    """The user's name of a parameter in lists (l+w with the fields it sets)."""
    return LISTED_NAMES.get(name, name)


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


def improvement_lines(table):
    """One line per bag and method: the RMSE with the nominal and the calibrated values."""
    lines = []
    for bag, rows in table.items():
        if NOMINAL in rows and CALIBRATED in rows:
            for method in REPORT_METHODS:
                before, after = rows[NOMINAL][method].rmse, rows[CALIBRATED][method].rmse
                if after > 0:
                    lines.append('%s, %s: RMSE %.4f m -> %.4f m (%.1fx smaller)'
                                 % (bag, METHOD_NAMES[method], before, after, before / after))
    return lines


def course_line(course):
    samples = len(course.ground_truth.stamps) if course.ground_truth is not None else 0
    return '  %s: %.1f s, %d wheel messages, %d usable ground-truth samples' % (
        course.name, course.duration, len(course.stamps), samples)


def spread_lines(spread):
    """What the rec. 1-sigma column is (or why it is empty), and the spread's notes."""
    if spread is None:
        return []
    if spread.skipped:
        return ['rec. 1-sigma (between recordings): not computed: %s' % spread.skipped]
    lines = []
    if spread.calibrations:
        jackknife = ('the jackknife over %d calibrations, each without one part of a bag cut '
                     'at standstills into %d' % (spread.calibrations, spread.parts))
        lines.append('rec. 1-sigma (between recordings): ' + (
            'the larger of %s, and the spread of the %d bags calibrated each alone (where two '
            'or more show the parameter)' % (jackknife, spread.bags) if spread.bags else
            jackknife + ' (one bag: no spread between bags)'))
    return lines + ['  ' + note for note in spread.notes]


def calibration_report(result, table, nominal, nominal_extrinsics, spread=None):
    """Lines of the calibration: the bags, input notes, the estimates table, what was held,
    the motion, the 1-sigma between recordings, warnings, the errors against the ground
    truth (``table``: fit.comparison)."""
    lines = ['bags:'] + [course_line(course) for course in result.courses]
    notes = ['  %s: %s' % (course.name, note) for course in result.courses
             for note in course.notes]
    if notes:
        lines += ['', 'input notes:'] + notes
    lines += ['', 'estimates:'] + parameter_table(result, nominal, nominal_extrinsics, spread)
    held = [(key, estimate.source) for key, estimate in result.estimates.items()
            if estimate.held]
    if held:
        lines += ['', 'held at nominal (or --initial) values:']
        lines += ['  %s: %s' % (listed(key), source) for key, source in held]
    lines += ['', 'motion in the fit: %.2f m travelled, %.2f rad turned; fit 1-sigma: from the '
              "fit's Jacobian, scaled for residuals correlated over %.0f ground-truth samples"
              % (result.distance, result.rotation, result.correlation_time)]
    lines += spread_lines(spread)
    if result.warnings:
        lines += ['', 'warnings:'] + ['  ' + warning for warning in result.warnings]
    if table:
        lines += ['', 'errors against the ground truth (OptiTrack marker position; nominal = '
                  'nominal parameters without marker extrinsics):']
        lines += error_table(table)
        lines += [''] + improvement_lines(table)
    return lines


def noise_report(estimate):
    """Lines of the noise model (a noise.NoiseEstimate, None without ground truth): its
    terms, each bag's, the held-out checks or why each was not made."""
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
    for parts in sorted(set(estimate.holdout) | set(estimate.skipped)):
        if parts in estimate.skipped:
            lines += ['', 'held out: each bag cut at standstills into %d: not checked: %s'
                      % (parts, estimate.skipped[parts])]
            continue
        lines += ['', 'held out: each bag cut at standstills into %d, each part checked with the '
                  'model of all the others (%d amcl updates):' % (parts,
                                                                 estimate.holdout_updates[parts]),
                  '%-40s %23s %12s %12s' % ('noise figures', 'normalised RMS a/c/h',
                                            'in 95% ell.', 'sigma/error')]
        for check in estimate.holdout[parts]:
            lines.append('%-40s %23s %11.1f%% %12.2f' % (
                check.label, '%.2f / %.2f / %.2f' % check.normalised_rms, 100 * check.inside,
                check.sigma_ratio))
    return lines


def params_noise(estimate):
    """The OdometryNoise the params file gets: the estimate's, DEFAULT_NOISE without one."""
    return DEFAULT_NOISE if estimate is None else estimate.fit.noise


def params_comment(result, estimate=None, spread=None):
    """The params file's header comment: the command and bags, what was estimated (with the
    1-sigma between recordings) and held, where the noise model came from."""
    estimated = ', '.join(listed(name) for name in result.estimated)
    sigmas = '' if spread is None or not spread.sigmas else \
        '\n1-sigma between recordings: %s' % ', '.join(
            '%s %.3g' % (listed(name), sigma) for name, sigma in spread.sigmas.items())
    held = ', '.join(listed(name) for name, e in result.estimates.items() if e.held)
    return ('robot parameters calibrated by: rosrun project1_calibration calibrate %s\n'
            'estimated: %s%s\nheld: %s\nodometry_noise: %s; amcl: its omni-corrected alphas '
            'at update_min_d 0.2 m, update_min_a pi/6' % (
                ' '.join(c.name for c in result.courses), estimated, sigmas, held,
                'the default model (no ground truth)' if estimate is None else
                'estimated from the ground truth' + (
                    '' if not estimate.fit.held else ' (held at the default: %s)'
                    % ', '.join(sorted(estimate.fit.held)))))


def write_plots(directory, table, params_name):
    """Trajectory and error PNGs per bag (RK) in ``directory``, named as project1's evaluate
    command names them, the calibrated odometry labelled with ``params_name``: the paths
    written."""
    written = []
    names = {NOMINAL: NOMINAL, CALIBRATED: '%s (%s)' % (CALIBRATED, params_name)}
    for bag, rows in table.items():
        chosen = {odometry_label(names[label], IntegrationMethod.RK):
                  evaluations[IntegrationMethod.RK] for label, evaluations in rows.items()}
        written += bag_evaluation.write_plots(bag_evaluation.output_paths(directory, bag),
                                              chosen, bag)
    return written


def write_noise_plots(directory, result, estimate, every=10.0):
    """``BAG_noise.png`` in ``directory`` per bag with ground truth: the noise model's
    normalised errors and the odometry with its 95 % ellipses every ``every`` s; the paths
    written (none without an estimate)."""
    if estimate is None:
        return []
    from project1.evaluation.plotting import plot_noise_consistency  # matplotlib: when plotting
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
        written.append(plot_noise_consistency(
            os.path.join(directory, '%s_noise.png' % name), course.name, updates.stamps,
            normalised, check.times, evaluation.truth_x, evaluation.truth_y,
            evaluation.path_x, evaluation.path_y, check.covariances[marks], centres))
    return written
