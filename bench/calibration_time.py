#!/usr/bin/env python3
"""Calibration time: `calibrate bag1 bag2` as a user runs it, best of --repeats runs.

Prints the command's wall time (interpreter start-up included) and its own split: reading
the bags, the trajectory fit (iterations, odometry runs).

    scripts/with_ros.sh /usr/bin/python3 bench/calibration_time.py [--bags B1 B2]
"""

import argparse
import os
import pathlib
import re
import subprocess
import sys
import tempfile
import time

REPO_ROOT = pathlib.Path(__file__).resolve().parent.parent
DEFAULT_BAGS = [REPO_ROOT.parent / 'shared' / 'bags' / name for name in ('bag1.bag', 'bag2.bag')]
COMMAND = REPO_ROOT / 'src' / 'project1_calibration' / 'nodes' / 'calibrate'
# calibrate's closing line, e.g. "calibrated 2 bag(s) in 6.72 s (reading 0.30 s, trajectory
# fit 1.07 s: 13 iterations, 76 residual evaluations; 4 calibrations for the 1-sigma between
# recordings 4.41 s)"
SUMMARY = re.compile(r'calibrated (\d+) bag\(s\) in ([\d.]+) s \(reading ([\d.]+) s, '
                     r'trajectory fit ([\d.]+) s: (\d+) iterations, (\d+) ([a-z ]+); '
                     r'(\d+) calibrations for the 1-sigma between recordings ([\d.]+) s\)')


def measure(bags=DEFAULT_BAGS, repeats=3):
    best = None
    with tempfile.TemporaryDirectory(prefix='calibration_time_') as work_dir:
        for _ in range(repeats):
            started = time.perf_counter()
            run = subprocess.run([sys.executable, str(COMMAND)] + [str(b) for b in bags]
                                 + ['--output', os.path.join(work_dir, 'params.yaml')],
                                 capture_output=True, text=True)
            wall = time.perf_counter() - started
            if run.returncode != 0:
                raise RuntimeError('calibrate failed: %s' % run.stderr.strip())
            match = SUMMARY.search(run.stdout)
            if match is None:
                raise RuntimeError('no summary line in the calibrate output:\n%s' % run.stdout)
            result = {'wall': wall, 'bags': int(match.group(1)),
                      'command': float(match.group(2)), 'reading': float(match.group(3)),
                      'fit': float(match.group(4)), 'iterations': int(match.group(5)),
                      'evaluations': int(match.group(6)), 'evaluated': match.group(7),
                      'spread_calibrations': int(match.group(8)),
                      'spread': float(match.group(9)), 'summary': match.group(0)}
            if best is None or wall < best['wall']:
                best = result
    best['repeats'] = repeats
    return best


def report_lines(figures):
    return ['calibrate %d bags: %.2f s wall (python3 start-up included); the command reports: '
            '%.2f s = reading %.2f s + trajectory fit %.2f s (%d iterations, %d %s) '
            '+ %d calibrations for the 1-sigma between recordings %.2f s + the rest; best of %d'
            % (figures['bags'], figures['wall'], figures['command'], figures['reading'],
               figures['fit'], figures['iterations'], figures['evaluations'],
               figures['evaluated'], figures['spread_calibrations'], figures['spread'],
               figures['repeats'])]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--bags', nargs='+', default=[str(p) for p in DEFAULT_BAGS])
    parser.add_argument('--repeats', type=int, default=3)
    args = parser.parse_args(argv)
    try:
        print('\n'.join(report_lines(measure(args.bags, args.repeats))))
    except RuntimeError as error:
        sys.exit('calibration_time: %s' % error)


if __name__ == '__main__':
    main()
