"""The CDR bytes of the contract messages decoded: JointTrajectory and JointState by hand,
the rest by rosbags.

`decode_trajectory` and `decode_state` are a few struct reads on the CDR bytes (measured
~2.4x and ~8x faster than rosbags' deserialize_cdr); `decode_trajectory_rosbags` and
`decode_state_rosbags` are the references they are cross-checked against (reader.py does
so on each topic's first message).
"""

import struct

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


class _Fields:
    """The fields of a little-endian CDR message, read in order."""

    BASE = 4          # XCDR1 aligns relative to the end of the encapsulation header

    def __init__(self, data):
        self.buf = memoryview(data)
        if len(self.buf) < 4 or self.buf[1] != 1:
            raise ValueError('not little-endian CDR')
        self.pos = self.BASE

    def _align(self, size):
        self.pos += -(self.pos - self.BASE) % size

    def time_ns(self):
        """A builtin_interfaces Time or Duration, in ns."""
        self._align(4)
        sec, nanosec = _I32U32.unpack_from(self.buf, self.pos)
        self.pos += 8
        return sec * 1_000_000_000 + nanosec

    def u32(self):
        self._align(4)
        value, = _U32.unpack_from(self.buf, self.pos)
        self.pos += 4
        return value

    def string(self):
        size = self.u32()
        text = bytes(self.buf[self.pos:self.pos + size - 1]).decode()
        self.pos += size
        return text

    def strings(self):
        return [self.string() for _ in range(self.u32())]

    def doubles(self):
        size = self.u32()
        if not size:
            return ()
        self._align(8)
        values = struct.unpack_from(f'<{size}d', self.buf, self.pos)
        self.pos += 8 * size
        return values

    def end(self):
        if self.pos > len(self.buf):
            raise ValueError('message shorter than its fields')


def decode_trajectory(data):
    """(stamp_ns, joint_names, points) of a little-endian CDR JointTrajectory, where
    points is a list of (positions, velocities, accelerations, effort, from_start_ns)."""
    fields = _Fields(data)
    stamp = fields.time_ns()
    fields.string()                                   # frame_id
    names = fields.strings()
    points = [(fields.doubles(), fields.doubles(), fields.doubles(), fields.doubles(),
               fields.time_ns()) for _ in range(fields.u32())]
    fields.end()
    return stamp, names, points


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
    """(stamp_ns, names, positions, velocities) of a little-endian CDR JointState."""
    fields = _Fields(data)
    stamp = fields.time_ns()
    fields.string()                                   # frame_id
    names = fields.strings()
    position, velocity = fields.doubles(), fields.doubles()
    fields.doubles()                                  # effort: its length is checked
    fields.end()
    return stamp, names, position, velocity


def decode_state_rosbags(data):
    """What decode_state returns, by rosbags' deserializer."""
    msg = typestore().deserialize_cdr(bytes(data), JOINT_STATE)
    return (_stamp_ns(msg.header.stamp), list(msg.name), tuple(msg.position),
            tuple(msg.velocity))


def decode_string(data):
    """The text of a CDR std_msgs/String."""
    return typestore().deserialize_cdr(bytes(data), STRING).data
