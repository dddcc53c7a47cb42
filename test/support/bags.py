"""The recorded bags of bags/ and doctored copies of them."""

from rosbags.rosbag2 import Reader, StoragePlugin, Writer

from vcable_ros.bag.cdr import typestore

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


def rewrite(src, dst, edit=None, storage=StoragePlugin.MCAP, keep=None):
    """Copy a bag message by message; `edit(topic, index, msg)` may change a deserialised
    message in place or return False to drop it."""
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
                msg = typestore().deserialize_cdr(bytes(data), c.msgtype)
                result = edit(c.topic.split('/vcable/')[-1], index, msg)
                if result is False:
                    continue
                data = typestore().serialize_cdr(msg, c.msgtype)
            out.write(conns[c.id], timestamp, data)
    return dst
