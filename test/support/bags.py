"""The recorded bags of bags/ and doctored copies of them."""

import struct
import zlib

import numpy as np
from mcap.reader import make_reader
from mcap.records import Footer
from mcap.stream_reader import StreamReader
from rosbags.rosbag2 import Reader, StoragePlugin, Writer

from vcable_ros.bag.cdr import typestore
from vcable_ros.contract import resolve

from .package_files import ROOT

BAGS = sorted(p for p in (ROOT / 'bags').iterdir() if (p / 'metadata.yaml').is_file())

# The kinds of point on_curve fails at, per bag: none since the bags were recorded by the
# stream that keeps every setpoint a pose (a bag recorded before it fails at its approach
# and stop points, which blend the lengths and brake each cable on its own).
OFF_CURVE = {}
ON_CURVE_TOPICS = ('winch_1+2/setpoint', 'cable_setpoints')


def assert_validates(bag, out):
    """The printed report `out` of recorded `bag`: OK, or for a bag of OFF_CURVE on_curve
    failing alone, at points of its kinds and nowhere else (every other kind of point,
    tracking first, on the curve)."""
    failing = OFF_CURVE.get(bag.name, ())
    if not failing:
        assert 'OK: 0 violation(s)' in out, out
        return
    rows = [line.split() for line in out.splitlines() if line.endswith((' ok', ' FAIL'))]
    assert [row[:2] for row in rows if row[-1] == 'FAIL'] == [
        ['on_curve', topic] for topic in ON_CURVE_TOPICS], out
    kinds = {}
    for line in out.splitlines():
        if line.startswith('on_curve ') and ' checked, ' in line:
            head, counts = line.split(': ', 1)
            topic, kind = head.split(' ', 2)[1:]
            checked, off = counts.split(' checked, ')
            kinds[topic, kind] = (int(checked), int(off.split(' off')[0]))
    for topic in ON_CURVE_TOPICS:
        assert kinds[topic, 'tracking'][0] > 0, out
    assert {k for k, (_, off) in kinds.items() if off} == {
        (topic, kind) for topic in ON_CURVE_TOPICS for kind in failing}, out
    total = sum(off for _, off in kinds.values())
    assert f'FAIL: {total} violation(s)' in out, out


def jerk_rows(out):
    """{topic: (checked, violations, worst, result)} of the jerk rows of a printed report
    (the result is `ok`, `FAIL` or `not checked: why`)."""
    rows = {}
    for line in out.splitlines():
        if line.startswith('jerk ') and ' checked, ' not in line:
            words = line.split(None, 4)
            worst, result = (words[4].split(None, 1) if words[4][0].isdigit()
                             else ('', words[4]))
            rows[words[1]] = (int(words[2]), int(words[3]), worst, result.strip())
    return rows


def setpoint_arrays(bag, topic):
    """(due times in ns, accelerations (n, joints)) of the setpoints of `topic` in `bag`, in
    the order recorded: decoded by rosbags alone, not by the validator's reader."""
    due, accels = [], []
    with Reader(bag) as r:
        wanted = [c for c in r.connections if c.topic == resolve(topic)]
        for c, _, data in r.messages(connections=wanted):
            msg = typestore().deserialize_cdr(bytes(data), c.msgtype)
            point, stamp = msg.points[0], msg.header.stamp
            due.append((stamp.sec + point.time_from_start.sec) * 1_000_000_000
                       + stamp.nanosec + point.time_from_start.nanosec)
            accels.append(point.accelerations)
    return np.array(due, np.int64), np.array(accels, float)


class _OnDemand:
    """A message as `edit` sees it: deserialised at its first attribute read or write, so
    the messages an edit passes over are copied as recorded, not decoded and encoded."""

    def __init__(self, data, msgtype):
        object.__setattr__(self, '_raw', (data, msgtype))
        object.__setattr__(self, '_msg', None)

    def _decoded(self):
        if self._msg is None:
            object.__setattr__(self, '_msg', typestore().deserialize_cdr(*self._raw))
        return self._msg

    def __getattr__(self, name):
        return getattr(self._decoded(), name)

    def __setattr__(self, name, value):
        setattr(self._decoded(), name, value)


def rewrite(src, dst, edit=None, storage=StoragePlugin.MCAP, keep=None):
    """Copy a bag message by message; `edit(topic, index, msg)` may change a deserialised
    message in place or return False to drop it (a message it does not look at is copied
    byte for byte)."""
    counts = {}
    with Reader(src) as bag, Writer(dst, version=9, storage_plugin=storage) as out:
        conns = {}
        for c in bag.connections:
            if keep is None or c.topic in keep:
                conns[c.id] = out.add_connection(c.topic, c.msgtype, typestore=typestore(),
                                                 offered_qos_profiles=c.ext.offered_qos_profiles)
        for c, timestamp, data in bag.messages():
            if c.id not in conns:
                continue
            index = counts.get(c.topic, 0)
            counts[c.topic] = index + 1
            if edit is not None:
                msg = _OnDemand(bytes(data), c.msgtype)
                result = edit(c.topic.split('/vcable/')[-1], index, msg)
                if result is False:
                    continue
                if msg._msg is not None:
                    data = typestore().serialize_cdr(msg._msg, c.msgtype)
            out.write(conns[c.id], timestamp, data)
    return dst


def summary_crc(raw):
    """CRC32 of the summary section through the footer's summary_offset_start field (MCAP
    spec, Footer): the footer record is opcode, length, 8 + 8 + 4 bytes, then the magic."""
    footer = len(raw) - 8 - (1 + 8 + 20)
    summary_start, = struct.unpack_from('<Q', raw, footer + 9)
    return zlib.crc32(raw[summary_start:footer + 9 + 16])


def assert_mcap_whole(path):
    """The MCAP file `path` is closed and whole, as the official reader reads it: every
    record in sequence with the chunk and data-section CRCs checked, the summary CRC
    recomputed, and its indexed messages as many as the statistics say; returns that
    count."""
    records = list(StreamReader(str(path), validate_crcs=True).records)
    footer, = [r for r in records if isinstance(r, Footer)]
    assert footer.summary_crc == summary_crc(path.read_bytes()) != 0
    with path.open('rb') as stream:
        reader = make_reader(stream, validate_crcs=True)
        count = sum(1 for _ in reader.iter_messages())
        assert count == reader.get_summary().statistics.message_count
    return count
