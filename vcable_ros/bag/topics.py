"""The contract topics of interfaces.md, as a recorder and a validator see them (no rclpy)."""

from ..params import CABLE_JOINTS, CONFIG_TOPIC, NAMESPACE, PHASE_JOINT  # noqa: F401

JOINT_TRAJECTORY = 'trajectory_msgs/msg/JointTrajectory'
JOINT_STATE = 'sensor_msgs/msg/JointState'
STRING = 'std_msgs/msg/String'
DIAGNOSTIC_ARRAY = 'diagnostic_msgs/msg/DiagnosticArray'

PHASE = 'ellipse_phase'
SETPOINTS = ('winch_1/setpoint', 'winch_2/setpoint', 'cable_setpoints')
STATES = ('winch_1/state', 'winch_2/state')
CONFIG = CONFIG_TOPIC
DIAGNOSTICS = '/diagnostics'

# The joint names each JointTrajectory / JointState contract topic carries (interfaces.md).
JOINT_NAMES = {
    PHASE: (PHASE_JOINT,),
    SETPOINTS[0]: (CABLE_JOINTS[0],),
    SETPOINTS[1]: (CABLE_JOINTS[1],),
    SETPOINTS[2]: CABLE_JOINTS,
    STATES[0]: (CABLE_JOINTS[0],),
    STATES[1]: (CABLE_JOINTS[1],),
}

# Relative names resolve in the namespace; '/diagnostics' is absolute.
CONTRACT = {
    PHASE: JOINT_TRAJECTORY,
    **{name: JOINT_TRAJECTORY for name in SETPOINTS},
    **{name: JOINT_STATE for name in STATES},
    CONFIG: STRING,
    DIAGNOSTICS: DIAGNOSTIC_ARRAY,
}
# Topics whose publishers keep their last message for late joiners.
LATCHED = (CONFIG,)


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
