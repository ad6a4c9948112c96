"""One thread that writes the queued messages of many sockets, none able to stall the others
(no ROS).

The odometry node publishes four messages per wheel message, each to every subscriber's
socket. With a writer thread per socket (as rospy has it) each publish wakes a thread, and
on an idle machine each wakes alone: four thread switches per wheel message. One writer
for all sockets wakes once for all four. A blocking write to a subscriber that does not
read would then stop every other subscriber, so the writer never blocks: it sends what the
socket takes (``MSG_DONTWAIT``), keeps the rest, and comes back to that socket every
``stall_poll`` s, while the others go on. A stalled socket's queue keeps at most
``queue_size`` messages, the oldest dropped first, as rospy's queue does.
"""

import errno
import socket
import threading

AVAILABLE = hasattr(socket, 'MSG_DONTWAIT')  # Linux, macOS; elsewhere: a thread per socket
STALL_POLL = 0.002   # s between tries of a socket that took only part of its data


class Channel:
    """The queue of one socket: ``write(data)`` from any thread; the writer sends it."""

    def __init__(self, writer, get_socket, queue_size):
        self._writer = writer
        self._get_socket = get_socket   # the socket now, or None once it is closed
        self._queue_size = queue_size   # 0: unbounded
        self.queue = []                 # under the writer's lock
        self.error = None               # a send's error, raised by the next write
        self.closed = False
        self.sent_bytes = 0
        self.sent_messages = 0
        self._out = None                # the writer's: bytes taken, not yet all sent
        self._out_messages = 0

    def write(self, data):
        writer = self._writer
        with writer.lock:
            if self.error is not None:
                error, self.error = self.error, None
                raise error
            if self.closed:
                return
            queue = self.queue
            if self._queue_size > 0 and len(queue) >= self._queue_size:
                del queue[0]
            queue.append(data)
            writer.wake_locked()

    def close(self):
        """Ends the channel: the next write raises (so that its publisher lets it go), later
        ones do nothing."""
        with self._writer.lock:
            if not self.closed and self.error is None:
                self.error = BrokenPipeError(errno.EPIPE, 'the connection is closed')
            self.closed = True
            self.queue = []
            self._writer.wake_locked()

    # --- the writer thread's side ---------------------------------------------------------

    def _take_locked(self):
        """Moves the queue into the bytes to send, unless earlier ones still wait."""
        if self._out is None and self.queue:
            queue, self.queue = self.queue, []
            # TCPROS is a stream of length-prefixed messages: one send for all
            self._out = memoryview(queue[0] if len(queue) == 1 else b''.join(queue))
            self._out_messages = len(queue)

    def _send(self):
        """Sends what the socket takes now; True when nothing of it is left."""
        out = self._out
        sock = self._get_socket()
        if sock is None:
            self._fail(BrokenPipeError(errno.EPIPE, 'the connection is closed'))
            return True
        while out:
            try:
                sent = sock.send(out, socket.MSG_DONTWAIT)
            except (BlockingIOError, InterruptedError):
                break
            except Exception as error:  # OSError, or a socket gone odd: this channel ends,
                self._fail(error)        # the writer thread goes on for the others
                return True
            self.sent_bytes += sent
            out = out[sent:]
        if out:
            self._out = out
            return False
        self._out = None
        self.sent_messages += self._out_messages
        return True

    def _fail(self, error):
        with self._writer.lock:
            self.error = error
            self.closed = True
            self.queue = []
        self._out = None


class SocketWriter:
    """The writer thread (started with the first channel) and its channels."""

    def __init__(self, name='socket writer', stall_poll=STALL_POLL):
        self.lock = threading.Lock()
        self._wake = threading.Condition(self.lock)
        self._waiting = False
        self._channels = []
        self._name = name
        self._stall_poll = stall_poll
        self._thread = None

    def channel(self, get_socket, queue_size=0):
        """A new Channel for the socket ``get_socket()`` returns (None once it is closed)."""
        channel = Channel(self, get_socket, queue_size)
        with self.lock:
            self._channels.append(channel)
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name=self._name, daemon=True)
                self._thread.start()
        return channel

    def wake_locked(self):
        """Wakes the writer if it waits (the caller holds ``lock``)."""
        if self._waiting:
            self._waiting = False
            self._wake.notify()

    def _run(self):
        stalled = False
        while True:
            with self.lock:
                self._channels = [c for c in self._channels if not c.closed or c._out]
                if not stalled and not any(c.queue for c in self._channels):
                    self._waiting = True
                    self._wake.wait()
                elif stalled and not any(c.queue and c._out is None for c in self._channels):
                    self._waiting = True
                    self._wake.wait(self._stall_poll)
                self._waiting = False
                busy = []
                for channel in self._channels:
                    channel._take_locked()
                    if channel._out is not None:
                        busy.append(channel)
            stalled = False
            for channel in busy:
                if not channel._send():
                    stalled = True
