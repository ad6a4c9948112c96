#!/usr/bin/env python3
"""Runs the benchmarks, prints their figures and writes each into its block of
docs/benchmarks.md (the prose around the blocks is kept):

1. live throughput (bench/live_throughput.py): a long course-format bag played at 20, 50,
   100, 200, 400x through the node with every output recorded;
2. latency (bench/latency.py): JointState publication -> odom arrival, course rate and 20x;
3. offline throughput (bench/offline_throughput.py): odometry_from_bag and the core alone;
   offline memory (bench/offline_memory.py): odometry_from_bag's peak memory on a 1 GB bag;
4. calibration time (bench/calibration_time.py): calibrate on bag1 + bag2;
5. calibration held out (bench/calibration_holdout.py): parts of bag1 and bag2 evaluated
   with the calibration of the rest;
6. ROS 2 bags (bench/ros2_bags.py): bag1 and bag2 read as rosbag2 through rosbags, against
   the ROS 1 fast path; rosbags' rosbag1 reader against project1.bags.ros1_bag.

Benchmarks are not tests: nothing here asserts a time. ROS masters use ports 11461-11469.

    scripts/with_ros.sh /usr/bin/python3 bench/run_all.py [--skip-live] [--only NAME ...]
"""

import argparse
import datetime
import io
import os
import pathlib
import platform
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import calibration_holdout  # noqa: E402
import calibration_time  # noqa: E402
import headline  # noqa: E402
import latency  # noqa: E402
import offline_memory  # noqa: E402
import offline_throughput  # noqa: E402
import results_doc  # noqa: E402
import ros2_bags  # noqa: E402
import stalled_subscriber_cost  # noqa: E402

REPO_ROOT = pathlib.Path(__file__).resolve().parent.parent
LIVE_RATES = (20.0, 50.0, 100.0, 200.0, 400.0)
PORTS = iter(range(11461, 11470))


def _read(path):
    try:
        with open(path) as f:
            return f.read()
    except OSError:
        return ''


def _command(arguments):
    try:
        return subprocess.run(arguments, capture_output=True, text=True,
                              cwd=REPO_ROOT).stdout.strip()
    except OSError:
        return ''


def machine_lines():
    cpu = next((line.split(':', 1)[1].strip() for line in _read('/proc/cpuinfo').splitlines()
                if line.startswith('model name')), platform.processor() or '?')
    memory = next((line.split()[1] for line in _read('/proc/meminfo').splitlines()
                   if line.startswith('MemTotal')), '0')
    system = next((line.split('=', 1)[1].strip('"') for line in
                   _read('/etc/os-release').splitlines() if line.startswith('PRETTY_NAME')), '?')
    rospy = _command(['dpkg-query', '-W', '-f', '${Version}', 'python3-rospy'])
    return [
        '| | |', '|---|---|',
        '| date | %s |' % datetime.datetime.now(datetime.timezone.utc).strftime(
            '%Y-%m-%d %H:%M UTC'),
        '| CPU | %s, %d logical cores |' % (cpu, os.cpu_count() or 0),
        '| memory | %.1f GiB |' % (int(memory) / 1024.0 ** 2),
        '| system | %s, kernel %s |' % (system, platform.release()),
        '| Python | %s (%s) |' % (platform.python_version(), sys.executable),
        '| ROS | ROS 1 from Debian packages (python3-rospy %s) |' % (rospy or '?'),
    ]


def _latency(work_dir):
    latency_dir = os.path.join(work_dir, 'latency')
    os.makedirs(latency_dir)
    return latency.report_lines(latency.measure(port=next(PORTS), work_dir=latency_dir))


def _stalled_subscriber_cost(_):
    rounds, size, repeats, idle = 20000, 700, 3, 1.0
    figures = stalled_subscriber_cost.measure(rounds, size, repeats,
                                              stalled_subscriber_cost.BASELINE, idle)
    return stalled_subscriber_cost.report_lines(figures, rounds, size, repeats, idle)


