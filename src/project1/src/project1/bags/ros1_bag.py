"""Streaming reading and writing of rosbag v2.0 files, as bytes, one chunk at a time (the
format: http://wiki.ros.org/Bags/Format/2.0); why not rosbag's API: docs/decisions.md.

- ``RawBagReader`` reads the index at the end of the file and each chunk's record header;
  ``messages(topics)`` reads a chunk only when its messages are due, so memory holds the
  chunks whose time spans overlap the current message, never the file. Messages come in
  bag-time order, as rosbag play gives them; at equal times in file order.
- ``BagWriter`` writes messages as they come, in any time order: a chunk at the threshold,
  with its index records sorted by time as rosbag's writer keeps them, and the connection
  and chunk-info records at the end.

Bags this reader does not parse (compressed or encrypted chunks, other versions) are read
through rosbag's API by the same interface (``RosbagReader``), rosbag imported only for
them; without rosbag they raise CourseBagError saying so in one line, as any unreadable file
does with its reason. project1.bags.access picks the reader a path needs.
"""

import bisect
import collections
import heapq
import os
import struct
from dataclasses import dataclass

from project1.bags.records import Connection, CourseBagError, RawMessage, with_progress
from project1.core.stamps import NANOSECONDS

MAGIC = b'#ROSBAG V2.0\n'
FILE_HEADER_LENGTH = 4096  # the file header record's padded header + data length
CHUNK_THRESHOLD = 768 * 1024  # bytes of records per chunk, rosbag's default
WRITE_PROGRESS_EVERY = 5000  # messages between progress calls while writing

OP_MSG_DATA = 0x02
OP_FILE_HEADER = 0x03
OP_INDEX_DATA = 0x04
OP_CHUNK = 0x05
OP_CHUNK_INFO = 0x06
OP_CONNECTION = 0x07

_UINT32 = struct.Struct('<I')
_UINT64 = struct.Struct('<Q')
_TIME = struct.Struct('<II')
_TIME_AND_LENGTH = struct.Struct('<III')
_PAIR = struct.Struct('<II')
_INDEX_ENTRY = struct.Struct('<III')  # secs, nsecs, offset in the chunk
# The header fields of an index data record, in the order `rosbag reindex` writes them
# (BagWriter's default), or rosbag's own writer (rosbag.Bag.write): the one difference
# between the two in a bag written in time order.
REINDEX_LAYOUT = (b'op', b'ver', b'conn', b'count')
ROSBAG_WRITER_LAYOUT = (b'op', b'conn', b'ver', b'count')


def open_bag(path):
    """rosbag.Bag opened for reading; CourseBagError saying in one line why it cannot be
    (rosbag's reason; without rosbag, why the plain reader cannot read it)."""
    try:
        import rosbag  # a tenth of a second at start-up: only for the bags that need it
    except ImportError:
        raise CourseBagError(_without_rosbag(path)) from None
    try:
        return rosbag.Bag(str(path), 'r')
    except rosbag.ROSBagUnindexedException:
        raise CourseBagError('%s: the bag is not indexed (run: rosbag reindex %s)'
                             % (path, path))
    except (rosbag.ROSBagException, rosbag.ROSBagFormatException) as error:
        raise CourseBagError('%s: not a readable bag (%s)' % (path, error))
    except UnicodeDecodeError:  # rosbag decodes the first line as its version text
        raise CourseBagError('%s: not a readable bag (no rosbag version line)' % path)
    except OSError as error:
        raise CourseBagError('cannot open bag %s: %s' % (path, error.strerror or error))


class FastPathUnavailable(Exception):
    """The file is not the plain kind this reader parses itself: use rosbag's reader.
    ``reason``: the one-line CourseBagError text when rosbag is not installed (it would
    read the bag, or say why not), None when rosbag's own words are wanted."""

    def __init__(self, reason=None):
        super().__init__(reason)
        self.reason = reason


