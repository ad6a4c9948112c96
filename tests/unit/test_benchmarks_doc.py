"""docs/benchmarks.md's figures are blocks that bench/run_all.py writes: one per benchmark it
runs, replaced whole, the prose around them kept."""

import ast
import os
import re
import sys

import pytest

TOP = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(TOP, 'bench'))
import headline  # noqa: E402
import results_doc  # noqa: E402

DOCUMENT = 'intro\n<!-- bench:a -->\nold 1\nold 2\n<!-- /bench:a -->\nmiddle\n' \
           '<!-- bench:b -->\n<!-- /bench:b -->\nend\n'


def test_a_block_is_replaced_whole_and_the_prose_kept():
    new = results_doc.replace_block(DOCUMENT, 'a', ['new'])
    assert new == DOCUMENT.replace('old 1\nold 2\n', 'new\n')
    assert results_doc.block(new, 'a') == ['new']
    assert results_doc.block(results_doc.replace_block(new, 'b', ['x', 'y']), 'b') == ['x', 'y']


def test_a_missing_block_is_an_error():
    with pytest.raises(results_doc.MissingBlock, match='bench:c'):
        results_doc.replace_block(DOCUMENT, 'c', ['x'])


def run_all_benchmarks():
    """The names of run_all.py's BENCHMARKS table (read from its source: it imports ROS)."""
    with open(os.path.join(TOP, 'bench', 'run_all.py')) as stream:
        tree = ast.parse(stream.read())
    for node in tree.body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], 'id', '') == 'BENCHMARKS':
            return [key.value for key in node.value.keys]
    raise AssertionError('run_all.py has no BENCHMARKS table')


def test_every_benchmark_has_its_block_in_the_docs():
    with open(os.path.join(TOP, 'docs', 'benchmarks.md')) as stream:
        document = stream.read()
    names = run_all_benchmarks()
    assert 'offline_throughput' in names
    for name in names + ['machine']:
        assert results_doc.block(document, name), name


def test_the_readme_headline_table_is_made_from_the_benchmarks_figures():
    with open(os.path.join(TOP, 'docs', 'benchmarks.md')) as stream:
        benchmarks = stream.read()
    with open(os.path.join(TOP, 'README.md')) as stream:
        readme = stream.read()
    assert results_doc.block(readme, 'headline') == headline.headline_lines(benchmarks)


def test_the_headline_follows_the_figures():
    with open(os.path.join(TOP, 'docs', 'benchmarks.md')) as stream:
        benchmarks = stream.read()
    live = results_doc.block(benchmarks, 'live_throughput')
    changed = [re.sub(r'= [0-9]+ us/msg', '= 999 us/msg', line) if line.startswith('20x:')
               else line for line in live]
    rows = headline.headline_lines(results_doc.replace_block(benchmarks, 'live_throughput',
                                                             changed))
    assert any('| 999 us' in row for row in rows)
