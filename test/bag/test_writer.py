"""SplitBag (bag/writer.py) and its storage files (bag/storage.py), without DDS: what goes in
comes out, through rotation and merging, read back by rosbags and by the mcap reader."""

import errno
import shutil
import sys
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Reader

from support.bags import assert_mcap_whole
from support.disks import fill, small_disk
from vcable_ros.bag.cdr import decode_string, typestore
from vcable_ros.bag.recover import recover
from vcable_ros.bag.writer import RESERVE_SIZE, SplitBag
from vcable_ros.contract import CONFIG, PHASE, STRING, resolve

ZERO = QosTime(0, 0)
QOS = Qos(QosHistory.KEEP_LAST, 10, QosReliability.RELIABLE, QosDurability.VOLATILE, ZERO, ZERO,
          QosLiveliness.AUTOMATIC, ZERO, False)
TOPICS = (resolve(PHASE), resolve(CONFIG))
T0 = 1_700_000_000_000_000_000


def _message(k):
    return bytes(typestore().serialize_cdr(typestore().types[STRING](data=str(k)), STRING))


def _write(path, storage, count=100, rotate_every=30):
    """`count` messages, alternating topics, received at T0 + k µs and sent 7 ns earlier."""
    bag = SplitBag(path, storage)
    for topic in TOPICS:
        bag.add_topic(topic, STRING, [QOS])
    for k in range(count):
        bag.write(TOPICS[k % 2], T0 + 1000 * k, T0 + 1000 * k - 7, _message(k))
        if k % rotate_every == rotate_every - 1:
            bag.rotate()
    return bag


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
@pytest.mark.parametrize('merge', [True, False])
def test_what_is_written_is_read_back_in_order(tmp_path, storage, merge):
    path = tmp_path / 'bag'
    bag = _write(path, storage)
    bag.close(merge=merge)
    suffix = '.mcap' if storage == 'mcap' else '.db3'
    names = sorted(p.name for p in path.iterdir())
    assert names == (['bag' + suffix] if merge else [f'bag_{i}{suffix}' for i in range(4)]) + \
        ['metadata.yaml']
    with Reader(path) as reader:
        read = [(c.topic, t, decode_string(d)) for c, t, d in reader.messages()]
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert read == [(TOPICS[k % 2], T0 + 1000 * k, str(k)) for k in range(100)]
    assert counts == {TOPICS[0]: 50, TOPICS[1]: 50}
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['message_count'] == 100 and info['storage_identifier'] == storage
    assert [f['message_count'] for f in info['files']] == ([100] if merge else [30, 30, 30, 10])
    assert info['starting_time']['nanoseconds_since_epoch'] == T0
    assert info['duration']['nanoseconds'] == 99_000


def test_mcap_keeps_the_send_time_through_the_merge(tmp_path):
    path = tmp_path / 'bag'
    _write(path, 'mcap').close(merge=True)
    with (path / 'bag.mcap').open('rb') as stream:
        reader = make_reader(stream)
        times = [(m.log_time, m.publish_time) for _, _, m in reader.iter_messages()]
        record, = [m for m in reader.iter_metadata() if m.name == 'rosbag2']
    assert times == [(T0 + 1000 * k, T0 + 1000 * k - 7) for k in range(100)]
    # Each file carries its own rosbag2 metadata, as rosbag2's MCAP plugin writes it.
    inner = yaml.safe_load(record.metadata['serialized_metadata'])
    assert inner['rosbag2_bagfile_information']['relative_file_paths'] == ['bag.mcap']
    assert inner['rosbag2_bagfile_information']['message_count'] == 100


def test_a_killed_bag_lists_only_closed_splits(tmp_path):
    """Before close(): metadata.yaml lists the closed splits, which open; the split being
    written is not in it."""
    path = tmp_path / 'bag'
    _write(path, 'mcap', count=75)       # two closed splits, 15 messages pending
    with Reader(path) as reader:
        assert reader.message_count == 60
        assert [decode_string(d) for _, _, d in reader.messages()] == \
            [str(k) for k in range(60)]


def test_an_existing_path_is_refused(tmp_path):
    (tmp_path / 'bag').mkdir()
    with pytest.raises(FileExistsError):
        SplitBag(tmp_path / 'bag', 'mcap')


# -- splits (rosbag2's rule), durability of the open split, recovery ------------------------

SECOND = 1_000_000_000


def _closed(path):
    """(messages as read back, per-file metadata entries) of what the bag lists now."""
    with Reader(path) as reader:
        read = [decode_string(d) for _, _, d in reader.messages()]
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['message_count'] == len(read) == sum(f['message_count'] for f in info['files'])
    return read, info['files']


