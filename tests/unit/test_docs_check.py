"""scripts/docs_check.py (`make docs-check`): runs the docs' shell blocks, compares what console
blocks quote with what their commands print, reports skipped blocks with their reasons, checks
relative links and their anchors by GitHub's slug rules."""

import os
import re
import sys
import textwrap

import pytest

TOP = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(TOP, 'scripts'))
import docs_check  # noqa: E402

SUMMARY = re.compile(r'^docs-check: (\d+) passed, (\d+) failed, (\d+) skipped$')


def check(capsys, tmp_path, markdown, *args, name='doc.md'):
    """(exit status, printed lines, (passed, failed, skipped)) of docs_check over one file."""
    path = tmp_path / name
    path.write_text(textwrap.dedent(markdown))
    status = docs_check.main([str(a) for a in args] + [str(path)])
    lines = capsys.readouterr().out.splitlines()
    assert SUMMARY.match(lines[-1]), lines
    assert sum(bool(SUMMARY.match(line)) for line in lines) == 1
    return status, lines, tuple(int(n) for n in SUMMARY.match(lines[-1]).groups())


def test_a_console_block_that_prints_what_it_quotes_passes(capsys, tmp_path):
    status, lines, counts = check(capsys, tmp_path, """\
        # Title

        ```console
        $ echo hello; echo world >&2
        hello
        world
        $ x=3; cd /tmp
        $ echo "$x $PWD"
        3 /tmp
        ```
        """)
    assert (status, counts) == (0, (2, 0, 0))
    assert re.match(r'ok .*doc\.md:3 \(\d+\.\d s\)$', lines[0])
    assert lines[1].endswith('doc.md: links (0)')


def test_a_console_block_that_prints_other_lines_fails_with_a_diff(capsys, tmp_path):
    status, lines, counts = check(capsys, tmp_path, """\
        ```console
        $ printf 'a\\nb\\nc\\n'
        a
        B
        c
        ```
        """)
    assert (status, counts) == (1, (1, 1, 0))
    assert re.match(r"FAIL .*doc\.md:1: `\$ printf 'a\\nb\\nc\\n'` \(line 2\): printed other",
                    lines[0])
    assert '    -B' in lines and '    +b' in lines and '     a' in lines


def test_dots_match_any_lines_and_bracketed_dots_any_text(capsys, tmp_path):
    status, _, counts = check(capsys, tmp_path, """\
        ```console
        $ seq 1 10; echo "took 0.$RANDOM s"
        1
        ...
        9
        10
        took [...] s
        $ seq 3
        ...
        $ true
        ...
        $ echo one two
        [...] two
        $ echo end
        ...
        end
        ```
        """)
    assert (status, counts) == (0, (2, 0, 0))
    assert docs_check.line_matches(['a', '...', 'd'], ['a', 'd'])
    assert not docs_check.line_matches(['a', '...', 'd'], ['a', 'b'])
    assert not docs_check.line_matches(['x [...] y'], ['x 1 y', 'extra'])
    assert not docs_check.line_matches(['a.c'], ['abc'])  # only [...] is a wildcard


def test_a_failing_console_command_fails_even_when_its_output_matches(capsys, tmp_path):
    status, lines, counts = check(capsys, tmp_path, """\
        ```console
        $ false
        $ sh -c 'echo out; exit 2'; echo "exit status $?"
        out
        exit status 2
        ```
        """)
    assert (status, counts) == (1, (1, 1, 0))
    assert '`$ false` (line 2): exit status 1' in lines[0]


def test_skips_are_reported_with_their_reason_and_a_skip_without_one_is_an_error(capsys,
                                                                                 tmp_path):
    status, lines, counts = check(capsys, tmp_path, """\
        <!-- docs-check: skip: needs rviz and a display -->
        ```sh
        rviz
        ```

        <!-- docs-check: skip -->
        ```console
        $ rqt
        ```

        <!-- docs-check: skip: -->
        ```bash
        ros2 launch x
        ```

        <!-- docs-check: skip: runs in CI -->

        ```bash
        exit 3  # a long command that CI runs itself
        ```
        """)
    assert (status, counts) == (1, (1, 4, 1))
    assert re.match(r'FAIL .*doc\.md:16: a docs-check marker belongs on the line just before',
                    lines[0])
    assert re.match(r'skip .*doc\.md:2: needs rviz and a display$', lines[1])
    assert re.match(r'FAIL .*doc\.md:7: a skip needs its reason', lines[2])
    assert re.match(r'FAIL .*doc\.md:12: a skip needs its reason', lines[3])
    assert re.match(r'FAIL .*doc\.md:18: exit status 3', lines[4])  # the misplaced marker's


