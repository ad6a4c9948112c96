"""One thread that sends the queued messages of many sockets, none able to stall the others
(no ROS).

``Channel.write(data)`` queues a message for one socket, from any thread; the writer thread
sends each socket's queue in order, as few sends as the socket allows, and never blocks in a
send (``MSG_DONTWAIT``): what a socket does not take waits until ``select.poll`` says it
can take more, while the writer goes on with the others. The writer sleeps in that poll
until a socket it waits for can take more or a new message comes (a byte on its wake
pipe); a stalled socket is tried again after ``fallback_wait`` s at the latest (one
without ``fileno()`` only then). A queue keeps at most ``queue_size`` messages, the oldest
dropped first in constant time, as rospy's does.
"""

import collections
import errno
import os
import select
import socket
import threading
import time

# Linux, macOS; elsewhere: a thread per socket
AVAILABLE = hasattr(socket, 'MSG_DONTWAIT') and hasattr(select, 'poll')
FALLBACK_WAIT = 1.0  # s: the longest a stalled socket waits for another try


class Channel:
    """The queue of one socket: ``write(data)`` from any thread; the writer sends it."""

    def __init__(self, writer, get_socket, queue_size):
        self._writer = writer
        self._get_socket = get_socket   # the socket now, or None once it is closed
        # under the writer's lock; a full one drops its oldest on append (0: unbounded)
        self.queue = collections.deque(maxlen=queue_size or None)
        self.error = None               # a send's error, raised by the next write
        self.closed = False
        self.sent_bytes = 0
        self.sent_messages = 0
        self._out = None                # the writer's: bytes taken, not yet all sent
        self._out_messages = 0
        self._stalled = False           # the writer's: waits for the socket to take more

    def write(self, data):
        writer = self._writer
        with writer.lock:
            if self.error is not None:
                error, self.error = self.error, None
                raise error
            if self.closed:
                return
            self.queue.append(data)
            if self._out is None:   # else the writer takes it once the bytes before are sent
                writer.wake_locked()

    def close(self):
        """Ends the channel: the next write raises (so that its publisher lets it go), later
        ones do nothing."""
        with self._writer.lock:
            if not self.closed and self.error is None:
                self.error = BrokenPipeError(errno.EPIPE, 'the connection is closed')
            self.closed = True
            self.queue.clear()
            self._writer.wake_locked()

    # --- the writer thread's side ---------------------------------------------------------

    def _take_locked(self):
        """Moves the queue into the bytes to send, unless earlier ones still wait."""
        queue = self.queue
        if self._out is None and queue:
            # TCPROS is a stream of length-prefixed messages: one send for all
            self._out = memoryview(queue[0] if len(queue) == 1 else b''.join(queue))
            self._out_messages = len(queue)
            queue.clear()

    def _fileno(self):
        """The socket's descriptor to poll, or None."""
        try:
            fd = self._get_socket().fileno()
        except Exception:  # gone, or no fileno(): tried again after fallback_wait
            return None
        return fd if isinstance(fd, int) and fd >= 0 else None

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
            self.queue.clear()
        self._out = None


class SocketWriter:
    """The writer thread (started with the first channel) and its channels."""

    def __init__(self, name='socket writer', fallback_wait=FALLBACK_WAIT):
        self.lock = threading.Lock()
        self._waiting = False   # the writer is in (or going into) its poll: wake it
        self._wake_read, self._wake_write = os.pipe()
        os.set_blocking(self._wake_read, False)
        os.set_blocking(self._wake_write, False)
        self._channels = []
        self._name = name
        self._fallback_wait = fallback_wait
        self._thread = None
        self._retry_at = None   # the writer's: when the stalled channels are tried again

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
            try:
                os.write(self._wake_write, b'\0')
            except BlockingIOError:  # the pipe is full of wake-ups: it wakes anyway
                pass

    def _run(self):
        while True:
            with self.lock:
                self._waiting = False
                channels = []
                busy = []
                for channel in self._channels:
                    if channel.closed:
                        channel._out = None  # its socket is gone: nothing more to send
                        continue
                    channels.append(channel)
                    channel._take_locked()
                    if channel._out is not None and not channel._stalled:
                        busy.append(channel)
                self._channels = channels
                stalled = [c for c in channels if c._stalled]
                if not busy:
                    self._waiting = True
            if busy:
                for channel in busy:
                    channel._stalled = not channel._send()
                if stalled:   # busy, yet a stalled socket that can take more is seen to
                    self._wait(stalled, block=False)
            else:
                self._wait(stalled, block=True)

    def _wait(self, stalled, block):
        """Marks the ``stalled`` channels whose sockets can take more (or are in error: the
        next send says so) to be tried again; every stalled one once ``fallback_wait`` s
        have passed (in case a socket's readiness goes unseen). With ``block``, first waits
        until one of them can, or a new message comes."""
        poller = select.poll()
        if block:
            poller.register(self._wake_read, select.POLLIN)
        by_fd = {}
        timeout = None
        if stalled:
            now = time.monotonic()
            if self._retry_at is None:
                self._retry_at = now + self._fallback_wait
            elif now >= self._retry_at:
                self._retry_at = None
                for channel in stalled:
                    channel._stalled = False
                return
            timeout = (self._retry_at - now) * 1000.0
            for channel in stalled:
                fd = channel._fileno()
                if fd is not None:
                    by_fd.setdefault(fd, []).append(channel)
                    poller.register(fd, select.POLLOUT)
        else:
            self._retry_at = None
        for fd, _ in poller.poll(timeout if block else 0):
            if fd == self._wake_read:
                try:
                    os.read(self._wake_read, 4096)
                except BlockingIOError:
                    pass
            else:
                for channel in by_fd.get(fd, ()):
                    channel._stalled = False
