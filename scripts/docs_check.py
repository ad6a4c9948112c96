#!/usr/bin/env python3
"""Runs the shell blocks of README.md and docs/*.md, checks what they print; checks links.

Usage: docs_check.py [--list] [--timeout S] [FILE | FILE:LINE ...]  (FILE:LINE: that block)

The markup (all of it reads as ordinary Markdown on GitHub):
- ```bash, ```sh or ```shell: the block runs as one bash script under `set -e`: every
  command in it must succeed. What it prints is not compared.
- ```console: `$ command` lines (one ending in `\\` goes on, the next line's `> ` dropped),
  each followed by what it prints, stdout and stderr as a terminal shows them. Each command
  must exit 0 and print exactly those lines (trailing spaces and blank lines aside), except
  that a line `...` stands for any number of lines and `[...]` within a line for any text.
  A failing command quotes its status: `$ rosrun project1 evaluate x.bag; echo "exit $?"`.
- An HTML comment (invisible on GitHub) on the line just before the opening fence:
    <!-- docs-check: skip: needs rviz and a display -->    not run here, for that reason
    <!-- docs-check: timeout=600 cwd=docs -->             seconds (default 120); directory
- Every relative link or image, [x](path) or [x](path#anchor), names an existing file or
  directory, and an anchor a heading of the target (GitHub's slugs: lowercase, punctuation
  dropped, spaces to '-', repeats get -1, -2, ...). A file's links are one check.

Each block runs in a bash of its own (`cd` and variables carry over within a block, not to
the next) under scripts/with_ros.sh (ROS and this workspace sourced), from the repository
root (or cwd=, relative to it), stdin empty, HOME a fresh directory shared by the run,
ROS_MASTER_URI on a free port that `roscore` also takes, PYTHONUNBUFFERED=1; what a block
leaves running (`roscore &`) is stopped when it ends. Blocks run in the working tree: they
should write their outputs under /tmp. One line per check (`ok`, `FAIL` with the reason and
a diff, `skip` with the reason), then `docs-check: N passed, N failed, N skipped`; exit
status 1 when a check failed.
"""

import argparse
import difflib
import glob
import itertools
import operator
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from urllib.parse import unquote

TOP = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
KINDS = {'bash': 'script', 'sh': 'script', 'shell': 'script',
         'console': 'console', 'shell-session': 'console'}
FENCE = re.compile(r'^(\s*)(`{3,}|~{3,})\s*([^\s`]*)')
COMMENT = re.compile(r'^\s*<!--.*-->\s*$')
MARKER = re.compile(r'^\s*<!--\s*docs-check:(.*?)-->\s*$')
HEADING = re.compile(r'^ {0,3}#{1,6}\s+(.*?)(?:\s+#+)?\s*$')
LINK = re.compile(r'!?\[[^\]]*\]\(\s*<?([^)\s>]*)>?(?:\s+[^)]*)?\)')
REFERENCE = re.compile(r'^ {0,3}\[[^\]]+\]:\s*<?([^\s>]+)')
RUN = {'home': None, 'anchors': {}}  # this run's HOME for the blocks; anchors of files read


def display(path):
    path = os.path.abspath(path)
    return os.path.relpath(path, TOP) if path.startswith(TOP + os.sep) else path


class Block(object):
    """A fenced block: its info word, kind (script, console or None), lines and markers."""

    def __init__(self, name, line, info, body):
        self.name, self.line, self.info, self.body = name, line, info, body
        self.where, self.kind = '%s:%d' % (name, line), KINDS.get(info)
        self.options, self.error = {}, None

    def read_marker(self, text):
        text = text.strip()
        skip = re.match(r'skip\s*(?::\s*(.*))?$', text)
        if self.kind is None:
            self.error = 'a docs-check marker on a block that is not bash, sh or console'
        elif text.startswith('skip'):
            if skip and (skip.group(1) or '').strip():
                self.options['skip'] = skip.group(1).strip()
            else:
                self.error = 'a skip needs its reason: <!-- docs-check: skip: why not here -->'
        for word in [] if text.startswith('skip') else text.split() or ['']:
            key, _, value = word.partition('=')
            if key == 'timeout' and re.match(r'\d+(\.\d*)?$', value) and float(value) > 0:
                self.options['timeout'] = float(value)
            elif key == 'cwd' and value:
                self.options['cwd'] = value
            else:
                self.error = ('unknown docs-check option %r (known: skip: REASON, '
                              'timeout=SECONDS, cwd=DIR)' % word)


