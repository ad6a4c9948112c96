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
import math
import pathlib
import sys

import numpy as np

from project1.core.integration import IntegrationMethod
from project1.core.interface import POSE_TOPIC, WHEEL_TOPIC
from project1.tools.progress import ProgressLine
from project1_calibration.fit import course_evaluations
from project1_calibration.holdout import recording_spread
from project1_calibration.tools.calibrate import read_bags

REPO_ROOT = pathlib.Path(__file__).resolve().parent.parent
DEFAULT_BAGS = [REPO_ROOT.parent / 'shared' / 'bags' / name for name in ('bag1.bag', 'bag2.bag')]


def report_lines(courses, parts_list=(2, 3)):
    lines = []
    for parts in parts_list:
        lines.append('held-out parts: each bag cut into %d at standstills' % parts)
        spread = recording_spread(courses, parts, ('wheel_radius', 'half_size_sum'),
                                  progress=ProgressLine('calibration_holdout: calibrating '
                                                        'without one part of %d' % parts))
        held_out = spread.held_out
        rmse = []
        for h in held_out:
            evaluation = course_evaluations(h.piece, h.result.geometry, h.result.extrinsics,
                                            (IntegrationMethod.RK,))[IntegrationMethod.RK]
            rmse.append(evaluation.rmse)
            lines.append('  %-28s RMSE %.4f m (calibrated on the rest: r %.5f m, l+w %.4f m)'
                         % (h.piece.name, evaluation.rmse, h.result.geometry.wheel_radius,
                            h.result.geometry.half_size_sum))
        rmse = np.array(rmse)
        lines.append('  mean RMSE %.4f m, RMS %.4f m, max %.4f m over %d parts'
                     % (rmse.mean(), np.sqrt(np.mean(rmse ** 2)), rmse.max(), len(rmse)))
        lines.append('  1-sigma between recordings: jackknife over the %d leave-one-part-out '
                     'calibrations r %.6f m, l+w %.5f m; spread of the bags alone r %.6f m, '
                     'l+w %.5f m' % (spread.calibrations,
                                     spread.part_sigmas.get('wheel_radius', math.nan),
                                     spread.part_sigmas.get('half_size_sum', math.nan),
                                     spread.bag_sigmas.get('wheel_radius', math.nan),
                                     spread.bag_sigmas.get('half_size_sum', math.nan)))
        lines += ['  ' + note for note in spread.notes]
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
