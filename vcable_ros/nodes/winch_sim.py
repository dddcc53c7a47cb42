"""winch_sim_node: a stand-in winch driver that tracks one winch's setpoints within its limits."""

import math

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from .common import CABLE_JOINTS, STREAM_QOS, SchemaParameters, VcableNode, main_for
from .wire import WINCH_SETPOINTS, WINCH_STATES, subscribe_raw, time_parts

# How quickly position error is closed on top of the setpoint's own speed (1/s).
POSITION_GAIN = 20.0
HOLD_AFTER_STEPS = 5
# A step after a stall integrates at most this many periods (a long stall is a hold).
MAX_STEPS_PER_TICK = 5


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
        self._target = None           # (length, speed, acceleration, receipt time in ns)
        self._timer = None
        self.received = 0
        self.parameters = SchemaParameters(self, self.NODE_NAME, self._configure)
        winch = self.parameters.values['winch']   # read-only: fixes the topics
        self._joint = CABLE_JOINTS[winch - 1]
        self._setpoint_layout = WINCH_SETPOINTS[winch - 1]
        self._state_layout = WINCH_STATES[winch - 1]
        self._state_pub = self.create_publisher(JointState, f'winch_{winch}/state', STREAM_QOS)
        subscribe_raw(self, JointTrajectory, f'winch_{winch}/setpoint', self._on_setpoint)

    def _configure(self, values):
        self._limits = values['speed_max'], values['accel_max']
        self._dt = 1.0 / values['rate_hz']
        if self._timer is not None:
            self.destroy_timer(self._timer)
        self._timer = self.create_timer(self._dt, self._step)

    def _on_setpoint(self, data):
        fields = self._setpoint_layout.unpack(data)
        if fields is not None:
            _, _, (target,), (target_speed,), (target_accel,), _, _ = fields
        else:
            msg = deserialize_message(data, JointTrajectory)
            if list(msg.joint_names) != [self._joint] or len(msg.points) != 1:
                self.get_logger().warning(f'ignored a setpoint for {list(msg.joint_names)}',
                                          throttle_duration_sec=1.0)
                return
            point = msg.points[0]
            target = point.positions[0] if point.positions else math.nan
            target_speed = point.velocities[0] if point.velocities else 0.0
            target_accel = point.accelerations[0] if point.accelerations else 0.0
        if not (math.isfinite(target) and math.isfinite(target_speed)
                and math.isfinite(target_accel)):
            self.get_logger().warning('ignored a non-finite setpoint', throttle_duration_sec=1.0)
            return
        now = self.get_clock().now().nanoseconds
        if self.position is None:
            self.position = target   # the winch starts where it is first told to be
            self._last_step_ns = now
        self._target = (target, target_speed, target_accel, now)
        self.received += 1

    def _step(self):
        if self._target is None:
            return
        now = self.get_clock().now().nanoseconds
        # The time since the last step, not the nominal period: a late timer moves the winch
        # no further than its limits allow over the time that really passed.
        dt = min((now - self._last_step_ns) * 1e-9, MAX_STEPS_PER_TICK * self._dt)
        self._last_step_ns = now
        target, target_speed, target_accel, received_ns = self._target
        age = (now - received_ns) * 1e-9
        if age > HOLD_AFTER_STEPS * self._dt:
            target_speed = 0.0   # the setpoints stopped: hold at the last length
        else:
            # Where the setpoint says the cable is by now (quadratic: right through a turn).
            target += (target_speed + 0.5 * target_accel * age) * age
            target_speed += target_accel * age
        self.position, self.speed = track(self.position, self.speed, target, target_speed,
                                          dt, *self._limits)
        self._state_pub.publish(self._state_layout.pack(
            *time_parts(self.get_clock().now().nanoseconds), (self.position,), (self.speed,)))

    def report(self):
        values = {'setpoints': self.received,
                  'setpoint_rate_hz': self.rate('setpoints', self.received),
                  'position': self.position, 'speed': self.speed}
        self.publish_diagnostics(
            self._joint, DiagnosticStatus.OK,
            'waiting for setpoints' if self.position is None else 'tracking', values)


def main(args=None):
    return main_for(WinchSimNode, args)
