"""vcable_ros.cdr_layout against rclpy's own serialisation (no DDS): the bytes it packs are rclpy's
bytes field by field, rclpy reads them back as the same message, and `unpack` reads what
rclpy writes exactly when the message has the layout's shape, and refuses everything else."""

import math
import random
import re
import struct

import pytest
from builtin_interfaces.msg import Duration, Time
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from vcable_ros.cdr_layout import StateLayout, TrajectoryLayout, stamp_of
from vcable_ros.contract import CABLE_JOINTS, PHASE_JOINT

JOINT_SETS = ([PHASE_JOINT], [CABLE_JOINTS[0]], [CABLE_JOINTS[1]], list(CABLE_JOINTS))
FRAMES = ('', 'world', 'a frame id of some length')
SPECIAL = (0.0, -0.0, 1.0, -1.0, 5e-324, -1.7976931348623157e308, 1.7976931348623157e308,
           1e300, -1e-300, math.inf, -math.inf, math.nan)


def random_double(rng):
    kind = rng.random()
    if kind < 0.3:
        return rng.choice(SPECIAL)
    if kind < 0.6:
        return rng.uniform(-10.0, 10.0)
    return struct.unpack('<d', struct.pack('<Q', rng.getrandbits(64)))[0]   # any bit pattern


def random_time(rng):
    """(sec, nanosec): zero, negative, the int32 extremes, sub-second, anything."""
    sec = rng.choice((0, 0, 1, -1, 2**31 - 1, -2**31, rng.randrange(-2**31, 2**31)))
    nanosec = rng.choice((0, 1, 999_999_999, rng.randrange(10**9), rng.randrange(2**32)))
    return sec, nanosec


def same_doubles(a, b):
    """Equal bit for bit (NaN included)."""
    return len(a) == len(b) and all(struct.pack('<d', x) == struct.pack('<d', y)
                                    for x, y in zip(a, b))


def padding_mask(layout, size):
    """True at each byte the layout writes as padding, read from its struct format."""
    mask, offset = [False] * size, 0
    for count, code in re.findall(r'(\d*)([a-zA-Z])', layout.struct.format):
        width = struct.calcsize(f'<{count}{code}')
        if code == 'x':
            mask[offset:offset + width] = [True] * width
        offset += width
    return mask


def assert_same_bytes(layout, ours, theirs):
    """Every byte of every field equal; padding ours zero; rmw may append its own tail."""
    assert len(ours) == layout.size
    assert len(theirs) >= len(ours)
    mask = padding_mask(layout, len(ours))
    fields = [i for i in range(len(ours)) if not mask[i]]
    assert bytes(ours[i] for i in fields) == bytes(theirs[i] for i in fields)
    assert all(ours[i] == 0 for i in range(len(ours)) if mask[i])


def trajectory(names, frame, stamp, values, from_start, points=1, effort=()):
    msg = JointTrajectory()
    msg.header.stamp = Time(sec=stamp[0], nanosec=stamp[1])
    msg.header.frame_id = frame
    msg.joint_names = list(names)
    positions, velocities, accelerations = values
    msg.points = [JointTrajectoryPoint(
        positions=list(positions), velocities=list(velocities),
        accelerations=list(accelerations), effort=list(effort),
        time_from_start=Duration(sec=from_start[0], nanosec=from_start[1]))
        for _ in range(points)]
    return msg


@pytest.mark.parametrize('seed', range(4))
def test_trajectory_bytes_equal_rclpy_field_by_field(seed):
    rng = random.Random(seed)
    for _ in range(200):
        names, frame = rng.choice(JOINT_SETS), rng.choice(FRAMES)
        layout = TrajectoryLayout(names, frame)
        stamp, from_start = random_time(rng), random_time(rng)
        values = [[random_double(rng) for _ in names] for _ in range(3)]
        msg = trajectory(names, frame, stamp, values, from_start)
        ours = layout.pack(*stamp, *values, *from_start)
        assert_same_bytes(layout, ours, serialize_message(msg))
        back = deserialize_message(ours, JointTrajectory)
        assert (back.header.stamp.sec, back.header.stamp.nanosec) == stamp
        assert back.header.frame_id == frame and list(back.joint_names) == names
        assert len(back.points) == 1
        point = back.points[0]
        for got, want in zip((point.positions, point.velocities, point.accelerations), values):
            assert same_doubles(list(got), want)
        assert len(point.effort) == 0
        assert (point.time_from_start.sec, point.time_from_start.nanosec) == from_start