class Doc(object):
    """A Markdown file's fenced blocks, its lines outside them, and misplaced markers."""

    def __init__(self, path):
        self.path, self.name = path, display(path)
        with open(path, encoding='utf-8') as stream:
            self.lines = stream.read().splitlines()
        self.blocks, self.outside, used, i = [], [], set(), 0
        while i < len(self.lines):
            fence = FENCE.match(self.lines[i])
            if not fence:
                self.outside.append(i)
                i += 1
                continue
            indent, mark = len(fence.group(1)), fence.group(2)
            close = re.compile(r'^\s*%s{%d,}\s*$' % (re.escape(mark[0]), len(mark)))
            end = next((j for j in range(i + 1, len(self.lines)) if close.match(self.lines[j])),
                       len(self.lines))
            block = Block(self.name, i + 1, fence.group(3).lower(),
                          [line[indent:] if not line[:indent].strip() else line.lstrip()
                           for line in self.lines[i + 1:end]])
            above = i - 1
            while above >= 0 and COMMENT.match(self.lines[above]):
                if MARKER.match(self.lines[above]):
                    used.add(above)
                    block.read_marker(MARKER.match(self.lines[above]).group(1))
                above -= 1
            self.blocks.append(block)
            i = end + 1
        self.errors = [(i + 1, "a docs-check marker belongs on the line just before a shell "
                               "block's opening fence") for i in self.outside
                       if i not in used and MARKER.match(self.lines[i])]


def heading_slugs(lines):
    """GitHub's anchors of the headings among these (Markdown, outside code) lines."""
    slugs, seen = [], {}
    for heading in filter(None, map(HEADING.match, lines)):
        text = re.sub(r'!?\[([^\]]*)\]\([^)]*\)', r'\1', heading.group(1))
        text = re.sub(r'<[^>]+>', '', text).strip().lower()
        slug = base = re.sub(r'[^\w\- ]', '', text).replace(' ', '-')
        while slug in seen:
            seen[base] += 1
            slug = '%s-%d' % (base, seen[base])
        seen[slug] = 0
        slugs.append(slug)
    return slugs


def anchors(path):
    if path not in RUN['anchors']:
        doc = Doc(path)
        lines = [doc.lines[i] for i in doc.outside]
        RUN['anchors'][path] = set(heading_slugs(lines)) | set(
            re.findall(r'<a\s+(?:name|id)="([^"]+)"', '\n'.join(lines)))
    return RUN['anchors'][path]


def broken_links(doc):
    """(links, [(line, target, what is wrong)]) of the doc's relative links."""
    count, broken = 0, []
    for i in doc.outside:
        line = re.sub(r'(`+).*?\1', 'code', doc.lines[i])
        for target in LINK.findall(line) + REFERENCE.findall(line):
            if not target or re.match(r'[A-Za-z][A-Za-z0-9+.-]*:|//', target):
                continue
            count += 1
            path, _, anchor = target.partition('#')
            path = unquote(path)
            full = (os.path.join(TOP, path.lstrip('/')) if path.startswith('/') else
                    os.path.join(os.path.dirname(doc.path), path) if path else doc.path)
            if not os.path.exists(full):
                broken.append((i + 1, target, 'no such file: ' + display(full)))
            elif anchor and full.endswith('.md') and unquote(anchor) not in anchors(full):
                broken.append((i + 1, target, 'no heading with that anchor in ' + display(full)))
    return count, broken


