"""ROS 2 bags (rosbag2: a directory with metadata.yaml and its .db3 or .mcap files, or a bare
.mcap or .db3) behind the ROS 1 reader's and writer's interfaces, with the `rosbags` library
(PyPI; pure Python, no ROS 2 needed) doing the storage and the CDR.

- ``Rosbag2Reader`` gives RawMessages of ROS 1 serialised bytes on Connections with ROS 1
  type names and md5sums, so everything downstream is the ROS 1 path unchanged; a message is
  converted only when its ``data`` is read (a ROS 2 Header has no seq: it reads as 0).
- ``Rosbag2Writer`` writes a rosbag2 directory: a message read by Rosbag2Reader goes out with
  its own CDR bytes, type and QoS; any other is converted from ROS 1, its ROS 2 type found
  from its ROS 1 name ('project1/WheelSpeed' -> 'project1/msg/WheelSpeed') or the definition
  its connection carries. Each type's definition goes into the bag.

rosbags is imported only when a ROS 2 bag is opened; without it, one CourseBagError line
says what to install. Messages come in rosbag2's order: by receive time, file after file.
"""

import os
import shutil
import sys

from project1.bags.records import Connection, CourseBagError, with_progress
from project1.core.stamps import NANOSECONDS

STORAGES = ('sqlite3', 'mcap')
SUFFIXES = {'.db3': 'sqlite3', '.mcap': 'mcap'}
MCAP_MAGIC = b'\x89MCAP0\r\n'
SQLITE_MAGIC = b'SQLite format 3\x00'
# The type definitions used when a bag stores none of its own (rosbag2 writes them from Iron
# on; Humble's bags have none) and its metadata names no distribution rosbags knows.
DEFAULT_DISTRIBUTION = 'humble'
WRITER_VERSION = 9  # rosbag2's metadata version written: the newest, rosbags-convert's too

INSTALL_HINT = ('%s: a ROS 2 bag, which needs the rosbags package (Python 3.10 or newer) to '
                'be read or written: run scripts/install_rosbags.sh, or pip install rosbags')


def storage_of(path):
    """'sqlite3' or 'mcap' when ``path`` is a rosbag2 (a directory, a .db3 or .mcap file, or
    a file that starts like one), else None: a ROS 1 bag, or no file at all."""
    path = str(path)
    if os.path.isdir(path):
        return _directory_storage(path)
    if os.path.basename(path) == 'metadata.yaml':
        return _directory_storage(os.path.dirname(path) or '.')
    storage = SUFFIXES.get(os.path.splitext(path)[1].lower())
    if storage:
        return storage
    try:
        with open(path, 'rb') as stream:
            start = stream.read(len(SQLITE_MAGIC))
    except OSError:
        return None
    if start.startswith(MCAP_MAGIC):
        return 'mcap'
    if start.startswith(SQLITE_MAGIC):
        return 'sqlite3'
    return None


def _directory_storage(directory):
    """'mcap' or 'sqlite3', from the suffixes of a rosbag2 directory's files (its
    metadata.yaml, which rosbags reads, names the same)."""
    names = os.listdir(directory) if os.path.isdir(directory) else []
    if any('.mcap' in name for name in names):
        return 'mcap'
    return 'sqlite3'


def _rosbags(path):
    """The rosbags modules used here; CourseBagError saying, for the bag ``path``, what to
    install without them."""
    try:
        import rosbags.rosbag2 as rosbag2
        import rosbags.typesys as typesys
        from rosbags.interfaces import MessageDefinitionFormat
    except ImportError:
        raise CourseBagError(INSTALL_HINT % path)
    except SyntaxError:  # an interpreter older than rosbags' (ROS Noetic's 3.8)
        raise CourseBagError(INSTALL_HINT % path + ' (this is Python %d.%d)'
                             % sys.version_info[:2])
    return rosbag2, typesys, MessageDefinitionFormat


def ros1_type(ros2_type):
    """'sensor_msgs/msg/JointState' -> 'sensor_msgs/JointState'."""
    package, _, name = ros2_type.rpartition('/')
    return package.rsplit('/', 1)[0] + '/' + name if package.endswith('/msg') else ros2_type


def ros2_type(ros1_name):
    """'sensor_msgs/JointState' -> 'sensor_msgs/msg/JointState' (a ROS 2 name unchanged)."""
    return ros1_name if ros1_name.count('/') != 1 else ros1_name.replace('/', '/msg/')


