#!/usr/bin/env python3
"""What ROS 2 bags cost: the course bags read as rosbag2 (converted here with
rosbags-convert, sqlite3 and MCAP) against the ROS 1 fast path (project1.bags.ros1_bag), and
rosbags' own rosbag1 reader against project1.bags.ros1_bag on the ROS 1 files.

- read_course_bag of bag1 + bag2 (what calibrate reads), each form in a fresh interpreter,
  so that importing rosbags and building the type stores are counted;
- all the messages of bag1 + bag2 as raw bytes (no decoding): project1.bags.ros1_bag,
  rosbags.rosbag1, rosbag's Python API; in one process, best of --repeats;
- odometry_from_bag over bag2, ROS 1 in and out against MCAP in and out.

    scripts/with_ros.sh /usr/bin/python3 bench/ros2_bags.py [--bags B1 B2] [--repeats 3]
"""

import argparse
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time

REPO_ROOT = pathlib.Path(__file__).resolve().parent.parent
DEFAULT_BAGS = [REPO_ROOT.parent / 'shared' / 'bags' / name for name in ('bag1.bag', 'bag2.bag')]
READ_COURSE = '''
import sys, time
started = time.perf_counter()
from project1.bags.course import read_course_bag
for path in sys.argv[1:]:
    read_course_bag(path)
print(time.perf_counter() - started)
'''


def convert(bag, target, storage):
    subprocess.run([sys.executable, '-m', 'rosbags.convert', '--src', str(bag),  # rosbags-convert
                    '--dst', str(target), '--dst-storage', storage], check=True,
                   capture_output=True)
    return str(target)


def best_of(repeats, function):
    best = None
    for _ in range(repeats):
        started = time.perf_counter()
        function()
        elapsed = time.perf_counter() - started
        best = elapsed if best is None else min(best, elapsed)
    return best


def read_course_seconds(paths, repeats):
    """Best wall time of read_course_bag over ``paths`` in a fresh interpreter (imports
    included, the interpreter's own start-up not)."""
    times = []
    for _ in range(repeats):
        run = subprocess.run([sys.executable, '-c', READ_COURSE] + list(paths),
                             capture_output=True, text=True, check=True)
        times.append(float(run.stdout.strip().splitlines()[-1]))
    return min(times)


def raw_reading(bags, repeats):
    """{reader: best seconds} of every message of ``bags`` as raw bytes."""
    from rosbags.rosbag1 import Reader

    from project1.bags import ros1_bag

    def rawbag_read():
        for bag in bags:
            with ros1_bag.RawBagReader(bag) as reader:
                for message in reader.messages():
                    message.data

    def rosbags_read():
        for bag in bags:
            with Reader(bag) as reader:
                for _, _, data in reader.messages():
                    data

    def rosbag_api_read():
        for bag in bags:
            with ros1_bag.RosbagReader(bag) as reader:
                for message in reader.messages():
                    message.data

    counts = 0
    for bag in bags:
        with ros1_bag.RawBagReader(bag) as reader:
            counts += reader.message_count()
    return counts, {'project1.bags.ros1_bag': best_of(repeats, rawbag_read),
                    'rosbags.rosbag1': best_of(repeats, rosbags_read),
                    "rosbag's Python API": best_of(repeats, rosbag_api_read)}


def odometry_seconds(source, work_dir, repeats, name):
    from project1.core.config import OdometryNodeConfig
    from project1.offline import bag_odometry
    out = os.path.join(work_dir, name)

    def run():
        if os.path.isdir(out):
            shutil.rmtree(out)
        bag_odometry.odometry_from_bag(source, out, OdometryNodeConfig())
    return best_of(repeats, run)


def measure(bags=DEFAULT_BAGS, repeats=3):
    """The figures of the module's docstring, as a dict."""
    bags = [str(bag) for bag in bags]
    figures = {'bags': [pathlib.Path(bag).stem for bag in bags], 'repeats': repeats}
    with tempfile.TemporaryDirectory(prefix='ros2_bags_') as work_dir:
        forms = {'ROS 1 (project1.bags.ros1_bag)': bags}
        for storage in ('sqlite3', 'mcap'):
            forms['ROS 2, %s' % storage] = [
                convert(bag, os.path.join(work_dir, '%s_%s' % (pathlib.Path(bag).stem, storage)),
                        storage) for bag in bags]
        figures['read_course'] = {form: read_course_seconds(paths, repeats)
                                  for form, paths in forms.items()}
        figures['messages'], figures['raw'] = raw_reading(bags, repeats)
        figures['odometry'] = {
            'ROS 1 -> ROS 1': odometry_seconds(bags[-1], work_dir, repeats, 'out.bag'),
            'ROS 2 MCAP -> ROS 2 MCAP': odometry_seconds(forms['ROS 2, mcap'][-1], work_dir,
                                                         repeats, 'out_mcap')}
    return figures


def report_lines(figures):
    names = ' + '.join(figures['bags'])
    lines = ['read_course_bag of %s (what calibrate reads) in a fresh interpreter, imports '
             'included, best of %d:' % (names, figures['repeats'])]
    base = figures['read_course']['ROS 1 (project1.bags.ros1_bag)']
    for form, seconds in figures['read_course'].items():
        lines.append('  %-28s %.3f s%s' % (form, seconds, '' if seconds == base
                                           else '  (+%.3f s)' % (seconds - base)))
    lines.append('every message of %s as raw bytes (%d messages, no decoding), best of %d:'
                 % (names, figures['messages'], figures['repeats']))
    for reader, seconds in figures['raw'].items():
        lines.append('  %-28s %.3f s  (%.1f us per message)'
                     % (reader, seconds, 1e6 * seconds / figures['messages']))
    lines.append('odometry_from_bag over %s in process (read, compute, write), best of %d:'
                 % (figures['bags'][-1], figures['repeats']))
    for what, seconds in figures['odometry'].items():
        lines.append('  %-28s %.3f s' % (what, seconds))
    return lines


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--bags', nargs='+', default=[str(b) for b in DEFAULT_BAGS])
    parser.add_argument('--repeats', type=int, default=3)
    args = parser.parse_args(argv)
    print('\n'.join(report_lines(measure(args.bags, args.repeats))))


if __name__ == '__main__':
    main()
