"""The CDR bytes of the hot path's messages, written and read in one `struct` call (no rclpy).

A node at 1 kHz spends most of its time building messages, serialising and
deserialising them: a one-point JointTrajectory built and published costs about
three times the publication of ready bytes.  A *layout* is one message shape
(fixed joint names, one value per joint): its CDR is one `struct.Struct` whose
constants (sequence lengths, strings) are fixed at construction and whose slots
(stamps, doubles) are filled per message, so `pack` returns the bytes that
`Publisher.publish` takes as they are (rclpy publishes `bytes` raw), and
`unpack` reads the bytes of a raw subscription back, or returns None when the
bytes have another shape: anything else goes through full deserialisation.

The encoding is what rmw_fastrtps writes for ROS 2 messages: plain CDR (XCDR1)
little-endian, a 4-byte encapsulation header, each primitive aligned to its size
counted from the end of that header, a string as a uint32 length including the
terminating NUL, a sequence as a uint32 count then its elements.  Padding is
written as zeros and ignored when read (rmw leaves it uninitialised), and so are
bytes after the last field (rmw's buffer is its size estimate, often longer).
"""

import operator
import struct

ENCAPSULATION = b'\x00\x01\x00\x00'   # CDR_LE, no options
_STAMP = struct.Struct('<iI')


def stamp_of(data):
    """(sec, nanosec) of header.stamp in the little-endian CDR of any message whose first
    field is a std_msgs/Header (both are the first 8 bytes after the encapsulation)."""
    if data[:4] != ENCAPSULATION:
        raise ValueError('not little-endian CDR')
    return _STAMP.unpack_from(data, len(ENCAPSULATION))


class _Writer:
    """Builds a layout's struct format field by field, in CDR order.

    `runs[k]` holds the constants before the k-th group of slots (and `runs[-1]`
    those after the last), so that a layout packs `*runs[0], slots..., *runs[1], ...`.
    """

    def __init__(self):
        self._codes = ['<']
        self._size = 0
        self._kinds = []              # per struct field: True for a constant
        self.constants = []
        self.runs = [[]]
        self.constant(ENCAPSULATION)

    def _align(self, alignment):
        pad = -(self._size - len(ENCAPSULATION)) % alignment
        if pad:
            self._codes.append(f'{pad}x')
            self._size += pad

    def constant(self, data):
        self._codes.append(f'{len(data)}s')
        self._size += len(data)
        self._kinds.append(True)
        self.constants.append(data)
        self.runs[-1].append(data)

    def uint32(self, value):
        self._align(4)
        self.constant(struct.pack('<I', value))

    def string(self, text):
        data = text.encode() + b'\x00'
        self.uint32(len(data))
        self.constant(data)

    def strings(self, texts):
        self.uint32(len(texts))
        for text in texts:
            self.string(text)

    def slots(self, codes):
        """One group of slots, e.g. 'iI' (a stamp) or 'ddd' (three doubles)."""
        for code in codes:
            size = struct.calcsize(code)
            self._align(size)
            self._codes.append(code)
            self._size += size
            self._kinds.append(False)
        self.runs.append([])

    def doubles(self, count):
        """A sequence of `count` doubles: its length, then the slots."""
        self.uint32(count)
        self.slots('d' * count)

    def stamp(self):
        """builtin_interfaces Time or Duration: int32 sec, uint32 nanosec."""
        self.slots('iI')

    def header(self, frame_id):
        self.stamp()
        self.string(frame_id)

    def layout(self):
        """(struct, runs as tuples, picker of the constants, picker of the slots)."""
        constants = [i for i, constant in enumerate(self._kinds) if constant]
        slots = [i for i, constant in enumerate(self._kinds) if not constant]
        return (struct.Struct(''.join(self._codes)), tuple(map(tuple, self.runs)),
                operator.itemgetter(*constants), operator.itemgetter(*slots))


class _Layout:
    def __init__(self, writer):
        self.struct, self._runs, self._constants_of, self._slots_of = writer.layout()
        self._constants = tuple(writer.constants)

    @property
    def size(self):
        """Bytes of a message of this layout (rmw's own buffer may be longer)."""
        return self.struct.size

    def _slots(self, data):
        """The slot values of `data`, or None when it is not a message of this layout."""
        if len(data) < self.struct.size:
            return None
        fields = self.struct.unpack_from(data)
        if self._constants_of(fields) != self._constants:
            return None
        return self._slots_of(fields)


class TrajectoryLayout(_Layout):
    """trajectory_msgs/JointTrajectory with `joint_names` and one point of one position,
    velocity and acceleration per joint, no effort."""

    def __init__(self, joint_names, frame_id=''):
        self.joint_names = tuple(joint_names)
        n = self._n = len(self.joint_names)
        writer = _Writer()
        writer.header(frame_id)
        writer.strings(self.joint_names)
        writer.uint32(1)                       # one point
        for _field in ('positions', 'velocities', 'accelerations'):
            writer.doubles(n)
        writer.uint32(0)                       # no effort
        writer.stamp()                         # time_from_start
        super().__init__(writer)

    def pack(self, stamp_sec, stamp_nanosec, positions, velocities, accelerations,
             from_start_sec=0, from_start_nanosec=0):
        """The message's CDR bytes; the sequences must hold one value per joint."""
        head, counts, v_count, a_count, effort, tail = self._runs
        return self.struct.pack(*head, stamp_sec, stamp_nanosec, *counts, *positions, *v_count,
                                *velocities, *a_count, *accelerations, *effort,
                                from_start_sec, from_start_nanosec, *tail)

    def unpack(self, data):
        """(stamp_sec, stamp_nanosec, positions, velocities, accelerations, from_start_sec,
        from_start_nanosec) of `data`, or None when it is not a message of this layout."""
        slots = self._slots(data)
        if slots is None:
            return None
        n = self._n
        return (slots[0], slots[1], slots[2:2 + n], slots[2 + n:2 + 2 * n],
                slots[2 + 2 * n:2 + 3 * n], slots[-2], slots[-1])


class StateLayout(_Layout):
    """sensor_msgs/JointState with `names` and one position and velocity per joint, no
    effort."""

    def __init__(self, names, frame_id=''):
        self.names = tuple(names)
        n = self._n = len(self.names)
        writer = _Writer()
        writer.header(frame_id)
        writer.strings(self.names)
        writer.doubles(n)                      # position
        writer.doubles(n)                      # velocity
        writer.uint32(0)                       # no effort
        super().__init__(writer)

    def pack(self, stamp_sec, stamp_nanosec, positions, velocities):
        head, counts, v_count, tail = self._runs
        return self.struct.pack(*head, stamp_sec, stamp_nanosec, *counts, *positions, *v_count,
                                *velocities, *tail)

    def unpack(self, data):
        """(stamp_sec, stamp_nanosec, positions, velocities) of `data`, or None when it is
        not a message of this layout."""
        slots = self._slots(data)
        if slots is None:
            return None
        n = self._n
        return slots[0], slots[1], slots[2:2 + n], slots[2 + n:]
