#!/usr/bin/env python3
"""Counts test cases in JUnit XML result files: prints 'tests: N passed, N failed, N skipped'
and exits 1 when a case failed (or a file is unreadable).

rostest writes two files per .test: rosunit-*.xml with the test node's cases, and
rostest-*.xml with one case for the whole launch. The launch case counts only when it
failed (a crashed or timed-out test node leaves no cases of its own).
"""

import os
import sys
import xml.etree.ElementTree as ElementTree


def count(paths):
    passed = failed = skipped = 0
    for path in paths:
        try:
            root = ElementTree.parse(path).getroot()
        except (OSError, ElementTree.ParseError) as error:
            print('unreadable test results %s: %s' % (path, error), file=sys.stderr)
            failed += 1
            continue
        launch_level = os.path.basename(path).startswith('rostest-')
        for case in root.iter('testcase'):
            if case.find('failure') is not None or case.find('error') is not None:
                failed += 1
            elif launch_level:
                continue
            elif case.find('skipped') is not None:
                skipped += 1
            else:
                passed += 1
    return passed, failed, skipped


if __name__ == '__main__':
    passed, failed, skipped = count(sys.argv[1:])
    print('tests: %d passed, %d failed, %d skipped' % (passed, failed, skipped))
    sys.exit(1 if failed else 0)
