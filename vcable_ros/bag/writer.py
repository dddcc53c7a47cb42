"""A ROS-free rosbag2 writer whose bag survives a kill: closed splits plus the metadata.

Every `rotate()` closes the split being written (a complete mcap / sqlite3 file with its
index, bag/storage.py), moves it into the bag directory and rewrites `metadata.yaml`
atomically to list every closed split, so a SIGKILL loses only the split being written.
`close()` merges the splits into one file, each step leaving a readable bag.  Messages
carry two times, as rosbag2's do: received (the bag's timestamp) and sent.
"""

import os
import shutil
from pathlib import Path

from .cdr import typestore
from .storage import FILES, dump_yaml, messages, schema_of

STORAGES = tuple(FILES)
PENDING_DIR = '.pending'


class SplitBag:
    """A rosbag2 bag written as closed splits plus a metadata.yaml that lists them."""

    def __init__(self, path, storage, compress=True):
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f'{self.path} exists already, not overwriting')
        self.path.mkdir(parents=True)
        (self.path / PENDING_DIR).mkdir()
        self.storage = storage
        # mcap chunks compressed with zstd: standard mcap, read by ros2 bag and rosbags alike.
        self.compress = compress and storage == 'mcap'
        self._file, self._suffix = FILES[storage]
        self.typestore = typestore()
        self.topics = {}          # topic -> [msgtype, [Qos], total count]
        self.files = []           # closed splits: dicts of the metadata 'files' entries
        self._writer = None
        self._channels = {}
        self._split = 0
        self._split_times = None  # (min, max) receive times in the split
        self._committed = {}      # topic -> messages in the closed splits
        self._pending = {}        # topic -> messages in the split being written

    def add_topic(self, topic, msgtype, qos):
        self.topics[topic] = [msgtype, list(qos), 0]

    def _open(self, name):
        return self._file(self.path / PENDING_DIR / f'{name}{self._suffix}', self.typestore,
                          self.compress)

    def write(self, topic, received_ns, sent_ns, data):
        if self._writer is None:
            self._writer = self._open(f'{self.path.name}_{self._split}')
            self._channels = {}
            self._split_times = [2**63 - 1, 0]
        channel = self._channels.get(topic)
        if channel is None:
            msgtype, qos, _ = self.topics[topic]
            channel = self._channels[topic] = self._writer.add_topic(topic, msgtype, qos)
        self._writer.write(channel, received_ns, sent_ns, data)
        self.topics[topic][2] += 1
        self._pending[topic] = self._pending.get(topic, 0) + 1
        times = self._split_times
        if received_ns < times[0]:
            times[0] = received_ns
        if received_ns > times[1]:
            times[1] = received_ns

    def rotate(self):
        """Close the split being written (if it holds anything) and commit the metadata."""
        if self._writer is None:
            return
        writer, self._writer = self._writer, None
        start, end = self._split_times
        entry = _file_entry(writer.path.name, start, end, sum(self._pending.values()))
        writer.close(self._metadata([entry], self._pending))
        for topic, count in self._pending.items():
            self._committed[topic] = self._committed.get(topic, 0) + count
        self._pending = {}
        self._move_in(writer)
        self.files.append(entry)
        self._split += 1
        self._commit_metadata()

    def _move_in(self, writer):
        os.replace(writer.path, self.path / writer.path.name)

    def _metadata(self, files, counts):
        """rosbag2_bagfile_information (version 9) of `files` holding `counts` per topic."""
        from rosbags.rosbag2.metadata import dump_qos_v9

        start = min((f['starting_time']['nanoseconds_since_epoch'] for f in files), default=0)
        end = max((f['starting_time']['nanoseconds_since_epoch'] + f['duration']['nanoseconds']
                   for f in files), default=0)
        return {
            'version': 9,
            'storage_identifier': self.storage,
            'relative_file_paths': [f['path'] for f in files],
            'duration': {'nanoseconds': max(0, end - start)},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': sum(f['message_count'] for f in files),
            'topics_with_message_count': [
                {'topic_metadata': {'name': topic, 'type': msgtype,
                                    'serialization_format': 'cdr',
                                    'offered_qos_profiles': dump_qos_v9(qos),
                                    'type_description_hash': schema_of(self.typestore,
                                                                       msgtype)[2]},
                 'message_count': counts.get(topic, 0)}
                for topic, (msgtype, qos, _) in self.topics.items() if topic in counts],
            'compression_format': '',
            'compression_mode': '',
            'files': files,
            'custom_data': None,
            'ros_distro': 'jazzy',
        }

    def _commit_metadata(self):
        # Per-topic counts of the closed splits only: what a reader will find.
        text = dump_yaml({'rosbag2_bagfile_information': self._metadata(self.files,
                                                                        self._committed)})
        tmp = self.path / 'metadata.yaml.tmp'
        with tmp.open('w', encoding='utf-8') as stream:
            stream.write(text)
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
        writer = self._open(self.path.name)
        channels = {}
        for topic, received_ns, sent_ns, data in messages(self.path, [f['path'] for f in
                                                                      self.files], self.storage):
            channel = channels.get(topic)
            if channel is None:
                msgtype, qos, _ = self.topics[topic]
                channel = channels[topic] = writer.add_topic(topic, msgtype, qos)
            writer.write(channel, received_ns, sent_ns, data)
        splits = [self.path / f['path'] for f in self.files]
        start = min(f['starting_time']['nanoseconds_since_epoch'] for f in self.files)
        end = max(f['starting_time']['nanoseconds_since_epoch'] + f['duration']['nanoseconds']
                  for f in self.files)
        merged = _file_entry(writer.path.name, start, end,
                             sum(f['message_count'] for f in self.files))
        writer.close(self._metadata([merged], self._committed))
        self._move_in(writer)
        self.files = [merged]
        self._commit_metadata()
        for split in splits:
            split.unlink()


def _file_entry(name, start, end, count):
    """A metadata 'files' entry."""
    return {'path': name, 'starting_time': {'nanoseconds_since_epoch': start},
            'duration': {'nanoseconds': end - start}, 'message_count': count}