def run_live(work_dir):
    """live_throughput's runs at LIVE_RATES: (report lines, the rates with every output)."""
    try:
        import live_throughput
    except ImportError as error:
        return ['live throughput not measured: bench/live_throughput.py cannot be imported '
                '(%s)' % error], []
    bags = [str(p) for p in live_throughput.DEFAULT_BAGS]
    bag_path = os.path.join(work_dir, 'course_x2.bag')
    wheel_count = live_throughput.build_long_bag(bag_path, bags * 2)
    out = io.StringIO()
    out.write('bag: bag1 + bag2 joined twice: %d wheel messages, %.1f s of recording\n'
              % (wheel_count, 2 * sum(offline_throughput.bag_facts(b)[0] for b in bags)))
    complete = []
    for rate in LIVE_RATES:
        result = live_throughput.run_rate(bag_path, wheel_count, rate, next(PORTS), work_dir)
        if live_throughput.print_report(result, wheel_count, out):
            complete.append(rate)
    out.write('\nrates with every output recorded and in order: %s\n'
              % (', '.join('%gx' % rate for rate in complete) or 'none'))
    return out.getvalue().rstrip('\n').split('\n'), complete


# name (the docs' block) -> the lines it measures, given a scratch directory
BENCHMARKS = {
    'offline_throughput': lambda _: offline_throughput.report_lines(offline_throughput.measure()),
    'offline_memory': lambda work_dir: offline_memory.report_lines(offline_memory.measure(
        1.0, os.path.join(work_dir, 'offline_memory'))),
    'calibration_time': lambda _: calibration_time.report_lines(calibration_time.measure()),
    'calibration_holdout': lambda _: calibration_holdout.report_lines(
        calibration_holdout.read_courses()),
    'ros2_bags': lambda _: ros2_bags.report_lines(ros2_bags.measure()),
    'latency': _latency,
    'live_throughput': lambda work_dir: run_live(work_dir)[0],
    'stalled_subscriber_cost': _stalled_subscriber_cost,
}


def measured_line():
    """When, at which commit and under which load a block was measured."""
    commit = _command(['git', 'rev-parse', '--short', 'HEAD']) or '?'
    changed = _command(['git', 'status', '--porcelain', '--untracked-files=no'])
    return 'measured %s at commit %s%s, load average %s' % (
        datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC'), commit,
        ' (with uncommitted changes)' if changed else '',
        _read('/proc/loadavg').split(' ')[0] or '?')


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--skip-live', action='store_true', help='no live throughput runs')
    parser.add_argument('--only', nargs='+', metavar='NAME', choices=BENCHMARKS,
                        help='run only these (%s)' % ', '.join(BENCHMARKS))
    parser.add_argument('--output', default=str(REPO_ROOT / 'docs' / 'benchmarks.md'))
    args = parser.parse_args(argv)
    wanted = [name for name in BENCHMARKS if name in (args.only or BENCHMARKS)
              and not (args.skip_live and name == 'live_throughput')]
    with open(args.output) as stream:
        document = stream.read()
    blocks = {'machine': machine_lines()}
    with tempfile.TemporaryDirectory(prefix='project1_bench_') as work_dir:
        for name in wanted:
            print('\n== %s' % name, flush=True)
            lines = [measured_line(), ''] + BENCHMARKS[name](work_dir)
            print('\n'.join(lines), flush=True)
            blocks[name] = ['```'] + lines + ['```']
    for name, lines in blocks.items():
        document = results_doc.replace_block(document, name, lines)
    with open(args.output, 'w') as stream:
        stream.write(document)
    print('\nwrote %s' % args.output)
    readme = REPO_ROOT / 'README.md'
    readme.write_text(results_doc.replace_block(readme.read_text(), 'headline',
                                                headline.headline_lines(document)))
    print('wrote %s (its headline table)' % readme)


if __name__ == '__main__':
    main()
