"""The node's input backlog: messages wait here for the work thread, which takes them at
``max_rate`` per second at most (no ROS; the clock and the sleep are injectable).

Why: rospy runs a subscriber's callback in the thread that reads its socket, so that thread
only queues and the socket is drained as fast as the interpreter allows; the work thread
catches up after. A backlog (a bag played fast) then goes out at a steady pace that
subscribers with small queues keep up with, instead of in bursts they would drop. After the
work thread has waited for input it has ``credit`` seconds of updates in hand, so a short
burst close to ``max_rate`` goes through at once rather than adding latency; a longer
backlog is paced. Beyond ``limit`` waiting messages, new ones are dropped and counted.
"""

import queue
import time

# s: the work thread sleeps only when this far ahead of the pace (one sleep per message
# would cost more than the pacing saves).
MIN_SLEEP = 0.005
# s of updates in hand after waiting for input: a burst this long goes through at once.
# Longer bursts overflow subscribers' small queues; much shorter ones add latency to an input
# close to max_rate (docs/decisions.md).
CREDIT = 0.02


class PacedBacklog:
    def __init__(self, limit, max_rate, credit=CREDIT, min_sleep=MIN_SLEEP,
                 clock=time.monotonic, sleep=time.sleep):
        self.limit = limit
        self.period = 1.0 / max_rate if max_rate else 0.0
        self.credit = credit
        self.min_sleep = min_sleep
        self.clock = clock
        self.sleep = sleep
        self.dropped = 0
        self._queue = queue.SimpleQueue()
        self._due = None  # when the next update is due at the pace of max_rate

    def __len__(self):
        return self._queue.qsize()

    def put(self, item):
        """Queues ``item``; False (and counted in ``dropped``) when ``limit`` items wait."""
        if self._queue.qsize() >= self.limit:
            self.dropped += 1
            return False
        self._queue.put(item)
        return True

    def get(self, timeout=None):
        """The next item (blocking; queue.Empty after ``timeout`` s), once the pace allows."""
        item = self._queue.get(timeout=timeout)
        if self.period:
            self._pace()
        return item

    def _pace(self):
        now = self.clock()
        due = self._due
        if due is None or due < now - self.credit:
            due = now - self.credit  # no more credit for the time spent waiting for input
        if due > now + self.min_sleep:
            self.sleep(due - now)
        self._due = due + self.period

    def run(self, handle, running=lambda: True):
        """``handle(item)`` for every item, in order, while ``running()``."""
        get = self.get
        while running():
            try:
                item = get(timeout=0.5)
            except queue.Empty:
                continue
            handle(item)
