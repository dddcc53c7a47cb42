"""winch_sim_node over DDS: setpoints taken raw, the same ones ignored by either path, its state
published as pre-serialised bytes that read back as the JointState it describes."""

import math

from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from support.ros import stamp_msg
from vcable_ros.contract import CABLE_JOINTS, NAMESPACE, STATES, WINCH_SETPOINTS
from vcable_ros.nodes.common import STREAM_QOS, duration_msg, trajectory_msg
from vcable_ros.nodes.winch_sim import WinchSimNode


def setpoint(joint_names=CABLE_JOINTS[:1], positions=(0.6,), velocities=(0.0,),
             accelerations=(0.0,), points=1, stamp=5_000_000_000, from_start=0.0):
    msg = trajectory_msg(stamp_msg(stamp), list(joint_names), list(positions),
                         list(velocities), list(accelerations), duration_msg(from_start))
    msg.points = msg.points * points
    return msg


def test_setpoints_ignored_or_taken_as_by_the_message_and_states_read_back(session):
    winch = session.add(WinchSimNode(context=session.context))
    probe = session.add(Node('winch_probe', namespace=NAMESPACE, context=session.context))
    publisher = probe.create_publisher(JointTrajectory, WINCH_SETPOINTS[0], STREAM_QOS)
    states = []
    probe.create_subscription(JointState, STATES[0], states.append, STREAM_QOS)
    session.spin_until(lambda: publisher.get_subscription_count() == 1, what='the match')
    # Ignored, each of them: another joint, two joints, no point, two points, NaN, inf.
    for msg in (setpoint(joint_names=CABLE_JOINTS[1:]), setpoint(CABLE_JOINTS),
                setpoint(points=0), setpoint(points=2), setpoint(positions=(math.nan,)),
                setpoint(velocities=(math.inf,))):
        publisher.publish(msg)
    # Taken, each due at stamp + time_from_start: the fixed layout, then missing
    # velocities and accelerations (zero, through full deserialisation).
    publisher.publish(setpoint(positions=(0.6,), velocities=(0.01,), from_start=0.25))
    publisher.publish(setpoint(positions=(0.61,), velocities=(), accelerations=(),
                               stamp=5_010_000_000, from_start=0.5))
    # One publisher's messages arrive in order: the two taken ones come last.
    session.spin_until(lambda: winch.received == 2, what='the two valid setpoints')
    assert [(p.due_ns, p.lengths, p.speeds, p.accels) for p in winch._due] == [
        (5_250_000_000, (0.6,), (0.01,), (0.0,)), (5_510_000_000, (0.61,), (0.0,), (0.0,))]
    count = len(states)
    session.spin_until(lambda: len(states) >= count + 3, what='three more states')
    for state in states[count:]:
        assert list(state.name) == [CABLE_JOINTS[0]] and len(state.effort) == 0
        assert 0.59 < state.position[0] < 0.62 and abs(state.velocity[0]) <= 0.5
    assert states[-1].header.stamp.sec > 0
