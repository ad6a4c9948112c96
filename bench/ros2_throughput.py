#!/usr/bin/env python3
"""CPU per wheel message of the ROS 2 node, beside the ROS 1 node's.

The input is bench/live_throughput.py's: the course bags joined end to end twice (15 850
wheel messages), built by its ROS 1 run in the same --work-dir. For each rate and repeat
this runs live_throughput.py once (the ROS 1 node under roslaunch, `rosbag play`, `rosbag
record`; through scripts/with_ros.sh), then the ROS 2 node (the `odometry_node` process)
fed by a test node that publishes the same wheel messages at that rate and takes every
output (odom, /tf, cmd_vel, wheels_rpm), and prints both nodes' CPU time per wheel message
(utime + stime of the node's process, /proc/PID/stat), the messages in and out and
whether each output kept the input's order. Rate 0: as fast as the publisher goes (the
ROS 1 node then gets --fast-ros1-rate, 200x). ``--profile`` samples the ROS 2 node with
py-spy (--py-spy PATH, else on PATH) and prints where its time goes.

Run from the repository root, isolated (as root in a network namespace of its own):

    scripts/ros2_isolated.sh python bench/ros2_throughput.py --rates 20 0 --repeat 2

Exits 1 when an output was lost or out of order, 2 on a usage error.
"""

import argparse
import collections
import os
import pathlib
import re
import shutil
import subprocess
import sys
import tempfile
import time

REPO_ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO_ROOT / 'tests'))

import rclpy  # noqa: E402

from testsupport.ros2_harness import OUTPUTS, Harness, NodeProcess, wheel_readings  # noqa: E402

ROS1_FIGURE = re.compile(r'^([\d.]+)x: played (\d+) wheel messages .* node CPU ([\d.]+) s = '
                         r'(\d+) us/msg', re.M)
# Not the ROS 2 environment's: the ROS 1 tools run on the system's Python and libraries.
ROS2_VARIABLES = ('VIRTUAL_ENV', 'AMENT_PREFIX_PATH', 'RMW_IMPLEMENTATION',
                  'ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_DOMAIN_ID')


def _cpu(stat):
    fields = stat.rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def cpu_seconds(pid):
    with open('/proc/%d/stat' % pid) as f:
        return _cpu(f.read())


def thread_cpu(pid):
    """{thread id: (name, CPU seconds)} of a process's threads."""
    found = {}
    for tid in os.listdir('/proc/%d/task' % pid):
        with open('/proc/%d/task/%s/stat' % (pid, tid)) as f:
            stat = f.read()
        found[tid] = (stat[stat.index('(') + 1:stat.rindex(')')], _cpu(stat))
    return found


def load_average():
    with open('/proc/loadavg') as f:
        return f.read().split()[0]


def run_ros1(rate, work_dir):
    """(CPU us per wheel message, wheel messages, its report) of live_throughput.py."""
    env = {k: v for k, v in os.environ.items() if k not in ROS2_VARIABLES}
    env['ROS_IP'] = '127.0.0.1'  # (the network namespace has only its loopback)
    done = subprocess.run([str(REPO_ROOT / 'scripts' / 'with_ros.sh'), '/usr/bin/python3',
                           str(REPO_ROOT / 'bench' / 'live_throughput.py'), '--rates', str(rate),
                           '--work-dir', str(work_dir)],
                          env=env, cwd=str(REPO_ROOT), capture_output=True, text=True)
    found = ROS1_FIGURE.search(done.stdout)
    if done.returncode not in (0, 1) or found is None:
        sys.exit('ros2_throughput: the ROS 1 run failed:\n%s%s' % (done.stdout, done.stderr))
    return int(found.group(4)), int(found.group(2)), done.stdout


