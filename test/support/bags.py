"""The recorded bags of bags/ and doctored copies of them."""

from rosbags.rosbag2 import Reader, StoragePlugin, Writer

from vcable_ros.bag.cdr import typestore

from .package_files import ROOT

BAGS = sorted(p for p in (ROOT / 'bags').iterdir() if (p / 'metadata.yaml').is_file())
# The committed bags were recorded before the stream rules (issue 9): the setpoint after
# paper_eq20's run of refusals jumps (an implied 1.57 m/s^2), and watchdog_fault's hold is
# a step to zero speed (1.78 m/s^2).  The stream check reports exactly these, on each
# setpoint topic; every other check passes.  Re-recorded bags have none.
STREAM_BREAKS = {'default': [], 'paper_eq20': [768], 'watchdog_fault': [704]}


def expected_report(bag, out):
    """The report `out` of `bag` is what STREAM_BREAKS says: (ok, why not)."""
    breaks = STREAM_BREAKS.get(bag.name, [])
    failures = [line for line in out.splitlines() if line.startswith('FAIL ')]
    if not breaks:
        return 'OK: 0 violation(s)' in out, out
    if not all(line.startswith('FAIL stream: ') for line in failures):
        return False, out
    found = sorted({int(line.split('[')[1].split(']')[0]) for line in failures})
    return (found == breaks
            and f'FAIL: {3 * len(breaks)} violation(s)' in out), out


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