def _without_rosbag(path):
    """The one line of a bag the plain reader leaves to rosbag, which is not installed."""
    try:
        RawBagReader(path).close()
    except FastPathUnavailable as unavailable:
        if unavailable.reason:
            return unavailable.reason
        return '%s: not a readable bag (rosbag, not installed here, would say why)' % path
    # plain enough: only a reading asked of rosbag's API (for comparisons) comes here
    return ('%s: reading it through rosbag\'s API needs rosbag, ROS 1\'s Python package, '
            'which is not installed' % path)


def _needs_rosbag(path, what):
    return ('%s: %s: reading such a bag needs rosbag, ROS 1\'s Python package, which is not '
            'installed' % (path, what))


@dataclass
class _Chunk:
    position: int       # of the chunk record in the file
    start_ns: int       # earliest and latest bag time of its messages (chunk info)
    end_ns: int
    counts: dict        # connection id -> messages
    data_start: int = 0  # the chunk's records, uncompressed
    data_end: int = 0
    records_end: int = 0  # end of the index records that follow the chunk


def _parse_fields(buf, start, end):
    """Header fields name=value of buf[start:end] as {name bytes: value memoryview}."""
    fields = {}
    unpack = _UINT32.unpack_from
    while start < end:
        (length,) = unpack(buf, start)
        start += 4
        field = buf[start:start + length]
        separator = bytes(field[:64]).index(b'=')
        fields[bytes(field[:separator])] = field[separator + 1:]
        start += length
    return fields


def _record_at(buf, position):
    """(header fields, data start, data end) of the record at ``position``."""
    unpack = _UINT32.unpack_from
    (header_length,) = unpack(buf, position)
    header_start = position + 4
    fields = _parse_fields(buf, header_start, header_start + header_length)
    (data_length,) = unpack(buf, header_start + header_length)
    data_start = header_start + header_length + 4
    if data_start + data_length > len(buf):
        raise ValueError('record beyond the end of its block')
    return fields, data_start, data_start + data_length


def _read_record_header(stream):
    """(header fields, data length) of the record at the stream's position; the stream is
    left at the record's data."""
    (length,) = _UINT32.unpack(stream.read(4))
    header = memoryview(stream.read(length))
    if len(header) != length:
        raise ValueError('record header cut short')
    fields = _parse_fields(header, 0, length)
    (data_length,) = _UINT32.unpack(stream.read(4))
    return fields, data_length


def _op(fields):
    return bytes(fields[b'op'])[0]


def _uint32(value):
    return _UINT32.unpack(value)[0]


def _time_ns(value):
    secs, nsecs = _TIME.unpack(value)
    return secs * NANOSECONDS + nsecs


