#!/usr/bin/env python3
"""Runs every benchmark, prints the figures and writes them to docs/benchmarks.md.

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

    scripts/with_ros.sh /usr/bin/python3 bench/run_all.py [--skip-live] [--output FILE]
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
import latency  # noqa: E402
import offline_memory  # noqa: E402
import offline_throughput  # noqa: E402
import ros2_bags  # noqa: E402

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
    commit = _command(['git', 'rev-parse', '--short', 'HEAD'])
    changed = [line.split(maxsplit=1)[1] for line in _command(
        ['git', 'status', '--porcelain', '--untracked-files=no']).splitlines()]
    dirty = ' plus uncommitted changes to %s' % ', '.join(changed) if changed else ''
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
        '| commit | %s%s |' % (commit or '?', dirty),
        '| load average before | %s |' % _read('/proc/loadavg').split(' ')[0],
    ]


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


NOTES = [
    '',
    '## Reading the figures',
    '',
    '- Offline: *process* is `python3 src/project1/nodes/odometry_from_bag IN --output OUT` '
    'from start to exit; *in-proc* the same work without interpreter start-up and imports, '
    'split into *read* (project1.bags.ros1_bag: the whole file, chunk by chunk), *odometry* '
    '(JointState decoding, WheelOdometry, filling and serialising the four outputs, sorting) '
    'and *write*. `rosrun` itself adds a constant (its rospack look-up) on top. *core* is '
    'WheelOdometry.update alone on decoded messages. The rosbag columns are what rosbag\'s '
    'Python API takes to read the input and write the output, the reason project1.bags.ros1_bag '
    'exists.',
    '- ROS 2 bags: converted from bag1 and bag2 with rosbags-convert; the difference to the '
    'ROS 1 row is importing rosbags, building the type stores and converting every message '
    'read from CDR to ROS 1 bytes (rosbags\' generated code). rosbags\' own rosbag1 reader is '
    'slower than project1.bags.ros1_bag, which stays the ROS 1 path.',
    '- Latency: the probe publishes with a synchronous publisher and subscribes /odom in one '
    'process; the figure includes both serialisations and the loopback TCP hops.',
    '- Live throughput: the node\'s CPU time per message gives the rate it can sustain; '
    'above it, messages queue (none are lost while the input queue has room) and the '
    'outputs fall behind the input.',
]

# How some of the code's numbers were found; the code's comments give only the reasons.
HISTORY = [
    '',
    '## History',
    '',
    'How some of the code\'s numbers were found, when they were chosen (the comments in '
    'the code give only the reasons).',
    '',
    '- The odometry node\'s pacing credit (`project1.core.backlog.CREDIT`, 20 ms): with 5 ms (the '
    'sleep granularity alone), input close to `~max_rate` (a bag at 20x, ~980 msg/s) '
    'queued up and the 20x latency p99 was 120 ms; with 0.1 s it fell to 0.95 ms, but '
    'bursts of 100 messages went out at once and overflowed `rosbag record`\'s queues of '
    '100 at 20x; with 20 ms nothing was lost at 20x and 50x and the 20x p99 was 10-28 ms.',
    '- `/tf`: `tf2_ros.TransformBroadcaster`\'s queue of 100 dropped transforms in bursts, '
    'so the node publishes its own prepared TFMessage with a queue of 100 000 like its '
    'other outputs.',
    '- `rosbag play --queue`: with the player\'s default queue of 100, 0.2-4 % of the '
    'messages were lost before the node at 50x and above (the player\'s queue overflows '
    'while the node\'s socket thread waits for the interpreter); with `--queue 100000` the '
    'node received every message up to 400x.',
    '- Calibration fit time, bag1 + bag2: 2.4 s, then 1.3 s once the wheel speeds were '
    'prepared once per series (`project1.evaluation.metrics.WheelSteps`), then about 1 s (Calibration '
    'time above) once each whole course was integrated once per residual evaluation instead '
    'of once per overlapping window (8 times over); the estimates did not change in 6 digits.',
    '- Calibration over windows, not whole bags: fitted over whole bags the parameters '
    'absorbed what the model cannot follow. r came out 0.0688 m from bag1 alone and '
    '0.0677 m from bag2 alone (over windows: 0.06724 and 0.06741 m), l+w 0.356 m from the '
    'whole of bag2, the clock offset 0.3 s on bag2 alone, the yaw offset 0.03 rad off; on '
    'the simulated bags with unseen yaw of `tests/unit/test_calibration_batch.py` (seeds 0 '
    'and 2) r and l+w were 0.5-0.8 % off.',
    '- Test margins when the bounds were set: `tests/unit/test_simulator.py` (WheelOdometry '
    'with the true parameters against the simulated truth; seed 7, 30 s, all three methods) '
    'at most 2.4 mm and 3.8 mrad (0.7 mrad of it the start heading) against bounds of 4.3 mm '
    '(Euler 5.6 mm) and 4.8 mrad; `tests/ros/test_simulated_bag.py` (freestyle, seed 11, '
    '24 s, Euler, 1.9 m of path) 2.1 mm and 2.0 mrad against 5.1 mm and 7.7 mrad.',
    '- The node\'s hot path, 2026-12-16 (bench/live_throughput.py --rates 20, repeated on '
    'this shared machine): 512-536 us of node CPU per wheel message before the work; the '
    'self-connection on cmd_vel removed and decoding into reused messages: 315-331 us; '
    'batched connection writes (rospy_internals.batch_writes): 259-305 us in most runs, but '
    '335-434 us in others on an idle machine (with nothing else running the writer threads '
    'wake for every single message, so batches stay small); at 50-400x 148-179 us. The '
    'original C++ node, measured the same way on this machine: 291-308 us.',
    '- odometry_from_bag on bag2 (103 s): 0.6 s direct and ~1.0 s through rosrun before; '
    'project1.bags.wire (no genpy objects), a merge instead of a sort, math instead of numpy per '
    'step, and no genpy/numpy/yaml import on its path: 0.33 s direct (316x); through rosrun '
    '0.55-0.79 s (130-190x): rosrun itself takes 0.2-0.33 s (two catkin_find runs, a find).',
    '- The ground truth\'s yaw noise in the noise model, 2026-12-17: measured from the second '
    'differences of consecutive samples alone (bag1 0.0116 rad, bag2 0.0098 rad), bag2\'s '
    'heading_variance_per_metre came out 0.00129 rad^2/m against bag1\'s 0.000121, and over '
    'the held-out thirds the ellipses were 3.40 times the errors (98.5 % inside). Consecutive '
    'updates\' heading errors were anti-correlated (lag-1 -0.58 in bag2, -0.35 in bag1), and '
    'bag2\'s yaw scatters by 0.016 rad while the robot stands. Measured at the updates\' '
    'scale from single updates and pairs (noise.endpoint_yaw_variance): 0.0104 and 0.0145 '
    'rad; the per-metre heading terms 8.4e-5 and 3.8e-4; thirds 2.62 (98.1 %), halves 1.11 '
    '(96.1 %). Runs of up to 4 or 8 updates instead of 2 read the simulated slip\'s heading '
    'term 25-29 % low (single updates and pairs: 8 % low); the lag-1 covariance alone left '
    '80.3 % inside the ellipses over the halves.',
    '- The 1-sigma between recordings (holdout.recording_spread), 2026-12-17: with the other '
    'bags cut into parts as well (as bench/calibration_holdout.py did before), the halves\' '
    'jackknife gave r 0.000107 m and l+w 0.00073 m; with the other bags whole, as the '
    'calibration sees them, r 0.000120 m and l+w 0.0030 m (thirds: 0.000121, 0.0026). On two '
    'simulated 40 s recordings whose radius differs by 1 %, that jackknife gave 0.000245 m '
    'while each recording alone lay 0.0005 m from the estimate of both: the parts of a '
    'recording share its radius. Hence the second figure, the spread of the bags calibrated '
    'alone (0.000433 m there, 0.000116 m on the shipped bags), and the larger one reported.',
    '- The node\'s writes, 2026-12-17 (bench/live_throughput.py --rates 20, idle machine): '
    'batched connection writes with a writer thread per connection 302 us of node CPU per '
    'wheel message; one shared writer (project1.ros1.socket_writer) 174-227 us; with the noise '
    'model loaded 191-220 us.',
    '- Deferring the shared writer\'s wake to the end of one wheel message\'s four publishes '
    '(one wake, no wait for the interpreter in between), 2026-12-17: 175-209 us of node CPU '
    'per wheel message at 20x against 185-222 us without, interleaved runs: no gain beyond '
    'the run-to-run spread, not kept.',
]


def section(title, command, lines):
    return ['', '## %s' % title, '', '`%s`' % command, '', '```'] + lines + ['```']


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--skip-live', action='store_true', help='no live throughput runs')
    parser.add_argument('--output', default=str(REPO_ROOT / 'docs' / 'benchmarks.md'))
    args = parser.parse_args(argv)
    machine = machine_lines()
    sections = []

    def record(title, command, lines):
        print('\n== %s\n%s' % (title, '\n'.join(lines)), flush=True)
        sections.extend(section(title, command, lines))

    with tempfile.TemporaryDirectory(prefix='project1_bench_') as work_dir:
        record('Offline throughput', 'bench/offline_throughput.py',
               offline_throughput.report_lines(offline_throughput.measure()))
        record('Offline memory', 'bench/offline_memory.py --gigabytes 1',
               offline_memory.report_lines(offline_memory.measure(
                   1.0, os.path.join(work_dir, 'offline_memory'))))
        record('Calibration time', 'bench/calibration_time.py',
               calibration_time.report_lines(calibration_time.measure()))
        record('Calibration held out', 'bench/calibration_holdout.py',
               calibration_holdout.report_lines(calibration_holdout.read_courses()))
        record('ROS 2 bags', 'bench/ros2_bags.py', ros2_bags.report_lines(ros2_bags.measure()))
        latency_dir = os.path.join(work_dir, 'latency')
        os.makedirs(latency_dir)
        record('Latency', 'bench/latency.py',
               latency.report_lines(latency.measure(port=next(PORTS), work_dir=latency_dir)))
        if not args.skip_live:
            lines, _ = run_live(work_dir)
            record('Live throughput', 'bench/live_throughput.py --rates %s'
                   % ' '.join('%g' % r for r in LIVE_RATES), lines)
    machine.append('| load average after | %s |' % _read('/proc/loadavg').split(' ')[0])
    document = [
        '# Benchmarks',
        '',
        'Written by `scripts/with_ros.sh /usr/bin/python3 bench/run_all.py`; each section '
        'names the script that measures it alone. Benchmarks are not tests: nothing asserts '
        'a time, and CI times nothing.',
        '',
        'The machine below has 2 cores and may run other work at the same time (builds, test '
        'suites): figures are the best of a few runs where the script repeats, '
        'and can be off by tens of percent from a quiet machine; the load averages before '
        'and after are given.',
        '',
    ] + machine + sections + NOTES + HISTORY
    with open(args.output, 'w') as stream:
        stream.write('\n'.join(document) + '\n')
    print('\nwrote %s' % args.output)


if __name__ == '__main__':
    main()
