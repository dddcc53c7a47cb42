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
from contextlib import contextmanager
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
        then fsynced: a reader of the unfinished file (UnfinishedMcap) finds it whole."""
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

    def abandon(self):
        """Close the file unfinished, after a write to it failed: what it holds is what
        UnfinishedMcap reads back (the buffered tail, if it can be written at all, is a
        record cut short)."""
        try:
            self._stream.close()
        except OSError:     # the buffered tail could not be written either; the file is closed
            pass


class Sqlite3File:
    """The same for a sqlite3 file, `path`, written in a directory of its own by rosbags."""

    def __init__(self, path, typestore, compress=False):
        from rosbags.rosbag2 import StoragePlugin, Writer

        directory = path.with_suffix('')
        self.path = directory / path.name
        self._typestore = typestore
        self._bag = Writer(directory, version=9, storage_plugin=StoragePlugin.SQLITE3)
        with _disk_full_as_oserror(self.path):
            self._bag.open()

    def add_topic(self, topic, msgtype, qos):
        with _disk_full_as_oserror(self.path):
            return self._bag.add_connection(topic, msgtype, typestore=self._typestore,
                                            offered_qos_profiles=qos)

    def write(self, channel, received_ns, sent_ns, data):
        with _disk_full_as_oserror(self.path):
            self._bag.write(channel, received_ns, data)

    def size(self):
        return self.path.stat().st_size

    def flush(self):
        """Nothing: rosbags' sqlite3 writer commits only on close."""

    def close(self, metadata):
        """Close (rosbags writes its own metadata.yaml beside the file; the bag's is
        SplitBag's, `metadata` is not stored in sqlite3)."""
        with _disk_full_as_oserror(self.path):
            self._bag.close()
        fsync_path(self.path)

    def abandon(self):
        """Nothing: an open sqlite3 split holds nothing committed (recover drops it)."""


@contextmanager
def _disk_full_as_oserror(path):
    """sqlite's 'database or disk is full' (SQLITE_FULL) raised as the OSError (ENOSPC) a
    full disk raises everywhere else."""
    import errno
    import sqlite3

    try:
        yield
    except sqlite3.OperationalError as error:
        if error.sqlite_errorcode != sqlite3.SQLITE_FULL:
            raise
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path)) from error


FILES = {'mcap': (McapFile, '.mcap'), 'sqlite3': (Sqlite3File, '.db3')}


