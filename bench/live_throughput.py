#!/usr/bin/env python3
"""Throughput of the live odometry node: a long course-format bag played fast, outputs recorded.

Builds (once, in /tmp) a course-format bag of several minutes by joining the course bags
end to end (stamps shifted so that time runs on, encoder ticks offset so that each seam
is a standstill), then for each rate: starts a ROS master, `roslaunch project1
project1.launch`, `rosbag record` of every output, `rosbag play --queue PLAYER_QUEUE -r RATE`
(``--player-queue 100`` for rosbag's default), and prints the
messages in and out per topic, whether each output topic kept the input's order, the
node's CPU time per message and the rate that this CPU time allows.

Run through scripts/with_ros.sh:

    scripts/with_ros.sh /usr/bin/python3 bench/live_throughput.py --rates 100 200

``--harness-alone`` plays the node's outputs (computed offline by odometry_from_bag, at the
input's times) straight into rosbag record, without the node: what the player and the
recorder let through by themselves at that rate. ``--param max_rate:=0`` and the like set
the node's private parameters; ``--profile`` samples it with py-spy.

Exits 1 when an output was lost or out of order at some rate, 2 on a usage error.
"""

import argparse
import os
import pathlib
import shutil
import socket
import sys
import tempfile
import time
import xmlrpc.client

import genpy
import rosbag
from ros_processes import (
    NODE,
    BenchError,
    Processes,
    start_master,
    start_odometry_node,
    subscribers,
    wait_for,
)

from project1.core.interface import POSE_TOPIC, WHEEL_TOPIC
from project1.core.odometry import WheelReader
from project1.offline.bag_odometry import odometry_for, odometry_from_bag
from project1.tools.progress import ProgressLine

REPO_ROOT = pathlib.Path(__file__).resolve().parent.parent
DEFAULT_BAGS = [REPO_ROOT.parent / 'shared' / 'bags' / name for name in ('bag1.bag', 'bag2.bag')]
# The outputs: one message on each per wheel message in.
OUTPUTS = ('/odom', '/cmd_vel', '/tf', '/wheels_rpm')
DIAGNOSTICS = '/diagnostics'  # the node's own counts: what it received and published
SEAM = 0.02  # seconds between the last message of a part and the first of the next
CALLER = '/live_throughput'
# rosbag play's outgoing queue (its --queue; rosbag's default of 100 drops messages above
# ~50x here, before they reach the node, while the node's socket thread waits for the GIL).
PLAYER_QUEUE = 100000


# --- the long bag ---------------------------------------------------------------------------

def _shift(stamp, offset):
    return genpy.Time.from_sec(stamp.to_sec() + offset) if offset else stamp


def build_long_bag(out_path, parts):
    """Joins course bags: time runs on across seams and the ticks continue; returns the count."""
    reader = WheelReader()
    end = None         # last wheel stamp written (seconds)
    last_ticks = None  # WHEELS order, as written
    total = sum(_message_count(path) for path in parts)
    progress = ProgressLine('building %s' % out_path)
    written = 0
    with rosbag.Bag(str(out_path), 'w') as out:
        for path in parts:
            with rosbag.Bag(str(path)) as bag:
                _, first, _ = next(bag.read_messages(topics=[WHEEL_TOPIC]))
                offset = 0.0 if end is None else end + SEAM - first.header.stamp.to_sec()
                tick_offset = None
                for topic, msg, record_time in bag.read_messages(topics=[WHEEL_TOPIC, POSE_TOPIC]):
                    msg.header.stamp = _shift(msg.header.stamp, offset)
                    if topic == WHEEL_TOPIC:
                        indices = reader.indices(msg.name)
                        if indices is None or not msg.position:
                            raise BenchError('%s: a wheel message without the four wheels' % path)
                        if tick_offset is None:
                            tick_offset = [0.0 if last_ticks is None else
                                           last_ticks[k] - msg.position[i]
                                           for k, i in enumerate(indices)]
                        position = list(msg.position)
                        for index, delta in zip(indices, tick_offset):
                            position[index] += delta
                        msg.position = position
                        last_ticks = [position[i] for i in indices]
                        end = msg.header.stamp.to_sec()
                    out.write(topic, msg, _shift(record_time, offset))
                    written += 1
                    if written % 2000 == 0:
                        progress(written, total)
    progress(total, total)
    return _wheel_count(out_path)


