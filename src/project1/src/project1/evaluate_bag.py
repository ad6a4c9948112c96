"""``evaluate``: one bag's odometry against its ground truth, as a table, PNGs and TUM files.

    rosrun project1 evaluate OUT.bag                   # /odom of odometry_from_bag or a recording
    rosrun project1 evaluate IN.bag --params P.yaml    # odometry computed on the fly

The odometry is the bag's /odom when it has one (and --recompute is not given); otherwise
it is computed from /wheel_states with WheelOdometry (the node's core, as odometry_from_bag
runs it) with the params file's geometry and --method. The errors are project1.evaluation's
(the same as the calibration's): odom aligned to the world on the first ground-truth pose through the
params file's ground-truth extrinsics, the OptiTrack marker pose predicted and compared at
each ground-truth sample; relative errors over pairs of samples 1 s and 1 m apart.

Written beside each other (--output-dir, default the current directory), named after the
bag: STEM_trajectory.png, STEM_errors.png, and the compared poses in TUM format,
STEM_groundtruth.tum and STEM_odometry.tum (planar: z = 0, roll = pitch = 0), so that
``evo_ape tum STEM_groundtruth.tum STEM_odometry.tum`` reproduces the table's ATE.
"""

import argparse
import math
import os
from dataclasses import dataclass

import numpy as np
from nav_msgs.msg import Odometry
from geometry_msgs.msg import PoseStamped

from .bag_io import POSE_TOPIC, POSE_TYPE, WHEEL_TOPIC, WHEEL_TYPE, \
    PoseCollector, check_topic
from .evaluation import (EvaluationError, Trajectory, evaluate, ground_truth_samples,
                         increasing_stamps, marker_poses, relative_error, write_tum)
from .frames import yaw_from_quaternion
from .offline import ODOM_TOPIC, OfflineSummary, add_odometry_arguments, decode_message, \
    no_progress, odometry_for, odometry_from_arguments, wheel_updates
from .pipeline import OdometryPipeline, seconds
from .progress import ProgressLine
from .rawbag import read_bag

ODOM_TYPE = 'nav_msgs/Odometry'
RELATIVE_SECONDS = 1.0
RELATIVE_METRES = 1.0


@dataclass
class BagEvaluation:
    """What ``evaluate_bag`` found: the Evaluation and where its odometry came from."""

    evaluation: object        # evaluation.Evaluation
    per_second: object        # evaluation.RelativeError over RELATIVE_SECONDS
    per_metre: object         # evaluation.RelativeError over RELATIVE_METRES
    source: str               # e.g. '/odom of the bag (2871 poses)'
    ground_truth_messages: int
    frame_id: str


def _bag_trajectory(path, messages, topic):
    """Trajectory of the bag's nav_msgs/Odometry messages (stamps strictly increasing)."""
    rows = []
    for message in messages:
        if message.connection.topic == topic:
            msg = decode_message(path, message, Odometry, topic)
            p, q = msg.pose.pose.position, msg.pose.pose.orientation
            rows.append((msg.header.stamp.to_sec(), p.x, p.y,
                         float(yaw_from_quaternion(q.x, q.y, q.z, q.w))))
    rows = np.asarray(rows, dtype=float).reshape(-1, 4)
    rows = rows[increasing_stamps(rows[:, 0])]  # a set_pose output may repeat a stamp
    if not np.all(np.isfinite(rows)):
        raise EvaluationError('%s: %s contains NaN or infinity' % (path, topic))
    return Trajectory(rows[:, 0], rows[:, 1], rows[:, 2], np.unwrap(rows[:, 3]))


def _computed_trajectory(path, messages, odometry, wheel_topic, progress=None):
    rows = [(seconds(output.stamp), output.x, output.y, output.theta) for output in
            wheel_updates(path, messages, OdometryPipeline(odometry), wheel_topic,
                          OfflineSummary(), progress)]
    rows = np.asarray(rows, dtype=float).reshape(-1, 4)
    rows = rows[increasing_stamps(rows[:, 0])]
    return Trajectory(rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3])


def evaluate_bag(path, odometry=None, extrinsics=None, recompute=False, odom_topic=ODOM_TOPIC,
                 wheel_topic=WHEEL_TOPIC, pose_topic=POSE_TOPIC, progress=no_progress):
    """BagEvaluation of a bag: its ``odom_topic`` if it has one and not ``recompute``, else
    ``odometry`` (a WheelOdometry; nominal if None) run over its wheel messages.
    ``progress`` as for offline.odometry_from_bag."""
    connections, messages = read_bag(path, progress('reading %s' % path))
    types = {connection.topic: connection.datatype for connection in connections}
    check_topic(path, types, pose_topic, POSE_TYPE, required=True)
    if not recompute and check_topic(path, types, odom_topic, ODOM_TYPE, required=False):
        trajectory = _bag_trajectory(path, messages, odom_topic)
        source = '%s of the bag (%d poses)' % (odom_topic, len(trajectory.stamps))
    else:
        if odometry is None:
            odometry, _ = odometry_for()
        check_topic(path, types, wheel_topic, WHEEL_TYPE, required=True)
        trajectory = _computed_trajectory(path, messages, odometry, wheel_topic,
                                          progress('odometry %s' % path))
        source = '%s integrated (%s, r=%.6f l=%.5f w=%.5f N=%.4f T=%.3f; %d poses)' % (
            wheel_topic, odometry.method.name, *odometry.geometry.as_dict().values(),
            len(trajectory.stamps))
    poses = PoseCollector()
    for message in messages:
        if message.connection.topic == pose_topic:
            poses.add(decode_message(path, message, PoseStamped, pose_topic))
    if not poses.rows:
        raise EvaluationError('%s: no usable %s message: nothing to evaluate against'
                              % (path, pose_topic))
    ground_truth = ground_truth_samples(poses.series())
    evaluation = evaluate(trajectory, ground_truth, extrinsics)
    return BagEvaluation(evaluation, relative_error(evaluation, RELATIVE_SECONDS, 's'),
                         relative_error(evaluation, RELATIVE_METRES, 'm'), source,
                         len(poses.rows) + poses.non_finite, ground_truth.frame_id)


