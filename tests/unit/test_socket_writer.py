"""project1.ros1.socket_writer: one thread sends many sockets' queues, in order, in few sends,
and a socket that takes nothing stalls only itself, costs the others nothing per message and
is not tried again until it can take more."""

import collections
import socket
import struct
import threading
import time

import pytest

from project1.ros1.socket_writer import SocketWriter

pytestmark = pytest.mark.skipif(not hasattr(socket, 'MSG_DONTWAIT'),
                                reason='no non-blocking sends on this system')


class CountingSocket:
    """A socket whose sends are counted."""

    def __init__(self, sock):
        self.sock = sock
        self.sends = 0

    def fileno(self):
        return self.sock.fileno()

    def send(self, data, flags=0):
        self.sends += 1
        return self.sock.send(data, flags)


def receive(sock, size, timeout=5.0):
    sock.settimeout(timeout)
    data = b''
    while len(data) < size:
        chunk = sock.recv(size - len(data))
        if not chunk:
            break
        data += chunk
    return data


def wait_for_error(channel, timeout=5.0):
    """Until the writer has recorded a send's error on ``channel``."""
    deadline = time.monotonic() + timeout
    while channel.error is None and time.monotonic() < deadline:
        time.sleep(0.001)


def message(seq, size):
    return struct.pack('<I', seq) + b'x' * (size - 4)


STALLING = 1 << 22   # one message more than a socket pair's buffers take


def stalled_channel(writer, queue_size=0):
    """(channel, its socket as the writer sees it, the other end): the writer has sent the
    socket what its buffers take of a message of STALLING bytes, and the rest waits."""
    near, far = socket.socketpair()
    near.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 4096)
    far.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    counted = CountingSocket(near)
    channel = writer.channel(lambda: counted, queue_size=queue_size)
    channel.write(message(0, STALLING))
    deadline = time.monotonic() + 5
    sent = -1
    while sent != channel.sent_bytes or sent <= 0:   # until the socket takes no more
        assert time.monotonic() < deadline
        sent = channel.sent_bytes
        time.sleep(0.05)
    assert channel.sent_bytes < STALLING
    return channel, counted, far


def test_every_message_arrives_in_order_in_fewer_sends():
    writer = SocketWriter()
    near, far = socket.socketpair()
    counted = CountingSocket(near)
    channel = writer.channel(lambda: counted)
    messages = [message(k, 16) for k in range(3000)]
    for data in messages:
        channel.write(data)
    assert receive(far, 16 * 3000) == b''.join(messages)
    assert counted.sends < len(messages)
    deadline = time.monotonic() + 5
    while channel.sent_messages < len(messages) and time.monotonic() < deadline:
        time.sleep(0.001)
    assert (channel.sent_messages, channel.sent_bytes) == (3000, 16 * 3000)
    channel.write(b'late')  # the writer, waiting again, is woken for a single message
    assert receive(far, 4) == b'late'


def test_a_socket_that_takes_nothing_stalls_only_itself_and_keeps_its_newest_messages():
    writer = SocketWriter()
    stalled_near, stalled_far = socket.socketpair()
    live_near, live_far = socket.socketpair()
    stalled = writer.channel(lambda: stalled_near, queue_size=10)
    live = writer.channel(lambda: live_near)
    size, count = 65536, 200   # 13 MB: far more than a socket's buffers hold
    for k in range(count):
        stalled.write(message(k, size))
        live.write(message(k, 8))
    # the other socket gets all of its messages while the stalled one reads nothing
    received = receive(live_far, 8 * count)
    assert [struct.unpack_from('<I', received, 8 * k)[0] for k in range(count)] == \
        list(range(count))
    # the stalled one: whole messages in order; of those still queued, the newest 10
    stalled_far.setblocking(True)
    data = b''
    stalled_far.settimeout(0.5)
    while True:
        try:
            chunk = stalled_far.recv(1 << 20)
        except socket.timeout:
            break
        if not chunk:
            break
        data += chunk
    assert len(data) % size == 0
    seqs = [struct.unpack_from('<I', data, k)[0] for k in range(0, len(data), size)]
    assert seqs == sorted(seqs) and seqs[-10:] == list(range(count - 10, count))
    assert len(seqs) < count  # the oldest of the queue were dropped


def test_a_failed_send_is_raised_by_the_next_write_and_later_ones_do_nothing():
    writer = SocketWriter()
    near, far = socket.socketpair()
    channel = writer.channel(lambda: near)
    far.close()
    channel.write(b'lost')
    wait_for_error(channel)
    with pytest.raises(OSError):
        channel.write(b'next')
    channel.write(b'after')  # the publisher has let it go: nothing raised, nothing sent


