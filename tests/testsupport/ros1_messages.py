"""ROS 1 messages for the tests without genpy: classes made from a message definition (the
text a bag's connection header holds, or project1.bags.message_types' constants), which
build, serialise and deserialise messages the way genpy's generated classes do, and bags of
them written and read through project1.bags' raw reader and writer.

The tests' own reading of what a bag holds, independent of project1.bags.wire's prepared
layouts: a message is decoded field by field from its definition. With ROS,
tests/unit/test_offline.py checks it against genpy and rosbag. No pytest, no ROS here.

    JointState = message_class(message_types.JOINT_STATE)
    msg = JointState()
    msg.header.stamp = Time.from_sec(12.5)
    msg.name, msg.position = ['a'], [1.0]
    write_bag(path, [('/wheel_states', msg, Time(12, 0))])
    for topic, msg, time in read_messages(path): ...
"""

import collections
import io
import struct

from project1.bags import access, ros1_bag
from project1.bags.message_types import MessageType
from project1.bags.records import Connection, RawMessage

SEPARATOR = '=' * 80
PRIMITIVES = {'bool': '?', 'int8': 'b', 'uint8': 'B', 'byte': 'b', 'char': 'B', 'int16': 'h',
              'uint16': 'H', 'int32': 'i', 'uint32': 'I', 'int64': 'q', 'uint64': 'Q',
              'float32': 'f', 'float64': 'd'}
_UINT32 = struct.Struct('<I')

STRING = MessageType('std_msgs/String', '992ce8a1687cec8c8bd883ec73ca41d1', 'string data\n')


class Time(collections.namedtuple('Time', 'secs nsecs')):
    """A ROS time as genpy's Time has it: secs, nsecs; from_sec and to_sec as genpy's."""

    __slots__ = ()

    def __new__(cls, secs=0, nsecs=0):
        secs, nsecs = int(secs), int(nsecs)
        over = nsecs // 1000000000  # genpy's canonical form
        return super().__new__(cls, secs + over, nsecs - over * 1000000000)

    @classmethod
    def from_sec(cls, seconds):
        secs = int(seconds)
        return cls(secs, int((seconds - secs) * 1000000000))

    def to_sec(self):
        return float(self.secs) + float(self.nsecs) / 1e9

    def to_nsec(self):
        return self.secs * 1000000000 + self.nsecs


def definitions(full_text, type_name):
    """{type name: [(field type, field name)]} of a full message definition (the message's
    own and every 'MSG: pkg/Type' section after it), constants left out."""
    found = {}
    for k, section in enumerate(full_text.split(SEPARATOR)):
        lines = section.strip('\n').split('\n')
        name = type_name
        if k:
            name = lines.pop(0)[len('MSG: '):].strip()
        package = name.split('/')[0]
        fields = []
        for line in lines:
            line = line.split('#')[0].strip()
            if not line or '=' in line:
                continue
            field_type, field_name = line.split()[:2]
            base = field_type.split('[')[0]
            if base == 'Header':
                base = 'std_msgs/Header'
            elif base not in PRIMITIVES and base not in ('string', 'time', 'duration') \
                    and '/' not in base:
                base = '%s/%s' % (package, base)
            fields.append((base + field_type[len(field_type.split('[')[0]):], field_name))
        found[name] = fields
    return found


class Message:
    """A message of one of the types message_class makes (genpy's interface: fields as
    attributes, defaults zero and empty, positional arguments in field order,
    ``serialize(buffer)``, ``deserialize(data)``, equality by value)."""

    _type = _md5sum = _full_text = None
    _fields = ()          # [(field type, field name)]
    _classes = None       # type name -> class, shared by a definition's types

    def __init__(self, *args, **kwargs):
        for (field_type, name), value in zip(self._fields, args):
            kwargs.setdefault(name, value)
        for field_type, name in self._fields:
            setattr(self, name, kwargs[name] if name in kwargs else
                    _default(field_type, self._classes))

    def __eq__(self, other):
        return isinstance(other, Message) and other._type == self._type and all(
            getattr(self, name) == getattr(other, name) for _, name in self._fields)

    def __repr__(self):
        return '%s(%s)' % (self._type, ', '.join('%s=%r' % (name, getattr(self, name))
                                                 for _, name in self._fields))

    def serialize(self, buffer):
        buffer.write(encode(self))

    def deserialize(self, data):
        decoded, end = _decode(type(self), memoryview(bytes(data)), 0)
        for _, name in self._fields:
            setattr(self, name, getattr(decoded, name))
        return self


def message_class(msg_type, type_name=None):
    """The class of a message type (a MessageType, a genpy class, or anything with _type,
    _md5sum and _full_text); ``type_name``: one of the types its definition uses instead."""
    fields = definitions(msg_type._full_text, msg_type._type)
    classes = {}
    for name, type_fields in fields.items():
        classes[name] = type(name.split('/')[-1], (Message,), {
            '_type': name, '_fields': type_fields, '_classes': classes,
            '_md5sum': msg_type._md5sum if name == msg_type._type else None,
            '_full_text': msg_type._full_text if name == msg_type._type else None})
    return classes[type_name or msg_type._type]