def test_a_bash_block_must_succeed_line_by_line(capsys, tmp_path):
    status, lines, counts = check(capsys, tmp_path, """\
        ```bash
        echo first
        false   # a failure in the middle
        echo never
        ```

        ```sh
        test "$PWD" = "$(git rev-parse --show-toplevel)"  # from the repository root
        test "$HOME" != "$REAL_HOME"
        cd docs && test -f ../README.md
        ```
        """.replace('$REAL_HOME', os.path.expanduser('~')))
    assert (status, counts) == (1, (2, 1, 0))
    assert re.match(r'FAIL .*doc\.md:1: exit status 1 at .*doc\.md:3: false   # a failure in the '
                    r'middle; its output ended with:$', lines[0])
    assert lines[1] == '    first' and 'never' not in '\n'.join(lines)
    assert any(re.match(r'ok .*doc\.md:7 ', line) for line in lines)


def test_markers_set_the_timeout_and_the_directory_and_leftovers_are_stopped(capsys, tmp_path):
    pid_file = tmp_path / 'pid'
    status, lines, counts = check(capsys, tmp_path, """\
        <!-- docs-check: timeout=0.5 -->
        ```sh
        sleep 30
        ```

        <!-- docs-check: cwd=docs timeout=20 -->
        ```console
        $ basename "$PWD"
        docs
        $ sleep 300 & echo $! > PID_FILE
        ```

        <!-- docs-check: timeout=soon -->
        ```sh
        true
        ```
        """.replace('PID_FILE', str(pid_file)))
    assert (status, counts) == (1, (2, 2, 0))
    assert re.match(r'FAIL .*doc\.md:2: timed out after 0.5 s', lines[0])
    assert any(re.match(r'ok .*doc\.md:7 ', line) for line in lines)
    assert not os.path.exists('/proc/%s' % pid_file.read_text().strip())
    assert any(re.match(r"FAIL .*doc\.md:14: unknown docs-check option 'timeout=soon'", line)
               for line in lines)


def test_what_a_block_leaves_running_is_stopped_and_what_it_prints_then_left_out(capsys,
                                                                                 tmp_path):
    flag = tmp_path / 'started'
    status, lines, _ = check(capsys, tmp_path, """\
        ```sh
        /usr/bin/python3 -c 'if 1:
            import signal, sys, time
            signal.signal(signal.SIGINT, lambda *_: sys.exit(print("stopping", flush=True)))
            print("started", flush=True)
            open(sys.argv[1], "w").close()
            time.sleep(300)' FLAG &
        echo $! > FLAG.pid
        while [ ! -e FLAG ]; do sleep 0.05; done
        false
        ```
        """.replace('FLAG', str(flag)))
    assert status == 1 and re.match(r'FAIL .*doc\.md:1: exit status 1 at .*doc\.md:10: false',
                                    lines[0])
    assert lines[1] == '    started' and 'stopping' not in '\n'.join(lines)
    assert not os.path.exists('/proc/%s' % (tmp_path / 'started.pid').read_text().strip())


