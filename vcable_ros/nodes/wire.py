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


# Messages taken after the one the executor delivered, at most, before the executor runs
# again: a node that fell behind catches up without starving its timers and services.
DRAIN_MAX = 100


def subscribe_raw(node, msg_type, topic, callback, drain=False):
    """A stream subscription whose callback receives the message's CDR bytes.

    With `drain`, the callback also gets the messages already queued behind the one the
    executor delivered (up to DRAIN_MAX), in order: one wait of rclpy's executor costs a
    node like ik_node ~100 µs, several times its callback, and it takes one message per
    wait, so a node that fell behind stays behind.  The take is the executor's own
    (`handle.take_message`, as Executor._take_subscription calls it)."""
    if not drain:
        return node.create_subscription(msg_type, topic, callback, STREAM_QOS, raw=True)
    subscription = None

    def take_queued(data):
        callback(data)
        handle = subscription.handle
        with handle:
            for _ in range(DRAIN_MAX):
                taken = handle.take_message(msg_type, True)
                if taken is None:
                    return
                callback(taken[0])

    subscription = node.create_subscription(msg_type, topic, take_queued, STREAM_QOS, raw=True)
    return subscription
