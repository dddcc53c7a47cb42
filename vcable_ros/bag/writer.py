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

`close()` closes the last split; `close(merge=True)` then rewrites the splits as one file
(a cost in the length of the run, paid at the stop), crash-safe: the merged file is
written in `.merge/` beside a plan naming it and the splits it replaces, moved in, and
listed by one atomic rewrite of `metadata.yaml`; only then do the splits go.  A kill at
any point leaves a bag that opens with every message once, and `settle_merge()` (run by
recover()) removes what the merge left: the merged file if the metadata does not list it
yet, else the splits it replaced.

A write that fails (a full disk: OSError ENOSPC) ends the recording: `abandon()` leaves
the open split as it is, its chunks written out so far recoverable.  A bag keeps
RESERVE_SIZE bytes allocated in `.pending/` until it closes, released by close() (the
last split's index) and by recover() (the summary it appends to the open split), so
neither fails on the disk the recording filled.
Messages carry two times, as rosbag2's do: received (the bag's timestamp) and sent.
"""

import os
import shutil
from pathlib import Path

import yaml

from .cdr import typestore
from .storage import FILES, UnfinishedMcap, dump_yaml, fsync_path, messages, schema_of

STORAGES = tuple(FILES)
PENDING_DIR = '.pending'
METADATA = 'metadata.yaml'
MERGE_DIR = '.merge'
MERGE_PLAN = 'plan.yaml'
RESERVE = 'reserve'
# What closing the open split in place needs (UnfinishedMcap.close: its index, measured
# 24 kB for a 60 s split of the contract topics flushed every 0.5 s, some 145 bytes a
# chunk over 7 kB) and a metadata.yaml rewrite (3 kB): room for the open split of an
# unsplit run (--max-bag-duration 0) of some 55 minutes.
RESERVE_SIZE = 1 << 20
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
        try:
            (self.path / PENDING_DIR).mkdir()
            with (self.path / PENDING_DIR / RESERVE).open('xb') as reserve:
                os.posix_fallocate(reserve.fileno(), 0, RESERVE_SIZE)
            self._setup(storage, compress, max_duration_ns, max_size)
            self._commit_metadata([], {})   # a bag that opens (empty) from the start
        except OSError:                     # no room even for that: nothing left behind
            shutil.rmtree(self.path)
            raise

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

    def write(self, topic, received_ns, sent_ns, data):
        if self._writer is not None and self._split_full(received_ns):
            self.rotate()
        if self._writer is None:
            self._writer = self._open(f'{self.path.name}_{self._split}')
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
        start, end = self._split_times
        entry = _file_entry(self._writer.path.name, start, end, sum(self._pending.values()))
        self._writer.close(self._metadata([entry], self._pending))
        self._list(self._writer.path, entry, self._pending)
        self._writer, self._pending = None, {}
        self._split += 1

    def _list(self, path, entry, counts):
        """Move the closed file `path` into the bag directory (if it is not there) and list
        it, holding `counts` messages per topic."""
        if path.parent != self.path:
            os.replace(path, self.path / path.name)
        committed = dict(self._committed)
        for topic, count in counts.items():
            committed[topic] = committed.get(topic, 0) + count
        self._commit_metadata(self.files + [entry], committed)

    def adopt(self, path):
        """List the MCAP split `path` a dead recorder left (in the bag directory, closed but
        not yet listed, or its open split in .pending/), closed in place first
        (UnfinishedMcap); returns that (what recover() did), or None if it holds no
        message (then it is left where it is)."""
        from rosbags.rosbag2.metadata import parse_qos

        unfinished = UnfinishedMcap(path)
        if not unfinished.count:
            return None
        counts = {}
        for topic, msgtype, qos, count in unfinished.topics:
            if topic not in self.topics:
                self.add_topic(topic, msgtype, parse_qos(qos))
            counts[topic] = counts.get(topic, 0) + count
        entry = _file_entry(path.name, unfinished.first_ns, unfinished.last_ns,
                            unfinished.count)
        unfinished.close(self._metadata([entry], counts))
        self._list(path, entry, counts)
        return unfinished

    def abandon(self):
        """After a write failed (OSError): close the open split's file as it is, unfinished,
        and write nothing more; returns whether there was one (its chunks written out so
        far are what recover() lists).  The metadata lists the splits closed before."""
        writer, self._writer = self._writer, None
        if writer is not None:
            writer.abandon()
        return writer is not None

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

    @property
    def listed(self):
        """Messages per topic in the splits metadata.yaml lists."""
        return dict(self._committed)

    def _commit_metadata(self, files, committed):
        """List `files`, holding `committed` messages per topic (the closed splits only: what
        a reader will find), in one atomic rewrite of metadata.yaml."""
        text = dump_yaml({'rosbag2_bagfile_information': self._metadata(files, committed)})
        _write_atomically(self.path / METADATA, text)
        self.files, self._committed = files, committed

    def close(self, merge=False):
        """Close the last split and, with `merge`, rewrite the splits as one file.  Raises
        OSError if a write fails: the bag then lists what it listed before (abandon())."""
        (self.path / PENDING_DIR / RESERVE).unlink(missing_ok=True)
        self.rotate()
        if merge and len(self.files) > 1:
            try:
                self._merge()
            except OSError:
                settle_merge(self.path)    # the splits kept, the merged file removed
                raise
        shutil.rmtree(self.path / PENDING_DIR, ignore_errors=True)

    def _merge(self):
        """Rewrite the closed splits as one file (a kill at any step: settle_merge)."""
        workspace = self.path / MERGE_DIR
        workspace.mkdir()
        name = f'{self.path.name}{self._suffix}'
        splits = [f['path'] for f in self.files]
        _write_atomically(workspace / MERGE_PLAN, dump_yaml({'merged': name, 'splits': splits}))
        writer = self._file(workspace / name, self.typestore, self.compress)
        channels = {}
        for topic, received_ns, sent_ns, data in messages(self.path, splits, self.storage):
            channel = channels.get(topic)
            if channel is None:
                msgtype, qos, _ = self.topics[topic]
                channel = channels[topic] = writer.add_topic(topic, msgtype, qos)
            writer.write(channel, received_ns, sent_ns, data)
        start = min(f['starting_time']['nanoseconds_since_epoch'] for f in self.files)
        end = max(f['starting_time']['nanoseconds_since_epoch'] + f['duration']['nanoseconds']
                  for f in self.files)
        merged = _file_entry(name, start, end, sum(f['message_count'] for f in self.files))
        writer.close(self._metadata([merged], self._committed))
        os.replace(writer.path, self.path / name)
        fsync_path(self.path)        # moved in on disk before the metadata lists it
        self._commit_metadata([merged], self._committed)
        settle_merge(self.path)


def settle_merge(path):
    """Finish or undo the merge of the bag at `path` that a kill (or a failed write)
    interrupted, by what its metadata.yaml lists: the merged file, then the splits the plan
    names go (every message is in the merged file); else the merged file goes, moved in or
    not (every message is in the splits).  Nothing to do if no merge was under way."""
    workspace = path / MERGE_DIR
    if not workspace.is_dir():
        return
    plan = workspace / MERGE_PLAN
    if plan.is_file():              # else killed before the plan: nothing moved in
        plan = yaml.safe_load(plan.read_text(encoding='utf-8'))
        info = yaml.safe_load((path / METADATA).read_text(encoding='utf-8'))
        listed = {f['path'] for f in info['rosbag2_bagfile_information']['files']}
        for name in plan['splits'] if plan['merged'] in listed else [plan['merged']]:
            if name not in listed:
                (path / name).unlink(missing_ok=True)
        fsync_path(path)
    shutil.rmtree(workspace)


def _write_atomically(path, text):
    """`path` holds `text`, whole or as before: written beside it, fsynced, renamed over
    it, and the directory fsynced (the rename reaches the disk)."""
    tmp = path.with_name(f'{path.name}.tmp')
    with tmp.open('w', encoding='utf-8') as stream:
        stream.write(text)
        stream.flush()
        os.fsync(stream.fileno())
    os.replace(tmp, path)
    fsync_path(path.parent)


def _file_entry(name, start, end, count):
    """A metadata 'files' entry."""
    return {'path': name, 'starting_time': {'nanoseconds_since_epoch': start},
            'duration': {'nanoseconds': end - start}, 'message_count': count}