def _feed(bag, count, step_ns, flush_every=None, listed=None):
    """`count` messages `step_ns` apart; after each split closes, the bag as listed is read
    back into `listed` (what a reader sees at that moment)."""
    for topic in TOPICS:
        bag.add_topic(topic, STRING, [QOS])
    for k in range(count):
        closed = len(bag.files)
        bag.write(TOPICS[k % 2], T0 + step_ns * k, T0 + step_ns * k - 7, _message(k))
        if listed is not None and len(bag.files) > closed:
            listed.append(_closed(bag.path))
        if flush_every and k % flush_every == flush_every - 1:
            bag.flush()


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_splits_by_duration_as_rosbag2(tmp_path, storage):
    """A split closes at the first message more than max_duration past the split's first
    message (rosbag2's should_split_bagfile): every split spans at most that, and the next
    one starts just past it.  metadata.yaml lists each closed split as it closes, readable
    at once; a clean stop lists all."""
    path = tmp_path / 'bag'
    bag = SplitBag(path, storage, max_duration_ns=SECOND)
    step = 3_000_000                                   # 3 ms
    listed = []
    _feed(bag, 1200, step, listed=listed)              # 3.6 s of messages
    assert [len(read) for read, _ in listed] == [334 * (i + 1) for i in range(3)]
    for read, files in listed:
        assert read == [str(k) for k in range(len(read))]
    bag.close()
    read, files = _closed(path)
    assert read == [str(k) for k in range(1200)]
    starts = [f['starting_time']['nanoseconds_since_epoch'] for f in files]
    assert all(f['duration']['nanoseconds'] <= SECOND for f in files)
    assert all(b - a > SECOND and b - a - step <= SECOND for a, b in zip(starts, starts[1:]))
    assert not (path / '.pending').exists()


def test_splits_by_size_as_rosbag2(tmp_path):
    """A split closes at the first message after its file has reached max_size bytes, as
    written out (the chunk in progress not counted, as rosbag2's MCAP plugin counts it):
    in each closed split the last chunk starts below max_size and ends at or beyond it."""
    path = tmp_path / 'bag'
    max_size = 4096
    bag = SplitBag(path, 'mcap', max_size=max_size)
    _feed(bag, 2000, 1000, flush_every=50)
    bag.close()
    read, files = _closed(path)
    assert read == [str(k) for k in range(2000)] and len(files) > 3
    for entry in files[:-1]:
        with (path / entry['path']).open('rb') as stream:
            chunks = sorted(make_reader(stream).get_summary().chunk_indexes,
                            key=lambda c: c.chunk_start_offset)
        # The file's size before that chunk was written out, and after (its message
        # indexes follow it).
        last = chunks[-1]
        assert last.chunk_start_offset < max_size <= \
            last.chunk_start_offset + last.chunk_length + last.message_index_length
    with pytest.raises(ValueError, match='1024'):
        SplitBag(tmp_path / 'tiny', 'mcap', max_size=100)
    assert not (tmp_path / 'tiny').exists()


def _crash(bag, where):
    """The bag directory as a SIGKILL leaves it: what is on disk now, copied."""
    return Path(shutil.copytree(bag.path, where))


def test_a_crash_mid_split_keeps_the_closed_splits_and_recovers_the_flushed_chunks(tmp_path):
    path = tmp_path / 'bag'
    bag = SplitBag(path, 'mcap', max_duration_ns=SECOND)
    _feed(bag, 2530, 1_000_000, flush_every=100)        # 1 ms apart: 2 closed splits
    crashed = _crash(bag, tmp_path / 'crashed')
    # As it is: the closed splits open, every message of them.
    read, files = _closed(crashed)
    assert len(files) == 2 and read == [str(k) for k in range(len(read))]
    closed = len(read)
    # Recovered: the open split up to its last flush (message 2499); the rest is lost.
    done = recover(crashed)
    assert (done.splits, done.messages) == (3, 2500 - closed)
    assert (done.first_ns, done.last_ns) == (T0 + closed * 1_000_000, T0 + 2499 * 1_000_000)
    read, files = _closed(crashed)
    assert read == [str(k) for k in range(2500)]
    assert [f['path'] for f in files] == [f'bag_{i}.mcap' for i in range(3)]
    assert assert_mcap_whole(crashed / 'bag_2.mcap') == 2500 - closed
    assert sorted(p.name for p in crashed.iterdir()) == \
        ['bag_0.mcap', 'bag_1.mcap', 'bag_2.mcap', 'metadata.yaml']
    # Once is enough: a second recovery finds nothing.
    assert recover(crashed) == type(done)(3, 0, 0, 0)
    assert _closed(crashed)[0] == read
    bag.close()


