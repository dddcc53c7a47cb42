"""relay_node: the baseline for the IK node's pipeline, with nothing computed.

Same message types (JointTrajectory in on `ellipse_phase`, out on
`winch_1/setpoint`, `winch_2/setpoint` and `cable_setpoints`), same QoS
(`STREAM_QOS`), same node namespace as `ik_node`.  Each phase is copied into the three
setpoint messages as they are.  `main` spins it as a naive rclpy node does
(`rclpy.spin`: the default SingleThreadedExecutor, as ros2/demos demo_nodes_py): the
baseline of issue 11's targets.  `main_events` spins the same node as this package spins
its nodes (`spin_node`, the EventsExecutor), so that the IK node's figure minus that one
is the cost of the IK itself.

    python -m benchmarks.relay [--events] --ros-args -r __ns:=/bench_relay
"""

import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from vcable_ros.contract import CABLE_JOINTS, CABLE_SETPOINTS, NAMESPACE, PHASE, WINCH_SETPOINTS
from vcable_ros.nodes.common import STREAM_QOS, spin_node


class RelayNode(Node):
    NODE_NAME = 'relay_node'

    def __init__(self, *, namespace=NAMESPACE, **kwargs):
        super().__init__(self.NODE_NAME, namespace=namespace, **kwargs)
        self._winch = [self.create_publisher(JointTrajectory, topic, STREAM_QOS)
                       for topic in WINCH_SETPOINTS]
        self._both = self.create_publisher(JointTrajectory, CABLE_SETPOINTS, STREAM_QOS)
        self.create_subscription(JointTrajectory, PHASE, self._on_phase, STREAM_QOS)

    def _on_phase(self, msg):
        point = msg.points[0]
        p, v, a = point.positions[0], point.velocities[0], point.accelerations[0]
        for i, pub in enumerate(self._winch):
            out = JointTrajectory()
            out.header.stamp = msg.header.stamp
            out.joint_names = [CABLE_JOINTS[i]]
            out.points = [JointTrajectoryPoint(positions=[p], velocities=[v], accelerations=[a])]
            pub.publish(out)
        out = JointTrajectory()
        out.header.stamp = msg.header.stamp
        out.joint_names = list(CABLE_JOINTS)
        out.points = [JointTrajectoryPoint(positions=[p, p], velocities=[v, v],
                                           accelerations=[a, a])]
        self._both.publish(out)


def main(args=None):
    """rclpy.spin until SIGINT (rclpy's own handler); exit code 0."""
    rclpy.init(args=args)
    node = RelayNode()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main_events(args=None):
    """Spin until SIGINT/SIGTERM exactly as main_for runs the package's nodes."""
    return spin_node(RelayNode, RelayNode.NODE_NAME, args)


if __name__ == '__main__':
    events = '--events' in sys.argv
    sys.exit(main_events() if events else main())