def test_other_blocks_are_not_run_and_a_line_selects_one_block(capsys, tmp_path):
    markdown = """\
        ```
        $ not a command
        ```

        ```xml
        <launch/>
        ```

        ```console
        $ echo 1
        1
        ```

        ```sh
        false
        ```
        """
    status, _, counts = check(capsys, tmp_path, markdown)
    assert (status, counts) == (1, (2, 1, 0))  # console, links; the sh block
    path = tmp_path / 'doc.md'
    assert docs_check.main(['%s:%d' % (path, 10)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 2 and re.match(r'ok .*doc\.md:9 ', out[0]) and SUMMARY.match(out[1])
    assert docs_check.main(['%s:%d' % (path, 12), '%s:%d' % (path, 4)]) == 1
    out = capsys.readouterr().out.splitlines()
    assert re.match(r'FAIL .*doc\.md:4: no shell block there$', out[0])
    assert re.match(r'ok .*doc\.md:9 ', out[1]) and len(out) == 3
    assert docs_check.main(['--list', str(path)]) == 0
    listed = capsys.readouterr().out.splitlines()
    assert [line.split(': ')[1] for line in listed] == ['console, 2 lines, run', 'sh, 1 lines, run']


def test_relative_links_and_anchors_must_resolve(capsys, tmp_path):
    (tmp_path / 'sub').mkdir()
    (tmp_path / 'sub' / 'other.md').write_text('# Other\n\n## A `code` part: here\n')
    (tmp_path / 'image.png').write_text('')
    status, lines, counts = check(capsys, tmp_path, """\
        # Doc

        [ok](sub/other.md) [ok](sub/other.md#a-code-part-here) ![ok](image.png) [ok](#doc)
        [ok](https://example.com/x.md) [ok](sub/) `[not a link](nowhere.md)`
        [missing](sub/nothing.md) and [bad anchor](sub/other.md#other-1) [own](#nope)

        [ref]: sub/gone.md

        ```sh
        # [in code](nowhere.md)
        ```
        """, '--timeout', 10)
    assert (status, counts) == (1, (1, 1, 0))
    broken = lines[lines.index([line for line in lines if 'links (9, 4 broken)' in line][0]):]
    assert broken[0].startswith('FAIL ')
    assert re.match(r'    .*doc\.md:5: sub/nothing\.md: no such file: .*sub/nothing\.md$',
                    broken[1])
    assert re.match(r'    .*doc\.md:5: sub/other\.md#other-1: no heading with that anchor in ',
                    broken[2])
    assert re.match(r'    .*doc\.md:5: #nope: no heading', broken[3])
    assert re.match(r'    .*doc\.md:7: sub/gone\.md: no such file', broken[4])


def test_github_slugs():
    lines = ['# Differences from the original C++', '## `/robot/pose`: the ground truth',
             "### The odometry's noise model", '## ROS 2 bags (rosbag2) ##', '# Notes',
             '## Notes', '#### Notes', '# Notes 1', '# Notes-1', '# [Linked](x.md) *emphasis*',
             '#not a heading', '    # indented code', '# Ünïcode wörds']
    assert docs_check.heading_slugs(lines) == [
        'differences-from-the-original-c', 'robotpose-the-ground-truth',
        'the-odometrys-noise-model', 'ros-2-bags-rosbag2', 'notes', 'notes-1', 'notes-2',
        'notes-1-1', 'notes-1-2', 'linked-emphasis', 'ünïcode-wörds']


def test_the_repository_docs_markers_are_well_formed(capsys):
    docs = [docs_check.Doc(os.path.join(TOP, name)) for name in
            ['README.md'] + ['docs/' + n for n in sorted(os.listdir(os.path.join(TOP, 'docs')))
                             if n.endswith('.md')]]
    assert any(block.kind for block in docs[0].blocks)
    assert docs_check.list_blocks(docs) == 0, capsys.readouterr().out


@pytest.mark.parametrize('console', [['output first', '$ echo'], ['', '']])
def test_a_console_block_needs_commands(console):
    block = docs_check.Block('doc.md', 1, 'console', console)
    with pytest.raises(ValueError, match='console block'):
        docs_check.console_commands(block)


def test_a_block_that_leaves_a_file_in_the_repository_fails(capsys, tmp_path, monkeypatch):
    left = iter([set(), {'stray.tum'}])
    monkeypatch.setattr(docs_check, 'untracked', lambda: next(left))
    status, lines, counts = check(capsys, tmp_path, """\
        ```bash
        true
        ```
        """)
    assert (status, counts) == (1, (1, 1, 0))
    assert 'left files in the repository' in lines[0] and '    stray.tum' in lines
