"""relay_node: the baseline for the IK node's pipeline, with nothing computed.

Same message types (JointTrajectory in on `ellipse_phase`, out on
`winch_1/setpoint`, `winch_2/setpoint` and `cable_setpoints`), same QoS
(`STREAM_QOS`), same executor and spin loop (`spin_node`, as `main_for` runs
`ik_node`), same node namespace.  Each phase is copied into the three setpoint
messages as they are: what any relay in rclpy pays, so that the IK node's figure
minus this one is the cost of the IK itself.

    python -m benchmarks.relay --ros-args -r __ns:=/bench_relay
"""

import sys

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
    """Spin until SIGINT/SIGTERM, exactly as main_for runs the package's nodes."""
    return spin_node(RelayNode, RelayNode.NODE_NAME, args)


if __name__ == '__main__':
    sys.exit(main())
