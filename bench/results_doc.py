"""The blocks of a Markdown document that benchmark scripts write: the lines between
``<!-- bench:NAME -->`` and ``<!-- /bench:NAME -->``, replaced whole; the prose around them
is kept as written."""

import re


class MissingBlock(ValueError):
    """The document has no block of that name."""


def _pattern(name):
    return re.compile(r'(<!-- bench:%s -->\n)(.*?)(<!-- /bench:%s -->)'
                      % (re.escape(name), re.escape(name)), re.S)


def replace_block(document, name, lines):
    """``document`` with block ``name``'s contents replaced by ``lines``."""
    pattern = _pattern(name)
    if not pattern.search(document):
        raise MissingBlock('no <!-- bench:%s --> ... <!-- /bench:%s --> block' % (name, name))
    body = ''.join(line + '\n' for line in lines)
    return pattern.sub(lambda match: match.group(1) + body + match.group(3), document, count=1)


def block(document, name):
    """The lines of block ``name``."""
    match = _pattern(name).search(document)
    if not match:
        raise MissingBlock('no <!-- bench:%s --> ... <!-- /bench:%s --> block' % (name, name))
    return match.group(2).splitlines()