@pytest.mark.parametrize('seed', range(4))
def test_state_bytes_equal_rclpy_field_by_field(seed):
    rng = random.Random(100 + seed)
    for _ in range(200):
        names, frame = rng.choice(JOINT_SETS), rng.choice(FRAMES)
        layout = StateLayout(names, frame)
        stamp = random_time(rng)
        positions = [random_double(rng) for _ in names]
        velocities = [random_double(rng) for _ in names]
        msg = JointState(name=names, position=positions, velocity=velocities)
        msg.header.stamp, msg.header.frame_id = Time(sec=stamp[0], nanosec=stamp[1]), frame
        ours = layout.pack(*stamp, positions, velocities)
        assert_same_bytes(layout, ours, serialize_message(msg))
        back = deserialize_message(ours, JointState)
        assert (back.header.stamp.sec, back.header.stamp.nanosec) == stamp
        assert list(back.name) == names and len(back.effort) == 0
        assert same_doubles(list(back.position), positions)
        assert same_doubles(list(back.velocity), velocities)
        assert layout.unpack(serialize_message(msg)) is not None


def random_trajectory(rng):
    """A phase-shaped JointTrajectory, half the time with one or two aspects changed: joint
    names, points, a sequence's length, the frame id, effort."""
    shape = dict(names=[PHASE_JOINT], points=1, lengths=[1, 1, 1], effort=(), frame='')
    changes = dict(names=([], ['ellipse_alphb'], ['ellipse_alpha2'], [PHASE_JOINT] * 2,
                          [CABLE_JOINTS[0]]),
                   points=(0, 2), lengths=([0, 1, 1], [1, 2, 1], [1, 1, 0], [0, 0, 0]),
                   effort=((1.0,),), frame=('map',))
    if rng.random() < 0.5:
        for aspect in rng.sample(sorted(changes), rng.choice((1, 2))):
            shape[aspect] = rng.choice(changes[aspect])
    values = [[random_double(rng) for _ in range(n)] for n in shape['lengths']]
    return trajectory(shape['names'], shape['frame'], random_time(rng), values,
                      random_time(rng), shape['points'], shape['effort'])


@pytest.mark.parametrize('seed', range(4))
def test_unpack_equals_deserialize_or_refuses_another_shape(seed):
    rng = random.Random(200 + seed)
    layout = TrajectoryLayout([PHASE_JOINT])
    parsed = 0
    for _ in range(500):
        msg = random_trajectory(rng)
        data = serialize_message(msg)
        fields = layout.unpack(data)
        read = deserialize_message(data, JointTrajectory)
        shaped = (list(read.joint_names) == [PHASE_JOINT] and read.header.frame_id == ''
                  and len(read.points) == 1 and len(read.points[0].effort) == 0 and all(
                      len(getattr(read.points[0], f)) == 1
                      for f in ('positions', 'velocities', 'accelerations')))
        if not shaped:
            assert fields is None
            continue
        parsed += 1
        point = read.points[0]
        stamp_sec, stamp_nanosec, positions, velocities, accelerations, fsec, fnsec = fields
        assert (stamp_sec, stamp_nanosec) == (read.header.stamp.sec, read.header.stamp.nanosec)
        for got, want in zip((positions, velocities, accelerations),
                             (point.positions, point.velocities, point.accelerations)):
            assert same_doubles(got, list(want))
        assert (fsec, fnsec) == (point.time_from_start.sec, point.time_from_start.nanosec)
    assert 150 < parsed < 350   # both paths taken


def test_unpack_refuses_short_big_endian_and_empty_bytes():
    layout = TrajectoryLayout([PHASE_JOINT])
    data = layout.pack(1, 2, (0.5,), (0.1,), (0.0,))
    assert layout.unpack(data) == (1, 2, (0.5,), (0.1,), (0.0,), 0, 0)
    assert layout.unpack(data[:-1]) is None
    assert layout.unpack(b'') is None
    assert layout.unpack(b'\x00\x00' + data[2:]) is None          # CDR_BE header
    state = StateLayout([CABLE_JOINTS[0]])
    assert state.unpack(data) is None                              # another type's bytes
    assert state.unpack(state.pack(3, 4, (1.5,), (-0.25,))) == (3, 4, (1.5,), (-0.25,))


def test_stamp_of_any_header_message():
    rng = random.Random(300)
    for _ in range(100):
        stamp = random_time(rng)
        for msg in (random_trajectory(rng), JointState(name=['x'], position=[1.0])):
            msg.header.stamp = Time(sec=stamp[0], nanosec=stamp[1])
            msg.header.frame_id = rng.choice(FRAMES)
            assert stamp_of(serialize_message(msg)) == stamp
    with pytest.raises(ValueError, match='not little-endian'):
        stamp_of(b'\x00\x00\x00\x00' + bytes(8))