class RawBagReader:
    """An indexed, uncompressed v2.0 bag read chunk by chunk (see the module's docstring).

    ``connections``: the connections that have messages; ``messages(topics)`` is an
    iterator of RawMessage in bag-time order. Use as a context manager, or ``close()``."""

    def __init__(self, path):
        self.path = str(path)
        try:
            self._file = open(path, 'rb')
        except OSError as error:  # rosbag's open says why, in its words; else these
            raise FastPathUnavailable('cannot open bag %s: %s' % (path, error.strerror or error))
        try:
            self._read_index()
        except (struct.error, KeyError, ValueError, IndexError) as error:
            self._file.close()
            # damaged: rosbag's reader reports how
            raise FastPathUnavailable('%s: not a readable bag (damaged: %s)' % (path, error))
        except FastPathUnavailable:
            self._file.close()
            raise

    def _read_index(self):
        stream, path = self._file, self.path
        magic = stream.read(len(MAGIC))
        if magic != MAGIC:
            if magic.startswith(MAGIC[:len('#ROSBAG V')]):
                raise FastPathUnavailable(_needs_rosbag(path, 'a bag of format version %s'
                                                        % magic[9:].decode('ascii', 'replace')
                                                        .strip()))
            raise FastPathUnavailable('%s: not a readable bag (no rosbag version line)' % path)
        fields, _ = _read_record_header(stream)
        if _op(fields) != OP_FILE_HEADER:
            raise ValueError('no file header record')
        if bytes(fields.get(b'encryptor', b'')) not in (b'', b'rosbag/NoEncryptor'):
            raise FastPathUnavailable(_needs_rosbag(path, 'an encrypted bag (%s)' % bytes(
                fields[b'encryptor']).decode('utf-8', 'replace')))
        (index_position,) = _UINT64.unpack(fields[b'index_pos'])
        chunk_count = _uint32(fields[b'chunk_count'])
        size = os.fstat(stream.fileno()).st_size
        if index_position == 0 or index_position > size:
            # unindexed or cut short: rosbag says which
            raise FastPathUnavailable('%s: the bag is not indexed (run: rosbag reindex %s)'
                                      % (path, path))
        stream.seek(index_position)
        index = memoryview(stream.read())
        connections, chunks = {}, []
        position = 0
        while position < len(index):
            fields, start, end = _record_at(index, position)
            op = _op(fields)
            if op == OP_CONNECTION:
                header = {name: bytes(value) for name, value in
                          _parse_fields(index, start, end).items()}
                connections[_uint32(fields[b'conn'])] = Connection(
                    bytes(fields[b'topic']).decode(), header)
            elif op == OP_CHUNK_INFO:
                if _uint32(fields[b'ver']) != 1:
                    raise FastPathUnavailable(_needs_rosbag(path, 'chunk info records of '
                                                            'version %d' % _uint32(
                                                                fields[b'ver'])))
                counts = dict(_PAIR.iter_unpack(index[start:end]))
                if len(counts) != _uint32(fields[b'count']):
                    raise ValueError('chunk info count')
                chunks.append(_Chunk(_UINT64.unpack(fields[b'chunk_pos'])[0],
                                     _time_ns(fields[b'start_time']),
                                     _time_ns(fields[b'end_time']), counts))
            position = end
        if len(chunks) != chunk_count:
            raise FastPathUnavailable('%s: the bag is not indexed (its index has %d of its %d '
                                      'chunks; run: rosbag reindex %s)'
                                      % (path, len(chunks), chunk_count, path))
        chunks.sort(key=lambda chunk: chunk.position)
        for k, chunk in enumerate(chunks):
            stream.seek(chunk.position)
            fields, length = _read_record_header(stream)
            if _op(fields) != OP_CHUNK:
                raise ValueError('no chunk record at a chunk position')
            compression = bytes(fields[b'compression'])
            if compression != b'none':
                raise FastPathUnavailable(_needs_rosbag(path, 'a bag of %s-compressed chunks'
                                                        % compression.decode('utf-8',
                                                                             'replace')))
            chunk.data_start = stream.tell()
            chunk.data_end = chunk.data_start + length
            chunk.records_end = chunks[k + 1].position if k + 1 < len(chunks) \
                else index_position
            if chunk.data_end > chunk.records_end:
                raise ValueError('chunk overruns the next one')
        messages = collections.Counter()
        for chunk in chunks:
            messages.update(chunk.counts)
        self._connections = {cid: connection for cid, connection in connections.items()
                             if messages[cid]}  # rosbag, too, drops connections without
        self._counts = messages
        self._chunks = chunks

    @property
    def connections(self):
        return list(self._connections.values())

    def topic_types(self):
        """{topic: message type name} of the bag's connections."""
        return {c.topic: c.datatype for c in self._connections.values()}

    def _wanted(self, topics):
        return {cid for cid, connection in self._connections.items()
                if topics is None or connection.topic in topics}

    def message_count(self, topics=None):
        return sum(self._counts[cid] for cid in self._wanted(topics))

    def messages(self, topics=None, progress=None):
        """RawMessages of ``topics`` (all when None) in bag-time order, at equal times in
        file order. ``progress``: an optional callable(done, total) in bytes of the chunks
        to read, called as each chunk is done. CourseBagError when a chunk turns out
        damaged."""
        wanted = self._wanted(topics)
        chunks = [chunk for chunk in self._chunks
                  if any(cid in wanted for cid in chunk.counts)]
        return self._merged(chunks, wanted, progress)

    def _merged(self, chunks, wanted, progress):
        """The chunks' messages merged by (time, file position): a chunk is read when the
        earliest message not yet given is not earlier than its start time."""
        pending = collections.deque(sorted(chunks, key=lambda c: (c.start_ns, c.position)))
        sizes = {chunk.position: chunk.records_end - chunk.position for chunk in chunks}
        total, done = sum(sizes.values()), 0
        if progress:
            progress(0, total)
        heap = []  # (time of the chunk's next message, chunk position, its index, times, messages)
        while heap or pending:
            if pending and (not heap or pending[0].start_ns <= heap[0][0]):
                chunk = pending.popleft()
                times, messages = self._load(chunk, wanted)
                if times:
                    heapq.heappush(heap, (times[0], chunk.position, 0, times, messages))
                continue
            if len(heap) == 1:
                # One chunk open (a recording's usual case): what comes before the next
                # chunk's start needs no comparisons.
                _, position, i, times, messages = heap[0]
                j = bisect.bisect_left(times, pending[0].start_ns, i) if pending \
                    else len(times)
                yield from messages[i:j]
                if j < len(times):
                    heap[0] = (times[j], position, j, times, messages)
                    continue
                heap.pop()
            else:
                _, position, i, times, messages = heap[0]
                yield messages[i]
                i += 1
                if i < len(times):
                    heapq.heapreplace(heap, (times[i], position, i, times, messages))
                    continue
                heapq.heappop(heap)
            done += sizes[position]  # the chunk's last message is out
            if progress:
                progress(done, total)
        if progress and done < total:
            progress(total, total)

    def _load(self, chunk, wanted):
        """(bag times, RawMessages) of the wanted connections' messages in a chunk, in
        (time, offset) order, found through the index records after it."""
        try:
            self._file.seek(chunk.data_start)
            block = self._file.read(chunk.records_end - chunk.data_start)
            if len(block) != chunk.records_end - chunk.data_start:
                raise ValueError('the file ends inside a chunk')
            view = memoryview(block)
            data_length = chunk.data_end - chunk.data_start
            entries = []
            position = data_length
            for _ in chunk.counts:
                fields, start, end = _record_at(view, position)
                if _op(fields) != OP_INDEX_DATA or _uint32(fields[b'ver']) != 1:
                    raise ValueError('expected an index data record after a chunk')
                cid = _uint32(fields[b'conn'])
                if cid in wanted:
                    count = len(entries)
                    entries += [(secs * NANOSECONDS + nsecs, offset, cid, secs, nsecs)
                                for secs, nsecs, offset
                                in _INDEX_ENTRY.iter_unpack(view[start:end])]
                    if len(entries) - count != chunk.counts.get(cid):
                        raise ValueError('index and chunk info disagree on connection %d'
                                         % cid)
                position = end
            entries.sort()
            unpack = _UINT32.unpack_from
            connections = self._connections
            times, messages = [], []
            for time_ns, offset, cid, secs, nsecs in entries:
                (header_length,) = unpack(block, offset)
                data_start = offset + header_length + 8
                (length,) = unpack(block, data_start - 4)
                if data_start + length > data_length:
                    raise ValueError('a message record overruns its chunk')
                times.append(time_ns)
                # a copy, smaller than a memoryview's object for messages of this size, and
                # the chunk's block is freed as soon as its messages are made
                messages.append(RawMessage(connections[cid], secs, nsecs,
                                           block[data_start:data_start + length]))
        except (struct.error, KeyError, ValueError, IndexError) as error:
            raise CourseBagError('%s: the bag is damaged (chunk at byte %d: %s)'
                                 % (self.path, chunk.position, error))
        return times, messages

    def close(self):
        self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class RosbagReader:
    """RawBagReader's interface over rosbag's Python API, for the bags that the plain
    reader leaves to it (compressed, encrypted, other versions)."""

    def __init__(self, path):
        self.path = str(path)
        self._bag = open_bag(path)
        # rosbag keeps its connections (id -> topic and header) in _connections (1.x);
        # the raw reading returns the header dict of each message's connection.
        self._by_header = {}
        for info in self._bag._connections.values():
            self._connection(info.topic, info.header)

    def _connection(self, topic, header):
        connection = self._by_header.get(id(header))
        if connection is None:
            connection = self._by_header[id(header)] = Connection(topic, {
                name.encode(): value.encode() if isinstance(value, str) else value
                for name, value in header.items()})
        return connection

    @property
    def connections(self):
        return list(self._by_header.values())

    def topic_types(self):
        topics = self._bag.get_type_and_topic_info().topics
        return {name: info.msg_type for name, info in topics.items()}

    def message_count(self, topics=None):
        return self._bag.get_message_count(topic_filters=topics)

    def messages(self, topics=None, progress=None):
        """As RawBagReader's, ``progress`` counted in messages (rosbag tells no bytes)."""
        return with_progress(self._read(topics), self.message_count(topics), progress)

    def _read(self, topics):
        import rosbag
        try:
            for topic, raw, time, header in self._bag.read_messages(
                    topics=topics, raw=True, return_connection_header=True):
                yield RawMessage(self._connection(topic, header), time.secs, time.nsecs,
                                 raw[1])
        except (rosbag.ROSBagException, rosbag.ROSBagFormatException) as error:
            raise CourseBagError('%s: the bag is damaged (%s)' % (self.path, error))

    def close(self):
        self._bag.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