def _closure(fielddefs, names):
    """The names and every type they use, transitively (those fielddefs has)."""
    todo, seen = list(names), set()
    while todo:
        name = todo.pop()
        if name in seen or name not in fielddefs:
            continue
        seen.add(name)
        for _, desc in fielddefs[name][1]:
            while isinstance(desc, tuple) and isinstance(desc[1], tuple) \
                    and len(desc[1]) == 2 and isinstance(desc[1][0], tuple):
                desc = desc[1][0]  # an array or sequence: its element
            if isinstance(desc[1], str):
                todo.append(desc[1])
    return seen


class TypeStores:
    """The ROS 2 type store of one bag and its ROS 1 twin (the same types, with ROS 1's
    std_msgs/Header, which has a seq): rosbags converts between the two wire formats and
    names the ROS 1 md5sum and definition of each type. ``fielddefs``: every definition at
    hand (rosbags' store of the bag's distribution, the bag's own); only the types in use
    are registered (``add``), which is what costs time."""

    def __init__(self, fielddefs, names=()):
        import rosbags.typesys as typesys  # (reached only once a reader or writer has it)
        self.fielddefs = fielddefs
        self.ros2 = typesys.get_typestore(typesys.Stores.EMPTY)
        self.ros1 = typesys.get_typestore(typesys.Stores.EMPTY)
        self._ros1_header = typesys.get_typestore(typesys.Stores.ROS1_NOETIC).fielddefs[
            'std_msgs/msg/Header']
        self._ros1_definitions = {}
        self.add(set(names) | {'std_msgs/msg/Header'})

    def add(self, names, fielddefs=None):
        """Registers the types ``names`` use (with ``fielddefs``' definitions of those not
        at hand yet, e.g. from a ROS 1 message definition)."""
        for name, fields in (fielddefs or {}).items():
            self.fielddefs.setdefault(name, fields)
        new = _closure(self.fielddefs, names) - set(self.ros2.fielddefs)
        if new:
            types = {name: self.fielddefs[name] for name in new}
            self.ros2.register(types)
            if 'std_msgs/msg/Header' in types:
                types['std_msgs/msg/Header'] = self._ros1_header
            self.ros1.register(types)

    def knows(self, ros2_name):
        return ros2_name in self.ros2.fielddefs

    def ros1_definition(self, ros2_name):
        """(definition text, md5sum) of the type's ROS 1 form."""
        found = self._ros1_definitions.get(ros2_name)
        if found is None:
            found = self._ros1_definitions[ros2_name] = self.ros1.generate_msgdef(
                ros2_name, ros_version=1)
        return found


def _base_fielddefs(distribution):
    """The type definitions of rosbags' store for a ROS 2 distribution (DEFAULT_DISTRIBUTION
    when rosbags has none of that name)."""
    import rosbags.typesys as typesys  # (reached only once a reader or writer has it)
    stores = {store.value: store for store in typesys.Stores}
    store = stores.get('ros2_%s' % (distribution or '').lower()) \
        or stores['ros2_%s' % DEFAULT_DISTRIBUTION]
    return dict(typesys.get_typestore(store).fielddefs)


def _bag_types(path, connection, typesys, formats):
    """The types a connection's stored definition describes ({} when it has none)."""
    definition = connection.msgdef
    try:
        if definition.format == formats.MSG and definition.data:
            return typesys.get_types_from_msg(definition.data, connection.msgtype)
        if definition.format == formats.IDL and definition.data:
            separator = '=' * 80 + '\n'
            types = {}
            parts = definition.data.split(separator)[1:] \
                if definition.data.startswith(separator + 'IDL: ') else [definition.data]
            for part in parts:
                types.update(typesys.get_types_from_idl(
                    part.split('\n', 1)[1] if part.startswith('IDL: ') else part))
            return types
    except Exception as error:  # rosbags' parser: TypesysError and what its grammar raises
        raise CourseBagError('%s: the definition of %s stored for topic %s cannot be parsed '
                             '(%s)' % (path, connection.msgtype, connection.topic,
                                       _reason(error)))
    return {}


def _reason(error):
    text = ' '.join(str(error).split())
    return '%s: %s' % (type(error).__name__, text) if text else type(error).__name__