def _default(field_type, classes):
    if field_type.endswith(']'):
        base, size = field_type[:-1].split('[')
        return [_default(base, classes) for _ in range(int(size))] if size else []
    if field_type in PRIMITIVES:
        return False if field_type == 'bool' else (0.0 if field_type.startswith('float') else 0)
    if field_type == 'string':
        return ''
    if field_type in ('time', 'duration'):
        return Time()
    return classes[field_type]()


def encode(msg):
    """A message's bytes, as genpy serialises it."""
    out = io.BytesIO()
    _encode(msg, type(msg)._fields, type(msg)._classes, out)
    return out.getvalue()


def _encode(msg, fields, classes, out):
    for field_type, name in fields:
        _encode_value(getattr(msg, name), field_type, classes, out)


def _encode_value(value, field_type, classes, out):
    if field_type.endswith(']'):
        base, size = field_type[:-1].split('[')
        if not size:
            out.write(_UINT32.pack(len(value)))
        elif len(value) != int(size):
            raise ValueError('%s has %d values, not %s' % (field_type, len(value), size))
        for item in value:
            _encode_value(item, base, classes, out)
    elif field_type in PRIMITIVES:
        out.write(struct.pack('<' + PRIMITIVES[field_type], value))
    elif field_type == 'string':
        data = value.encode('utf-8')
        out.write(_UINT32.pack(len(data)) + data)
    elif field_type in ('time', 'duration'):
        out.write(struct.pack('<II' if field_type == 'time' else '<ii', value.secs, value.nsecs))
    else:
        _encode(value, classes[field_type]._fields, classes, out)


def _decode(cls, data, position):
    msg = cls.__new__(cls)
    for field_type, name in cls._fields:
        value, position = _decode_value(field_type, cls._classes, data, position)
        setattr(msg, name, value)
    return msg, position


def _decode_value(field_type, classes, data, position):
    if field_type.endswith(']'):
        base, size = field_type[:-1].split('[')
        if size:
            count = int(size)
        else:
            (count,) = _UINT32.unpack_from(data, position)
            position += 4
        values = []
        for _ in range(count):
            value, position = _decode_value(base, classes, data, position)
            values.append(value)
        return values, position
    if field_type in PRIMITIVES:
        layout = struct.Struct('<' + PRIMITIVES[field_type])
        return layout.unpack_from(data, position)[0], position + layout.size
    if field_type == 'string':
        (length,) = _UINT32.unpack_from(data, position)
        end = position + 4 + length
        if end > len(data):
            raise struct.error('a string runs past the end of the message')
        return bytes(data[position + 4:end]).decode('utf-8', 'replace'), end
    if field_type in ('time', 'duration'):
        return Time(*struct.unpack_from('<II' if field_type == 'time' else '<ii', data,
                                        position)), position + 8
    return _decode(classes[field_type], data, position)


def connection(topic, msg_type, **extra):
    """A Connection of a topic of a message type (header fields in rosbag's order, then
    ``extra`` ones, e.g. callerid='/node')."""
    header = {b'topic': topic.encode(), b'type': msg_type._type.encode(),
              b'md5sum': msg_type._md5sum.encode(),
              b'message_definition': msg_type._full_text.encode()}
    header.update((name.encode(), value.encode()) for name, value in extra.items())
    return Connection(topic, header)


def write_bag(path, messages, chunk_threshold=ros1_bag.CHUNK_THRESHOLD, connections=None):
    """Writes [(topic, message, Time)] as a ROS 1 bag (project1.bags.ros1_bag's writer), in
    the order given; ``connections``: {topic: Connection} instead of the default ones."""
    connections = dict(connections or {})
    raw = []
    for topic, msg, time in messages:
        if topic not in connections:
            connections[topic] = connection(topic, type(msg))
        raw.append(RawMessage(connections[topic], time.secs, time.nsecs, encode(msg)))
    ros1_bag.write_bag(str(path), raw, chunk_threshold)


_READ_CLASSES = {}  # (type, definition) -> class, for every bag read


def read_messages(path, topics=None):
    """[(topic, message, Time)] of a bag (ROS 1 or 2) in bag-time order, each decoded with
    the definition its connection holds, as rosbag's read_messages gives them."""
    classes = _READ_CLASSES
    found = []
    with access.open_raw_bag(path) as bag:
        for message in bag.messages(topics):
            header = message.connection.header
            key = (header[b'type'], header[b'message_definition'])
            cls = classes.get(key)
            if cls is None:
                cls = classes[key] = message_class(MessageType(
                    header[b'type'].decode(), header[b'md5sum'].decode(),
                    header[b'message_definition'].decode()))
            found.append((message.connection.topic, cls().deserialize(message.data),
                          Time(message.secs, message.nsecs)))
    return found


def messages_by_topic(path, topics):
    """{topic: [(message, Time)]} of a bag's messages on ``topics``, in bag-time order."""
    result = {topic: [] for topic in topics}
    for topic, msg, time in read_messages(path, topics):
        result[topic].append((msg, time))
    return result


def raw_messages(path, topics=None):
    """[(topic, bytes, Time, connection header as str: str)] of a bag, in bag-time order:
    what rosbag's raw read_messages(return_connection_header=True) gives."""
    with access.open_raw_bag(path) as bag:
        return [(m.connection.topic, bytes(m.data), Time(m.secs, m.nsecs),
                 {name.decode(): value.decode() for name, value in m.connection.header.items()})
                for m in bag.messages(topics)]
