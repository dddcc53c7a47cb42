"""winch_sim_node: a stand-in winch driver that tracks one winch's setpoints within its limits.

Each setpoint is due at header.stamp + time_from_start: the winch follows the point
due now (extrapolated from its due time with its l̇, l̈), and checks the stream it
receives against its own speed and acceleration limits (vcable_ros.stream rules),
reporting every break on /diagnostics.
"""

import json
import math

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from ..contract import CABLE_JOINTS, CONFIG, STATES, WINCH_SETPOINTS
from ..kinematics import CableModel, Geometry
from ..params import Limits
from ..stream import Point, StreamChecker
from .common import LATCHED_QOS, STREAM_QOS, SchemaParameters, VcableNode, main_for, stamp_ns
from .health import setpoint_input
from .wire import WINCH_SETPOINT_LAYOUTS, WINCH_STATE_LAYOUTS, subscribe_raw, time_parts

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
        self.speed = 0.0
        self._due = []                # received points not yet overtaken, in due order
        self._timer = None
        self._checker = None
        self.received = 0
        self.parameters = SchemaParameters(self, self.NODE_NAME, self._configure)
        winch = self.parameters.values['winch']   # read-only: fixes the topics
        self._joint = CABLE_JOINTS[winch - 1]
        # The winch it drives: its topics' namespace (/vcable/winch_1).
        self.hardware_id = self.resolve_topic_name(STATES[winch - 1]).rpartition('/')[0]
        self._state_topic = STATES[winch - 1]
        self._setpoint_layout = WINCH_SETPOINT_LAYOUTS[winch - 1]
        self._state_layout = WINCH_STATE_LAYOUTS[winch - 1]
        self._checker = StreamChecker(self._stream_limits, cables=(winch,))
        initial = self.parameters.values['initial_length']
        self.position = None
        self._state_pub = None
        if initial >= 0.0:
            self._start_at(initial)
        else:
            # Parked at the pose of start_phase, in the geometry the IK node runs.
            self._config_sub = self.create_subscription(String, CONFIG, self._on_config,
                                                        LATCHED_QOS)
        subscribe_raw(self, JointTrajectory, WINCH_SETPOINTS[winch - 1], self._on_setpoint)

    def _configure(self, values):
        self._limits = values['speed_max'], values['accel_max']
        # The stream rules with this winch's limits (it has no length limits of its own).
        self._stream_limits = Limits(-math.inf, math.inf, *self._limits)
        if self._checker is not None:
            self._checker.limits = self._stream_limits
        self._dt = 1.0 / values['rate_hz']
        if self._timer is not None:
            self.destroy_timer(self._timer)
        self._timer = self.create_timer(self._dt, self._step)

    def _on_setpoint(self, data):
        fields = self._setpoint_layout.unpack(data)
        if fields is not None:
            sec, nanosec, (target,), (target_speed,), (target_accel,), from_sec, from_nsec = fields
            due = (sec + from_sec) * 1_000_000_000 + nanosec + from_nsec
        else:
            msg = deserialize_message(data, JointTrajectory)
            if list(msg.joint_names) != [self._joint] or len(msg.points) != 1:
                self.warn_throttled('joints', f'ignored a setpoint for '
                                              f'{list(msg.joint_names)}')
                return
            point = msg.points[0]
            target = point.positions[0] if point.positions else math.nan
            target_speed = point.velocities[0] if point.velocities else 0.0
            target_accel = point.accelerations[0] if point.accelerations else 0.0
            due = stamp_ns(msg.header.stamp) + stamp_ns(point.time_from_start)
        if not (math.isfinite(target) and math.isfinite(target_speed)
                and math.isfinite(target_accel)):
            self.warn_throttled('non_finite', 'ignored a non-finite setpoint')
            return
        point = Point(due, (target,), (target_speed,), (target_accel,))
        self.received += 1
        why = self._checker.push(point)
        if why is not None:
            self.warn_throttled('stream', f'setpoint beyond this winch\'s limits: {why}')
        if self._due and point.due_ns <= self._due[-1].due_ns:
            return   # not after the last: the stream is out of order, keep the first
        if self.position is None:
            self._start_at(target)   # the winch starts where it is first told to be
        self._due.append(point)

    def _on_config(self, msg):
        if self.position is not None:
            return
        try:
            geometry = Geometry.from_dict(json.loads(msg.data)['geometry'])
        except (ValueError, KeyError, TypeError) as error:
            self.warn_throttled('config', f'ignored an unreadable {CONFIG}: {error}')
            return
        lengths = CableModel(geometry).sample(self.parameters.values['start_phase'], 0.0, 0.0)
        self._start_at(lengths[self.parameters.values['winch'] - 1])

    def _start_at(self, length):
        """The winch's length is known from now on.  Only then is its state publisher
        created: the IK node waits for the state of a winch that publishes one."""
        self.position = length
        self._last_step_ns = self.get_clock().now().nanoseconds
        self._state_pub = self.create_publisher(JointState, self._state_topic, STREAM_QOS)

    def _step(self):
        if self.position is None:
            return
        now = self.get_clock().now().nanoseconds
        # The time since the last step, not the nominal period: a late timer moves the winch
        # no further than its limits allow over the time that really passed.
        dt = min((now - self._last_step_ns) * 1e-9, MAX_STEPS_PER_TICK * self._dt)
        self._last_step_ns = now
        while len(self._due) > 1 and self._due[1].due_ns <= now:
            self._due.pop(0)
        target, target_speed = self.position, 0.0     # nothing due yet: stay
        if self._due and self._due[0].due_ns <= now:
            point = self._due[0]
            target, target_speed, target_accel = (point.lengths[0], point.speeds[0],
                                                  point.accels[0])
            age = (now - point.due_ns) * 1e-9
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
        broken = len(self._checker.violations)
        values = {'setpoints': self.received,
                  'setpoint_rate_hz': self.rate('setpoints', self.received),
                  'position': self.position, 'speed': self.speed, 'stream_violations': broken,
                  'last_violation': self._checker.violations[-1] if broken else ''}
        level, message = DiagnosticStatus.OK, ('waiting for setpoints' if self.position is None
                                               else 'at its initial length')
        now = self.get_clock().now().nanoseconds
        if self._due and self._due[0].due_ns <= now:
            point = self._due[0]      # the point it follows
            age = (now - point.due_ns) * 1e-9
            values['setpoint_age'] = age
            warn, message = setpoint_input(age, HOLD_AFTER_STEPS * self._dt,
                                           bool(point.speeds[0] or point.accels[0]),
                                           point.lengths[0])
            level = DiagnosticStatus.WARN if warn else DiagnosticStatus.OK
        # A stream beyond this winch's limits: WARN while recent (health.RECENT_WINDOW).
        recent = self.recent('stream_violations', broken)
        if recent:
            level, message = DiagnosticStatus.WARN, f'{recent} setpoints beyond its limits'
        self.publish_diagnostics(self._joint, level, message, values)


def main(args=None):
    return main_for(WinchSimNode, args)
