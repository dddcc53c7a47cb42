"""The hot path's messages as bytes: phases taken raw, setpoints and states published as
pre-serialised CDR (vcable_ros.cdr_layout); any message of another shape is deserialised in full
and judged as before, so that refusals and their reasons do not depend on the path."""

from rclpy.serialization import deserialize_message
from trajectory_msgs.msg import JointTrajectory

from ..cdr_layout import StateLayout, TrajectoryLayout
from ..contract import CABLE_JOINTS, PHASE_JOINT
from .common import STREAM_QOS, phase_of

# The layouts of the contract topics (contract.JOINT_NAMES): one per topic.
PHASE_LAYOUT = TrajectoryLayout([PHASE_JOINT])
WINCH_SETPOINT_LAYOUTS = tuple(TrajectoryLayout([joint]) for joint in CABLE_JOINTS)
CABLE_SETPOINTS_LAYOUT = TrajectoryLayout(CABLE_JOINTS)
WINCH_STATE_LAYOUTS = tuple(StateLayout([joint]) for joint in CABLE_JOINTS)


def time_parts(nanoseconds):
    """(sec, nanosec) of a time in ns, as rclpy's Time.to_msg() splits it."""
    return divmod(nanoseconds, 1_000_000_000)


def phase_from_bytes(data):
    """(stamp_sec, stamp_nanosec, α, α̇, α̈) of a raw `ellipse_phase` message, or raise
    ValueError saying what is wrong with its shape (phase_of's reasons)."""
    fields = PHASE_LAYOUT.unpack(data)
    if fields is not None:
        stamp_sec, stamp_nanosec, (alpha,), (alpha_dot,), (alpha_ddot,), _, _ = fields
        return stamp_sec, stamp_nanosec, alpha, alpha_dot, alpha_ddot
    msg = deserialize_message(data, JointTrajectory)
    return (msg.header.stamp.sec, msg.header.stamp.nanosec, *phase_of(msg))


def subscribe_raw(node, msg_type, topic, callback, qos=STREAM_QOS, event_callbacks=None):
    """A subscription (the stream's QoS unless told) whose callback receives the message's
    CDR bytes.  A backlog is taken in one go by the package's executor
    (common.make_executor: every message an event announces), so a node that fell behind
    catches up."""
    return node.create_subscription(msg_type, topic, callback, qos, raw=True,
                                    event_callbacks=event_callbacks)


def take_queue(subscription):
    """Every message a raw subscription holds, as (CDR bytes, rmw message info), taken dry
    without an executor round (about 2 µs a message).  rclpy 7.1 has no public take; this
    takes as its executor does (Executor._take_subscription, rclpy/executors.py)."""
    handle, msg_type = subscription.handle, subscription.msg_type
    with handle:
        while (taken := handle.take_message(msg_type, True)) is not None:
            yield taken
