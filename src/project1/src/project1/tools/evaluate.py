"""``evaluate``: a bag's odometry against its ground truth, as a table, PNGs and TUM files.

    rosrun project1 evaluate OUT.bag                          # the bag's /odom, as recorded
    rosrun project1 evaluate OUT.bag --extrinsics P.yaml      # ... through P.yaml's marker
    rosrun project1 evaluate IN.bag --params P.yaml [--method rk ...]   # computed, and nominal

What is evaluated:
- a bag with /odom (odometry_from_bag's output, a recording of the node), without
  --recompute: that /odom as it is. Nothing says which parameters or method made it, so
  the options that say how to compute odometry (--params, --method, --velocity-source) are
  refused, with a pointer to --recompute; --extrinsics gives the marker extrinsics.
- otherwise (no /odom, or --recompute): the odometry computed from /wheel_states by the
  node's own pipeline (project1.core.pipeline, as odometry_from_bag runs it) for each --method,
  with the
  nominal parameters, or with --params' and then with the nominal ones beside them for
  comparison (the nominal without marker extrinsics, as calibrate compares them).
- --initial-pose is refused: the evaluation aligns the odometry to the first ground-truth
  pose, which takes any start pose away (it moves the whole trajectory rigidly).

The errors are project1.evaluation.metrics's (the same as the calibration's): odom aligned to the
world on the first ground-truth pose through the marker extrinsics, the OptiTrack marker
pose predicted and compared at each ground-truth sample; relative errors over pairs of
samples 1 s and 1 m apart.

Written beside each other (--output-dir, default the current directory), named after the
bag: STEM_trajectory.png and STEM_errors.png (every odometry evaluated), and the compared
poses of the evaluated odometry (the params file's, or the only one) in TUM format,
STEM_groundtruth.tum and STEM_odometry.tum (STEM_odometry_METHOD.tum for several methods;
planar: z = 0, roll = pitch = 0), so that ``evo_ape tum STEM_groundtruth.tum
STEM_odometry.tum`` reproduces the table's ATE.
"""

import argparse
import os

import yaml

from project1.bags.access import bag_name, open_raw_bag
from project1.bags.course import check_topic
from project1.core.config import OdometryNodeConfig
from project1.core.frames import GroundTruthExtrinsics
from project1.core.integration import IntegrationMethod
from project1.core.interface import ODOM_TOPIC, POSE_TOPIC, WHEEL_TOPIC
from project1.core.kinematics import RobotGeometry
from project1.core.odometry import VelocitySource
from project1.core.params_file import ParamsFileError, load_params_file
from project1.evaluation.bag_evaluation import (
    NOMINAL,
    ODOM_TYPE,
    Subject,
    evaluate_subjects,
    odometry_label,
    output_paths,
    report_lines,
    write_plots,
    write_tum_outputs,
)
from project1.tools.progress import ProgressLine


class _Refused(Exception):
    """An option this evaluation cannot honour; the message says why and what to do."""


def _parser():
    parser = argparse.ArgumentParser(
        prog='evaluate',
        description="Errors of a bag's odometry against its ground truth (/robot/pose): "
                    "ATE, heading, relative errors per metre and per second; PNG plots and "
                    "TUM files of the compared trajectories. A bag with /odom is evaluated "
                    "as recorded; otherwise (or with --recompute) the odometry is computed "
                    "from /wheel_states, for each --method, with the nominal parameters or "
                    "with --params' and the nominal ones beside them.")
    parser.add_argument('bag', metavar='BAG',
                        help='an odometry_from_bag output or a recording with /odom, or a '
                             'course bag (then the odometry is computed); ROS 1, or ROS 2 (a '
                             'rosbag2 directory, a .mcap or .db3)')
    parser.add_argument('--recompute', action='store_true',
                        help='compute the odometry from the wheel topic even if the bag has '
                             '/odom (it is computed anyway when the bag has none)')
    parser.add_argument('--params', metavar='PARAMS.yaml',
                        help='compute the odometry with these robot parameters (a complete '
                             'params file, e.g. the output of calibrate) and compare it '
                             'through its marker extrinsics; the nominal parameters are '
                             'evaluated beside it')
    parser.add_argument('--method', action='append', type=str.lower, metavar='METHOD',
                        choices=[m.name.lower() for m in IntegrationMethod],
                        help='integration method of the computed odometry: euler, rk or '
                             'exact; repeatable (default: euler, like the node)')
    parser.add_argument('--velocity-source', choices=[s.value for s in VelocitySource],
                        help='wheel speeds of the computed odometry from encoder ticks '
                             '(default) or the rad/min field')
    parser.add_argument('--extrinsics', metavar='PARAMS.yaml',
                        help="the marker extrinsics (a params file's ground_truth: section) "
                             "to compare through, e.g. for a bag's /odom computed with that "
                             "file (default: --params' own; none for the nominal parameters)")
    # odometry_from_bag's option, refused with the reason (see _check_options)
    parser.add_argument('--initial-pose', nargs=3, type=float, help=argparse.SUPPRESS)
    parser.add_argument('--output-dir', '-d', default='.', metavar='DIR',
                        help='where the PNGs and TUM files go (default: .)')
    parser.add_argument('--no-plots', action='store_true', help='write no PNGs')
    parser.add_argument('--odom-topic', default=ODOM_TOPIC)
    parser.add_argument('--wheel-topic', default=WHEEL_TOPIC)
    parser.add_argument('--pose-topic', default=POSE_TOPIC)
    return parser


