"""vcable_ros.nodes.wire: a raw phase gives what the deserialised message gives, values or
the same refusal reason, by whichever path; what DDS delivers takes the fixed-layout path."""

import math
import threading

import pytest
from builtin_interfaces.msg import Time
from rclpy.node import Node
from rclpy.serialization import serialize_message
from trajectory_msgs.msg import JointTrajectory

from vcable_ros.contract import PHASE_JOINT
from vcable_ros.nodes.common import (
    STREAM_QOS,
    make_executor,
    phase_of,
    spin_until,
    trajectory_msg,
)
from vcable_ros.nodes.wire import PHASE_LAYOUT, phase_from_bytes, subscribe_raw

STAMP = Time(sec=1_700_000_000, nanosec=123_456_789)


def phase(joint_names=(PHASE_JOINT,), positions=(0.5,), velocities=(0.3,), accelerations=(0.0,),
          points=1, frame_id='', effort=()):
    msg = trajectory_msg(STAMP, list(joint_names), list(positions), list(velocities),
                         list(accelerations))
    msg.header.frame_id = frame_id
    msg.points[0].effort = list(effort)
    msg.points = msg.points * points
    return msg


MESSAGES = {
    'well formed': phase(),
    'NaN': phase(positions=(math.nan,)), 'inf': phase(velocities=(math.inf,)),
    '-inf': phase(accelerations=(-math.inf,)),
    'another frame (full path)': phase(frame_id='map'),
    'effort (full path)': phase(effort=(1.0,)),
    'wrong joint name': phase(joint_names=('phase',)),
    'two joint names': phase(joint_names=(PHASE_JOINT, 'extra')),
    'no joint names': phase(joint_names=()),
    'no points': phase(points=0), 'two points': phase(points=2),
    'empty positions': phase(positions=()), 'empty velocities': phase(velocities=()),
    'empty accelerations': phase(accelerations=()),
    'two positions': phase(positions=(0.5, 0.6)),
}


def outcome(call):
    try:
        return 'values', call()
    except ValueError as error:
        return 'refused', str(error)


@pytest.mark.parametrize('name', MESSAGES)
def test_raw_phase_gives_the_message_outcome(name):
    msg = MESSAGES[name]
    stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
    kind, got = outcome(lambda: phase_from_bytes(serialize_message(msg)))
    expected_kind, expected = outcome(lambda: phase_of(msg))
    assert kind == expected_kind
    if kind == 'refused':
        assert got == expected
    else:
        assert got[:2] == stamp
        assert [repr(v) for v in got[2:]] == [repr(v) for v in expected]   # NaN too


def test_what_dds_delivers_takes_the_fixed_layout_path(session):
    node = session.add(Node('wire_probe', context=session.context))
    publisher = node.create_publisher(JointTrajectory, 'wire_phase', STREAM_QOS)
    received = []
    subscribe_raw(node, JointTrajectory, 'wire_phase', received.append)
    session.spin_until(lambda: publisher.get_subscription_count() == 1, what='the match')
    sent = [phase(positions=(0.1 * k,), velocities=(-0.2 * k,)) for k in range(5)]
    for msg in sent:
        publisher.publish(msg)
    publisher.publish(PHASE_LAYOUT.pack(7, 8, (1.5,), (2.5,), (3.5,), 0, 500))
    session.spin_until(lambda: len(received) == 6, what='six raw messages')
    for data, msg in zip(received, sent):
        assert isinstance(data, bytes)
        assert PHASE_LAYOUT.unpack(data) == (STAMP.sec, STAMP.nanosec, tuple(
            msg.points[0].positions), tuple(msg.points[0].velocities), (0.0,), 0, 0)
    assert PHASE_LAYOUT.unpack(received[-1]) == (7, 8, (1.5,), (2.5,), (3.5,), 0, 500)


def test_the_package_executor_takes_a_backlog_in_order(session):
    """A node that fell behind catches up: spun by make_executor, a wake takes every
    message the middleware announces."""
    node = Node('wire_backlog', context=session.context)
    publisher = node.create_publisher(JointTrajectory, 'wire_backlog', STREAM_QOS)
    received = []
    subscribe_raw(node, JointTrajectory, 'wire_backlog', received.append)
    executor = make_executor(context=session.context)
    executor.add_node(node)
    never = threading.Event()
    count = 300
    try:
        assert spin_until(executor, never, lambda: publisher.get_subscription_count() == 1,
                          timeout=10.0), 'the match'
        for k in range(count):
            publisher.publish(PHASE_LAYOUT.pack(k, 0, (0.0,), (0.0,), (0.0,), 0, 0))
        assert spin_until(executor, never, lambda: len(received) == count,
                          timeout=10.0), 'the backlog'
    finally:
        executor.shutdown()
        node.destroy_node()
    assert [PHASE_LAYOUT.unpack(data)[0] for data in received] == list(range(count))
