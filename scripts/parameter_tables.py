#!/usr/bin/env python3
"""The nodes' parameter tables (Markdown), generated from their definitions
(project1.core.parameters, project1_calibration.parameters).

    parameter_tables.py [KEY ...]          print the tables, each between its markers
    parameter_tables.py --write [KEY ...]  rewrite them in README.md and docs/*.md
    parameter_tables.py --check [KEY ...]  exit status 1 if a table there differs

A docs table is whatever stands between ``<!-- parameters:KEY ... -->`` (the rest of that
line is free text) and ``<!-- /parameters:KEY -->``; KEY is one of TABLES. Run with
/usr/bin/python3 (scripts/with_ros.sh or not: the packages' sources are on the path).
"""

import argparse
import glob
import os
import re
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# After what is there: a built workspace's devel space wins, the sources otherwise.
sys.path.extend(os.path.join(ROOT, 'src', package, 'src')
                for package in ('project1', 'project1_calibration'))

from project1.core.parameters import ODOMETRY_NODE_PARAMETERS, markdown_table  # noqa: E402
from project1_calibration.parameters import CALIBRATION_NODE_PARAMETERS  # noqa: E402

TABLES = {'odometry_node': ODOMETRY_NODE_PARAMETERS,
          'calibration_node': CALIBRATION_NODE_PARAMETERS}
MARKED = re.compile(r'(<!-- parameters:([\w-]+)\b[^\n]*?-->\n)(.*?)(<!-- /parameters:\2 -->)',
                    re.S)


def doc_files(root=ROOT):
    """README.md and docs/*.md: where marked tables may stand."""
    return [os.path.join(root, 'README.md')] + sorted(glob.glob(os.path.join(root, 'docs',
                                                                           '*.md')))


def marked_keys(text):
    """The keys of the marked tables in ``text``, in order."""
    return [match.group(2) for match in MARKED.finditer(text)]


def rewrite(text, keys=None):
    """``text`` with each marked table (of ``keys``, all if None) as generated; ValueError
    for a marker of no known table."""
    def table(match):
        key = match.group(2)
        if key not in TABLES:
            raise ValueError('<!-- parameters:%s --> names no table (known: %s)'
                             % (key, ', '.join(TABLES)))
        if keys is not None and key not in keys:
            return match.group(0)
        return match.group(1) + markdown_table(TABLES[key]) + match.group(4)
    return MARKED.sub(table, text)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    action = parser.add_mutually_exclusive_group()
    action.add_argument('--write', action='store_true',
                        help='rewrite the marked tables in README.md and docs/*.md')
    action.add_argument('--check', action='store_true',
                        help='exit status 1 if a marked table differs from its definitions')
    parser.add_argument('keys', nargs='*', metavar='KEY',
                        help='tables to print or write (%s; default: all)' % ', '.join(TABLES))
    args = parser.parse_args(argv)
    for key in args.keys:
        if key not in TABLES:
            parser.error('no table %r (known: %s)' % (key, ', '.join(TABLES)))
    keys = args.keys or list(TABLES)
    if not (args.write or args.check):
        for key in keys:
            sys.stdout.write('<!-- parameters:%s -->\n%s<!-- /parameters:%s -->\n\n'
                             % (key, markdown_table(TABLES[key]), key))
        return 0
    stale = []
    for path in doc_files():
        with open(path) as stream:
            text = stream.read()
        try:
            new = rewrite(text, keys)
        except ValueError as error:
            sys.stderr.write('%s: %s\n' % (os.path.relpath(path, ROOT), error))
            return 1
        if new != text:
            stale.append(os.path.relpath(path, ROOT))
            if args.write:
                with open(path, 'w') as stream:
                    stream.write(new)
    if stale:
        sys.stderr.write('%s %s\n' % ('rewrote' if args.write else 'out of date:',
                                      ', '.join(stale)))
    return 1 if stale and args.check else 0


if __name__ == '__main__':
    sys.exit(main())
