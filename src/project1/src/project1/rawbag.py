"""Bulk raw reading and writing of rosbag v2.0 files, for offline tools that copy whole bags.

rosbag's Python API costs some 10-20 us per message written (an index kept sorted with
Python-level time comparisons, a header dict per record) and about 9 us per message read
(a seek and a header parse per message): at the course bags' sizes that alone would hold
odometry_from_bag under 100x real time. Here a bag is read chunk by chunk, front to back,
and written in one go, messages sorted by time, with the records built from bytes; the
format is rosbag's own (http://wiki.ros.org/Bags/Format/2.0): uncompressed chunks, an index
record per connection and chunk, connection and chunk-info records at the end.

Bags this reader does not handle itself (compressed or encrypted chunks, other versions)
are read through rosbag's API instead; unreadable or unindexed files raise
bag_io.CourseBagError with rosbag's reason.
"""

import struct
from dataclasses import dataclass

from .bag_io import CourseBagError, open_bag

MAGIC = b'#ROSBAG V2.0\n'
FILE_HEADER_LENGTH = 4096  # the file header record's padded header + data length
CHUNK_THRESHOLD = 768 * 1024  # bytes of records per chunk, rosbag's default
PROGRESS_EVERY = 5000  # messages between progress calls

OP_MSG_DATA = 0x02
OP_FILE_HEADER = 0x03
OP_INDEX_DATA = 0x04
OP_CHUNK = 0x05
OP_CHUNK_INFO = 0x06
OP_CONNECTION = 0x07

_UINT32 = struct.Struct('<I')
_TIME = struct.Struct('<II')
_TIME_AND_LENGTH = struct.Struct('<III')
_PAIR = struct.Struct('<II')
_OP_MSG_DATA_BYTE = bytes([OP_MSG_DATA])
_OP_CONNECTION_BYTE = bytes([OP_CONNECTION])  # chunk info: connection id, message count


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

    connection: Connection
    secs: int
    nsecs: int
    data: bytes  # or a memoryview of the chunk it was read from

    @property
    def time_ns(self):
        return self.secs * 1000000000 + self.nsecs


class _FastPathUnavailable(Exception):
    """The file is not the plain kind this reader parses itself: use rosbag's reader."""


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
    return fields, data_start, data_start + data_length


def _read_plain(path, progress):
    """Connections and messages (file order) of an uncompressed, unencrypted v2.0 bag."""
    try:
        with open(path, 'rb') as stream:
            content = stream.read()
    except OSError:
        raise _FastPathUnavailable()  # rosbag's open says why, in its words
    buf = memoryview(content)
    if bytes(buf[:len(MAGIC)]) != MAGIC:
        raise _FastPathUnavailable()
    try:
        fields, _, position = _record_at(buf, len(MAGIC))
        if bytes(fields.get(b'op', b'')) != bytes([OP_FILE_HEADER]) \
                or bytes(fields.get(b'encryptor', b'')) not in (b'', b'rosbag/NoEncryptor'):
            raise _FastPathUnavailable()
        (index_position,) = struct.unpack('<Q', fields[b'index_pos'])
        if index_position == 0 or index_position > len(buf):
            raise _FastPathUnavailable()  # unindexed or cut short: rosbag reports it
        connections = {}
        messages = []
        if progress:
            progress(0, index_position)
        while position < index_position:
            fields, start, end = _record_at(buf, position)
            if bytes(fields[b'op']) == bytes([OP_CHUNK]):
                if bytes(fields[b'compression']) != b'none':
                    raise _FastPathUnavailable()
                _read_chunk(buf, start, end, connections, messages)
                if progress:
                    progress(end, index_position)
            position = end
        if progress:
            progress(index_position, index_position)
    except (struct.error, KeyError, ValueError, IndexError):
        raise _FastPathUnavailable()  # damaged: rosbag's reader reports how
    return list(connections.values()), messages


