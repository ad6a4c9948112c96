"""README.md's headline table, made from the figures the benchmark scripts wrote into
docs/benchmarks.md (never copied by hand): ``headline_lines(benchmarks_document)``.
bench/run_all.py rewrites README's ``<!-- bench:headline -->`` block with it, and a unit test
fails when the README's block differs from what docs/benchmarks.md gives."""

import re

import results_doc


def _search(pattern, lines, what):
    for line in lines:
        match = re.search(pattern, line)
        if match:
            return match
    raise ValueError('docs/benchmarks.md: no %s' % what)


def _held_out(lines, parts):
    """The block's mean RMSE (m) over ``parts`` held-out parts."""
    match = _search(r'mean RMSE ([0-9.]+) m, .* over %d parts' % parts, lines,
                    'held-out mean RMSE over %d parts' % parts)
    return float(match.group(1))


def headline_lines(document):
    holdout = results_doc.block(document, 'calibration_holdout')
    live = results_doc.block(document, 'live_throughput')
    offline = results_doc.block(document, 'offline_throughput')
    node_20x = _search(r'^20x: .* = ([0-9]+) us/msg', live, 'node CPU at 20x').group(1)
    complete = _search(r'rates with every output recorded and in order: (.*)$', live,
                       'rates with every output').group(1)
    bag2 = _search(r'^bag2\.bag .* ([0-9.]+)s \(([0-9]+)x\) +[0-9.]+s +[0-9.]+s', offline,
                   'bag2 offline row')
    rows = [
        ('the equations of the original, Euler and RK',
         'the node\'s /odom equals them to 1e-9 on every message of both course bags',
         '[test_course_bags.py](tests/ros/test_course_bags.py)'),
        ('live and offline', 'odometry_from_bag writes the same bytes the node publishes',
         '[test_offline_matches_live.py](tests/ros/test_offline_matches_live.py)'),
        ('calibration, error on held-out data',
         'mean ATE %.3f m over the halves of bag1 and bag2, %.3f m over their thirds, each '
         'part calibrated on all the rest' % (_held_out(holdout, 4), _held_out(holdout, 6)),
         '[calibration](docs/calibration.md), '
         '[benchmarks](docs/benchmarks.md#calibration-held-out)'),
        ('node CPU per wheel message, 20x',
         '%s us (the original C++ node: 291-308 us, measured the same way)' % node_20x,
         '[benchmarks](docs/benchmarks.md#live-throughput), '
         '[decisions](docs/decisions.md#the-odometry-nodes-input-and-output)'),
        ('nothing lost', 'every output of every wheel message, in order, at %s' % complete,
         '[benchmarks](docs/benchmarks.md#live-throughput)'),
        ('odometry_from_bag over bag2 (103 s)', '%s s, %sx real time' % (bag2.group(1),
                                                                        bag2.group(2)),
         '[benchmarks](docs/benchmarks.md#offline-throughput)'),
    ]
    return ['| what | result | where measured |', '|---|---|---|'] + [
        '| %s | %s | %s |' % row for row in rows]