def test_a_split_moved_in_but_not_yet_listed_is_recovered(tmp_path):
    """Killed between moving a closed split in and listing it: the metadata lists one split
    of two (the metadata.yaml as the first split left it); the other is recovered with the
    open split's chunks, in order."""
    bag = SplitBag(tmp_path / 'bag', 'mcap', max_duration_ns=SECOND)
    _feed(bag, 1500, 1_000_000)                         # one split closed
    after_the_first = (bag.path / 'metadata.yaml').read_text()
    for k in range(1500, 2530):
        bag.write(TOPICS[k % 2], T0 + 1_000_000 * k, T0, _message(k))
    bag.flush()
    crashed = _crash(bag, tmp_path / 'crashed')
    (crashed / 'metadata.yaml').write_text(after_the_first)
    assert _closed(crashed)[0] == [str(k) for k in range(1001)]
    done = recover(crashed)
    assert (done.splits, done.messages) == (3, 2530 - 1001)
    assert _closed(crashed)[0] == [str(k) for k in range(2530)]
    bag.close()


@pytest.mark.parametrize('cut, kept', [('in_the_chunk', 200), ('in_its_indexes', 300)])
def test_a_chunk_cut_short_is_dropped_whole(tmp_path, cut, kept):
    """A crash while the third chunk was being written out: cut inside the chunk record,
    the two before it are recovered; cut inside the message indexes that follow it, the
    chunk itself is whole and recovered too."""
    bag = SplitBag(tmp_path / 'bag', 'mcap')
    sizes = []
    for topic in TOPICS:
        bag.add_topic(topic, STRING, [QOS])
    for k in range(300):
        bag.write(TOPICS[k % 2], T0 + 1000 * k, T0 + 1000 * k, _message(k))
        if k % 100 == 99:
            bag.flush()
            pending, = (bag.path / '.pending').glob('*.mcap')
            sizes.append(pending.stat().st_size)
    crashed = _crash(bag, tmp_path / 'crashed')
    pending = crashed / '.pending' / pending.name
    end = sizes[1] + 10 if cut == 'in_the_chunk' else sizes[2] - 5
    pending.write_bytes(pending.read_bytes()[:end])
    done = recover(crashed)
    assert done.messages == kept
    assert _closed(crashed)[0] == [str(k) for k in range(kept)]
    # Closed in place, its message indexes written anew where the cut fell among them.
    assert assert_mcap_whole(crashed / pending.name) == kept
    bag.close()


def test_an_open_split_with_nothing_written_out_is_dropped(tmp_path):
    """Killed before the open split's first flush: its file is empty on disk (the mcap
    writer's header is still in its buffer); recovery drops it and keeps the rest."""
    bag = _write(tmp_path / 'bag', 'mcap', count=65)    # two closed splits, five written
    crashed = _crash(bag, tmp_path / 'crashed')
    pending, = (crashed / '.pending').glob('*.mcap')
    assert pending.stat().st_size == 0
    assert recover(crashed).messages == 0
    assert _closed(crashed)[0] == [str(k) for k in range(60)]
    assert _files_left(crashed) == ['bag_0.mcap', 'bag_1.mcap', 'metadata.yaml']
    bag.close()


def test_a_crashed_sqlite3_bag_keeps_its_closed_splits(tmp_path):
    bag = SplitBag(tmp_path / 'bag', 'sqlite3', max_duration_ns=SECOND)
    _feed(bag, 2500, 1_000_000)
    crashed = _crash(bag, tmp_path / 'crashed')
    assert recover(crashed).messages == 0         # sqlite3 commits only when a split closes
    read, files = _closed(crashed)
    assert len(files) == 2 and read == [str(k) for k in range(len(read))]
    bag.close()


def test_recovering_what_is_no_bag_is_refused(tmp_path):
    with pytest.raises(FileNotFoundError):
        recover(tmp_path)


# -- a kill during the merge; a full disk ----------------------------------------------------

# The filesystem operations a kill can fall between, as Python's audit hooks see them.
FILE_EVENTS = {'open', 'os.rename', 'os.remove', 'os.mkdir', 'os.rmdir', 'os.truncate',
               'shutil.rmtree'}
_watch = {}                # while armed: 'bag' (str path), 'into', 'taken' (snapshots)


