#!/usr/bin/env python3
"""Offline throughput: odometry_from_bag end to end, its phases, and the odometry core alone.

For each course bag: the command through `rosrun project1 odometry_from_bag` and as a
direct process (interpreter start-up and imports included), the same work in-process, the
reading and the writing alone (project1.bags.ros1_bag), the core alone (WheelOdometry.update over
decoded messages), and, for comparison, rosbag's Python API reading the input and writing
the output. Each figure is the best of --repeats runs (the machine is shared; the best is
the least disturbed).

    scripts/with_ros.sh /usr/bin/python3 bench/offline_throughput.py [--bags B1 B2]
"""

import argparse
import os
import pathlib
import subprocess
import sys
import tempfile
import time

import rosbag
from sensor_msgs.msg import JointState

from project1.bags.access import read_bag
from project1.bags.ros1_bag import write_bag
from project1.core.interface import WHEEL_TOPIC
from project1.core.pipeline import OdometryPipeline
from project1.offline.bag_odometry import odometry_for, odometry_from_bag

REPO_ROOT = pathlib.Path(__file__).resolve().parent.parent
DEFAULT_BAGS = [REPO_ROOT.parent / 'shared' / 'bags' / name for name in ('bag1.bag', 'bag2.bag')]
COMMAND = REPO_ROOT / 'src' / 'project1' / 'nodes' / 'odometry_from_bag'


def best_of(repeats, function):
    """(smallest wall time, last result) of ``repeats`` calls."""
    best, result = float('inf'), None
    for _ in range(repeats):
        started = time.perf_counter()
        result = function()
        best = min(best, time.perf_counter() - started)
    return best, result


def bag_facts(path):
    """(duration in s, messages, wheel messages) of a bag."""
    with rosbag.Bag(str(path)) as bag:
        return (bag.get_end_time() - bag.get_start_time(), bag.get_message_count(),
                bag.get_message_count(topic_filters=[WHEEL_TOPIC]))


def _decoded_wheels(path):
    _, messages = read_bag(str(path))
    decoded = []
    for message in messages:
        if message.connection.topic == WHEEL_TOPIC:
            msg = JointState()
            msg.deserialize(bytes(message.data))
            decoded.append((msg.header.stamp.to_sec(), msg.name, msg.position, msg.velocity))
    return decoded


def _core_alone(decoded):
    update = OdometryPipeline(odometry_for()[0]).odometry.update
    for stamp, names, position, velocity in decoded:
        update(stamp, names, position, velocity)


def _rosbag_read(path):
    with rosbag.Bag(str(path)) as bag:
        return sum(1 for _ in bag.read_messages(raw=True))


def _rosbag_write(source, out):
    """rosbag's Bag.write of every message of ``source`` (an odometry_from_bag output)."""
    with rosbag.Bag(str(source)) as bag, rosbag.Bag(str(out), 'w') as written:
        messages = list(bag.read_messages(raw=True))
        started = time.perf_counter()
        for topic, raw, t in messages:
            written.write(topic, raw, t, raw=True)
    return time.perf_counter() - started


