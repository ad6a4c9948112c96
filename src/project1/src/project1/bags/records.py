"""What every bag reader and writer shares: a connection, a raw message, the one error type,
and progress counting over a stream of messages."""

from dataclasses import dataclass

from project1.core.stamps import NANOSECONDS

READ_PROGRESS_EVERY = 500  # messages between progress calls of a reader that counts messages


class CourseBagError(ValueError):
    """A bag that cannot be read or used as a course bag; the message says why in one line."""


@dataclass
class Connection:
    """One topic's connection: its header fields (topic, type, md5sum, message_definition,
    and whatever the recorder added, e.g. callerid, latching), values as bytes."""

    topic: str
    header: dict

    @property
    def datatype(self):
        return self.header[b'type'].decode()


@dataclass
class RawMessage:
    """A serialised message and its bag time (secs, nsecs) on a connection."""

    __slots__ = ('connection', 'secs', 'nsecs', 'data')  # a bag's worth of them, at times
    connection: Connection
    secs: int
    nsecs: int
    data: bytes  # (a bytes-like object: a writer takes a memoryview too)

    @property
    def time_ns(self):
        return self.secs * NANOSECONDS + self.nsecs


def with_progress(messages, total, progress):
    """``messages`` with progress(done, total) counted in messages."""
    if not progress:
        yield from messages
        return
    progress(0, total)
    done = 0
    for message in messages:
        yield message
        done += 1
        if done % READ_PROGRESS_EVERY == 0:
            progress(done, total)
    progress(total, total)