# --- writing --------------------------------------------------------------------------------

def _field(name, value):
    return _UINT32.pack(len(name) + 1 + len(value)) + name + b'=' + value


def _header(fields):
    body = b''.join(_field(name, value) for name, value in fields)
    return _UINT32.pack(len(body)) + body


def _record(fields, data):
    return _header(fields) + _UINT32.pack(len(data)) + data


def _time(time_ns):
    return _TIME.pack(time_ns // NANOSECONDS, time_ns % NANOSECONDS)


class BagWriter:
    """Writes RawMessages as they come, in any time order, to an indexed v2.0 bag.

    Memory holds one chunk. Use as a context manager (or call ``close()``): the index goes
    at the end when it closes; left by an exception, the file stays unindexed (``rosbag
    reindex`` can recover what was written). OSError when the file cannot be written."""

    def __init__(self, path, chunk_threshold=CHUNK_THRESHOLD, index_fields=REINDEX_LAYOUT):
        self.path = str(path)
        self.chunk_threshold = chunk_threshold
        self._index_fields = index_fields
        self.count = 0
        self._ids = {}           # id(Connection) -> (its id in this bag, record prefix)
        self._connections = []   # in id order
        self._chunk_infos = []   # (chunk position, start ns, end ns, {connection id: count})
        self._out = open(path, 'wb')
        self._out.write(MAGIC)
        self._out.write(_file_header(0, 0, 0))  # index_pos 0 (unindexed) until closed
        self._new_chunk()

    def _new_chunk(self):
        self._chunk = bytearray()
        self._indexes = {}  # connection id -> [(secs, nsecs, offset)] of this chunk

    def _connection_state(self, connection):
        """(connection id, its message records' first bytes), the connection record going
        into the chunk where it first appears."""
        connection_id = len(self._connections)
        self._connections.append(connection)
        self._chunk += _connection_record(connection_id, connection)
        state = self._ids[id(connection)] = (connection_id, _message_prefix(connection_id))
        return state

    def write(self, message):
        self.write_all((message,))

    def write_all(self, messages):
        """Writes RawMessages (an iterable), in the order given."""
        ids, threshold, pack = self._ids, self.chunk_threshold, _TIME_AND_LENGTH.pack
        chunk, indexes = self._chunk, self._indexes
        count = 0
        for message in messages:
            count += 1
            state = ids.get(id(message.connection))
            if state is None:
                state = self._connection_state(message.connection)
            connection_id, prefix = state
            entries = indexes.get(connection_id)
            if entries is None:
                entries = indexes[connection_id] = []
            secs, nsecs, data = message.secs, message.nsecs, message.data
            entries.append((secs, nsecs, len(chunk)))
            chunk += prefix
            chunk += pack(secs, nsecs, len(data))
            chunk += data
            if len(chunk) >= threshold:
                self._write_chunk()
                chunk, indexes = self._chunk, self._indexes
        self.count += count

    def _write_chunk(self):
        """Writes the chunk and its index records; remembers its chunk-info entry."""
        out = self._out
        position = out.tell()
        chunk = self._chunk
        out.write(_record([(b'op', bytes([OP_CHUNK])), (b'compression', b'none'),
                           (b'size', _UINT32.pack(len(chunk)))], bytes(chunk)))
        counts = {}
        pack = _INDEX_ENTRY.pack
        start = end = None
        for connection_id, entries in self._indexes.items():
            entries.sort(key=_entry_time)  # stable: equal times keep order; sorted: O(n)
            first, last = entries[0][:2], entries[-1][:2]
            start = first if start is None or first < start else start
            end = last if end is None or last > end else end
            counts[connection_id] = len(entries)
            fields = {b'op': bytes([OP_INDEX_DATA]), b'ver': _UINT32.pack(1),
                      b'conn': _UINT32.pack(connection_id),
                      b'count': _UINT32.pack(len(entries))}
            out.write(_record([(name, fields[name]) for name in self._index_fields],
                              b''.join([pack(*entry) for entry in entries])))
        self._chunk_infos.append((position, start[0] * NANOSECONDS + start[1],
                                  end[0] * NANOSECONDS + end[1], counts))
        self._new_chunk()

    def close(self):
        """Writes the last chunk, the connection and chunk-info records, the file header."""
        if self._out.closed:
            return
        try:
            if self._chunk:
                self._write_chunk()
            out = self._out
            index_position = out.tell()
            for connection_id, connection in enumerate(self._connections):
                out.write(_connection_record(connection_id, connection))
            for position, start, end, counts in self._chunk_infos:
                out.write(_record(
                    [(b'op', bytes([OP_CHUNK_INFO])), (b'ver', _UINT32.pack(1)),
                     (b'chunk_pos', _UINT64.pack(position)), (b'start_time', _time(start)),
                     (b'end_time', _time(end)), (b'count', _UINT32.pack(len(counts)))],
                    b''.join(_PAIR.pack(cid, count) for cid, count in counts.items())))
            out.seek(len(MAGIC))
            out.write(_file_header(index_position, len(self._connections),
                                   len(self._chunk_infos)))
        finally:
            self._out.close()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *exc):
        if exc_type is None:
            self.close()
        else:
            self._out.close()


