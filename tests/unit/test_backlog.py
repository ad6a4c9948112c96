"""project1.core.backlog.PacedBacklog: the node's input queue, paced to ~max_rate with a burst
credit, on a simulated clock."""

import queue
import threading

import pytest

from project1.core.backlog import PacedBacklog


class SimulatedTime:
    """A clock that only a sleep moves (the work itself takes no time)."""

    def __init__(self):
        self.now = 50.0
        self.sleeps = []

    def clock(self):
        return self.now

    def sleep(self, seconds):
        assert seconds > 0
        self.sleeps.append(seconds)
        self.now += seconds


def backlog_of(time, limit=100000, max_rate=1000.0, **options):
    return PacedBacklog(limit, max_rate, clock=time.clock, sleep=time.sleep, **options)


def take_all(backlog, time):
    """(item, time it was handed out) of everything waiting."""
    taken = []
    while len(backlog):
        taken.append((backlog.get(timeout=0), time.now))
    return taken


def test_items_come_out_in_order_and_a_full_queue_drops_and_counts():
    time = SimulatedTime()
    backlog = backlog_of(time, limit=3)
    assert [backlog.put(k) for k in range(5)] == [True, True, True, False, False]
    assert backlog.dropped == 2 and len(backlog) == 3
    assert [item for item, _ in take_all(backlog, time)] == [0, 1, 2]
    assert backlog.put(3) and backlog.dropped == 2


def test_a_backlog_goes_out_at_max_rate_after_the_burst_credit():
    time = SimulatedTime()
    backlog = backlog_of(time, max_rate=1000.0, credit=0.02, min_sleep=0.005)
    for k in range(1000):
        backlog.put(k)
    start = time.now
    taken = take_all(backlog, time)
    times = [t - start for _, t in taken]
    # the first 20 ms of credit at once, then paced
    assert times[20] == 0.0 and times[21] == 0.0
    assert times[-1] == pytest.approx((1000 - 21) / 1000.0, abs=0.006)
    # never ahead of the pace by more than the credit and the shortest sleep (5 items)
    for k, t in enumerate(times):
        assert k <= 21 + 5 + 1000.0 * t + 1e-6
    assert any(k > 21 + 4 + 1000.0 * t for k, t in enumerate(times))  # that far, no further
    assert min(time.sleeps) >= 0.005  # sleeps of a few ms at a time, not one per item


def test_time_spent_waiting_for_input_gives_no_more_than_the_credit():
    time = SimulatedTime()
    backlog = backlog_of(time, max_rate=100.0, credit=0.05, min_sleep=0.001)
    backlog.put('first')
    take_all(backlog, time)
    time.now += 60.0  # a minute without input
    for k in range(30):
        backlog.put(k)
    start = time.now
    times = [t - start for _, t in take_all(backlog, time)]
    assert sum(1 for t in times if t == 0.0) == 6  # 50 ms of credit at 100/s, and one due now
    assert times[-1] == pytest.approx(0.24, abs=0.011)


def test_no_limit_means_no_sleeps():
    time = SimulatedTime()
    backlog = backlog_of(time, max_rate=0)
    for k in range(500):
        backlog.put(k)
    assert len(take_all(backlog, time)) == 500 and time.sleeps == []


def test_run_hands_every_item_to_the_handler_until_stopped():
    backlog = PacedBacklog(100, 0)
    handled, stop = [], threading.Event()

    def handle(item):
        handled.append(item)
        if item == 9:
            stop.set()

    for k in range(10):
        backlog.put(k)
    worker = threading.Thread(target=backlog.run, args=(handle, lambda: not stop.is_set()))
    worker.start()
    worker.join(timeout=5)
    assert not worker.is_alive() and handled == list(range(10))
    with pytest.raises(queue.Empty):
        backlog.get(timeout=0)
