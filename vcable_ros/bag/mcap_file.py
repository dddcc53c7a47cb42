"""One rosbag2 MCAP storage file, written with the official `mcap` writer (no rclpy).

What rosbag2's own MCAP storage plugin writes (rosbag2_storage_mcap 0.26.5,
mcap_storage.cpp): profile `ros2`; one schema per message type holding its full
message definition (`ros2msg`, the dependencies concatenated, as rosbags' typestore
generates it); one channel per topic, `cdr`, with the metadata `offered_qos_profiles`
(the v9 YAML list) and `topic_type_hash` (RIHS01); each message's log time the
receive time and its publish time the sender's (`logTime = recv_timestamp`,
`publishTime = send_timestamp`, write()); and a `rosbag2` metadata record holding
the file's `serialized_metadata` (update_metadata()).

Unlike the rosbags writer, which leaves every CRC zero, the mcap writer fills the
chunk CRCs, the summary CRC and the data-section CRC, so a reader can tell a
damaged file from a valid one.  rosbag2 itself leaves the chunk CRCs out by
default (`noChunkCRC = true`, open_impl()); nothing reads them as required.
"""

from functools import lru_cache

import yaml
from mcap.writer import CompressionType, Writer

LIBRARY = 'vcable_ros'


def qos_yaml(qos):
    """The v9 `offered_qos_profiles` text of a list of rosbags Qos."""
    from rosbags.rosbag2.metadata import dump_qos_v9
    return dump_yaml(dump_qos_v9(qos)).strip()


def dump_yaml(data):
    """Block-style YAML, with libyaml's emitter where PyYAML has it (about 50× ruamel's)."""
    dumper = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)
    return yaml.dump(data, Dumper=dumper, default_flow_style=False, sort_keys=False)


@lru_cache(maxsize=None)
def schema_of(typestore, msgtype):
    """(encoding, message definition, RIHS01 hash) of a type: some 10 ms each to generate,
    so once per recorder, not once per split."""
    text, _ = typestore.generate_msgdef(msgtype, ros_version=2)
    encoding = 'ros2idl' if text.startswith('=' * 80 + '\nIDL: ') else 'ros2msg'
    return encoding, text.encode(), typestore.hash_rihs01(msgtype)


class McapFile:
    """Messages in, one closed MCAP file out: `add_topic`, `write`..., `close(metadata)`."""

    def __init__(self, path, typestore, compress=True):
        self.path = path
        self._typestore = typestore
        self._stream = open(path, 'xb')
        self._writer = Writer(self._stream,
                              compression=CompressionType.ZSTD if compress
                              else CompressionType.NONE,
                              enable_crcs=True, enable_data_crcs=True)
        self._writer.start(profile='ros2', library=LIBRARY)
        self._schemas = {}     # msgtype -> schema id
        self._channels = {}    # topic -> channel id

    def add_topic(self, topic, msgtype, qos):
        """Register a topic (once); returns its channel id."""
        encoding, definition, type_hash = schema_of(self._typestore, msgtype)
        schema = self._schemas.get(msgtype)
        if schema is None:
            schema = self._writer.register_schema(msgtype, encoding, definition)
            self._schemas[msgtype] = schema
        channel = self._writer.register_channel(
            topic, 'cdr', schema,
            {'offered_qos_profiles': qos_yaml(qos), 'topic_type_hash': type_hash})
        self._channels[topic] = channel
        return channel

    def channel(self, topic):
        return self._channels.get(topic)

    def write(self, channel, received_ns, sent_ns, data):
        self._writer.add_message(channel, received_ns, bytes(data), sent_ns)

    def close(self, metadata):
        """Write the `rosbag2` metadata record, the summary and the footer; close the file."""
        self._writer.add_metadata('rosbag2', {'serialized_metadata': dump_yaml(metadata)})
        self._writer.finish()
        self._stream.close()