def _message_count(path, topics=None):
    try:
        with rosbag.Bag(str(path)) as bag:
            return bag.get_message_count(topic_filters=topics)
    except (OSError, rosbag.ROSBagException) as error:
        raise BenchError('cannot read bag %s: %s' % (path, error))


def _is_fresh(path, sources):
    """True when ``path`` exists and is newer than every source (a previous build)."""
    try:
        built = os.path.getmtime(path)
    except OSError:
        return False
    return all(os.path.getmtime(source) < built for source in sources)


def _wheel_count(path):
    return _message_count(path, [WHEEL_TOPIC])


# --- processes ------------------------------------------------------------------------------

def _free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _node_pid(master):
    return xmlrpc.client.ServerProxy(master.lookupNode(NODE)).getPid(CALLER)[2]


def _cpu_seconds(pid):
    with open('/proc/%d/stat' % pid) as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _load_average():
    with open('/proc/loadavg') as f:
        return f.read().split()[0]


# --- one run --------------------------------------------------------------------------------

def run_rate(bag_path, wheel_count, rate, port, work_dir, profile=False, params=(),
             player_queue=PLAYER_QUEUE, launch_args=()):
    recorded = os.path.join(work_dir, 'outputs_%gx.bag' % rate)
    processes = Processes(work_dir)
    try:
        env, master = start_master(processes, port, work_dir, CALLER)
        start_odometry_node(processes, env, master, params, launch_args)
        recorder = processes.start(
            'record', ['rosbag', 'record', '-q', '--tcpnodelay', '-O', recorded, DIAGNOSTICS]
            + list(OUTPUTS),
            env)
        wait_for(lambda: all(any(n.startswith('/record') for n in subscribers(master, topic))
                          for topic in OUTPUTS), 30, 'rosbag record')
        pid = _node_pid(master)
        if profile:
            profiler = processes.start('py-spy', [
                'py-spy', 'record', '--pid', str(pid), '--format', 'raw', '--nonblocking', '--gil',
                '--rate', '250', '-o', os.path.join(work_dir, 'profile_%gx.txt' % rate)], env)
        cpu_before = _cpu_seconds(pid)
        started = time.monotonic()
        player = processes.start('play', ['rosbag', 'play', '-q', '--queue', str(player_queue),
                                          '-r', str(rate), bag_path], env)
        player.wait()
        played = time.monotonic() - started
        # The node may still be working through what it received: wait until its CPU
        # time stops growing, then give the recorder a moment for the last outputs.
        last = _cpu_seconds(pid)
        while True:
            time.sleep(1.0)
            now = _cpu_seconds(pid)
            if now - last < 0.02:
                break
            last = now
        cpu = last - cpu_before
        time.sleep(1.0)
        processes.stop(recorder)
        if profile:
            processes.stop(profiler)
    finally:
        processes.stop_all()
    counts, node_counts, span = count_outputs(recorded)
    return {'rate': rate, 'played': played, 'cpu': cpu, 'counts': counts, 'odom_span': span,
            'node_received': node_counts.get('input messages', '?'),
            'node_published': node_counts.get('odometry published', '?'),
            'input_rate': wheel_count / played if played > 0 else float('nan')}


