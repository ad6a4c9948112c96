#!/usr/bin/env python3
"""Memory of odometry_from_bag on a large bag: it streams, so its peak stays flat.

Builds (once, in --work-dir) a course-format bag of about --gigabytes by joining copies of
the course bags end to end (header stamps and bag times shifted so that time runs on; the
ticks restart, which the odometry takes as a counter reset, once per seam), runs
`odometry_from_bag` on it as a process and prints the input's size, the wall time and the
process's peak resident memory, beside the same figures for bag1.

    scripts/with_ros.sh /usr/bin/python3 bench/offline_memory.py [--gigabytes 1]
"""

import argparse
import os
import pathlib
import struct
import subprocess
import sys
import time

from project1.bags.access import open_raw_bag
from project1.bags.records import RawMessage
from project1.bags.ros1_bag import BagWriter

REPO_ROOT = pathlib.Path(__file__).resolve().parent.parent
DEFAULT_BAGS = [REPO_ROOT.parent / 'shared' / 'bags' / name for name in ('bag1.bag', 'bag2.bag')]
COMMAND = REPO_ROOT / 'src' / 'project1' / 'nodes' / 'odometry_from_bag'
STAMPED = ('sensor_msgs/JointState', 'geometry_msgs/PoseStamped')  # a Header first
_TIME = struct.Struct('<II')
NS = 1000000000


def build_long_bag(bags, target_bytes, out):
    """Copies of ``bags`` one after the other until ``target_bytes``; its size."""
    offset = 0
    with BagWriter(out) as writer:
        while os.path.getsize(out) < target_bytes:
            for path in bags:
                with open_raw_bag(path) as bag:
                    first = last = None
                    for message in bag.messages():
                        time_ns = message.secs * NS + message.nsecs
                        first = time_ns if first is None else first
                        last = time_ns
                        shifted = time_ns + offset
                        data = message.data
                        if message.connection.datatype in STAMPED:
                            data = bytearray(data)
                            secs, nsecs = _TIME.unpack_from(data, 4)
                            _TIME.pack_into(data, 4, *divmod(secs * NS + nsecs + offset, NS))
                        writer.write(RawMessage(message.connection, shifted // NS,
                                                shifted % NS, bytes(data)))
                offset += last - first + NS
    return os.path.getsize(out)


def run(path, out):
    """(wall s, peak resident MB) of odometry_from_bag IN --output OUT as a process.

    Measured by /usr/bin/time: a child forked from this (large) process would count this
    one's memory too, before its exec."""
    started = time.perf_counter()
    result = subprocess.run(['/usr/bin/time', '-f', 'maxrss %M', sys.executable, str(COMMAND),
                             str(path), '--output', str(out)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, universal_newlines=True)
    wall = time.perf_counter() - started
    if result.returncode != 0:
        raise SystemExit('offline_memory: odometry_from_bag failed on %s' % path)
    kilobytes = [line for line in result.stderr.splitlines() if line.startswith('maxrss ')]
    return wall, int(kilobytes[-1].split()[1]) / 1024.0


def measure(gigabytes=1.0, work_dir='/tmp/offline_memory', bags=DEFAULT_BAGS):
    os.makedirs(work_dir, exist_ok=True)
    long_bag = os.path.join(work_dir, 'long_%gGB.bag' % gigabytes)
    if not os.path.exists(long_bag):
        build_long_bag([str(b) for b in bags], gigabytes * 1e9, long_bag + '.part')
        os.rename(long_bag + '.part', long_bag)
    out = os.path.join(work_dir, 'out.bag')
    small = run(bags[0], out)
    large = run(long_bag, out)
    os.remove(out)
    return {'small': (str(bags[0]), os.path.getsize(str(bags[0])), small),
            'large': (long_bag, os.path.getsize(long_bag), large)}


def report_lines(figures):
    lines = ['%-40s %10s %9s %12s' % ('input', 'size (MB)', 'wall (s)', 'peak RSS (MB)')]
    for path, size, (wall, rss) in (figures['small'], figures['large']):
        lines.append('%-40s %10.0f %9.2f %12.0f' % (os.path.basename(path), size / 1e6, wall,
                                                    rss))
    return lines


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--gigabytes', type=float, default=1.0)
    parser.add_argument('--work-dir', default='/tmp/offline_memory')
    args = parser.parse_args(argv)
    missing = [str(b) for b in DEFAULT_BAGS if not b.is_file()]
    if missing:
        sys.exit('offline_memory: bag not found: %s' % ', '.join(missing))
    print('\n'.join(report_lines(measure(args.gigabytes, args.work_dir))))


if __name__ == '__main__':
    main()