def _snapshot(event, args):
    """Audit hook: before each file operation on the watched bag, a copy of it as it is on
    disk then (what a SIGKILL at that instant leaves; Python's buffers are not in it)."""
    bag = _watch.get('bag')
    if bag is None or event not in FILE_EVENTS or _watch['busy'] or not any(
            isinstance(a, (str, Path)) and str(a).startswith(bag) for a in args):
        return
    _watch['busy'] = True
    try:
        taken = _watch['taken']
        taken.append(Path(shutil.copytree(bag, _watch['into'] / f'{len(taken):03d}')))
    finally:
        _watch['busy'] = False


sys.addaudithook(_snapshot)   # once per process; inert unless _watch['bag'] is set


def _files_left(path):
    return sorted(p.name for p in path.iterdir())


def _killed_during(bag, action, into):
    """The bag as a kill before each file operation of `action()` leaves it (copies, in
    order), and as it is after."""
    _watch.update(bag=str(bag.path), into=into, taken=[], busy=False)
    try:
        action()
    finally:
        del _watch['bag']
    return _watch['taken'] + [_crash(bag, into / 'done')]


def _assert_recovered(state, count, storage='mcap'):
    """`state` recovered: messages 0..count-1 once each, in order, read back by rosbags
    and, for MCAP, every listed file whole by the official reader; nothing else left in
    the directory.  Returns the listed files."""
    recover(state)
    read, files = _closed(state)
    assert read == [str(k) for k in range(count)], state.name
    names = [f['path'] for f in files]
    assert _files_left(state) == sorted(names + ['metadata.yaml']), state.name
    if storage == 'mcap':
        assert sum(assert_mcap_whole(state / name) for name in names) == count
    return files


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_recover_after_a_kill_at_any_step_of_the_merge_keeps_every_message_once(tmp_path,
                                                                                 storage):
    """The bag as a kill leaves it before each file operation of close(merge=True) (each
    open, rename, removal: the merged file written, moved in, listed, the splits removed),
    then recovered: every message once.  (Before: killed between moving the merged file
    in and listing it, recover listed it beside the splits, every message twice.)"""
    bag = _write(tmp_path / 'bag', storage)
    bag.rotate()                                   # four closed splits: 30, 30, 30, 10
    killed = _killed_during(bag, lambda: bag.close(merge=True), tmp_path / 'killed')
    assert len(killed) > 10
    listed = {len(_assert_recovered(state, 100, storage)) for state in killed}
    assert listed == {4, 1}     # some kills before the switch (the splits), some after


def test_recover_after_a_kill_at_any_step_of_a_rotation_keeps_every_message_once(tmp_path):
    """The same for a split closed, moved in and listed while recording: what was written
    out before the kill (here, everything) is recovered once, from wherever it was."""
    bag = _write(tmp_path / 'bag', 'mcap')      # three closed splits, the fourth written
    bag.flush()
    killed = _killed_during(bag, bag.rotate, tmp_path / 'killed')
    assert len(killed) > 3
    assert {len(_assert_recovered(state, 100)) for state in killed} == {4}
    bag.close()


SMALL_DISK = 4 << 20           # a tmpfs of 4 MiB


def _padded(k):
    return f'{k}:' + 'x' * 200


def _fill_until_the_disk_is_full(bag, flush_every=20):
    """Messages (uncompressed, 1 ms apart) until a write fails; returns (the error, the
    messages written before the last flush that succeeded)."""
    for topic in TOPICS:
        bag.add_topic(topic, STRING, [QOS])
    flushed = 0
    for k in range(10 ** 7):
        try:
            bag.write(TOPICS[k % 2], T0 + 1_000_000 * k, T0, _message(_padded(k)))
            if k % flush_every == flush_every - 1:
                bag.flush()
                flushed = k + 1
        except OSError as error:
            return error, flushed
    raise AssertionError('the disk never filled')


def test_a_full_disk_ends_the_recording_and_recovery_needs_no_room(tmp_path):
    """Writing until the disk is full: the write fails with ENOSPC, abandon() leaves the bag
    listing its closed splits, and recover(), on that disk still full, lists every message
    flushed before the failure (in place: no copy of the open split; the bag's reserve
    holds its summary).  (Before: the error left the open split to a recovery that needed
    as much room again as the split, and failed.)"""
    with small_disk(tmp_path / 'disk', SMALL_DISK) as disk:
        bag = SplitBag(disk / 'bag', 'mcap', compress=False, max_duration_ns=SECOND)
        error, flushed = _fill_until_the_disk_is_full(bag)
        assert error.errno == errno.ENOSPC
        assert bag.abandon() is True
        closed, files = _closed(bag.path)
        assert closed == [_padded(k) for k in range(len(closed))] and len(files) >= 1
        assert flushed > len(closed)
        assert shutil.disk_usage(disk).free < 64 << 10      # full but for a few pages
        done = recover(bag.path)
        read, files = _closed(bag.path)
        assert len(read) == len(closed) + done.messages >= flushed
        assert read == [_padded(k) for k in range(len(read))]
        assert all(assert_mcap_whole(bag.path / f['path']) for f in files)
        assert _files_left(bag.path) == sorted([f['path'] for f in files] + ['metadata.yaml'])