class Rosbag2Connection(Connection):
    """A rosbag2 connection as records.Connection (ROS 1 type name, md5sum and definition in
    ``header``), with what writing it back to a rosbag2 needs."""

    def __init__(self, topic, header, source, stores, path):
        super().__init__(topic, header)
        self.source = source  # rosbags' Connection: ROS 2 type, QoS, serialization
        self.stores = stores
        self.path = path
        self.convertible = stores.knows(source.msgtype)

    @property
    def ros2_type(self):
        return self.source.msgtype

    def to_ros1(self, cdr):
        if not self.convertible:
            raise CourseBagError('%s: topic %s has type %s, whose definition neither the bag '
                                 'nor rosbags has' % (self.path, self.topic, self.ros2_type))
        try:
            return bytes(self.stores.ros2.cdr_to_ros1(cdr, self.ros2_type))
        except Exception as error:  # SerdeError, struct.error, ... from the generated code
            raise CourseBagError('%s: a %s message cannot be decoded (%s)'
                                 % (self.path, self.topic, _reason(error)))


class Rosbag2Message:
    """records.RawMessage's interface over a rosbag2 message: ``data`` is its ROS 1 bytes,
    converted when first read; ``cdr`` the bytes as stored."""

    __slots__ = ('connection', 'secs', 'nsecs', 'cdr', '_data')

    def __init__(self, connection, time_ns, cdr):
        self.connection = connection
        self.secs, self.nsecs = divmod(time_ns, NANOSECONDS)
        self.cdr = cdr
        self._data = None

    @property
    def data(self):
        if self._data is None:
            self._data = self.connection.to_ros1(self.cdr)
        return self._data

    @property
    def time_ns(self):
        return self.secs * NANOSECONDS + self.nsecs


class Rosbag2Reader:
    """RawBagReader's interface over a rosbag2 (see the module's docstring). ``storage``:
    'sqlite3' or 'mcap'; ``stores``: its TypeStores."""

    def __init__(self, path):
        self.path = str(path)
        location = self.path
        if os.path.basename(location) == 'metadata.yaml':
            location = os.path.dirname(location) or '.'
        if os.path.isdir(location) and not os.path.isfile(os.path.join(location,
                                                                       'metadata.yaml')):
            raise CourseBagError('%s: a directory without metadata.yaml, not a rosbag2 (a '
                                 'rosbag2 is a directory with metadata.yaml and its .db3 or '
                                 '.mcap files, or a bare .mcap or .db3 file)' % self.path)
        if not os.path.exists(location):
            raise CourseBagError('cannot open bag %s: No such file or directory' % self.path)
        self.storage = storage_of(location)
        rosbag2, typesys, formats = _rosbags(self.path)
        try:
            self._reader = rosbag2.Reader(location)
            self._reader.open()
        except PermissionError as error:
            raise CourseBagError('cannot open bag %s: %s' % (self.path, error.strerror))
        except Exception as error:  # rosbags' ReaderError, and what its storages raise
            raise self._error(error)
        try:
            self._connections = self._make_connections(typesys, formats)
        except BaseException:
            self._reader.close()
            raise

    def _error(self, error, reading=False):
        """The CourseBagError of what rosbags raised, in the user's terms (its own text in
        parentheses). ``reading``: raised while reading messages, not at opening."""
        text = str(error)
        if 'ompression' in text:  # rosbags: "Compression format 'x' is not supported."
            what = 'a compression this reader does not know'
        elif self.storage == 'sqlite3' and ('missing tables' in text or 'not a database'
                                            in text or 'NotADB' in type(error).__name__):
            what = 'not a rosbag2 sqlite3 database'
        elif self.storage == 'mcap' and ('magic' in text or 'runcated' in text):
            what = 'the MCAP file is cut short or damaged'
        elif reading:
            what = 'the bag is damaged'
        else:
            what = 'not a readable rosbag2'
        return CourseBagError('%s: %s (%s)' % (self.path, what, _reason(error)))

    def _make_connections(self, typesys, formats):
        reader = self._reader
        fielddefs = _base_fielddefs(reader.ros_distro)
        for connection in reader.connections:
            fielddefs.update(_bag_types(self.path, connection, typesys, formats))
        try:
            self.stores = TypeStores(fielddefs, [c.msgtype for c in reader.connections])
        except Exception as error:
            raise CourseBagError('%s: the bag\'s message definitions are not usable (%s)'
                                 % (self.path, _reason(error)))
        connections = {}
        for source in reader.connections:
            if self.stores.knows(source.msgtype):
                definition, md5sum = self.stores.ros1_definition(source.msgtype)
            else:
                definition, md5sum = '', ''
            header = {b'topic': source.topic.encode(),
                      b'type': ros1_type(source.msgtype).encode(),
                      b'md5sum': md5sum.encode(), b'message_definition': definition.encode()}
            connections[source.id] = Rosbag2Connection(source.topic, header, source,
                                                       self.stores, self.path)
        self._by_id = connections
        self._counts = {source.id: source.msgcount for source in reader.connections}
        return [connections[source.id] for source in reader.connections]

    @property
    def connections(self):
        return list(self._connections)

    def topic_types(self):
        """{topic: ROS 1 message type name} of the bag's connections."""
        return {c.topic: c.datatype for c in self._connections}

    def _wanted(self, topics):
        return [c for c in self._connections if topics is None or c.topic in topics]

    def message_count(self, topics=None):
        return sum(self._counts[c.source.id] for c in self._wanted(topics))

    def messages(self, topics=None, progress=None):
        """Rosbag2Messages of ``topics`` (all when None), ``progress`` counted in messages.
        CourseBagError when the storage turns out damaged."""
        wanted = self._wanted(topics)
        return with_progress(self._read(wanted), self.message_count(topics), progress)

    def _read(self, wanted):
        if not wanted:
            return
        by_id = self._by_id
        try:
            for source, time_ns, cdr in self._reader.messages(
                    connections=[c.source for c in wanted]):
                yield Rosbag2Message(by_id[source.id], time_ns, cdr)
        except CourseBagError:
            raise
        except Exception as error:  # ReaderError, a short read, a bad chunk, zstd, sqlite
            raise self._error(error, reading=True)

    def close(self):
        if self._reader is not None:
            self._reader.close()
            self._reader = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _ros1_types(definition, ros1_name, typesys):
    """ROS 2 type definitions of a ROS 1 message definition (its full text, with the types
    it uses after '=====' lines), std_msgs/Header left to the store (ROS 2's has no seq)."""
    types = typesys.get_types_from_msg(definition, ros2_type(ros1_name))
    types.pop('std_msgs/msg/Header', None)
    return types


