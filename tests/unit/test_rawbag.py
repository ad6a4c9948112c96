"""project1.bags.ros1_bag: the streaming reader and writer, against rosbag's own reader, `rosbag
info` and `rosbag reindex`, on bags whose chunks overlap in time and on the course bags.

The expected order is computed here, independently: the messages as written, sorted by
bag time with Python's stable sort (at equal times, the order they were written in). The
comparisons with rosbag need ROS (they skip without); without rosbag, the bags only it
reads, and files that are no bag, get one line saying so.
"""

import bz2
import random
import struct
import subprocess
import sys
import tracemalloc

import pytest
from conftest import course_bag, needs_ros

from project1.bags import access, ros1_bag
from project1.bags.access import open_raw_bag
from project1.bags.records import Connection, CourseBagError, RawMessage
from project1.bags.ros1_bag import BagWriter
from testsupport import ros1_messages

try:  # ROS 1: rosbag's reader and writer, the references (their tests skip without)
    import genpy
    import rosbag
    from std_msgs.msg import String as GenpyString
except ImportError:
    genpy = rosbag = GenpyString = None

String = ros1_messages.message_class(ros1_messages.STRING)


def string_connection(topic, callerid='/writer'):
    return Connection(topic, {b'topic': topic.encode(), b'type': String._type.encode(),
                              b'md5sum': String._md5sum.encode(),
                              b'message_definition': String._full_text.encode(),
                              b'callerid': callerid.encode(), b'latching': b'0'})


def serialised(text):
    return ros1_messages.encode(String(text))


def shuffled_messages(count=3000, seed=1):
    """Messages on two topics in no time order (many at equal times): written in this
    order, every chunk spans most of the bag's time."""
    rng = random.Random(seed)
    topics = [string_connection('/a'), string_connection('/b')]
    return [RawMessage(topics[k % 3 == 0], 100 + rng.randint(0, 400), rng.choice([0, 500]),
                       serialised('message %d' % k)) for k in range(count)]


def key(message):
    return message.connection.topic, message.secs, message.nsecs, bytes(message.data)


def in_bag_time_order(messages):
    return sorted(messages, key=lambda m: (m.secs, m.nsecs))


@pytest.fixture(scope='module')
def overlapping(tmp_path_factory):
    """A bag written by BagWriter from shuffled messages, in small chunks, and the input."""
    path = tmp_path_factory.mktemp('rawbag') / 'overlapping.bag'
    messages = shuffled_messages()
    with BagWriter(str(path), chunk_threshold=4000) as writer:
        for message in messages:
            writer.write(message)
    assert writer.count == len(messages)
    return path, messages


def test_overlapping_chunks_read_back_in_bag_time_order(overlapping):
    path, messages = overlapping
    with open_raw_bag(path) as bag:
        assert isinstance(bag, ros1_bag.RawBagReader) and len(bag._chunks) > 30
        assert bag.message_count() == len(messages)
        assert [key(m) for m in bag.messages()] == [key(m) for m in in_bag_time_order(messages)]
        # by topic: the same order, the other topic's messages left out
        assert [key(m) for m in bag.messages(['/b'])] == \
            [key(m) for m in in_bag_time_order(messages) if m.connection.topic == '/b']
        assert bag.message_count(['/b']) == sum(m.connection.topic == '/b' for m in messages)


@needs_ros
def test_rosbag_accepts_what_the_writer_writes(overlapping):
    path, messages = overlapping
    with rosbag.Bag(str(path)) as bag:
        assert bag.get_message_count() == len(messages)
        got = [(topic, t.secs, t.nsecs, bytes(raw[1]))
               for topic, raw, t in bag.read_messages(raw=True)]
    # rosbag's Python reader merges connections, not chunks: with chunks overlapping in
    # time it gives every message, but not in time order (its own files' too)
    assert sorted(got) == sorted(key(m) for m in messages)
    info = subprocess.run(['rosbag', 'info', str(path)], capture_output=True, text=True,
                          check=True).stdout
    assert 'messages:    %d' % len(messages) in info
    counts = {topic: sum(m.connection.topic == topic for m in messages) for topic in ('/a', '/b')}
    for topic, count in counts.items():
        assert '%s   %d msgs' % (topic, count) in info, info