def _read_chunk(buf, start, end, connections, messages):
    """Appends the chunk's messages; record headers are parsed inline (the hot loop)."""
    chunk = bytes(buf[start:end])  # header fields as bytes slices, data as views
    view = memoryview(chunk)
    unpack_uint32 = _UINT32.unpack_from
    append = messages.append
    offset, size = 0, len(chunk)
    while offset < size:
        (header_length,) = unpack_uint32(chunk, offset)
        field_start = offset + 4
        header_end = field_start + header_length
        fields = {}
        while field_start < header_end:
            (length,) = unpack_uint32(chunk, field_start)
            field_start += 4
            separator = chunk.index(b'=', field_start)
            fields[chunk[field_start:separator]] = chunk[separator + 1:field_start + length]
            field_start += length
        (data_length,) = unpack_uint32(chunk, header_end)
        data_start = header_end + 4
        offset = data_start + data_length
        op = fields[b'op']
        if op == _OP_MSG_DATA_BYTE:
            secs, nsecs = _TIME.unpack(fields[b'time'])
            append(RawMessage(connections[_UINT32.unpack(fields[b'conn'])[0]], secs, nsecs,
                              view[data_start:offset]))
        elif op == _OP_CONNECTION_BYTE:
            header = {name: bytes(value) for name, value in
                      _parse_fields(view, data_start, offset).items()}
            connections[_UINT32.unpack(fields[b'conn'])[0]] = Connection(
                fields[b'topic'].decode(), header)


def _read_with_rosbag(path):
    connections = {}
    messages = []
    with open_bag(path) as bag:
        for topic, raw, time, header in bag.read_messages(raw=True,
                                                           return_connection_header=True):
            key = (topic, raw[2])
            connection = connections.get(key)
            if connection is None:
                connection = connections[key] = Connection(
                    topic, {name.encode(): value.encode() if isinstance(value, str) else value
                            for name, value in header.items()})
            messages.append(RawMessage(connection, time.secs, time.nsecs, raw[1]))
    return list(connections.values()), messages


def read_bag(path, progress=None):
    """(connections, messages sorted by bag time, stable) of a whole bag; CourseBagError.

    ``progress`` is an optional callable(done, total) called after each chunk (bytes)."""
    try:
        connections, messages = _read_plain(path, progress)
    except _FastPathUnavailable:
        import rosbag  # only for the bags the plain reader leaves to it
        try:
            connections, messages = _read_with_rosbag(path)
        except (rosbag.ROSBagException, rosbag.ROSBagFormatException) as error:
            raise CourseBagError('%s: the bag is damaged (%s)' % (path, error))
    messages.sort(key=RawMessage.time_ns.fget)
    return connections, messages


# --- writing --------------------------------------------------------------------------------

def _field(name, value):
    return _UINT32.pack(len(name) + 1 + len(value)) + name + b'=' + value


def _header(fields):
    body = b''.join(_field(name, value) for name, value in fields)
    return _UINT32.pack(len(body)) + body


def _record(fields, data):
    return _header(fields) + _UINT32.pack(len(data)) + data


def _time(secs, nsecs):
    return _TIME.pack(secs, nsecs)