def _check_options(args, recorded):
    if args.initial_pose is not None:
        raise _Refused('--initial-pose changes nothing in an evaluation: the odometry is '
                       'aligned to the first ground-truth pose, which moves the whole '
                       'trajectory rigidly onto it whatever its start (odometry_from_bag '
                       'takes it)')
    given = [option for option, value in (('--params', args.params), ('--method', args.method),
                                          ('--velocity-source', args.velocity_source))
             if value]
    if recorded and given:
        raise _Refused('%s has %s, which is evaluated as recorded: %s set%s how odometry is '
                       'computed; add --recompute to compute it from %s with %s (to compare '
                       'the recorded %s through a params file\'s marker extrinsics, give '
                       '--extrinsics PARAMS.yaml alone)'
                       % (args.bag, args.odom_topic, ', '.join(given),
                          '' if len(given) > 1 else 's', args.wheel_topic,
                          'them' if len(given) > 1 else 'it', args.odom_topic))


def _extrinsics_file(path):
    """The GroundTruthExtrinsics of a params file that has a ground_truth: section."""
    _, extrinsics = load_params_file(path)  # the errors of an unreadable or invalid file
    with open(path) as stream:
        data = yaml.safe_load(stream)
    if not isinstance(data, dict) or not data.get('ground_truth'):
        raise ParamsFileError('%s has no ground_truth: section (the marker extrinsics)' % path)
    return extrinsics


def _subjects(args, recorded):
    extrinsics = _extrinsics_file(args.extrinsics) if args.extrinsics else None
    if recorded:
        return [Subject('%s of the bag' % args.odom_topic, None,
                        extrinsics or GroundTruthExtrinsics())]
    methods = list(dict.fromkeys(IntegrationMethod.parse(m) for m in args.method or ['euler']))
    velocity_source = args.velocity_source or VelocitySource.TICKS.value

    def subject(geometry, parameters, method, subject_extrinsics, compared_only=False):
        config = OdometryNodeConfig(geometry=geometry, method=method,
                                    velocity_source=VelocitySource.parse(velocity_source))
        return Subject(odometry_label(parameters, method), config, subject_extrinsics,
                       parameters, compared_only)

    nominal = [subject(RobotGeometry(), NOMINAL, method, GroundTruthExtrinsics(),
                       compared_only=bool(args.params)) for method in methods]
    if not args.params:
        if extrinsics:
            for s in nominal:
                s.extrinsics = extrinsics
        return nominal
    geometry, params_extrinsics = load_params_file(args.params, complete=True)
    name = os.path.basename(args.params)
    if name == NOMINAL:
        name = args.params
    return nominal + [subject(geometry, name, method, extrinsics or params_extrinsics)
                      for method in methods]


def main(argv=None):
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        with open_raw_bag(args.bag) as bag:
            recorded = not args.recompute and check_topic(
                args.bag, bag.topic_types(), args.odom_topic, ODOM_TYPE, required=False)
            _check_options(args, recorded)
            subjects = _subjects(args, recorded)
            results = evaluate_subjects(bag, subjects, args.odom_topic, args.wheel_topic,
                                        args.pose_topic, ProgressLine('reading %s' % args.bag))
        os.makedirs(args.output_dir, exist_ok=True)
        paths = output_paths(args.output_dir, args.bag)
        written = write_tum_outputs(paths, results)
        if not args.no_plots:
            written += write_plots(paths, {r.label: r.evaluation for r in results},
                                   bag_name(args.bag), results[0].frame_id or 'world')
    except (ValueError, _Refused) as error:  # CourseBagError, EvaluationError, ParamsFileError
        parser.exit(2, 'evaluate: error: %s\n' % ' '.join(str(error).split()))
    except OSError as error:  # the output directory or files
        parser.exit(2, 'evaluate: error: %s: %s\n' % (error.filename, error.strerror))
    print('%s:' % args.bag)
    print('\n'.join(report_lines(results) + ['']))
    for path in written:
        print('wrote %s' % path)
