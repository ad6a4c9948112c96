"""A single updating progress line on stderr for long command-line work (no ROS).

On a terminal the line is redrawn in place (at most a few times a second); when stderr
is a log file or pipe only the start and the end are written, so logs are not flooded.
"""

import sys
import time


class ProgressLine:
    """Callable ``(done, total)``: ``ProgressLine('reading bag1.bag')(120, 12795)``."""

    def __init__(self, label, stream=None, min_interval=0.2):
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.min_interval = min_interval
        self._interactive = bool(getattr(self.stream, 'isatty', lambda: False)())
        self._started = False
        self._finished = False
        self._last_draw = None

    def __call__(self, done, total):
        if self._finished:
            return
        finished = total is not None and done >= total
        if not self._started:
            self._started = True
            self._draw(done, total, final=finished)
        elif finished:
            self._draw(done, total, final=True)
        elif self._interactive and time.monotonic() - self._last_draw >= self.min_interval:
            self._draw(done, total, final=False)
        self._finished = finished

    def _draw(self, done, total, final):
        if total:
            text = '%s: %d/%d (%.0f%%)' % (self.label, done, total, 100.0 * done / total)
        else:
            text = '%s: %d' % (self.label, done)
        if self._interactive:
            # \r and the erase-to-end-of-line code redraw the same line in place.
            self.stream.write('\r%s\033[K%s' % (text, '\n' if final else ''))
        else:
            self.stream.write(text + '\n')
        self.stream.flush()
        self._last_draw = time.monotonic()