def measure_bag(path, work_dir, repeats):
    duration, messages, wheels = bag_facts(path)
    out = os.path.join(work_dir, 'offline_%s' % os.path.basename(str(path)))
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE='1')
    process, _ = best_of(repeats, lambda: subprocess.run(
        [sys.executable, str(COMMAND), str(path), '--output', out], check=True, env=env,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    rosrun, _ = best_of(repeats, lambda: subprocess.run(
        ['rosrun', 'project1', 'odometry_from_bag', str(path), '--output', out], check=True,
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    in_process, summary = best_of(repeats, lambda: odometry_from_bag(
        str(path), out, odometry_for()[0]))
    read, (_, inputs) = best_of(repeats, lambda: read_bag(str(path)))
    _, outputs = read_bag(out)
    write, _ = best_of(repeats, lambda: write_bag(out + '.copy', outputs))
    decoded = _decoded_wheels(path)
    core, _ = best_of(repeats, lambda: _core_alone(decoded))
    rosbag_read, _ = best_of(repeats, lambda: _rosbag_read(path))
    rosbag_write = min(_rosbag_write(out, out + '.rosbag') for _ in range(repeats))
    for leftover in (out + '.copy', out + '.rosbag'):
        os.remove(leftover)
    return {
        'bag': os.path.basename(str(path)), 'duration': duration, 'messages': messages,
        'wheel_messages': wheels, 'output_messages': len(outputs), 'process': process,
        'rosrun': rosrun,
        'in_process': in_process, 'read': read, 'write': write,
        'odometry': in_process - read - write, 'core': core, 'rosbag_read': rosbag_read,
        'rosbag_write': rosbag_write, 'final_pose': summary.final_pose,
    }


def rosrun_overhead(repeats):
    """rosrun's own start-up (a shell script that asks rospack where the package is)."""
    def run():
        subprocess.run(['rosrun', 'project1', 'odometry_from_bag', '--help'], check=True,
                       stdout=subprocess.DEVNULL)

    def direct():
        subprocess.run([sys.executable, str(COMMAND), '--help'], check=True,
                       stdout=subprocess.DEVNULL)
    return best_of(repeats, run)[0] - best_of(repeats, direct)[0]


def measure(bags=DEFAULT_BAGS, repeats=3):
    with tempfile.TemporaryDirectory(prefix='offline_throughput_') as work_dir:
        results = [measure_bag(path, work_dir, repeats) for path in bags]
    return {'bags': results, 'rosrun_overhead': rosrun_overhead(repeats), 'repeats': repeats}


def _total(results, key):
    return sum(r[key] for r in results)


def report_lines(figures):
    results = figures['bags']
    lines = ['%-10s %7s %8s %8s %14s %14s %9s %8s %8s %8s %9s %10s %10s' % (
        'bag', 'length', 'in msgs', 'out msgs', 'rosrun', 'process', 'in-proc', 'read',
        'odometry', 'write', 'core', 'rosbag rd', 'rosbag wr')]
    rows = results + [{'bag': 'together', **{key: _total(results, key) for key in (
        'duration', 'messages', 'output_messages', 'rosrun', 'process', 'in_process', 'read',
        'odometry', 'write', 'core', 'rosbag_read', 'rosbag_write', 'wheel_messages')}}]
    for r in rows:
        lines.append('%-10s %6.1fs %8d %8d %6.3fs (%3.0fx) %6.3fs (%3.0fx) %8.3fs %7.3fs '
                     '%7.3fs %7.3fs %8.4fs %9.3fs %9.3fs' % (
                         r['bag'], r['duration'], r['messages'], r['output_messages'],
                         r['rosrun'], r['duration'] / r['rosrun'], r['process'],
                         r['duration'] / r['process'], r['in_process'], r['read'],
                         r['odometry'], r['write'], r['core'], r['rosbag_read'],
                         r['rosbag_write']))
    together = rows[-1]
    lines += [
        '',
        'odometry_from_bag, bag1 + bag2 (%.1f s of recording, %d wheel messages):'
        % (together['duration'], together['wheel_messages']),
        '  as a process (python3 start-up and imports included): %.3f s = %.0fx real time, '
        '%.0f wheel msgs/s, %.0f bag msgs/s in+out' % (
            together['process'], together['duration'] / together['process'],
            together['wheel_messages'] / together['process'],
            (together['messages'] + together['output_messages']) / together['process']),
        '  in-process (read, compute, write): %.3f s = %.0fx real time, %.0f wheel msgs/s'
        % (together['in_process'], together['duration'] / together['in_process'],
           together['wheel_messages'] / together['in_process']),
        '  start-up and imports: %.3f s per run; rosrun adds %.3f s more per run'
        % ((together['process'] - together['in_process']) / len(results),
           figures['rosrun_overhead']),
        '  core alone (WheelOdometry.update on decoded messages): %.0f msgs/s = %.0fx real time'
        % (together['wheel_messages'] / together['core'],
           together['duration'] / together['core']),
        '  rosbag\'s Python API instead of project1.bags.ros1_bag: reading %.3f s, writing %.3f s '
        '(project1.bags.ros1_bag: %.3f s, %.3f s)' % (
            together['rosbag_read'], together['rosbag_write'], together['read'],
            together['write']),
        '  (best of %d runs each)' % figures['repeats'],
    ]
    return lines


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--bags', nargs='+', default=[str(p) for p in DEFAULT_BAGS])
    parser.add_argument('--repeats', type=int, default=3)
    args = parser.parse_args(argv)
    missing = [path for path in args.bags if not os.path.isfile(path)]
    if missing:
        sys.exit('offline_throughput: bag not found: %s' % ', '.join(missing))
    print('\n'.join(report_lines(measure(args.bags, args.repeats))))


if __name__ == '__main__':
    main()
