"""``odometry_from_bag``: the odometry node's outputs (/odom, /tf, /cmd_vel, /wheels_rpm)
computed over a bag without a ROS master (project1.offline.bag_odometry), written with the
input topics to a new bag."""

import argparse
import dataclasses
import sys

from project1.bags.ros2_bag import STORAGES
from project1.core.integration import IntegrationMethod
from project1.core.interface import WHEEL_TOPIC
from project1.core.odometry import Pose2D, VelocitySource
from project1.offline.bag_odometry import odometry_for, odometry_from_bag, remove_output
from project1.tools.progress import ProgressLine


def add_odometry_arguments(parser):
    """--method, --params, --velocity-source, --initial-pose: how odometry is computed."""
    parser.add_argument('--method', default='euler', type=str.lower,
                        choices=[m.name.lower() for m in IntegrationMethod],
                        help='integration method (default: euler, like the node)')
    parser.add_argument('--params', metavar='params.yaml',
                        help='robot parameters (the calibration output; default: nominal)')
    parser.add_argument('--velocity-source', default='ticks',
                        choices=[s.value for s in VelocitySource],
                        help='wheel speeds from encoder ticks (default) or the rad/min field')
    parser.add_argument('--initial-pose', nargs=3, type=float, metavar=('X', 'Y', 'THETA'),
                        default=(0.0, 0.0, 0.0), help='initial pose (default: 0 0 0)')


def odometry_from_arguments(args):
    """(OdometryNodeConfig, GroundTruthExtrinsics) from add_odometry_arguments' options."""
    return odometry_for(args.params, IntegrationMethod.parse(args.method),
                        args.velocity_source, Pose2D(*args.initial_pose))


def _parser():
    parser = argparse.ArgumentParser(
        prog='odometry_from_bag',
        description="The odometry node's outputs (/odom, /tf, /cmd_vel, /wheels_rpm, stamped "
                    "like the node stamps them) computed over a bag without a ROS master, "
                    "written with the input topics to OUT.bag.")
    parser.add_argument('input', metavar='IN.bag',
                        help='a bag with /wheel_states: ROS 1, or ROS 2 (a rosbag2 directory, '
                             'a .mcap or .db3)')
    parser.add_argument('--output', '-o', metavar='OUT.bag', required=True,
                        help='bag to write (for a ROS 2 input: a new rosbag2 directory)')
    parser.add_argument('--storage', choices=STORAGES,
                        help="a ROS 2 output's storage (default: the input's)")
    add_odometry_arguments(parser)
    parser.add_argument('--wheel-topic', default=WHEEL_TOPIC,
                        help='the JointState topic (default: %s)' % WHEEL_TOPIC)
    parser.add_argument('--no-tf', action='store_true', help='do not write /tf')
    return parser


def main(argv=None):
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        config, _ = odometry_from_arguments(args)
        config = dataclasses.replace(config, publish_tf=not args.no_tf)
        summary = odometry_from_bag(args.input, args.output, config, args.wheel_topic,
                                    progress=ProgressLine, storage=args.storage)
    except (ValueError, OSError) as error:  # CourseBagError, ParamsFileError are ValueErrors
        parser.exit(2, 'odometry_from_bag: error: %s\n' % error)
    except KeyboardInterrupt:
        remove_output(args.output)
        parser.exit(130, 'odometry_from_bag: interrupted, %s removed\n' % args.output)
    _print_summary(args, config, summary)


def _print_summary(args, config, summary, stream=sys.stdout):
    x, y, theta = summary.final_pose
    stream.write('wrote %s: %d wheel messages -> %s; %d input messages copied; '
                 '%s integration; final pose x=%.6f y=%.6f theta=%.6f\n'
                 % (args.output, summary.wheel_messages,
                    ', '.join('%d %s' % (n, topic) for topic, n in summary.written.items()),
                    summary.copied, config.method.name, x, y, theta))
    if summary.replaced:
        stream.write('  %d input messages on the output topics were replaced\n'
                     % summary.replaced)
    if summary.malformed:
        stream.write('  skipped %d wheel messages: they do not deserialise as '
                     'sensor_msgs/JointState\n' % summary.malformed)
    for reason, count in summary.skipped.items():
        stream.write('  skipped %d wheel messages: %s\n' % (count, reason.value))
    for event, count in summary.events.items():
        stream.write('  %d times: %s\n' % (count, event.value))