def write_bag(path, messages, chunk_threshold=CHUNK_THRESHOLD, progress=None):
    """Writes RawMessages, which must be sorted by time, as an indexed v2.0 bag.

    ``progress`` is an optional callable(done, total) called every few thousand messages.
    """
    ids = {}           # id(Connection) -> connection id in this bag
    connections = []   # in id order
    chunk_infos = []   # (chunk position, start, end, {connection id: count})
    with open(path, 'wb') as out:
        out.write(MAGIC)
        out.write(b'\0' * (8 + FILE_HEADER_LENGTH))  # the file header record, written last
        chunk = bytearray()
        indexes = {}  # connection id -> index entries (secs, nsecs, offset) of this chunk
        first = None
        total = len(messages)
        if progress:
            progress(0, total)
        for done, message in enumerate(messages, 1):
            if progress and done % PROGRESS_EVERY == 0:
                progress(done, total)
            connection_id = ids.get(id(message.connection))
            if connection_id is None:
                connection_id = ids[id(message.connection)] = len(connections)
                connections.append(message.connection)
                chunk += _connection_record(connection_id, message.connection)
            entries = indexes.get(connection_id)
            if entries is None:
                entries = indexes[connection_id] = []
            entries.append(_TIME.pack(message.secs, message.nsecs)
                           + _UINT32.pack(len(chunk)))
            if first is None:
                first = (message.secs, message.nsecs)
            chunk += _message_prefix(connection_id)
            chunk += _TIME_AND_LENGTH.pack(message.secs, message.nsecs, len(message.data))
            chunk += message.data
            if len(chunk) >= chunk_threshold:
                chunk_infos.append(_write_chunk(out, chunk, indexes, first,
                                                (message.secs, message.nsecs)))
                chunk, indexes, first = bytearray(), {}, None
        if chunk:
            chunk_infos.append(_write_chunk(out, chunk, indexes, first,
                                            (message.secs, message.nsecs)))
        index_position = out.tell()
        for connection_id, connection in enumerate(connections):
            out.write(_connection_record(connection_id, connection))
        for position, start, end, counts in chunk_infos:
            out.write(_record(
                [(b'op', bytes([OP_CHUNK_INFO])), (b'ver', _UINT32.pack(1)),
                 (b'chunk_pos', struct.pack('<Q', position)), (b'start_time', _time(*start)),
                 (b'end_time', _time(*end)), (b'count', _UINT32.pack(len(counts)))],
                b''.join(_PAIR.pack(cid, count) for cid, count in counts.items())))
        out.seek(len(MAGIC))
        out.write(_file_header(index_position, len(connections), len(chunk_infos)))
    if progress:
        progress(total, total)


_MESSAGE_PREFIXES = {}


def _message_prefix(connection_id):
    """A message data record up to its time: header length, op and conn fields, 'time='."""
    prefix = _MESSAGE_PREFIXES.get(connection_id)
    if prefix is None:
        fields = _field(b'op', bytes([OP_MSG_DATA])) + _field(b'conn', _UINT32.pack(connection_id))
        header_length = len(fields) + 4 + len(b'time=') + 8
        prefix = _MESSAGE_PREFIXES[connection_id] = (
            _UINT32.pack(header_length) + fields + _UINT32.pack(len(b'time=') + 8) + b'time=')
    return prefix


def _connection_record(connection_id, connection):
    return _record([(b'op', bytes([OP_CONNECTION])), (b'topic', connection.topic.encode()),
                    (b'conn', _UINT32.pack(connection_id))],
                   b''.join(_field(name, value) for name, value in connection.header.items()))


def _write_chunk(out, chunk, indexes, start, end):
    """Writes a chunk and its index records; its chunk-info entry."""
    position = out.tell()
    out.write(_record([(b'op', bytes([OP_CHUNK])), (b'compression', b'none'),
                       (b'size', _UINT32.pack(len(chunk)))], bytes(chunk)))
    counts = {}
    for connection_id, entries in indexes.items():
        counts[connection_id] = len(entries)
        out.write(_record([(b'op', bytes([OP_INDEX_DATA])), (b'ver', _UINT32.pack(1)),
                           (b'conn', _UINT32.pack(connection_id)),
                           (b'count', _UINT32.pack(len(entries)))], b''.join(entries)))
    return position, start, end, counts


def _file_header(index_position, connection_count, chunk_count):
    fields = [(b'op', bytes([OP_FILE_HEADER])), (b'index_pos', struct.pack('<Q', index_position)),
              (b'conn_count', _UINT32.pack(connection_count)),
              (b'chunk_count', _UINT32.pack(chunk_count))]
    header = _header(fields)
    padding = FILE_HEADER_LENGTH - (len(header) - 4)
    return header + _UINT32.pack(padding) + b' ' * padding
