#!/usr/bin/env python3
"""What a subscriber that stopped reading costs the node's other subscribers: the shared
writer (project1.ros1.socket_writer) of the working tree against that of --baseline.

The node's publishes, without ROS: per wheel message, one message of --size bytes to each
of 4 topics, each with one subscriber that reads everything (a socket pair read by a child
process, so that reading costs this process nothing); with a stalled subscriber, a fifth
connection on the first topic whose other end reads nothing and whose queue (of the node's
100 000 messages) is full, so that every publish to it drops its oldest message. Printed:
per publish, the publishing thread's wall time and this process's CPU time (publisher and
writer thread), best of --repeats; then, with the stalled subscriber and nothing published
for --idle s, the writer's sends to the stalled socket per second and its CPU time.

    scripts/with_ros.sh /usr/bin/python3 bench/stalled_subscriber_cost.py [--rounds 20000]
        [--baseline REV] [--repeats 3]
"""

import argparse
import multiprocessing
import pathlib
import socket
import subprocess
import sys
import time
import types

REPO_ROOT = pathlib.Path(__file__).resolve().parent.parent
MODULE = 'src/project1/src/project1/ros1/socket_writer.py'
# the last socket_writer.py with a list queue (del queue[0]) and a 2 ms retry of a stalled socket
BASELINE = '8c50d3c4476c2400329867bafcff8f59bb80f346'
TOPICS = 4
QUEUE_SIZE = 100000   # the node's PUBLISHER_QUEUE


def load(source, name):
    module = types.ModuleType(name)
    exec(compile(source, name, 'exec'), module.__dict__)
    return module


def socket_writer_versions(baseline):
    old = subprocess.run(['git', 'show', '%s:%s' % (baseline, MODULE)], cwd=REPO_ROOT,
                         check=True, capture_output=True).stdout
    new = (REPO_ROOT / MODULE).read_bytes()
    return [('baseline %s' % baseline[:7], load(old, 'socket_writer@' + baseline[:7])),
            ('working tree', load(new, 'socket_writer'))]


def blocking(sockets):
    """The sockets in blocking mode without a timeout, as rospy's TCPROS connections are once
    their header is written; a socket made after rospy set its default timeout (when the
    latency benchmark ran in this process) would otherwise wait in send() despite
    MSG_DONTWAIT."""
    for sock in sockets:
        sock.setblocking(True)
    return sockets


class CountingSocket:
    def __init__(self, sock):
        self.sock = sock
        self.sends = 0

    def fileno(self):
        return self.sock.fileno()

    def send(self, data, flags=0):
        self.sends += 1
        return self.sock.send(data, flags)


def drain(sockets):
    """The child process: reads every live subscriber's socket to its end."""
    import selectors
    selector = selectors.DefaultSelector()
    for sock in sockets:
        selector.register(sock, selectors.EVENT_READ)
    left = len(sockets)
    while left:
        for key, _ in selector.select():
            if not key.fileobj.recv(1 << 20):
                selector.unregister(key.fileobj)
                left -= 1