def _entry_time(entry):
    return entry[0], entry[1]


def write_bag(path, messages, chunk_threshold=CHUNK_THRESHOLD, progress=None):
    """Writes RawMessages (any time order; a recording's order keeps chunks apart) as an
    indexed v2.0 bag. ``progress`` is an optional callable(done, total) called every few
    thousand messages."""
    total = len(messages) if hasattr(messages, '__len__') else None
    if progress:
        progress(0, total)
    with BagWriter(path, chunk_threshold) as writer:
        for done, message in enumerate(messages, 1):
            writer.write(message)
            if progress and done % WRITE_PROGRESS_EVERY == 0:
                progress(done, total)
    if progress:
        progress(writer.count, writer.count)


def _message_prefix(connection_id):
    """A message data record up to its time: header length, op and conn fields, 'time='."""
    fields = _field(b'op', bytes([OP_MSG_DATA])) + _field(b'conn', _UINT32.pack(connection_id))
    header_length = len(fields) + 4 + len(b'time=') + 8
    return _UINT32.pack(header_length) + fields + _UINT32.pack(len(b'time=') + 8) + b'time='


def _connection_record(connection_id, connection):
    return _record([(b'op', bytes([OP_CONNECTION])), (b'topic', connection.topic.encode()),
                    (b'conn', _UINT32.pack(connection_id))],
                   b''.join(_field(name, value) for name, value in connection.header.items()))


def _file_header(index_position, connection_count, chunk_count):
    fields = [(b'op', bytes([OP_FILE_HEADER])), (b'index_pos', _UINT64.pack(index_position)),
              (b'conn_count', _UINT32.pack(connection_count)),
              (b'chunk_count', _UINT32.pack(chunk_count))]
    header = _header(fields)
    padding = FILE_HEADER_LENGTH - (len(header) - 4)
    return header + _UINT32.pack(padding) + b' ' * padding