def fsync_path(path):
    """fsync a file or a directory by its path."""
    descriptor = os.open(path, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


class UnfinishedMcap:
    """An MCAP file as a killed (or failed) writer left it, read up to the end of its last
    whole chunk: records in sequence, each chunk's CRC checked, up to the first that is not
    whole (the truncated end), the data end (a closed file, or one killed while closing),
    or any record McapFile does not write in the data section.  `close(metadata)` makes it
    a closed file in place: cut there, then the data end, the summary and the footer
    appended, as McapFile.close writes them, and first the `rosbag2` metadata record if the
    file holds none yet (McapFile.close writes it before the last chunk); it needs only the
    space of those (some kB), not a copy.

    `topics`: (topic, msgtype, offered QoS text, messages) of each channel with messages;
    `count`, `first_ns`, `last_ns`: its messages and their first and last receive times
    (a file without a whole header holds none)."""

    def __init__(self, path):
        from io import BytesIO

        from mcap.data_stream import ReadDataStream
        from mcap.opcode import Opcode
        from mcap.records import Chunk, ChunkIndex, MessageIndex, Metadata, MetadataIndex

        self.path = path
        self._schemas, self._channels, self._chunks = {}, {}, []
        self._counts = {}                  # channel id -> messages
        self._metadata = []                # MetadataIndex of each metadata record
        self._last_indexes = {}            # channel id -> MessageIndex of the last chunk
        self.first_ns = self.last_ns = 0
        self._end = 0                      # where what is kept ends
        with open(path, 'rb') as stream:
            # Nothing written out yet (the magic and header are written with the first
            # chunk): no records, no messages.
            whole = stream.read(len(MCAP_MAGIC)) == MCAP_MAGIC
            for offset, opcode, body in _whole_records(stream) if whole else ():
                record = ReadDataStream(BytesIO(body))
                end = offset + RECORD_HEADER + len(body)
                if opcode == Opcode.HEADER and not self._end:
                    pass                   # the file's first record: kept
                elif opcode == Opcode.MESSAGE_INDEX and self._chunks:
                    index = self._chunks[-1]
                    index.message_index_offsets[MessageIndex.read(record).channel_id] = offset
                    index.message_index_length = \
                        end - index.chunk_start_offset - index.chunk_length
                elif opcode == Opcode.METADATA and self._end:
                    self._metadata.append(MetadataIndex(offset=offset, length=end - offset,
                                                        name=Metadata.read(record).name))
                elif opcode == Opcode.CHUNK and self._end:
                    chunk = Chunk.read(record)
                    try:
                        self._last_indexes = self._read_chunk(chunk)
                    except Exception:      # a CRC mismatch, or data that does not decompress
                        break
                    self._chunks.append(ChunkIndex(
                        message_start_time=chunk.message_start_time,
                        message_end_time=chunk.message_end_time, chunk_start_offset=offset,
                        chunk_length=end - offset, message_index_offsets={},
                        message_index_length=0, compression=chunk.compression,
                        compressed_size=len(chunk.data),
                        uncompressed_size=chunk.uncompressed_size))
                else:
                    break
                self._end = end
        last = self._chunks[-1] if self._chunks else None
        if last is not None and set(last.message_index_offsets) != set(self._last_indexes):
            # Cut among the last chunk's message indexes: cut after the chunk, and close()
            # writes them anew.
            last.message_index_offsets, last.message_index_length = {}, 0
            self._end = last.chunk_start_offset + last.chunk_length
        else:
            self._last_indexes = {}
        self.count = sum(self._counts.values())
        self.topics = [(channel.topic, self._schemas[channel.schema_id].name,
                        channel.metadata.get('offered_qos_profiles', ''), self._counts[id_])
                       for id_, channel in self._channels.items() if id_ in self._counts]

    def _read_chunk(self, chunk):
        """Note the schemas, channels and messages of a chunk (its CRC checked); returns its
        message indexes (channel id -> MessageIndex), as the mcap writer builds them."""
        from mcap.opcode import Opcode
        from mcap.records import Channel, Message, MessageIndex, Schema
        from mcap.stream_reader import get_chunk_data_stream

        stream, length = get_chunk_data_stream(chunk, validate_crc=True)
        indexes = {}
        while stream.count < length:
            offset = stream.count
            opcode, size = stream.read1(), stream.read8()
            if opcode == Opcode.SCHEMA:
                schema = Schema.read(stream)
                self._schemas[schema.id] = schema
            elif opcode == Opcode.CHANNEL:
                channel = Channel.read(stream)
                self._channels[channel.id] = channel
            elif opcode == Opcode.MESSAGE:
                message = Message.read(stream, size)
                channel, time = message.channel_id, message.log_time
                indexes.setdefault(channel, MessageIndex(channel, [])).records.append(
                    (time, offset))
                self._counts[channel] = self._counts.get(channel, 0) + 1
                self.first_ns = min(self.first_ns or time, time)
                self.last_ns = max(self.last_ns, time)
            else:
                stream.read(size)
        return indexes

    def close(self, metadata):
        """Cut after the whole chunks and append what closes the file (`metadata`: its
        rosbag2_bagfile_information), then fsync."""
        import struct
        import zlib

        from mcap.data_stream import RecordBuilder
        from mcap.opcode import Opcode
        from mcap.records import (
            DataEnd,
            Footer,
            Metadata,
            MetadataIndex,
            Statistics,
            SummaryOffset,
        )

        with open(self.path, 'r+b') as stream:
            stream.truncate(self._end)
            data_crc = 0
            while block := stream.read(1 << 20):
                data_crc = zlib.crc32(block, data_crc)
            data = RecordBuilder()
            if self._last_indexes:
                last = self._chunks[-1]
                for channel, index in self._last_indexes.items():
                    last.message_index_offsets[channel] = self._end + data.count
                    index.write(data)
                last.message_index_length = data.count
            if not any(index.name == 'rosbag2' for index in self._metadata):
                start = data.count
                Metadata(name='rosbag2', metadata={'serialized_metadata': dump_yaml(
                    {'rosbag2_bagfile_information': metadata})}).write(data)
                self._metadata.append(MetadataIndex(offset=self._end + start,
                                                    length=data.count - start, name='rosbag2'))
            tail = data.end()
            DataEnd(zlib.crc32(tail, data_crc)).write(data)
            tail += data.end()
            summary_start = self._end + len(tail)
            summary, offsets = RecordBuilder(), RecordBuilder()
            groups = [(Opcode.SCHEMA, self._schemas.values()),
                      (Opcode.CHANNEL, self._channels.values()),
                      (Opcode.STATISTICS, [Statistics(
                          attachment_count=0, channel_count=len(self._channels),
                          channel_message_counts=self._counts, chunk_count=len(self._chunks),
                          message_count=self.count, message_end_time=self.last_ns,
                          message_start_time=self.first_ns,
                          metadata_count=len(self._metadata),
                          schema_count=len(self._schemas))]),
                      (Opcode.CHUNK_INDEX, self._chunks),
                      (Opcode.METADATA_INDEX, self._metadata)]
            for opcode, records in groups:
                start = summary.count
                for record in records:
                    record.write(summary)
                SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                              group_length=summary.count - start).write(offsets)
            summary_offset_start = summary_start + summary.count
            summary = summary.end() + offsets.end()
            summary_crc = zlib.crc32(struct.pack('<BQQQ', Opcode.FOOTER, 20, summary_start,
                                                 summary_offset_start), zlib.crc32(summary))
            Footer(summary_start=summary_start, summary_offset_start=summary_offset_start,
                   summary_crc=summary_crc).write(data)
            stream.write(tail + summary + data.end() + MCAP_MAGIC)
            stream.flush()
            os.fsync(stream.fileno())


MCAP_MAGIC = b'\x89MCAP0\r\n'
RECORD_HEADER = 9          # an MCAP record's opcode (1 byte) and length (8)


def _whole_records(stream):
    """(offset, opcode, body) of each record from the stream's position on, up to the first
    that is not whole (the file's truncated end)."""
    import struct

    offset = stream.tell()
    while len(head := stream.read(RECORD_HEADER)) == RECORD_HEADER:
        opcode, length = struct.unpack('<BQ', head)
        body = stream.read(length)
        if len(body) < length:
            return
        yield offset, opcode, body
        offset += RECORD_HEADER + length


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