def line_matches(quoted, got):
    """Whether the got lines are the quoted: `...` any number of lines, `[...]` any text."""
    reach = [True] + [False] * len(got)  # reach[j]: the quoted lines so far match got[:j]
    for want in quoted:
        if want.strip() == '...':
            reach = list(itertools.accumulate(reach, operator.or_))
        else:
            parts = want.rstrip().split('[...]')
            pattern = re.compile('.*'.join(map(re.escape, parts)))
            reach = [False] + [reach[j] and bool(pattern.fullmatch(line))
                               for j, line in enumerate(got)]
    return reach[-1]


def screen_lines(text):
    """The lines a terminal shows: escape codes dropped, a \\r-redrawn line's last form."""
    text = re.sub(r'\x1b(\[[0-9;?]*[A-Za-z]|\][^\x07\x1b]*(\x07|\x1b\\))', '', text)
    lines = [line.rstrip('\r').split('\r')[-1].rstrip() for line in text.split('\n')]
    while lines and not lines[-1]:
        lines.pop()
    return lines


def run_bash(script, cwd, timeout, extra_env=()):
    """(exit status, None on a timeout; output) of the script under with_ros.sh, in a session
    of its own; whatever it leaves running is then stopped (SIGINT, SIGTERM, SIGKILL), and
    what that prints as it stops is left out."""
    with socket.socket() as probe:
        probe.bind(('localhost', 0))
        port = probe.getsockname()[1]
    env = dict(os.environ, HOME=RUN['home'], PYTHONUNBUFFERED='1',
               ROS_MASTER_URI='http://localhost:%d/' % port, **dict(extra_env))
    # roscore takes its port from -p only (default 11311): a bash function gives it this one.
    # Scripts the block runs inherit it: one giving its own -p keeps it, and a background
    # roscore is exec'd so that a signal to its pid reaches roscore itself.
    env['BASH_FUNC_roscore%%'] = (
        '() { case " $* " in *" -p "*) ;; *) set -- -p %d "$@" ;; esac; '
        'if [ "$BASHPID" != "$$" ]; then exec roscore "$@"; fi; command roscore "$@"; }' % port)
    env.pop('BASH_ENV', None)
    with tempfile.NamedTemporaryFile('w', suffix='.sh') as file, tempfile.TemporaryFile() as out:
        file.write(script)
        file.flush()
        process = subprocess.Popen(
            [os.path.join(TOP, 'scripts', 'with_ros.sh'), 'bash', file.name], cwd=cwd, env=env,
            stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
        status = None
        try:
            status = process.wait(timeout)
        except subprocess.TimeoutExpired:
            pass
        finally:
            size = os.fstat(out.fileno()).st_size
            for sig, grace in ((signal.SIGINT, 3), (signal.SIGTERM, 3), (signal.SIGKILL, 3)):
                deadline = time.monotonic() + grace
                try:
                    os.killpg(process.pid, sig)
                    while time.monotonic() < deadline:
                        process.poll()  # the group lives on while its leader is unreaped
                        os.killpg(process.pid, 0)
                        time.sleep(0.05)
                except ProcessLookupError:
                    break
            process.wait()
        out.seek(0)
        return status, out.read(size).decode('utf-8', 'replace')


def check_script(block, cwd, timeout):
    """None when the bash/sh block succeeded, else (why, detail lines)."""
    with tempfile.NamedTemporaryFile(suffix='.err') as error:
        trap = 'set -e; trap \'echo "$LINENO $?" > "$DOCS_CHECK_ERR"\' ERR\n'  # script line 1
        status, output = run_bash(trap + '\n'.join(block.body) + '\n', cwd, timeout,
                                  {'DOCS_CHECK_ERR': error.name})
        with open(error.name) as stream:
            failed = stream.read().split()  # the failing command's script line and status
    if status == 0:
        return None
    why = 'timed out after %g s' % timeout if status is None else 'exit status %d' % status
    if failed and status is not None:
        i = int(failed[0]) - 2
        why = 'exit status %s at %s:%d: %s' % (failed[1], block.name, block.line + 1 + i,
                                              block.body[i].strip() if 0 <= i < len(block.body)
                                              else '')
    return why + '; its output ended with:', screen_lines(output)[-15:]


def console_commands(block):
    """[(line, command, quoted output lines)] of a console block; ValueError when malformed."""
    commands, i = [], 0
    while i < len(block.body):
        line = block.body[i]
        if line.startswith('$ ') or line.rstrip() == '$':
            start, command = i, line[2:]
            while command.endswith('\\') and i + 1 < len(block.body):
                i += 1
                follow = block.body[i]
                command += '\n' + (follow[2:] if follow.startswith('> ') else follow)
            commands.append((block.line + 1 + start, command, []))
        elif commands:
            commands[-1][2].append(line)
        elif line.strip():
            raise ValueError('a console block quotes output before its first `$ ` command')
        i += 1
    if not commands:
        raise ValueError('a console block without a `$ ` command')
    return commands


def check_console(block, cwd, timeout):
    """None when every command exited 0 and printed what it quotes, else (why, a diff)."""
    try:
        commands = console_commands(block)
    except ValueError as error:
        return str(error), []
    token = 'docs-check-%s' % uuid.uuid4().hex
    status, output = run_bash(''.join('%s\nprintf "\\n%s %%d\\n" "$?"\n' % (command, token)
                                      for _, command, _ in commands), cwd, timeout)
    pieces = re.split(r'\n%s (\d+)\n' % token, output)  # output, status, ..., the rest
    for k, (line, command, quoted) in enumerate(commands):
        got = screen_lines(pieces[2 * k])
        if 2 * k + 1 < len(pieces):
            why = 'exit status %s' % pieces[2 * k + 1] if pieces[2 * k + 1] != '0' else None
        else:
            why = ('timed out after %g s' % timeout if status is None else
                   'the shell ended in it, status %d' % status)
        while quoted and not quoted[-1].strip():
            quoted = quoted[:-1]
        if why or not line_matches(quoted, got):
            diff = difflib.unified_diff(quoted, got, 'quoted', 'printed', lineterm='', n=2)
            return ('`$ %s` (line %d): %s' % (command.split('\n')[0], line,
                                              why or 'printed other lines than quoted'),
                    [line for line in diff if not line.startswith('@@')])
    return None


def untracked():
    """The repository's untracked files that git does not ignore (empty outside a checkout)."""
    try:
        out = subprocess.run(['git', 'ls-files', '--others', '--exclude-standard'], cwd=TOP,
                             stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, check=False)
    except OSError:
        return set()
    return set(out.stdout.decode(errors='replace').split('\n')) - {''}


def check_block(block, timeout):
    """('ok' | 'FAIL' | 'skip', the report's lines) of a shell block: it must also leave no
    new file in the repository (outputs go under /tmp)."""
    if block.error:
        return 'FAIL', ['FAIL %s: %s' % (block.where, block.error)]
    if 'skip' in block.options:
        return 'skip', ['skip %s: %s' % (block.where, block.options['skip'])]
    cwd, started = os.path.join(TOP, block.options.get('cwd', '')), time.monotonic()
    if not os.path.isdir(cwd):
        return 'FAIL', ['FAIL %s: no directory %s' % (block.where, display(cwd))]
    run = check_script if block.kind == 'script' else check_console
    before = untracked()
    failure = run(block, cwd, block.options.get('timeout', timeout))
    left = sorted(untracked() - before)
    if left and not failure:
        failure = ('it left files in the repository (write them under /tmp)', left)
    if failure:
        more = max(0, len(failure[1]) - 40)
        return 'FAIL', ['FAIL %s: %s' % (block.where, failure[0])] + [
            '    ' + line for line in failure[1][:40] + ['... (%d more)' % more] * bool(more)]
    return 'ok', ['ok %s (%.1f s)' % (block.where, time.monotonic() - started)]


def check(docs, only, timeout):
    """Runs the checks, prints each one's report and the count; 1 when any failed, else 0."""
    counts = {'ok': 0, 'FAIL': 0, 'skip': 0}

    def report(outcome, lines):
        counts[outcome] += 1
        print('\n'.join(lines), flush=True)
    for doc in docs:
        lines = only.get(doc.path)
        chosen = [block for block in doc.blocks if (block.kind or block.error) and (
            not lines or any(block.line <= n <= block.line + len(block.body) + 1 for n in lines))]
        for where, error in [] if lines else doc.errors:
            report('FAIL', ['FAIL %s:%d: %s' % (doc.name, where, error)])
        for n in lines or []:
            if not any(block.line <= n <= block.line + len(block.body) + 1 for block in chosen):
                report('FAIL', ['FAIL %s:%d: no shell block there' % (doc.name, n)])
        for block in chosen:
            report(*check_block(block, timeout))
        if not lines:
            count, broken = broken_links(doc)
            outcome = 'FAIL' if broken else 'ok'
            report(outcome, ['%s %s: links (%d%s)' % (outcome, doc.name, count, ', %d broken'
                                                      % len(broken) if broken else '')] + [
                '    %s:%d: %s: %s' % (doc.name, where, target, why)
                for where, target, why in broken])
    print('docs-check: %(ok)d passed, %(FAIL)d failed, %(skip)d skipped' % counts)
    return 1 if counts['FAIL'] else 0


def list_blocks(docs):
    """Prints every shell block and what the check would do with it; 1 on a markup error."""
    errors = 0
    for doc in docs:
        for where, error in doc.errors:
            print('%s:%d: error: %s' % (doc.name, where, error))
        errors += len(doc.errors)
        for block in (block for block in doc.blocks if block.kind or block.error):
            what = ('error: ' + block.error if block.error else
                    'skip: ' + block.options['skip'] if 'skip' in block.options else
                    ' '.join(['run'] + ['%s=%s' % item for item in sorted(block.options.items())]))
            first = next((line.strip() for line in block.body if line.strip()), '')
            print('%s: %s, %d lines, %s: %s' % (block.where, block.info, len(block.body), what,
                                                first[:70]))
            errors += bool(block.error)
    return 1 if errors else 0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('files', nargs='*', metavar='FILE[:LINE]')
    parser.add_argument('--list', action='store_true', help='list the blocks, run nothing')
    parser.add_argument('--timeout', type=float, default=120.0,
                        help='seconds per block without timeout= (default %(default)g)')
    args = parser.parse_args(argv)
    docs, only = {}, {}  # path: Doc, path: the lines whose blocks alone are checked
    for name in args.files or [os.path.join(TOP, 'README.md')] + sorted(
            glob.glob(os.path.join(TOP, 'docs', '*.md'))):
        block = re.match(r'(.*):(\d+)$', name)
        if block and not os.path.isfile(name):
            name = block.group(1)
        if not os.path.isfile(name):
            parser.error('no such file: %s' % name)
        path = os.path.abspath(name)
        docs.setdefault(path, Doc(path))
        if block and name == block.group(1):
            only.setdefault(path, []).append(int(block.group(2)))
    docs = list(docs.values())
    if args.list:
        return list_blocks(docs)
    RUN['home'], RUN['anchors'] = tempfile.mkdtemp(prefix='docs-check-home-'), {}
    try:
        return check(docs, only, args.timeout)
    finally:
        shutil.rmtree(RUN['home'], ignore_errors=True)


if __name__ == '__main__':
    sys.exit(main())
