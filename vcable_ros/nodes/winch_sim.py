"""winch_sim_node: a stand-in winch driver that tracks one winch's setpoints within its limits."""

import math

from diagnostic_msgs.msg import DiagnosticStatus
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from .common import CABLE_JOINTS, STREAM_QOS, SchemaParameters, VcableNode, main_for

# How quickly position error is closed on top of the setpoint's own speed (1/s).
POSITION_GAIN = 20.0
HOLD_AFTER_STEPS = 5


def track(position, speed, target, target_speed, dt, speed_max, accel_max):
    """One step of a winch: feed-forward speed plus position feedback, within its limits."""
    wanted = target_speed + POSITION_GAIN * (target - position)
    wanted = max(-speed_max, min(speed_max, wanted))
    step = max(-accel_max * dt, min(accel_max * dt, wanted - speed))
    speed += step
    return position + speed * dt, speed


class WinchSimNode(VcableNode):
    NODE_NAME = 'winch_sim_node'

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.position = None          # unknown until the first setpoint
        self.speed = 0.0
        self._target = None           # (length, speed, node-clock receipt time in ns)
        self._timer = None
        self.received = 0
        self.parameters = SchemaParameters(self, self.NODE_NAME, self._configure)
        winch = self.parameters.values['winch']   # read-only: fixes the topics
        self._joint = CABLE_JOINTS[winch - 1]
        self._state_pub = self.create_publisher(JointState, f'winch_{winch}/state', STREAM_QOS)
        self.create_subscription(JointTrajectory, f'winch_{winch}/setpoint', self._on_setpoint,
                                 STREAM_QOS)

    def _configure(self, values):
        self._limits = values['speed_max'], values['accel_max']
        self._dt = 1.0 / values['rate_hz']
        if self._timer is not None:
            self.destroy_timer(self._timer)
        self._timer = self.create_timer(self._dt, self._step)

    def _on_setpoint(self, msg):
        if list(msg.joint_names) != [self._joint] or len(msg.points) != 1:
            self.get_logger().warning(f'ignored a setpoint for {list(msg.joint_names)}',
                                      throttle_duration_sec=1.0)
            return
        point = msg.points[0]
        target = point.positions[0] if point.positions else math.nan
        target_speed = point.velocities[0] if point.velocities else 0.0
        if not (math.isfinite(target) and math.isfinite(target_speed)):
            self.get_logger().warning('ignored a non-finite setpoint', throttle_duration_sec=1.0)
            return
        if self.position is None:
            self.position = target   # the winch starts where it is first told to be
        self._target = (target, target_speed, self.get_clock().now().nanoseconds)
        self.received += 1

    def _step(self):
        if self._target is None:
            return
        target, target_speed, received_ns = self._target
        # A setpoint older than a few steps no longer carries its speed: hold at its length.
        if self.get_clock().now().nanoseconds - received_ns > HOLD_AFTER_STEPS * self._dt * 1e9:
            target_speed = 0.0
        self.position, self.speed = track(self.position, self.speed, target, target_speed,
                                          self._dt, *self._limits)
        state = JointState(name=[self._joint], position=[self.position], velocity=[self.speed])
        state.header.stamp = self.get_clock().now().to_msg()
        self._state_pub.publish(state)

    def report(self):
        values = {'setpoints': self.received,
                  'setpoint_rate_hz': self.rate('setpoints', self.received),
                  'position': self.position, 'speed': self.speed}
        self.publish_diagnostics(
            self._joint, DiagnosticStatus.OK,
            'waiting for setpoints' if self.position is None else 'tracking', values)


def main(args=None):
    return main_for(WinchSimNode, args)
