"""The recorded bags of bags/ and doctored copies of them."""

from rosbags.rosbag2 import Reader, StoragePlugin, Writer

from vcable_ros.bag.cdr import typestore

from .package_files import ROOT

BAGS = sorted(p for p in (ROOT / 'bags').iterdir() if (p / 'metadata.yaml').is_file())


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
