"""The interface of docs/design/interfaces.md as plain data (no rclpy): names, types, QoS.

Every node, tool, benchmark, recorder and test takes the namespace, topic, service and
joint names and the QoS from here; nodes/common.py turns the QoS into rclpy profiles.
Relative names resolve in the node namespace; '/diagnostics' is absolute.
"""

from dataclasses import dataclass

NAMESPACE = 'vcable'

# Joint names (the phase joint and the phase topic share a name by the contract).
PHASE_JOINT = 'ellipse_phase'
CABLE_JOINTS = ('cable_1', 'cable_2')

# Topics and the service.
PHASE = 'ellipse_phase'
WINCH_SETPOINTS = ('winch_1/setpoint', 'winch_2/setpoint')
CABLE_SETPOINTS = 'cable_setpoints'
SETPOINTS = (*WINCH_SETPOINTS, CABLE_SETPOINTS)
STATES = ('winch_1/state', 'winch_2/state')
# ros2_control's joint_state_broadcaster: the IK node reads cable_1 and cable_2 from it.
JOINT_STATES = 'joint_states'
CONFIG = 'vcable_config'
# The managed IK node's lifecycle_msgs/TransitionEvent: a bag shows a stop on request
# (deactivate, shutdown) by it.
TRANSITIONS = 'ik_node/transition_event'
READY = 'ik_ready'              # std_msgs/Bool, latched: the IK node tracks the phases
RESUME = 'resume'               # std_srvs/Trigger: rejoin after a stop (fault_rejoin: manual)
DIAGNOSTICS = '/diagnostics'
CHECK_MOBILITY = 'check_mobility'
MARKERS = 'markers'

# Message types, as rosbag2 names them.
JOINT_TRAJECTORY = 'trajectory_msgs/msg/JointTrajectory'
JOINT_STATE = 'sensor_msgs/msg/JointState'
STRING = 'std_msgs/msg/String'
DIAGNOSTIC_ARRAY = 'diagnostic_msgs/msg/DiagnosticArray'
MARKER_ARRAY = 'visualization_msgs/msg/MarkerArray'
TRANSITION_EVENT = 'lifecycle_msgs/msg/TransitionEvent'

# The joint names each JointTrajectory / JointState topic carries.
JOINT_NAMES = {
    PHASE: (PHASE_JOINT,),
    WINCH_SETPOINTS[0]: (CABLE_JOINTS[0],),
    WINCH_SETPOINTS[1]: (CABLE_JOINTS[1],),
    CABLE_SETPOINTS: CABLE_JOINTS,
    STATES[0]: (CABLE_JOINTS[0],),
    STATES[1]: (CABLE_JOINTS[1],),
}

# Every contract topic and its message type.
CONTRACT = {
    PHASE: JOINT_TRAJECTORY,
    **{name: JOINT_TRAJECTORY for name in SETPOINTS},
    **{name: JOINT_STATE for name in STATES},
    CONFIG: STRING,
    DIAGNOSTICS: DIAGNOSTIC_ARRAY,
    MARKERS: MARKER_ARRAY,
    TRANSITIONS: TRANSITION_EVENT,
}
# Topics whose publishers keep their last message for late joiners.
LATCHED = (CONFIG,)


@dataclass(frozen=True)
class Qos:
    """A QoS profile as data: keep-last `depth`, reliability and durability by name."""

    depth: int
    reliability: str = 'reliable'      # or 'best_effort'
    durability: str = 'volatile'       # or 'transient_local'


# Phases and setpoints: reliable, keep-last, depth >= 10.  A reliable keep-last writer
# drops what a slow reader has not acknowledged after `depth` newer samples: 1000 rides
# out a 1 s stall of a reader at 1 kHz (10 s at the default 100 Hz) for a few hundred kB.
STREAM_QOS = Qos(depth=1000)
# The run's configuration: the last value stays for late joiners (recorders).
LATCHED_QOS = Qos(depth=1, durability='transient_local')
# The contract's least: what /diagnostics is published with, and what a recorder notes
# for a topic nobody offers yet.
MINIMUM_QOS = Qos(depth=10)
# Measured winch lengths: best effort, which a reliable writer (winch_sim_node) matches too,
# as does a SensorDataQoS driver; a state replaces the last, so a short queue.
STATE_QOS = Qos(depth=10, reliability='best_effort')
# The live view (markers_node): each message replaces the last, so a short queue.
MARKERS_QOS = Qos(depth=10)


def resolve(name, namespace=NAMESPACE):
    """'/vcable/ellipse_phase' for 'ellipse_phase'; absolute names stay as they are."""
    if name.startswith('/'):
        return name
    namespace = namespace.strip('/')
    return f'/{namespace}/{name}' if namespace else f'/{name}'


def relative(topic, namespace=NAMESPACE):
    """The contract name of a recorded topic ('ellipse_phase' for '/vcable/ellipse_phase')."""
    prefix = resolve('', namespace)
    return topic[len(prefix):] if topic.startswith(prefix) else topic