def report_lines(result, extrinsics):
    """The table: absolute and relative errors of a BagEvaluation."""
    e = result.evaluation
    excluded = ', '.join('%d %s' % (n, why) for why, n in e.excluded.items())
    lines = [
        'odometry: %s' % result.source,
        'ground truth: %d messages, %d samples compared%s; alignment on the first %d'
        % (result.ground_truth_messages, e.samples,
           ' (left out: %s)' % excluded if excluded else '', e.anchor_samples),
        'extrinsics: marker (%.4f, %.4f) m in base_link, yaw offset %.4f rad, '
        'time offset %.4f s' % (extrinsics.marker_x, extrinsics.marker_y,
                                extrinsics.yaw_offset, extrinsics.time_offset),
        '',
        '%-44s %12s' % ('error of the OptiTrack marker pose', 'value'),
    ]
    rows = [
        ('ATE position RMSE (m)', '%.4f' % e.rmse),
        ('ATE position mean (m)', '%.4f' % e.mean),
        ('ATE position median (m)', '%.4f' % e.median),
        ('ATE position max (m)', '%.4f' % e.max),
        ('ATE position final (m)', '%.4f' % e.final),
        ('heading RMSE (deg)', '%.3f' % math.degrees(e.heading_rmse)),
        ('distance travelled (m)', '%.3f' % e.distance),
        ('final error per metre travelled (%)', '%.2f' % (100.0 * e.final_per_metre)),
    ]
    for relative in (result.per_metre, result.per_second):
        label = 'relative error over %g %s' % (relative.delta, relative.unit)
        rows += [('%s: RMSE (m)' % label, '%.4f' % relative.rmse),
                 ('%s: mean (m)' % label, '%.4f' % relative.mean),
                 ('%s: heading RMSE (deg)' % label,
                  '%.3f' % math.degrees(relative.rotation_rmse)),
                 ('%s: pairs' % label, '%d' % relative.pairs)]
    return lines + ['%-44s %12s' % row for row in rows]


def output_paths(directory, bag_path):
    stem = os.path.join(directory, os.path.splitext(os.path.basename(bag_path))[0])
    return {'trajectory': stem + '_trajectory.png', 'errors': stem + '_errors.png',
            'groundtruth': stem + '_groundtruth.tum', 'odometry': stem + '_odometry.tum'}


def write_tum_files(paths, evaluation):
    """The compared poses: measured and predicted marker poses at the samples."""
    truth, predicted = marker_poses(evaluation)
    write_tum(paths['groundtruth'], evaluation.times, *truth)
    write_tum(paths['odometry'], evaluation.times, *predicted)
    return [paths['groundtruth'], paths['odometry']]


def write_plots(paths, evaluations, name, frame_id='world', what='odometry'):
    """Trajectory and error PNGs (``output_paths``) of {label: Evaluation} for the bag called
    ``name``; the titles call the odometry ``what``."""
    from .plotting import plot_errors, plot_trajectories  # matplotlib: only when plotting
    return [plot_trajectories(paths['trajectory'], evaluations,
                              '%s: %s over ground truth' % (name, what), frame_id),
            plot_errors(paths['errors'], evaluations,
                        '%s: %s error against ground truth' % (name, what))]


def _parser():
    parser = argparse.ArgumentParser(
        prog='evaluate',
        description='Errors of a bag\'s odometry against its ground truth (/robot/pose): '
                    'ATE, heading, relative errors per metre and per second; PNG plots and '
                    'TUM files of the compared trajectories.')
    parser.add_argument('bag', metavar='BAG',
                        help='an odometry_from_bag output or a recording with /odom, or a '
                             'course bag (then the odometry is computed)')
    add_odometry_arguments(parser)
    parser.add_argument('--recompute', action='store_true',
                        help='compute the odometry from the wheel topic even if the bag has '
                             '/odom (it is computed anyway when the bag has none)')
    parser.add_argument('--output-dir', '-d', default='.', metavar='DIR',
                        help='where the PNGs and TUM files go (default: .)')
    parser.add_argument('--no-plots', action='store_true', help='write no PNGs')
    parser.add_argument('--odom-topic', default=ODOM_TOPIC)
    parser.add_argument('--wheel-topic', default=WHEEL_TOPIC)
    parser.add_argument('--pose-topic', default=POSE_TOPIC)
    return parser


def main(argv=None):
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        odometry, extrinsics = odometry_from_arguments(args)
        result = evaluate_bag(args.bag, odometry, extrinsics, args.recompute, args.odom_topic,
                              args.wheel_topic, args.pose_topic, progress=ProgressLine)
        os.makedirs(args.output_dir, exist_ok=True)
        paths = output_paths(args.output_dir, args.bag)
        written = write_tum_files(paths, result.evaluation)
        if not args.no_plots:
            written += write_plots(paths, {'odometry': result.evaluation},
                                   os.path.basename(args.bag), result.frame_id or 'world')
    except ValueError as error:  # CourseBagError, EvaluationError, ParamsFileError
        parser.exit(2, 'evaluate: error: %s\n' % error)
    except OSError as error:  # the output directory or files
        parser.exit(2, 'evaluate: error: %s: %s\n' % (error.filename, error.strerror))
    print('%s:' % args.bag)
    print('\n'.join(report_lines(result, extrinsics)))
    for path in written:
        print('wrote %s' % path)