class Node:
    """One SocketWriter, TOPICS live subscribers and, if ``stalled``, a full stalled one."""

    def __init__(self, module, stalled, size):
        self.writer = module.SocketWriter('bench writer')
        pairs = [blocking(socket.socketpair()) for _ in range(TOPICS)]
        self.live_socks = [near for near, _ in pairs]
        self.reader = multiprocessing.get_context('fork').Process(
            target=drain, args=([far for _, far in pairs],), daemon=True)
        self.reader.start()
        for _, far in pairs:
            far.close()
        self.topics = [[self.writer.channel(lambda s=near: s, QUEUE_SIZE)]
                       for near in self.live_socks]
        self.stalled = None
        if stalled:
            near, self._stalled_far = blocking(socket.socketpair())
            self._stalled_far.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
            self.stalled = CountingSocket(near)
            channel = self.writer.channel(lambda: self.stalled, QUEUE_SIZE)
            self.topics[0].append(channel)
            data = b'\0' * size
            for _ in range(100 * QUEUE_SIZE):   # its socket full, then its queue
                channel.write(data)
                if len(channel.queue) >= QUEUE_SIZE:
                    break
            else:
                raise RuntimeError('the stalled queue did not fill')
        self._size = size

    def publish(self, rounds):
        """(wall s, CPU s) per publish of ``rounds`` wheel messages' TOPICS publishes."""
        data = b'\0' * self._size
        topics = self.topics
        cpu, wall = time.process_time(), time.perf_counter()
        for _ in range(rounds):
            for connections in topics:
                for channel in connections:   # rospy's publish: each connection's write
                    channel.write(data)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        self.wait_sent()
        return wall / (rounds * TOPICS), cpu / (rounds * TOPICS)

    def wait_sent(self, timeout=60.0):
        deadline = time.monotonic() + timeout
        live = [connections[0] for connections in self.topics]
        while any(c.queue or c._out is not None for c in live):
            if time.monotonic() > deadline:
                raise RuntimeError('the live subscribers were not sent everything')
            time.sleep(0.005)

    def idle(self, seconds):
        """(sends to the stalled socket, writer CPU s) per second with nothing published."""
        sends, cpu = self.stalled.sends, time.process_time()
        time.sleep(seconds)
        return ((self.stalled.sends - sends) / seconds,
                (time.process_time() - cpu) / seconds)

    def close(self):
        """Ends every connection (a stalled one too: its writer then drops it)."""
        for sock in self.live_socks:
            sock.shutdown(socket.SHUT_WR)
        if self.stalled is not None:
            self.topics[0][1].close()
            self._stalled_far.close()
        self.reader.join(10)


def measure(rounds, size, repeats, baseline, idle_seconds):
    figures = []
    for label, module in socket_writer_versions(baseline):
        row = {'code': label}
        for stalled in (False, True):
            best = None
            for _ in range(repeats):
                node = Node(module, stalled, size)
                try:
                    node.publish(min(rounds, 1000))   # warm-up
                    result = node.publish(rounds)
                    if stalled and best is None:
                        row['idle'] = node.idle(idle_seconds)
                finally:
                    node.close()
                best = result if best is None else tuple(map(min, best, result))
            row['stalled' if stalled else 'alone'] = best
        figures.append(row)
    return figures


def report_lines(figures, rounds, size, repeats, idle_seconds):
    lines = ['%d wheel messages x %d topics, %d-byte messages, 1 reading subscriber per topic; '
             'stalled: one more on the first topic, its queue of %d full; best of %d'
             % (rounds, TOPICS, size, QUEUE_SIZE, repeats),
             'per publish (us)         wall: alone  stalled    added   CPU: alone  stalled    '
             'added   idle, stalled one: sends/s  CPU']
    for row in figures:
        (alone_wall, alone_cpu), (stalled_wall, stalled_cpu) = row['alone'], row['stalled']
        sends, cpu = row['idle']
        lines.append('%-22s %13.2f %8.2f %8.2f %12.2f %8.2f %8.2f %27.0f %4.1f%%'
                     % (row['code'], 1e6 * alone_wall, 1e6 * stalled_wall,
                        1e6 * (stalled_wall - alone_wall), 1e6 * alone_cpu, 1e6 * stalled_cpu,
                        1e6 * (stalled_cpu - alone_cpu), sends, 100 * cpu))
    lines.append('wall: the publishing thread; CPU: this process (publisher and writer threads); '
                 'idle: %g s with nothing published' % idle_seconds)
    return lines


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--rounds', type=int, default=20000)
    parser.add_argument('--size', type=int, default=700, help='bytes per message (an odom)')
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--idle', type=float, default=1.0)
    parser.add_argument('--baseline', default=BASELINE,
                        help='git revision of the socket_writer.py to compare with')
    args = parser.parse_args(argv)
    figures = measure(args.rounds, args.size, args.repeats, args.baseline, args.idle)
    print('\n'.join(report_lines(figures, args.rounds, args.size, args.repeats, args.idle)))


if __name__ == '__main__':
    sys.exit(main())