@needs_ros
def test_a_rosbag_written_bag_with_overlapping_chunks_reads_in_time_order(tmp_path):
    messages = shuffled_messages(600, seed=2)
    path = tmp_path / 'rosbag_written.bag'
    with rosbag.Bag(str(path), 'w', chunk_threshold=3000) as bag:
        for message in messages:
            bag.write(message.connection.topic,
                      GenpyString(bytes(message.data)[4:].decode()),
                      genpy.Time(message.secs, message.nsecs))
    with open_raw_bag(path) as bag:
        assert [key(m)[1:] for m in bag.messages()] == \
            [key(m)[1:] for m in in_bag_time_order(messages)]


@needs_ros
def test_written_in_time_order_it_is_what_rosbag_reindex_makes(tmp_path):
    """In time order the writer's index records are byte for byte rosbag's."""
    messages = in_bag_time_order(shuffled_messages(500, seed=3))
    path = tmp_path / 'ordered.bag'
    ros1_bag.write_bag(str(path), messages, chunk_threshold=2000)
    reindexed = tmp_path / 'reindexed.bag'
    reindexed.write_bytes(path.read_bytes())
    subprocess.run(['rosbag', 'reindex', '-q', str(reindexed)], check=True,
                   stdout=subprocess.DEVNULL)
    assert reindexed.read_bytes() == path.read_bytes()


def test_chunks_without_the_wanted_topics_are_not_read(tmp_path, monkeypatch):
    a, b = string_connection('/a'), string_connection('/b')
    first = [RawMessage(a, 100 + k, 0, serialised('a%d' % k)) for k in range(200)]
    then = [RawMessage(b, 400 + k, 0, serialised('b%d' % k)) for k in range(200)]
    path = tmp_path / 'halves.bag'
    ros1_bag.write_bag(str(path), first + then, chunk_threshold=1000)
    loaded = []
    load = ros1_bag.RawBagReader._load
    monkeypatch.setattr(ros1_bag.RawBagReader, '_load',
                        lambda self, chunk, wanted: loaded.append(chunk) or
                        load(self, chunk, wanted))
    with open_raw_bag(path) as bag:
        chunks = len(bag._chunks)
        assert [key(m) for m in bag.messages(['/b'])] == [key(m) for m in then]
    assert 0 < len(loaded) <= chunks // 2 + 1
    assert all(1 in chunk.counts for chunk in loaded)  # /b is connection 1


