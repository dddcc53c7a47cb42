"""A ROS-free rosbag2 writer whose bag survives a kill: closed splits, the metadata that
lists them, and the open split written out chunk by chunk.

Splits as rosbag2 makes them (rosbag2_cpp 0.26.5, writers/sequential_writer.cpp,
SequentialWriter::write and should_split_bagfile, l. 412 and 458-481): before a message
is written, the open split is closed and the next one opened if its size has reached
`max_size` bytes, or if the message's time is more than `max_duration_ns` past the
split's first (earliest) message; 0 disables either.  Unlike rosbag2, which writes
`metadata.yaml` only on close, every split closed here (a complete mcap / sqlite3 file
with its index, bag/storage.py, fsynced) is moved into the bag directory and
`metadata.yaml` rewritten atomically to list it, so a SIGKILL leaves a bag that opens.

The open split (in `.pending/`) is written out as it goes: `flush()` closes the MCAP
chunk in progress, writes it and fsyncs, so a crash loses at most the messages since the
last flush; `recover()` (bag/recover.py) turns the complete chunks of a dead recorder's
open split into a closed split.  sqlite3 splits (rosbags commits only on close) are
durable only when closed.

`close()` closes the last split; `close(merge=True)` then rewrites the splits as one file,
each step leaving a readable bag (a cost in the length of the run, paid at the stop).
Messages carry two times, as rosbag2's do: received (the bag's timestamp) and sent.
"""

import os
import shutil
from pathlib import Path

import yaml

from .cdr import typestore
from .storage import FILES, dump_yaml, fsync_path, messages, schema_of

STORAGES = tuple(FILES)
PENDING_DIR = '.pending'
METADATA = 'metadata.yaml'
# rosbag2's MCAP plugin refuses a smaller --max-bag-size (mcap_storage.cpp,
# get_minimum_split_file_size, l. 834-837).
MIN_SPLIT_SIZE = 1024


class SplitBag:
    """A rosbag2 bag written as closed splits plus a metadata.yaml that lists them."""

    def __init__(self, path, storage, compress=True, max_duration_ns=0, max_size=0):
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f'{self.path} exists already, not overwriting')
        if max_size and max_size < MIN_SPLIT_SIZE:
            raise ValueError(f'a split size below {MIN_SPLIT_SIZE} bytes')
        self.path.mkdir(parents=True)
        (self.path / PENDING_DIR).mkdir()
        self._setup(storage, compress, max_duration_ns, max_size)
        self._commit_metadata()       # a bag that opens (empty) from the start

    def _setup(self, storage, compress, max_duration_ns, max_size):
        self.storage = storage
        # mcap chunks compressed with zstd: standard mcap, read by ros2 bag and rosbags alike.
        self.compress = compress and storage == 'mcap'
        self.max_duration_ns, self.max_size = int(max_duration_ns), int(max_size)
        self._file, self._suffix = FILES[storage]
        self.typestore = typestore()
        self.topics = {}          # topic -> [msgtype, [Qos], total count]
        self.files = []           # closed splits: dicts of the metadata 'files' entries
        self._writer = None
        self._next_name = None
        self._channels = {}
        self._split = 0
        self._split_times = None  # (min, max) receive times in the split
        self._committed = {}      # topic -> messages in the closed splits
        self._pending = {}        # topic -> messages in the split being written

    @classmethod
    def reopen(cls, path):
        """The bag at `path` as its metadata.yaml lists it, open to more splits (what a
        recovery adds to)."""
        from rosbags.rosbag2.metadata import parse_qos

        self = cls.__new__(cls)
        self.path = Path(path)
        info = yaml.safe_load((self.path / METADATA).read_text(encoding='utf-8'))
        info = info['rosbag2_bagfile_information']
        self._setup(info['storage_identifier'], True, 0, 0)
        for entry in info['topics_with_message_count']:
            topic = entry['topic_metadata']
            count = int(entry['message_count'])
            self.topics[topic['name']] = [topic['type'],
                                          parse_qos(topic['offered_qos_profiles']), count]
            self._committed[topic['name']] = count
        self.files = list(info['files'])
        self._split = len(self.files)
        (self.path / PENDING_DIR).mkdir(exist_ok=True)
        return self

    def add_topic(self, topic, msgtype, qos):
        self.topics[topic] = [msgtype, list(qos), 0]

    def _open(self, name):
        return self._file(self.path / PENDING_DIR / f'{name}{self._suffix}', self.typestore,
                          self.compress)

    def name_next(self, name):
        """Call the split opened next `name` (no suffix), not BAG_<index>: a recovery keeps
        the name a dead recorder gave its open split."""
        self._next_name = name

    def write(self, topic, received_ns, sent_ns, data):
        if self._writer is not None and self._split_full(received_ns):
            self.rotate()
        if self._writer is None:
            self._writer = self._open(self._next_name or f'{self.path.name}_{self._split}')
            self._next_name = None
            self._channels = {}
            self._split_times = [received_ns, received_ns]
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

    def _split_full(self, received_ns):
        """rosbag2's should_split_bagfile: by size, or by time past the split's start."""
        return bool((self.max_size and self._writer.size() >= self.max_size)
                    or (self.max_duration_ns
                        and received_ns - self._split_times[0] > self.max_duration_ns))

    def flush(self):
        """Write out (and fsync) what the open split holds so far: the MCAP chunk in progress."""
        if self._writer is not None:
            self._writer.flush()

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
        tmp = self.path / f'{METADATA}.tmp'
        with tmp.open('w', encoding='utf-8') as stream:
            stream.write(text)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(tmp, self.path / METADATA)
        # The directory too: the renames of the split and of the metadata reach the disk.
        fsync_path(self.path)

    def close(self, merge=False):
        self.rotate()
        if merge and len(self.files) > 1:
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
