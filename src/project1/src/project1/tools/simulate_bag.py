"""``simulate_bag``: a simulated course-format bag (ROS 1 or ROS 2) and its true parameters."""

import argparse
import os
from dataclasses import replace

from project1.bags.course import write_course_bag, write_course_rosbag2
from project1.core.frames import GroundTruthExtrinsics
from project1.core.kinematics import RobotGeometry
from project1.core.odometry_noise import OdometryNoise
from project1.core.params_file import load_params_file
from project1.sim.simulator import (
    TRAJECTORIES,
    SimulationConfig,
    simulate,
    true_params_path,
    write_true_params,
)
from project1.tools.progress import ProgressLine


def _parser():
    parser = argparse.ArgumentParser(
        prog='simulate_bag',
        description='Write a simulated bag in the course format and its true parameters '
                    '(OUT.true.yaml beside it).')
    parser.add_argument('out', metavar='OUT.bag',
                        help='bag to write (with --format ros2: a new rosbag2 directory)')
    parser.add_argument('--format', choices=('ros1', 'ros2'), default='ros1',
                        help='a ROS 1 bag (default) or a ROS 2 bag (rosbag2)')
    parser.add_argument('--storage', choices=('sqlite3', 'mcap'),
                        help='the ROS 2 bag\'s storage (default: mcap, as ros2 bag record)')
    parser.add_argument('--trajectory', choices=TRAJECTORIES, default='line')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--duration', type=float, default=60.0, help='seconds (default 60)')
    parser.add_argument('--unseen-yaw', type=float, nargs=2, default=(0.0, 0.0),
                        metavar=('FORWARD', 'LEFT'),
                        help='yaw (rad) the robot turns per metre forward and per metre to its '
                             'left that its wheels do not show (the course bags: about 0.004 '
                             '-0.017; default 0 0)')
    parser.add_argument('--slip-noise', type=float, nargs=5, metavar=('ALONG', 'ACROSS',
                                                                     'HEADING_M', 'HEADING_RAD',
                                                                     'POSITION_RAD'),
                        help='random slip the wheels do not show, as the variance growth of '
                             'the odometry_noise terms (m^2/m, m^2/m, rad^2/m, rad^2/rad, '
                             'm^2/rad; default: none)')
    parser.add_argument('--params-file', metavar='TRUE.yaml',
                        help='true parameters (params-file format); the options below override it')
    geometry = parser.add_argument_group('true robot parameters (default: nominal)')
    for name, help_text in (('wheel_radius', 'r, m'), ('wheel_position_x', 'l, m'),
                            ('wheel_position_y', 'w, m'), ('encoder_cpr', 'N, counts'),
                            ('gear_ratio', 'T')):
        geometry.add_argument('--' + name.replace('_', '-'), type=float, dest=name,
                              help=help_text)
    marker = parser.add_argument_group('ground-truth marker (default: 0)')
    for name, help_text in (('marker_x', 'marker position in base_link, m'),
                            ('marker_y', 'marker position in base_link, m'),
                            ('yaw_offset', 'marker yaw minus robot heading, rad'),
                            ('time_offset', 'ground-truth clock minus wheel clock, s')):
        marker.add_argument('--' + name.replace('_', '-'), type=float, dest=name,
                            help=help_text)
    return parser


def _config_from_args(args):
    if args.params_file:
        geometry, extrinsics = load_params_file(args.params_file)
    else:
        geometry, extrinsics = RobotGeometry(), GroundTruthExtrinsics()
    given = {key: value for key, value in vars(args).items() if value is not None}
    geometry = RobotGeometry.from_mapping(given, base=geometry)
    extrinsics = replace(extrinsics, **{key: given[key] for key in extrinsics.as_dict()
                                        if key in given})
    return SimulationConfig(geometry=geometry, extrinsics=extrinsics,
                            trajectory=args.trajectory, duration=args.duration, seed=args.seed,
                            unseen_yaw_per_metre=tuple(args.unseen_yaw),
                            slip_noise=None if args.slip_noise is None else
                            OdometryNoise(*args.slip_noise))


def main(argv=None):
    parser = _parser()
    args = parser.parse_args(argv)
    if args.storage and args.format != 'ros2':
        parser.error('--storage is for --format ros2')
    try:
        config = _config_from_args(args)
        recording = simulate(config)
        if args.format == 'ros2':
            write_course_rosbag2(args.out, recording, args.storage or 'mcap',
                                 progress=ProgressLine('writing ' + args.out))
        else:
            write_course_bag(args.out, recording, progress=ProgressLine('writing ' + args.out))
        params_path = true_params_path(args.out)
        write_true_params(params_path, config, os.path.basename(args.out))
    except (ValueError, OSError) as error:  # ParamsFileError, CourseBagError are ValueErrors
        parser.exit(2, 'simulate_bag: error: %s\n' % error)
    print('wrote %s: %s trajectory, seed %d, %.1f s, %d wheel messages, %d poses; '
          'true parameters in %s' % (args.out, config.trajectory, config.seed,
                                     recording.wheel_stamps[-1] - recording.wheel_stamps[0],
                                     len(recording.wheel_stamps), len(recording.gt_stamps),
                                     params_path))
