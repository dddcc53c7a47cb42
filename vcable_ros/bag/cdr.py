"""The CDR bytes of the contract messages decoded: JointTrajectory by hand, the rest by rosbags.

`decode_trajectory` is a few struct reads on the CDR bytes (measured ~2.4x faster than
rosbags' deserialize_cdr); `decode_trajectory_rosbags` is the reference it is
cross-checked against (reader.py does so on each topic's first message).
"""

import struct

import numpy as np

from ..contract import JOINT_STATE, JOINT_TRAJECTORY, STRING

_typestore = None


def typestore():
    """The rosbags typestore of ROS 2 Jazzy (built once, on first use)."""
    global _typestore
    if _typestore is None:
        from rosbags.typesys import Stores, get_typestore
        _typestore = get_typestore(Stores.ROS2_JAZZY)
    return _typestore


_U32 = struct.Struct('<I')
_I32U32 = struct.Struct('<iI')


def decode_trajectory(data):
    """(stamp_ns, joint_names, points) of a little-endian CDR JointTrajectory, where
    points is a list of (positions, velocities, accelerations, effort, from_start_ns)."""
    buf = memoryview(data)
    if len(buf) < 4 or buf[1] != 1:
        raise ValueError('not little-endian CDR')
    base = 4          # XCDR1 aligns relative to the end of the encapsulation header
    sec, nanosec = _I32U32.unpack_from(buf, base)
    pos = base + 8

    def u32(pos):
        pos += -(pos - base) % 4
        return _U32.unpack_from(buf, pos)[0], pos + 4

    def string(pos):
        size, pos = u32(pos)
        return bytes(buf[pos:pos + size - 1]).decode(), pos + size

    _frame, pos = string(pos)
    count, pos = u32(pos)
    names = []
    for _ in range(count):
        name, pos = string(pos)
        names.append(name)
    npoints, pos = u32(pos)
    points = []
    for _ in range(npoints):
        arrays = []
        for _field in range(4):
            size, pos = u32(pos)
            if size:
                pos += -(pos - base) % 8
                arrays.append(struct.unpack_from(f'<{size}d', buf, pos))
                pos += 8 * size
            else:
                arrays.append(())
        pos += -(pos - base) % 4
        fsec, fnsec = _I32U32.unpack_from(buf, pos)
        pos += 8
        points.append((*arrays, fsec * 1_000_000_000 + fnsec))
    if pos > len(buf):
        raise ValueError('message shorter than its fields')
    return sec * 1_000_000_000 + nanosec, names, points


def _stamp_ns(time):
    return time.sec * 1_000_000_000 + time.nanosec


def decode_trajectory_rosbags(data):
    """What decode_trajectory returns, by rosbags' deserializer."""
    msg = typestore().deserialize_cdr(bytes(data), JOINT_TRAJECTORY)
    points = [(tuple(p.positions), tuple(p.velocities), tuple(p.accelerations),
               tuple(p.effort), _stamp_ns(p.time_from_start))
              for p in msg.points]
    return _stamp_ns(msg.header.stamp), list(msg.joint_names), points


def decode_state(data):
    """(stamp_ns, names, positions, velocities) of a CDR JointState."""
    msg = typestore().deserialize_cdr(bytes(data), JOINT_STATE)
    return (_stamp_ns(msg.header.stamp), list(msg.name), np.asarray(msg.position, float),
            np.asarray(msg.velocity, float))


def decode_string(data):
    """The text of a CDR std_msgs/String."""
    return typestore().deserialize_cdr(bytes(data), STRING).data