class Rosbag2Writer:
    """BagWriter's interface: RawMessages (any connection, ROS 1 bytes) written as they come
    to a new rosbag2 directory ``path`` in ``storage`` ('sqlite3' or 'mcap'), uncompressed.

    ``stores``: the TypeStores of the bag the messages come from (its definitions go out
    with them), else those of DEFAULT_DISTRIBUTION. Use as a context manager: left by an
    exception, the directory is removed. CourseBagError when ``path`` exists (rosbag2
    writes a new directory, as ros2 bag record does) or a message's type cannot be written."""

    def __init__(self, path, storage, stores=None):
        self.path = str(path)
        if storage not in STORAGES:
            raise CourseBagError('unknown rosbag2 storage %r (one of: %s)'
                                 % (storage, ', '.join(STORAGES)))
        if os.path.lexists(self.path):
            raise CourseBagError('%s exists already: a rosbag2 is written as a new directory '
                                 '(remove it, or give another output)' % self.path)
        self._rosbag2, self._typesys, _ = _rosbags(self.path)
        self.storage = storage
        self._stores = stores
        self._states = {}  # id(Connection) -> (rosbags connection, converter or None)
        self._targets = {}  # (topic, ROS 2 type, QoS) -> rosbags connection
        self._writer = None
        self.count = 0

    def open(self):
        rosbag2 = self._rosbag2
        plugin = rosbag2.StoragePlugin.MCAP if self.storage == 'mcap' \
            else rosbag2.StoragePlugin.SQLITE3
        try:
            self._writer = rosbag2.Writer(self.path, version=WRITER_VERSION,
                                          storage_plugin=plugin)
            self._writer.open()
        except Exception as error:  # WriterError, OSError
            self._writer = None
            raise CourseBagError('cannot write bag %s: %s' % (self.path, _reason(error)))
        return self

    def _state(self, connection):
        """(rosbags connection, ROS 1 -> CDR converter or None to copy the CDR as stored)."""
        if isinstance(connection, Rosbag2Connection):
            stores, name = connection.stores, connection.ros2_type
            qos = connection.source.ext.offered_qos_profiles
            copy = True
        else:
            stores = self._output_stores(connection)
            name, qos, copy = ros2_type(connection.datatype), [], False
        if not stores.knows(name):
            raise CourseBagError('cannot write %s to %s: no definition of %s'
                                 % (connection.topic, self.path, name))
        if not copy:
            md5sum = connection.header.get(b'md5sum', b'').decode()
            if md5sum not in ('', '*', stores.ros1_definition(name)[1]):
                raise CourseBagError(
                    'cannot write %s to %s: its ROS 1 definition of %s (md5sum %s) is not the '
                    'ROS 2 one (%s)' % (connection.topic, self.path, connection.datatype,
                                        md5sum, stores.ros1_definition(name)[1]))
        # Messages of one topic, type and QoS share a rosbag2 connection, wherever they
        # come from (an input /tf copied and the new /tf).
        key = (connection.topic, name, repr(qos))
        target = self._targets.get(key)
        if target is None:
            try:
                target = self._targets[key] = self._writer.add_connection(
                    connection.topic, name, typestore=stores.ros2, serialization_format='cdr',
                    offered_qos_profiles=qos)
            except Exception as error:  # WriterError
                raise CourseBagError('cannot write %s to %s: %s'
                                     % (connection.topic, self.path, _reason(error)))
        convert = None if copy else self._converter(stores, name, connection)
        state = self._states[id(connection)] = (target, convert)
        return state

    def _output_stores(self, connection):
        """The TypeStores of the source bag (else DEFAULT_DISTRIBUTION's), with the
        connection's type registered: from rosbags' definitions, else from the ROS 1
        definition the connection carries (project1/WheelSpeed)."""
        name = ros2_type(connection.datatype)
        if self._stores is None:
            self._stores = TypeStores(_base_fielddefs(DEFAULT_DISTRIBUTION))
        stores = self._stores
        if stores.knows(name):
            return stores
        extra = None
        definition = connection.header.get(b'message_definition', b'').decode()
        if name not in stores.fielddefs and definition:
            try:
                extra = _ros1_types(definition, connection.datatype, self._typesys)
            except Exception as error:  # rosbags' parser
                raise CourseBagError('cannot write %s to %s: the definition of %s cannot be '
                                     'parsed (%s)' % (connection.topic, self.path,
                                                      connection.datatype, _reason(error)))
        try:
            stores.add([name], extra)
        except Exception as error:  # TypesysError: a type defined two ways
            raise CourseBagError('cannot write %s to %s: %s'
                                 % (connection.topic, self.path, _reason(error)))
        return stores

    @staticmethod
    def _converter(stores, name, connection):
        to_cdr = stores.ros2.ros1_to_cdr

        def convert(data):
            try:
                return to_cdr(data, name)
            except Exception as error:
                raise CourseBagError('a %s message cannot be converted to CDR (%s)'
                                     % (connection.topic, _reason(error)))
        return convert

    def write(self, message):
        self.write_all((message,))

    def write_all(self, messages):
        """Writes RawMessages (an iterable), in the order given."""
        states, write = self._states, self._writer.write
        count = 0
        for message in messages:
            state = states.get(id(message.connection))
            if state is None:
                state = self._state(message.connection)
            target, convert = state
            data = message.cdr if convert is None else convert(message.data)
            write(target, message.secs * NANOSECONDS + message.nsecs, data)
            count += 1
        self.count += count

    def close(self):
        """Writes the storage's index and metadata.yaml."""
        if self._writer is None:
            return
        writer, self._writer = self._writer, None
        try:
            writer.close()
        except Exception as error:
            self._remove()
            raise CourseBagError('cannot write bag %s: %s' % (self.path, _reason(error)))

    def abort(self):
        """Leaves nothing of the bag."""
        writer, self._writer = self._writer, None
        if writer is not None:
            try:
                writer.abort()
            except Exception:  # the directory goes anyway
                pass
        self._remove()

    def _remove(self):
        shutil.rmtree(self.path, ignore_errors=True)

    def __enter__(self):
        return self.open()

    def __exit__(self, exc_type, *exc):
        if exc_type is None:
            self.close()
        else:
            self.abort()