def test_memory_holds_a_chunk_not_the_file(tmp_path):
    chunk_threshold = 64 * 1024
    path = tmp_path / 'large.bag'
    data, connection = serialised('x' * 2000), string_connection('/big')
    with BagWriter(str(path), chunk_threshold) as writer:
        for k in range(6000):  # 12 MB, some 190 chunks
            writer.write(RawMessage(connection, 1000 + k // 100, k % 100 * 1000, data))
    size = path.stat().st_size
    tracemalloc.start()
    try:
        with open_raw_bag(path) as bag:
            count = sum(1 for _ in bag.messages())
        _, streaming = tracemalloc.get_traced_memory()
        tracemalloc.stop()  # and start again: a new peak
        tracemalloc.start()
        _, everything = access.read_bag(str(path))
        _, whole = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert count == len(everything) == 6000
    assert streaming < 4 * chunk_threshold + 1024 * 1024, streaming  # a chunk and its objects
    assert whole > size  # read_bag keeps everything: the whole file and more


def test_progress_in_bytes_of_the_chunks_read(overlapping):
    path, _ = overlapping
    calls = []
    with open_raw_bag(path) as bag:
        for _ in bag.messages(progress=lambda done, total: calls.append((done, total))):
            pass
        total = sum(chunk.records_end - chunk.position for chunk in bag._chunks)
    assert calls[0] == (0, total) and calls[-1] == (total, total) and len(calls) > 30
    assert [done for done, _ in calls] == sorted(done for done, _ in calls)


@needs_ros
def test_compressed_bags_go_through_rosbag(tmp_path):
    # at distinct times: rosbag orders messages at equal times by connection, not by file
    messages = [RawMessage(m.connection, 100 + k, 0, m.data)
                for k, m in enumerate(shuffled_messages(300, seed=4))]
    path = tmp_path / 'bz2.bag'
    with rosbag.Bag(str(path), 'w', compression='bz2', chunk_threshold=2000) as bag:
        for message in messages:
            bag.write(message.connection.topic,
                      GenpyString(bytes(message.data)[4:].decode()),
                      genpy.Time(message.secs, message.nsecs))
    calls = []
    with open_raw_bag(path) as bag:
        assert isinstance(bag, ros1_bag.RosbagReader)
        assert bag.topic_types() == {'/a': 'std_msgs/String', '/b': 'std_msgs/String'}
        got = list(bag.messages(progress=lambda done, total: calls.append((done, total))))
        assert len(bag.connections) == 2
    assert [key(m)[1:] for m in got] == [key(m)[1:] for m in messages]
    assert calls[0] == (0, 300) and calls[-1] == (300, 300)


def test_damage_is_one_line_and_an_interrupted_write_is_unindexed(tmp_path, overlapping):
    path, _ = overlapping
    damaged = tmp_path / 'damaged.bag'
    data = bytearray(path.read_bytes())
    with open_raw_bag(path) as bag:
        chunk = bag._chunks[10]
    # the index records after a chunk: overwrite the first one's header length
    data[chunk.data_end:chunk.data_end + 4] = b'\xff\xff\xff\x7f'
    damaged.write_bytes(bytes(data))
    with open_raw_bag(damaged) as bag:
        with pytest.raises(CourseBagError, match=r'damaged.bag: the bag is damaged \(chunk at '
                                                 r'byte %d: ' % chunk.position):
            for _ in bag.messages():
                pass
    interrupted = tmp_path / 'interrupted.bag'
    with pytest.raises(KeyboardInterrupt):
        with BagWriter(str(interrupted), chunk_threshold=1000) as writer:
            for message in shuffled_messages(100):
                writer.write(message)
            raise KeyboardInterrupt
    with pytest.raises(CourseBagError, match='not indexed'):
        open_raw_bag(interrupted)


@needs_ros
@pytest.mark.parametrize('name', ['bag1', 'bag2'])
def test_course_bags_read_as_rosbag_reads_them(name):
    path = course_bag(name)
    with rosbag.Bag(str(path)) as bag:
        expected = [(topic, t.secs, t.nsecs, bytes(raw[1]))
                    for topic, raw, t in bag.read_messages(raw=True)]
    for rosbag_api in (False, True):
        with open_raw_bag(path, rosbag_api) as bag:
            assert isinstance(bag, ros1_bag.RosbagReader) == rosbag_api
            assert [key(m) for m in bag.messages()] == expected


# --- without rosbag ------------------------------------------------------------------------

def _record(fields, data):
    header = b''.join(struct.pack('<I', len(name) + 1 + len(value)) + name + b'=' + value
                      for name, value in fields)
    return struct.pack('<I', len(header)) + header + struct.pack('<I', len(data)) + data


def bz2_copy(path, out):
    """A copy of a one-chunk bag written by BagWriter, its chunk compressed with bz2 (as
    rosbag's writer compresses one): the index records after the chunk and at the end stay
    as they are; the file header's index position moves."""
    data = path.read_bytes()
    with open_raw_bag(path) as bag:
        (chunk,) = bag._chunks
        connections = len(bag.connections)
    records = data[chunk.position:chunk.records_end]
    body = _record([(b'op', bytes([ros1_bag.OP_CHUNK])), (b'compression', b'bz2'),
                    (b'size', struct.pack('<I', chunk.data_end - chunk.data_start))],
                   bz2.compress(data[chunk.data_start:chunk.data_end])) \
        + data[chunk.data_end:chunk.records_end]
    index_position = chunk.position + len(body)
    out.write_bytes(ros1_bag.MAGIC + ros1_bag._file_header(index_position, connections, 1)
                    + body + data[chunk.position + len(records):])


@pytest.fixture
def without_rosbag(monkeypatch):
    """rosbag not importable, whether installed or not (make core-check has none)."""
    monkeypatch.setitem(sys.modules, 'rosbag', None)


@pytest.fixture
def bz2_bag(tmp_path):
    messages = [RawMessage(m.connection, 100 + k, 0, m.data)
                for k, m in enumerate(shuffled_messages(50, seed=5))]
    plain = tmp_path / 'plain.bag'
    ros1_bag.write_bag(str(plain), messages)
    compressed = tmp_path / 'bz2.bag'
    bz2_copy(plain, compressed)
    return plain, compressed, messages


def test_without_rosbag_a_compressed_bag_is_one_line_saying_it_needs_rosbag(bz2_bag,
                                                                          without_rosbag):
    _, compressed, _ = bz2_bag
    with pytest.raises(CourseBagError) as error:
        open_raw_bag(compressed)
    assert str(error.value) == (
        "%s: a bag of bz2-compressed chunks: reading such a bag needs rosbag, ROS 1's Python "
        "package, which is not installed" % compressed)
    with pytest.raises(CourseBagError, match='needs rosbag'):
        access.read_bag(compressed)


@needs_ros
def test_the_compressed_copy_is_a_bag_rosbag_reads(bz2_bag):
    _, compressed, messages = bz2_bag
    with open_raw_bag(compressed) as bag:
        assert isinstance(bag, ros1_bag.RosbagReader)
        assert [key(m) for m in bag.messages()] == [key(m) for m in messages]


def test_without_rosbag_files_that_are_no_bag_say_why_in_one_line(tmp_path, overlapping,
                                                                 without_rosbag):
    path, _ = overlapping
    data = path.read_bytes()
    cases = {
        'garbage.bag': (bytes(range(256)) * 8, 'garbage.bag: not a readable bag \\(no rosbag '
                                               'version line\\)'),
        'text.bag': (b'this is not a bag\n', 'not a readable bag'),
        'truncated.bag': (data[:3000], r'truncated.bag: the bag is not indexed \(run: rosbag '
                                       r'reindex .*truncated.bag\)'),
        'old.bag': (b'#ROSBAG V1.2\n' + bytes(100), 'a bag of format version 1.2: reading '
                                                     'such a bag needs rosbag'),
        'damaged.bag': (data[:len(ros1_bag.MAGIC)] + b'\xff' * 100, 'damaged.bag: not a '
                                                                    'readable bag'),
    }
    for name, (content, reason) in cases.items():
        (tmp_path / name).write_bytes(content)
        with pytest.raises(CourseBagError, match=reason) as error:
            access.read_bag(str(tmp_path / name))
        assert '\n' not in str(error.value)
    with pytest.raises(CourseBagError, match='cannot open bag .*absent.bag: No such file'):
        access.read_bag(str(tmp_path / 'absent.bag'))
    # the plain reader reads a plain bag all the same; asked for rosbag's API, it says why not
    assert [key(m) for m in access.read_bag(str(path))[1]] == \
        [key(m) for m in in_bag_time_order(overlapping[1])]
    with pytest.raises(CourseBagError, match="through rosbag's API needs rosbag"):
        open_raw_bag(path, rosbag_api=True)
