"""Time stamps as the pipeline carries them: integer nanoseconds since the epoch."""

NANOSECONDS = 1000000000  # in a second


def seconds(stamp):
    """Integer nanoseconds as float seconds, computed as genpy's Time.to_sec does."""
    secs, nsecs = divmod(stamp, NANOSECONDS)
    return float(secs) + float(nsecs) / 1e9


def stamp_ns(secs, nsecs):
    """A (secs, nsecs) pair as integer nanoseconds."""
    return secs * NANOSECONDS + nsecs
