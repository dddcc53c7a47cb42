"""SplitBag (bag/writer.py) and its storage files (bag/storage.py), without DDS: what goes in
comes out, through rotation and merging, read back by rosbags and by the mcap reader."""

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

from vcable_ros.bag.cdr import decode_string, typestore
from vcable_ros.bag.writer import SplitBag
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
