"""``demo_report``: what `make demo` prints after playing a bag through the live node.

    rosrun project1 demo_report INPUT.bag RECORDED.bag [--plot DIR] [--params P.yaml]

Messages in (the input bag's /wheel_states) against messages out (the recording's /odom,
/cmd_vel, /wheels_rpm and odom -> base_link transforms), the final pose, and the errors of
the recorded /odom against the recorded ground truth, by the same evaluation as the
``evaluate`` command (project1.evaluation.bag_evaluation), with its plots.
"""

import argparse
import os

from project1.bags.access import open_raw_bag
from project1.bags.wire import OdometryReader
from project1.core.frames import GroundTruthExtrinsics, yaw_from_quaternion
from project1.core.interface import (
    CMD_VEL_TOPIC,
    ODOM_TOPIC,
    POSE_TOPIC,
    TF_TOPIC,
    WHEEL_TOPIC,
    WHEELS_RPM_TOPIC,
)
from project1.core.params_file import load_params_file
from project1.evaluation.bag_evaluation import evaluate_bag, output_paths, report_lines, write_plots

OUTPUT_TOPICS = (ODOM_TOPIC, CMD_VEL_TOPIC, WHEELS_RPM_TOPIC, TF_TOPIC)


def message_counts(path):
    """Messages per topic, and the pose of the last /odom message as (x, y, theta); None
    without one."""
    counts = {}
    last_odom = None
    with open_raw_bag(path) as bag:
        for message in bag.messages():
            topic = message.connection.topic
            counts[topic] = counts.get(topic, 0) + 1
            if topic == ODOM_TOPIC:
                last_odom = message.data
    if last_odom is None:
        return counts, None
    x, y, _, qx, qy, qz, qw = OdometryReader().read(bytes(last_odom))[3:]
    return counts, (x, y, yaw_from_quaternion(qx, qy, qz, qw))


def _parser():
    parser = argparse.ArgumentParser(
        prog='demo_report',
        description='Messages in and out, final pose and errors against ground truth of a '
                    'bag played through the odometry node and recorded.')
    parser.add_argument('input', metavar='INPUT.bag', help='the bag that was played')
    parser.add_argument('recorded', metavar='RECORDED.bag', help='the rosbag record output')
    parser.add_argument('--plot', metavar='DIR', help='write the PNGs into DIR')
    parser.add_argument('--params', metavar='P.yaml',
                        help='params file whose ground_truth extrinsics the errors use')
    parser.add_argument('--label', help='what made the recorded /odom (parameters, method), '
                                        'for the table and the plot legends')
    return parser


def main(argv=None):
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        extrinsics = (load_params_file(args.params)[1] if args.params
                      else GroundTruthExtrinsics())
        input_counts = message_counts(args.input)[0]
        inputs = input_counts.get(WHEEL_TOPIC, 0)
        recorded, last_odom = message_counts(args.recorded)
        if last_odom is None:
            raise ValueError('%s has no %s: the odometry node published nothing (see its '
                             'log beside the recording)' % (args.recorded, ODOM_TOPIC))
        result = evaluate_bag(args.recorded, extrinsics=extrinsics, pose_topic=POSE_TOPIC)
        if args.label:
            result.label = args.label
        written = []
        if args.plot:
            os.makedirs(args.plot, exist_ok=True)
            written = write_plots(output_paths(args.plot, args.recorded),
                                  {result.label: result.evaluation},
                                  os.path.basename(args.input), result.frame_id or 'world')
    except ValueError as error:  # CourseBagError, EvaluationError, ParamsFileError
        parser.exit(2, 'demo_report: error: %s\n' % error)
    except OSError as error:
        parser.exit(2, 'demo_report: error: %s: %s\n' % (error.filename, error.strerror))

    print('')
    print('== demo: %s' % args.input)
    print('messages in : %d %s' % (inputs, WHEEL_TOPIC))
    print('messages out: %s' % ', '.join('%d %s' % (recorded.get(topic, 0), topic)
                                         for topic in OUTPUT_TOPICS))
    lost = inputs - recorded.get(ODOM_TOPIC, 0)
    print('odometry lost: %d of %d' % (lost, inputs) if lost else
          'odometry: one /odom per input message, none lost')
    played, kept = input_counts.get(POSE_TOPIC, 0), recorded.get(POSE_TOPIC, 0)
    if kept < played:
        # the recorder's loss, not the node's: the figures below use the poses it kept
        print('note: the recording has %d of the bag\'s %d %s messages (rosbag record '
              'dropped %d): the errors below are over those it kept'
              % (kept, played, POSE_TOPIC, played - kept))
    print('final pose (odom): x %.4f m, y %.4f m, theta %.4f rad' % last_odom)
    print('\n'.join(report_lines(result)))
    for path in written:
        print('plot: %s' % path)
    if lost:
        raise SystemExit(1)