def run_harness_alone(outputs_bag, rate, port, work_dir):
    """The node's outputs, computed offline and recorded at their stamps, played at ``rate``
    straight into rosbag record: what the player and the recorder alone let through."""
    recorded = os.path.join(work_dir, 'harness_%gx.bag' % rate)
    processes = Processes(work_dir)
    try:
        env, _ = start_master(processes, port, work_dir, CALLER)
        recorder = processes.start(
            'record', ['rosbag', 'record', '-q', '--tcpnodelay', '-O', recorded] + list(OUTPUTS),
            env)
        player = processes.start('play', ['rosbag', 'play', '-q', '-r', str(rate),
                                          '--wait-for-subscribers', outputs_bag, '--topics']
                                 + list(OUTPUTS), env)
        player.wait()
        time.sleep(2.0)
        processes.stop(recorder)
    finally:
        processes.stop_all()
    counts, _, _ = count_outputs(recorded)
    return counts


def count_outputs(recorded):
    """Per output topic: (messages, stamps strictly increasing); and the node's last counts."""
    result = {}
    try:
        bag = rosbag.Bag(recorded)
    except (OSError, rosbag.ROSBagException) as error:
        raise BenchError('no recorded outputs in %s: %s' % (recorded, error))
    node_counts = {}
    odom_times = []
    with bag:
        last = {}
        counts = {topic: 0 for topic in OUTPUTS}
        ordered = {topic: True for topic in OUTPUTS}
        for topic, msg, record_time in bag.read_messages(topics=list(OUTPUTS) + [DIAGNOSTICS]):
            if topic == '/odom':
                odom_times.append(record_time.to_sec())
            if topic == DIAGNOSTICS:
                for status in msg.status:
                    if status.name.endswith('odometry'):
                        node_counts = {kv.key: kv.value for kv in status.values}
                continue
            stamps = [t.header.stamp for t in msg.transforms] if topic == '/tf' \
                else [msg.header.stamp]
            for stamp in stamps:
                counts[topic] += 1
                if topic in last and stamp <= last[topic]:
                    ordered[topic] = False
                last[topic] = stamp
    for topic in OUTPUTS:
        result[topic] = (counts[topic], ordered[topic])
    span = odom_times[-1] - odom_times[0] if odom_times else float('nan')
    return result, node_counts, span


def print_report(result, wheel_count, stream=sys.stdout):
    rate = result['rate']
    per_message = result['cpu'] / wheel_count
    stream.write('\n%gx: played %d wheel messages in %.2f s (%.0f msg/s in); node CPU %.2f s '
                 '= %.0f us/msg, enough for %.0f msg/s = %.0fx real time (49 Hz)\n'
                 % (rate, wheel_count, result['played'], result['input_rate'], result['cpu'],
                    1e6 * per_message, 1.0 / per_message, 1.0 / per_message / 49.0))
    stream.write('  the node received %s wheel messages and published %s odometry updates '
                 '(odom recorded over %.2f s)\n' % (result['node_received'],
                                                    result['node_published'],
                                                    result['odom_span']))
    return print_counts(result['counts'], wheel_count, stream)


def print_counts(counts, wheel_count, stream=sys.stdout):
    stream.write('  %-12s %7s %7s %6s  %s\n' % ('topic', 'in', 'out', 'lost', 'order'))
    complete = True
    for topic, (count, ordered) in counts.items():
        lost = wheel_count - count
        complete = complete and lost == 0 and ordered
        stream.write('  %-12s %7d %7d %6d  %s\n' % (topic, wheel_count, count, lost,
                                                    'in order' if ordered else 'OUT OF ORDER'))
    return complete


