#!/usr/bin/env python3
"""Held-out check of the batch calibrator on recorded bags.

Each bag is cut into --parts pieces at moments the robot stands still (the odometry does
not move); for every piece, the calibration is fitted on all the rest (the other pieces
of its bag as separate recordings, and the other bags) and the piece is evaluated with it
(RK, aligned on its own first ground-truth pose). This is the closest the shipped bags
come to a recording the calibration has not seen.

    scripts/with_ros.sh /usr/bin/python3 bench/calibration_holdout.py [--parts 2 3] [--bags ...]
"""

import argparse
import pathlib
import sys
import numpy as np

from project1.bag_io import POSE_TOPIC, WHEEL_TOPIC
from project1.integration import IntegrationMethod
from project1_calibration.batch import calibrate, course_evaluations, course_piece
from project1_calibration.cli import read_bags
from project1_calibration.noise import rest_cuts

REPO_ROOT = pathlib.Path(__file__).resolve().parent.parent
DEFAULT_BAGS = [REPO_ROOT.parent / 'shared' / 'bags' / name for name in ('bag1.bag', 'bag2.bag')]


def holdout(courses, parts):
    """[(piece name, RMSE m, calibrated geometry)] of every piece evaluated with the
    calibration of the rest (progress on stderr)."""
    pieces = []
    for course in courses:
        cuts = rest_cuts(course, parts)
        pieces.append([course_piece(course, a, b, name='%s part %d/%d'
                                    % (course.name, k + 1, parts))
                       for k, (a, b) in enumerate(zip(cuts[:-1], cuts[1:]))])
    results = []
    for k, bag_pieces in enumerate(pieces):
        for j, test in enumerate(bag_pieces):
            print('calibration_holdout: %s' % test.name, file=sys.stderr, flush=True)
            train = [p for other, others in enumerate(pieces) if other != k for p in others]
            before, after = bag_pieces[:j], bag_pieces[j + 1:]
            base = courses[k]
            for run in (before, after):
                if run:
                    train.append(course_piece(base, run[0].stamps[0], run[-1].stamps[-1],
                                              name=base.name + ' rest'))
            result = calibrate(train)
            evaluation = course_evaluations(test, result.geometry, result.extrinsics,
                                            (IntegrationMethod.RK,))[IntegrationMethod.RK]
            results.append((test.name, evaluation.rmse, result.geometry))
    return results


def jackknife_sigma(values):
    """The jackknife standard error of an estimate from its leave-one-out values: how far
    the estimate moves when one part of the data is replaced by another, not how well the
    fit's residuals pin it down."""
    values = np.asarray(values, dtype=float)
    n = len(values)
    return float(np.sqrt((n - 1) / n * np.sum((values - values.mean()) ** 2)))


def report_lines(courses, parts_list=(2, 3)):
    lines = []
    for parts in parts_list:
        lines.append('held-out parts: each bag cut into %d at standstills' % parts)
        results = holdout(courses, parts)
        for name, rmse, geometry in results:
            lines.append('  %-28s RMSE %.4f m (calibrated on the rest: r %.5f m, l+w %.4f m)'
                         % (name, rmse, geometry.wheel_radius, geometry.half_size_sum))
        rmse = np.array([result[1] for result in results])
        lines.append('  mean RMSE %.4f m, RMS %.4f m, max %.4f m over %d parts'
                     % (rmse.mean(), np.sqrt(np.mean(rmse ** 2)), rmse.max(), len(rmse)))
        lines.append('  1-sigma between recordings (jackknife over the %d leave-one-part-out '
                     'calibrations): r %.6f m, l+w %.5f m' % (
                         len(results), jackknife_sigma([g.wheel_radius for _, _, g in results]),
                         jackknife_sigma([g.half_size_sum for _, _, g in results])))
    return lines


def read_courses(bags=DEFAULT_BAGS):
    missing = [str(b) for b in bags if not pathlib.Path(b).exists()]
    if missing:
        raise FileNotFoundError('bag(s) not found: %s (the course bags live in ../shared/bags)'
                                % ', '.join(missing))
    return read_bags([str(b) for b in bags], WHEEL_TOPIC, POSE_TOPIC)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--bags', nargs='+', default=[str(b) for b in DEFAULT_BAGS])
    parser.add_argument('--parts', nargs='+', type=int, default=[2, 3])
    args = parser.parse_args(argv)
    try:
        print('\n'.join(report_lines(read_courses(args.bags), args.parts)))
    except (FileNotFoundError, ValueError) as error:
        sys.exit('calibration_holdout: %s' % error)


if __name__ == '__main__':
    main()
