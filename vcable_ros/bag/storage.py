"""One rosbag2 storage file (a split, or the merged bag): written, closed, read back. No rclpy.

MCAP files are written with the official `mcap` writer, as rosbag2's own MCAP storage
plugin writes them (rosbag2_storage_mcap 0.26.5, src/mcap_storage.cpp): profile
`ros2`; one schema per message type with its full definition (`ros2msg`, the
dependencies concatenated, as rosbags' typestore generates it); one `cdr` channel per
topic with the metadata `offered_qos_profiles` and `topic_type_hash` (create_topic(),
l. 938); each message's log time the receive time and its publish time the sender's
(`logTime = recv_timestamp`, `publishTime = send_timestamp`, l. 875-876); a `rosbag2`
metadata record with the file's `serialized_metadata` (update_metadata(), l. 956).
Unlike rosbags' writer, which leaves every CRC zero, the mcap writer fills the chunk,
data-section and summary CRCs, so a reader can tell a damaged file from a valid one
(rosbag2 itself omits chunk CRCs by default, `noChunkCRC = true`, l. 390).

sqlite3 files are written with rosbags' writer: that schema keeps one timestamp per
message, the receive time.

`size()` is what the file holds on disk so far, as rosbag2's plugins count it for
--max-bag-size (mcap_storage.cpp get_bagfile_size, l. 519-530: the bytes the writer has
written out, the chunk in progress not included).  `flush()` writes an MCAP file's chunk
in progress out and fsyncs it; a closed file is fsynced before it is listed.
"""

import os
from functools import lru_cache

import yaml

LIBRARY = 'vcable_ros'


def dump_yaml(data):
    """Block-style YAML with libyaml's emitter where PyYAML has it (some 12× faster than
    ruamel's, which took 30-40 ms of every split's 0.5 s)."""
    dumper = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)
    return yaml.dump(data, Dumper=dumper, default_flow_style=False, sort_keys=False)


def qos_yaml(qos):
    """The v9 `offered_qos_profiles` text of a list of rosbags Qos."""
    from rosbags.rosbag2.metadata import dump_qos_v9
    return dump_yaml(dump_qos_v9(qos)).strip()


@lru_cache(maxsize=None)
def schema_of(typestore, msgtype):
    """(encoding, full message definition, RIHS01 hash) of a type: some 10 ms to generate,
    so once per process, not once per split."""
    text, _ = typestore.generate_msgdef(msgtype, ros_version=2)
    encoding = 'ros2idl' if text.startswith('=' * 80 + '\nIDL: ') else 'ros2msg'
    return encoding, text.encode(), typestore.hash_rihs01(msgtype)


class McapFile:
    """`add_topic`, `write`..., `close(metadata)`: one closed MCAP file at `path`."""

    def __init__(self, path, typestore, compress=True):
        from mcap.writer import CompressionType, Writer

        self.path = path
        self._typestore = typestore
        self._stream = open(path, 'xb')
        self._writer = Writer(self._stream, compression=(CompressionType.ZSTD if compress
                                                         else CompressionType.NONE),
                              enable_crcs=True, enable_data_crcs=True)
        self._writer.start(profile='ros2', library=LIBRARY)
        self._schemas = {}     # msgtype -> schema id

    def add_topic(self, topic, msgtype, qos):
        """Register a topic; returns the channel to `write` it to."""
        encoding, definition, type_hash = schema_of(self._typestore, msgtype)
        if msgtype not in self._schemas:
            self._schemas[msgtype] = self._writer.register_schema(msgtype, encoding, definition)
        return self._writer.register_channel(
            topic, 'cdr', self._schemas[msgtype],
            {'offered_qos_profiles': qos_yaml(qos), 'topic_type_hash': type_hash})

    def write(self, channel, received_ns, sent_ns, data):
        self._writer.add_message(channel, received_ns, data, sent_ns)

    def size(self):
        return self._stream.tell()

    def flush(self):
        """The chunk in progress closed and written (a chunk with no message is not),
        then fsynced: a reader of the unfinished file (salvage) finds it whole."""
        self._writer.flush()
        os.fsync(self._stream.fileno())

    def close(self, metadata):
        """The `rosbag2` metadata record (`metadata`: the file's rosbag2_bagfile_information),
        the summary and the footer."""
        self._writer.add_metadata('rosbag2', {'serialized_metadata': dump_yaml(
            {'rosbag2_bagfile_information': metadata})})
        self._writer.finish()
        self._stream.flush()
        os.fsync(self._stream.fileno())
        self._stream.close()


class Sqlite3File:
    """The same for a sqlite3 file, `path`, written in a directory of its own by rosbags."""

    def __init__(self, path, typestore, compress=False):
        from rosbags.rosbag2 import StoragePlugin, Writer

        directory = path.with_suffix('')
        self.path = directory / path.name
        self._typestore = typestore
        self._bag = Writer(directory, version=9, storage_plugin=StoragePlugin.SQLITE3)
        self._bag.open()

    def add_topic(self, topic, msgtype, qos):
        return self._bag.add_connection(topic, msgtype, typestore=self._typestore,
                                        offered_qos_profiles=qos)

    def write(self, channel, received_ns, sent_ns, data):
        self._bag.write(channel, received_ns, data)

    def size(self):
        return self.path.stat().st_size

    def flush(self):
        """Nothing: rosbags' sqlite3 writer commits only on close."""

    def close(self, metadata):
        """Close (rosbags writes its own metadata.yaml beside the file; the bag's is
        SplitBag's, `metadata` is not stored in sqlite3)."""
        self._bag.close()
        fsync_path(self.path)


FILES = {'mcap': (McapFile, '.mcap'), 'sqlite3': (Sqlite3File, '.db3')}


def fsync_path(path):
    """fsync a file or a directory by its path."""
    descriptor = os.open(path, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


def salvage(path):
    """(topic, msgtype, offered QoS text, received ns, sent ns, data) of every message in the
    complete chunks of an unfinished MCAP file (a recorder killed while writing it), in
    file order: records are read in sequence, CRCs checked, up to the first that is not
    whole (the file's truncated end)."""
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    schemas, channels = {}, {}
    with open(path, 'rb') as stream:
        records = StreamReader(stream, validate_crcs=True).records
        while True:
            try:
                record = next(records)
            except Exception:       # StopIteration, or the first record not written whole
                return
            if isinstance(record, Schema):
                schemas[record.id] = record.name
            elif isinstance(record, Channel):
                channels[record.id] = (record.topic, schemas[record.schema_id],
                                       record.metadata.get('offered_qos_profiles', ''))
            elif isinstance(record, Message):
                yield (*channels[record.channel_id], record.log_time, record.publish_time,
                       record.data)


def messages(bag, names, storage):
    """(topic, received ns, sent ns, data) of every message in the files `names` of the bag
    directory `bag`, file by file, in receive-time order (sqlite3 keeps no send time: the
    receive time stands in; rosbags reads those files as the bag's metadata lists them)."""
    if storage == 'mcap':
        from mcap.reader import make_reader
        for name in names:
            with open(bag / name, 'rb') as stream:
                for _, channel, message in make_reader(stream).iter_messages(
                        log_time_order=False):
                    yield channel.topic, message.log_time, message.publish_time, message.data
    else:
        from rosbags.rosbag2 import Reader
        with Reader(bag) as reader:
            for connection, timestamp, data in reader.messages():
                yield connection.topic, timestamp, timestamp, data