def test_a_closed_channel_raises_once_so_that_its_publisher_lets_it_go():
    writer = SocketWriter()
    near, far = socket.socketpair()
    channel = writer.channel(lambda: near)
    channel.close()
    with pytest.raises(BrokenPipeError):
        channel.write(b'x')
    channel.write(b'y')


def test_writes_from_many_threads_keep_each_threads_order():
    writer = SocketWriter()
    near, far = socket.socketpair()
    channel = writer.channel(lambda: near)

    def publish(thread):
        for k in range(500):
            channel.write(struct.pack('<II', thread, k))

    threads = [threading.Thread(target=publish, args=(t,)) for t in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    data = receive(far, 8 * 2000)
    pairs = [struct.unpack_from('<II', data, k) for k in range(0, len(data), 8)]
    for thread in range(4):
        assert [k for t, k in pairs if t == thread] == list(range(500))


def test_a_socket_that_raises_anything_ends_its_channel_and_not_the_writer():
    class Broken:
        def send(self, data, flags=0):
            raise ValueError('a socket gone odd')

    writer = SocketWriter()
    broken = writer.channel(lambda: Broken())
    near, far = socket.socketpair()
    fine = writer.channel(lambda: near)
    broken.write(b'x')
    wait_for_error(broken)
    with pytest.raises(ValueError):
        broken.write(b'y')
    fine.write(b'still here')
    assert receive(far, 10) == b'still here'


def test_a_full_queue_drops_its_oldest_in_constant_time_and_keeps_the_newest_in_order():
    writer = SocketWriter()
    channel, _, far = stalled_channel(writer, queue_size=1000)
    for k in range(1, 5001):
        channel.write(message(k, 8))
    # a bounded deque drops on append; a list's del [0] moves every entry left, under the
    # lock every publisher connection shares
    assert isinstance(channel.queue, collections.deque)
    assert channel.queue.maxlen == 1000
    assert [struct.unpack_from('<I', m)[0] for m in channel.queue] == list(range(4001, 5001))
    data = receive(far, STALLING + 8 * 1000, timeout=10)
    assert struct.unpack_from('<I', data, 0)[0] == 0
    assert [struct.unpack_from('<I', data, STALLING + 8 * k)[0] for k in range(1000)] == \
        list(range(4001, 5001))


def test_a_stalled_socket_is_not_tried_again_until_it_can_take_more():
    writer = SocketWriter()
    channel, stalled, far = stalled_channel(writer)
    live_near, live_far = socket.socketpair()
    live = writer.channel(lambda: live_near)
    sends = stalled.sends
    # half a second of messages to the other socket and to the stalled one: the writer,
    # woken for each, leaves the stalled socket alone (a 2 ms retry loop: ~250 sends)
    for k in range(100):
        live.write(message(k, 8))
        channel.write(message(k + 1, 8))
        time.sleep(0.005)
    assert receive(live_far, 800) == b''.join(message(k, 8) for k in range(100))
    assert stalled.sends - sends <= 2
    # once read, the socket can take more: the rest follows, then what was queued, in order
    data = receive(far, STALLING + 800, timeout=10)
    assert data == message(0, STALLING) + b''.join(message(k + 1, 8) for k in range(100))


def test_a_stalled_socket_is_sent_the_rest_once_it_can_take_more_not_on_a_timer():
    writer = SocketWriter(fallback_wait=60.0)
    channel, _, far = stalled_channel(writer)
    channel.write(message(1, 8))
    started = time.monotonic()
    assert receive(far, STALLING + 8, timeout=10) == message(0, STALLING) + message(1, 8)
    assert time.monotonic() - started < 30


def test_a_stalled_socket_without_fileno_is_tried_again_after_the_fallback_wait():
    class Refusing:
        """Takes one byte, then nothing for two tries, then all it is given."""

        def __init__(self, sock):
            self.sock = sock
            self.sends = 0

        def send(self, data, flags=0):
            self.sends += 1
            if self.sends == 1:
                return self.sock.send(data[:1], flags)
            if self.sends <= 3:
                raise BlockingIOError()
            return self.sock.send(data, flags)

    writer = SocketWriter(fallback_wait=0.05)
    near, far = socket.socketpair()
    refusing = Refusing(near)
    channel = writer.channel(lambda: refusing)
    channel.write(b'whole message')
    assert receive(far, 13) == b'whole message'
    assert refusing.sends == 4
