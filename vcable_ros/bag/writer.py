"""A ROS-free rosbag2 writer whose bag survives a kill: closed splits plus the metadata.

Every `rotate()` closes the split being written (a complete mcap / sqlite3 file with its
index), moves it into the bag directory and rewrites `metadata.yaml` atomically to list
every closed split, so a SIGKILL loses only the split being written.  `close()` merges
the splits into one file, each step leaving a readable bag.
"""

import os
import shutil
from pathlib import Path

STORAGES = ('mcap', 'sqlite3')
PENDING_DIR = '.pending'


class SplitBag:
    """A rosbag2 bag written as closed splits plus a metadata.yaml that lists them."""

    def __init__(self, path, storage, compress=True):
        from rosbags.rosbag2 import StoragePlugin
        from rosbags.typesys import Stores, get_typestore

        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f'{self.path} exists already, not overwriting')
        self.path.mkdir(parents=True)
        (self.path / PENDING_DIR).mkdir()
        self.storage = storage
        # mcap chunks compressed with zstd: standard mcap, read by ros2 bag and rosbags alike.
        self.compress = compress and storage == 'mcap'
        self._plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
        self._suffix = '.mcap' if storage == 'mcap' else '.db3'
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self.topics = {}          # topic -> [msgtype, [Qos], total count]
        self.files = []           # closed splits: dicts of the metadata 'files' entries
        self._writer = None
        self._connections = {}
        self._split = 0
        self._split_start = None
        self._split_times = None  # (min, max) timestamps in the split
        self._split_count = 0
        self._committed = {}      # topic -> messages in the closed splits
        self._pending = {}        # topic -> messages in the split being written

    def add_topic(self, topic, msgtype, qos):
        self.topics[topic] = [msgtype, list(qos), 0]

    def _open_split(self):
        from rosbags.rosbag2 import Writer

        name = f'{self.path.name}_{self._split}'
        self._writer = Writer(self.path / PENDING_DIR / name, version=9,
                              storage_plugin=self._plugin)
        if self.compress:
            from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._writer.open()
        self._connections = {}
        self._split_times = [2**63 - 1, 0]
        self._split_count = 0

    def write(self, topic, timestamp, data):
        if self._writer is None:
            self._open_split()
        connection = self._connections.get(topic)
        if connection is None:
            msgtype, qos, _ = self.topics[topic]
            connection = self._writer.add_connection(topic, msgtype, typestore=self.typestore,
                                                     offered_qos_profiles=qos)
            self._connections[topic] = connection
        self._writer.write(connection, timestamp, data)
        self.topics[topic][2] += 1
        self._pending[topic] = self._pending.get(topic, 0) + 1
        times = self._split_times
        times[0], times[1] = min(times[0], timestamp), max(times[1], timestamp)
        self._split_count += 1

    def rotate(self):
        """Close the split being written (if it holds anything) and commit the metadata."""
        if self._writer is None:
            return
        writer, self._writer = self._writer, None
        writer.close()
        for topic, count in self._pending.items():
            self._committed[topic] = self._committed.get(topic, 0) + count
        self._pending = {}
        name = f'{self.path.name}_{self._split}'
        source = writer.path / f'{name}{self._suffix}'
        target = self.path / f'{name}{self._suffix}'
        os.replace(source, target)
        shutil.rmtree(writer.path, ignore_errors=True)
        start, end = self._split_times
        self.files.append({'path': target.name,
                           'starting_time': {'nanoseconds_since_epoch': start},
                           'duration': {'nanoseconds': end - start},
                           'message_count': self._split_count})
        self._split += 1
        self._commit_metadata()

    def _commit_metadata(self):
        from rosbags.rosbag2.metadata import dump_qos_v9
        from ruamel.yaml import YAML

        # Per-topic counts of the closed splits only: what a reader will find.
        counts = self._committed
        start = min((f['starting_time']['nanoseconds_since_epoch'] for f in self.files),
                    default=0)
        end = max((f['starting_time']['nanoseconds_since_epoch'] + f['duration']['nanoseconds']
                   for f in self.files), default=0)
        info = {
            'version': 9,
            'storage_identifier': self.storage,
            'relative_file_paths': [f['path'] for f in self.files],
            'duration': {'nanoseconds': max(0, end - start)},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': sum(f['message_count'] for f in self.files),
            'topics_with_message_count': [
                {'topic_metadata': {'name': topic, 'type': msgtype,
                                    'serialization_format': 'cdr',
                                    'offered_qos_profiles': dump_qos_v9(qos),
                                    'type_description_hash': self.typestore.hash_rihs01(msgtype)},
                 'message_count': counts.get(topic, 0)}
                for topic, (msgtype, qos, _) in self.topics.items() if topic in counts],
            'compression_format': '',
            'compression_mode': '',
            'files': self.files,
            'custom_data': None,
            'ros_distro': 'jazzy',
        }
        yaml = YAML(typ='safe')
        yaml.default_flow_style = False
        tmp = self.path / 'metadata.yaml.tmp'
        with tmp.open('w', encoding='utf-8') as stream:
            yaml.dump({'rosbag2_bagfile_information': info}, stream)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(tmp, self.path / 'metadata.yaml')

    def close(self, merge=True):
        self.rotate()
        if not self.files:
            self._commit_metadata()
        elif merge and len(self.files) > 1:
            self._merge()
        shutil.rmtree(self.path / PENDING_DIR, ignore_errors=True)

    def _merge(self):
        """Rewrite the closed splits as one file; every step leaves a readable bag."""
        from rosbags.rosbag2 import Reader, Writer
        from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

        name = self.path.name
        writer = Writer(self.path / PENDING_DIR / name, version=9, storage_plugin=self._plugin)
        if self.compress:
            writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        writer.open()
        connections = {}
        with Reader(self.path) as reader:
            for connection, timestamp, data in reader.messages():
                target = connections.get(connection.topic)
                if target is None:
                    msgtype, qos, _ = self.topics[connection.topic]
                    target = writer.add_connection(connection.topic, msgtype,
                                                   typestore=self.typestore,
                                                   offered_qos_profiles=qos)
                    connections[connection.topic] = target
                writer.write(target, timestamp, data)
        writer.close()
        merged = self.path / f'{name}{self._suffix}'
        os.replace(writer.path / merged.name, merged)
        splits = [self.path / f['path'] for f in self.files]
        start = min(f['starting_time']['nanoseconds_since_epoch'] for f in self.files)
        end = max(f['starting_time']['nanoseconds_since_epoch'] + f['duration']['nanoseconds']
                  for f in self.files)
        self.files = [{'path': merged.name, 'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': end - start},
                       'message_count': sum(f['message_count'] for f in self.files)}]
        self._commit_metadata()
        for split in splits:
            split.unlink()