def _parser():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--rates', type=float, nargs='+', default=[100.0, 200.0],
                        help='rosbag play rates (default: 100 200)')
    parser.add_argument('--bag', help='a course-format bag to play (default: the course bags '
                        'joined --loops times, built in --work-dir)')
    parser.add_argument('--parts', nargs='+', default=[str(p) for p in DEFAULT_BAGS],
                        help='the bags to join (default: ../shared/bags/bag1.bag bag2.bag)')
    parser.add_argument('--loops', type=int, default=2,
                        help='how many times the parts are joined (default 2: 5.4 minutes)')
    parser.add_argument('--port', type=int, default=0,
                        help='ROS master port (default: a free one)')
    parser.add_argument('--param', action='append', default=[], metavar='NAME:=VALUE',
                        help="a private parameter of the node, e.g. max_rate:=0 (repeatable)")
    parser.add_argument('--params-file', metavar='PARAMS.yaml',
                        help="the launch file's params_file (e.g. one with a noise model)")
    parser.add_argument('--player-queue', type=int, default=PLAYER_QUEUE,
                        help="rosbag play's --queue (default %(default)s; rosbag's own: 100)")
    parser.add_argument('--harness-alone', action='store_true',
                        help='instead of the node: its outputs computed offline '
                        '(odometry_from_bag), played at each rate into rosbag record')
    parser.add_argument('--profile', action='store_true',
                        help='sample the node with py-spy (collapsed stacks in --work-dir)')
    parser.add_argument('--work-dir', default=os.path.join(tempfile.gettempdir(),
                                                           'project1_live_throughput'),
                        help='where the long bag, recordings and logs go')
    return parser


def main(argv=None):
    args = _parser().parse_args(argv)
    if args.loops < 1 or any(rate <= 0 for rate in args.rates):
        _parser().error('--loops and --rates must be positive')
    params = [tuple(p.split(':=', 1)) for p in args.param]
    if any(len(p) != 2 or not p[0] for p in params):
        _parser().error('--param takes NAME:=VALUE')
    if shutil.which('roscore') is None:
        sys.exit('live_throughput: roscore not found: run through scripts/with_ros.sh')
    if args.profile and shutil.which('py-spy') is None:
        sys.exit('live_throughput: --profile needs py-spy (pip install py-spy)')
    os.makedirs(args.work_dir, exist_ok=True)
    try:
        if args.bag:
            bag_path = args.bag
            wheel_count = _wheel_count(bag_path)
        else:
            for part in args.parts:
                if not os.path.isfile(part):
                    raise BenchError('bag not found: %s (give --parts or --bag)' % part)
            bag_path = os.path.join(args.work_dir, 'course_x%d.bag' % args.loops)
            if _is_fresh(bag_path, args.parts):
                wheel_count = _wheel_count(bag_path)
            else:
                wheel_count = build_long_bag(bag_path, list(args.parts) * args.loops)
        with rosbag.Bag(bag_path) as bag:
            duration = bag.get_end_time() - bag.get_start_time()
        print('bag %s: %d wheel messages, %.1f s; load average before: %s'
              % (bag_path, wheel_count, duration, _load_average()))
        complete = True
        if args.harness_alone:
            outputs_bag = os.path.join(args.work_dir, 'offline_outputs.bag')
            if not _is_fresh(outputs_bag, [bag_path]):
                odometry_from_bag(bag_path, outputs_bag, odometry_for()[0])
        for rate in args.rates:
            port = args.port or _free_port()
            if args.harness_alone:
                counts = run_harness_alone(outputs_bag, rate, port, args.work_dir)
                print('\n%gx, no node: rosbag play of the outputs into rosbag record' % rate)
                complete = print_counts(counts, wheel_count) and complete
            else:
                result = run_rate(bag_path, wheel_count, rate, port, args.work_dir,
                                  args.profile, params, args.player_queue,
                                  ['params_file:=' + os.path.abspath(args.params_file)]
                                  if args.params_file else [])
                complete = print_report(result, wheel_count) and complete
            print('  load average after: %s' % _load_average())
    except BenchError as error:
        sys.exit('live_throughput: %s' % error)
    print('\nall outputs complete and in order' if complete else '\nOUTPUTS LOST OR REORDERED')
    return 0 if complete else 1


if __name__ == '__main__':
    sys.exit(main())