def run_ros2(harness, readings, rate, work_dir, params, profile=None):
    """What the ROS 2 node did with ``readings`` published at ``rate`` (0: at once)."""
    node = NodeProcess(os.path.join(work_dir, 'ros2_node_%gx.log' % rate), *params)
    spy = None
    try:
        harness.wait_connected()
        harness.clear()
        if profile:
            spy = subprocess.Popen([profile, 'record', '--pid', str(node.pid), '--format', 'raw',
                                    '--nonblocking', '--rate', '250', '-o',
                                    os.path.join(work_dir, 'ros2_profile_%gx.txt' % rate)],
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        before, threads_before = cpu_seconds(node.pid), thread_cpu(node.pid)
        started = time.monotonic()
        harness.publish_wheels(readings, rate or None)
        played = time.monotonic() - started
        # until the node has worked off what it received and its CPU time stops growing
        last = cpu_seconds(node.pid)
        while True:
            time.sleep(1.0)
            now = cpu_seconds(node.pid)
            if now - last < 0.02 and harness.count('/odom') >= len(readings):
                break
            if now - last < 0.02 and time.monotonic() - started > 600:
                break
            last = now
        cpu = last - before
        threads = collections.Counter()
        for tid, (name, seconds) in thread_cpu(node.pid).items():
            # the threads' names: python3 (the main, the take and the work thread), dds.*
            threads[name.split('.')[0] if name.startswith('dds.') else name] += \
                seconds - threads_before.get(tid, (name, 0.0))[1]
        time.sleep(1.0)
        _, node_counts = harness.diagnostics()
    finally:
        if spy is not None:
            spy.send_signal(2)
            spy.wait()
        node.stop()
    counts = {}
    for topic in OUTPUTS:
        messages = harness.messages(topic)
        stamps = [(t.header.stamp.sec, t.header.stamp.nanosec) for m in messages
                  for t in (m.transforms if topic == '/tf' else [m])]
        counts[topic] = (len(stamps), all(a < b for a, b in zip(stamps, stamps[1:])))
    return {'cpu': cpu, 'played': played, 'counts': counts, 'threads': threads,
            'received': node_counts.get('input messages', '?'),
            'published': node_counts.get('odometry published', '?')}


def print_ros2(rate, result, count):
    per_message = result['cpu'] / count
    print('ROS 2 %s: published %d wheel messages in %.2f s; node CPU %.2f s = %.0f us/msg; '
          'the node received %s and published %s odometry updates'
          % ('%gx' % rate if rate else 'as fast as the publisher', count, result['played'],
             result['cpu'], 1e6 * per_message, result['received'], result['published']))
    print('  CPU by thread (us/msg): ' + ', '.join(
        '%s %.0f' % (name, 1e6 * seconds / count)
        for name, seconds in result['threads'].most_common() if seconds > 0.01))
    complete = True
    for topic, (out, ordered) in result['counts'].items():
        complete = complete and out == count and ordered
        print('  %-12s in %6d out %6d lost %5d  %s' % (topic, count, out, count - out,
                                                      'in order' if ordered else 'OUT OF ORDER'))
    return complete


def print_profile(path, top=40):
    """py-spy's raw samples: the share of the functions most often on the stack."""
    if not os.path.exists(path):
        return
    total, inclusive = 0, collections.Counter()
    with open(path) as stream:
        for line in stream:
            stack, _, count = line.rstrip().rpartition(' ')
            total += int(count)
            for frame in set(stack.split(';')):
                inclusive[frame] += int(count)
    print('  profile (%d samples of the node\'s threads at work): share of samples with the '
          'function on the stack' % total)
    for frame, count in inclusive.most_common(top):
        print('  %5.1f%%  %s' % (100.0 * count / total, frame[:110]))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--rates', type=float, nargs='+', default=[20.0, 0.0],
                        help='publishing rates, multiples of the bag pace; 0: as fast as the '
                        'publisher goes (default: 20 0)')
    parser.add_argument('--repeat', type=int, default=1, help='runs of each (interleaved)')
    parser.add_argument('--fast-ros1-rate', type=float, default=200.0,
                        help="the ROS 1 node's rosbag play rate beside rate 0 (default 200)")
    parser.add_argument('--no-ros1', action='store_true', help='only the ROS 2 node')
    parser.add_argument('--param', action='append', default=[], metavar='NAME:=VALUE',
                        help='a parameter of the ROS 2 node (repeatable)')
    parser.add_argument('--profile', action='store_true', help='sample the ROS 2 node with py-spy')
    parser.add_argument('--py-spy', default=shutil.which('py-spy'), help='py-spy to use')
    parser.add_argument('--work-dir', default=os.path.join(tempfile.gettempdir(),
                                                           'project1_live_throughput'),
                        help="live_throughput.py's work dir: the long bag, logs, profiles")
    args = parser.parse_args(argv)
    if args.profile and not args.py_spy:
        parser.error('--profile needs py-spy (--py-spy PATH)')
    os.makedirs(args.work_dir, exist_ok=True)
    bag = os.path.join(args.work_dir, 'course_x2.bag')
    params = [item for p in args.param for item in ('-p', p)]
    print('load average before: %s' % load_average())
    rclpy.init()
    harness = Harness('ros2_throughput')
    complete = True
    figures = collections.defaultdict(list)
    try:
        readings = None
        for _ in range(args.repeat):
            for rate in args.rates:
                if not args.no_ros1:
                    ros1_rate = rate or args.fast_ros1_rate
                    us, _, report = run_ros1(ros1_rate, args.work_dir)
                    figures['ROS 1', rate].append(us)
                    print('ROS 1 %gx: node CPU %d us/msg (bench/live_throughput.py)'
                          % (ros1_rate, us))
                if readings is None:
                    if not os.path.exists(bag):
                        sys.exit('ros2_throughput: no %s: run without --no-ros1 once (the ROS 1 '
                                 'run builds it)' % bag)
                    readings = wheel_readings(bag)
                result = run_ros2(harness, readings, rate, args.work_dir, params,
                                  args.py_spy if args.profile else None)
                figures['ROS 2', rate].append(round(1e6 * result['cpu'] / len(readings)))
                complete = print_ros2(rate, result, len(readings)) and complete
                if args.profile:
                    print_profile(os.path.join(args.work_dir, 'ros2_profile_%gx.txt' % rate))
                sys.stdout.flush()
    finally:
        harness.close()
        rclpy.try_shutdown()
    print('\nnode CPU per wheel message (us), every run:')
    for rate in args.rates:
        ros1, ros2 = figures['ROS 1', rate], figures['ROS 2', rate]
        ratio = ' = %.2fx the ROS 1 node' % (sum(ros2) / sum(ros1)) if ros1 else ''
        print('  %-26s ROS 1 %-16s ROS 2 %s%s' % (
            '%gx' % rate if rate else 'as fast as the publisher',
            ', '.join(map(str, ros1)) or '-', ', '.join(map(str, ros2)), ratio))
    print('load average after: %s' % load_average())
    print('\nall outputs complete and in order' if complete else '\nOUTPUTS LOST OR REORDERED')
    return 0 if complete else 1


if __name__ == '__main__':
    sys.exit(main())