def test_a_full_disk_under_sqlite3_is_the_same_oserror_and_keeps_the_closed_splits(
        tmp_path):
    """sqlite's 'database or disk is full' comes as the OSError ENOSPC (what vcable_record
    reports); the closed splits stay listed, the open one (nothing committed) is dropped."""
    with small_disk(tmp_path / 'disk', SMALL_DISK) as disk:
        bag = SplitBag(disk / 'bag', 'sqlite3', max_duration_ns=SECOND)
        error, _ = _fill_until_the_disk_is_full(bag)
        assert isinstance(error, OSError) and error.errno == errno.ENOSPC
        bag.abandon()
        closed, files = _closed(bag.path)
        assert closed == [_padded(k) for k in range(len(closed))] and len(files) >= 1
        assert recover(bag.path).messages == 0 and _closed(bag.path) == (closed, files)
        assert _files_left(bag.path) == sorted([f['path'] for f in files] + ['metadata.yaml'])


def test_a_recovery_without_room_fails_and_can_be_run_again(tmp_path):
    """Without the reserve (an open split whose index outgrew it), on the full disk:
    recover() fails with ENOSPC, the bag still opens as before, and once there is room a
    second recover() lists every message flushed before the disk filled."""
    with small_disk(tmp_path / 'disk', SMALL_DISK) as disk:
        bag = SplitBag(disk / 'bag', 'mcap', compress=False, max_duration_ns=SECOND)
        # Flushed often: the index to append (a chunk index every 5 messages) outweighs by
        # far the page the cut frees.
        _, flushed = _fill_until_the_disk_is_full(bag, flush_every=5)
        bag.abandon()
        (bag.path / '.pending' / 'reserve').unlink()
        filler = fill(disk)
        closed = _closed(bag.path)
        with pytest.raises(OSError) as raised:
            recover(bag.path)
        assert raised.value.errno == errno.ENOSPC
        assert _closed(bag.path) == closed
        filler.unlink()
        recover(bag.path)
        read, files = _closed(bag.path)
        assert len(read) >= flushed and read == [_padded(k) for k in range(len(read))]
        assert all(assert_mcap_whole(bag.path / f['path']) for f in files)


def test_a_merge_without_room_keeps_the_splits(tmp_path):
    """A merge the disk has no room for fails with ENOSPC and leaves the splits, listed,
    every message once, and nothing of the merge: a recovery after it finds nothing to add."""
    with small_disk(tmp_path / 'disk', SMALL_DISK) as disk:
        bag = SplitBag(disk / 'bag', 'mcap', compress=False, max_duration_ns=SECOND)
        for topic in TOPICS:
            bag.add_topic(topic, STRING, [QOS])
        for k in range(6000):
            bag.write(TOPICS[k % 2], T0 + 1_000_000 * k, T0, _message(_padded(k)))
        bag.rotate()
        # The reserve, released at the close, holds less than the merged file needs.
        assert sum(f.stat().st_size for f in bag.path.glob('*.mcap')) > RESERVE_SIZE
        fill(disk)
        with pytest.raises(OSError) as raised:
            bag.close(merge=True)
        assert raised.value.errno == errno.ENOSPC
        read, files = _closed(bag.path)
        assert read == [_padded(k) for k in range(6000)] and len(files) == 6
        assert _files_left(bag.path) == sorted([f['path'] for f in files] +
                                               ['.pending', 'metadata.yaml'])
        assert recover(bag.path).messages == 0       # nothing of the merge is taken for data
        assert _closed(bag.path) == (read, files)


def test_a_bag_without_room_for_its_reserve_is_not_created(tmp_path):
    with small_disk(tmp_path / 'disk', RESERVE_SIZE // 2) as disk:
        with pytest.raises(OSError) as raised:
            SplitBag(disk / 'bag', 'mcap')
        assert raised.value.errno == errno.ENOSPC and not (disk / 'bag').exists()
