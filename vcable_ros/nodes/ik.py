"""ik_node: ellipse phase in, winch setpoints out, never outside the winch limits."""

import json
import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from .. import params
from ..contract import CABLE_JOINTS, CABLE_SETPOINTS, CONFIG, PHASE, WINCH_SETPOINTS
from ..kinematics import CableModel
from .common import (
    LATCHED_QOS,
    STREAM_QOS,
    SchemaParameters,
    VcableNode,
    main_for,
    phase_of,
    stamp_ns,
    trajectory_msg,
)
from .health import RECENT_WINDOW

REFUSALS = ('shape', 'non_finite', 'stale_stamp', 'limit')


class IkNode(VcableNode):
    NODE_NAME = 'ik_node'

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.winch_publishers = [self.create_publisher(JointTrajectory, topic, STREAM_QOS)
                                 for topic in WINCH_SETPOINTS]
        self._both_pub = self.create_publisher(JointTrajectory, CABLE_SETPOINTS, STREAM_QOS)
        self._config_pub = self.create_publisher(String, CONFIG, LATCHED_QOS)
        self.counts = dict.fromkeys(('phases', 'setpoints', 'holds', *REFUSALS), 0)
        self.last_refusal = ''
        self._last_stamp = None        # newest stamp of a well-formed phase (ns)
        self._last_sent = None         # (l1, l2) of the last setpoint
        self._last_phase = None        # α of the last accepted phase
        self._moving = False
        self._last_valid_time = None   # node-clock time of the last accepted phase
        self.stale = False
        self._watchdog = None
        self.parameters = SchemaParameters(self, self.NODE_NAME, self._configure,
                                           check=self._holdable)
        self.create_subscription(JointTrajectory, PHASE, self._on_phase, STREAM_QOS)

    def _configure(self, values):
        """(Re)build the model and limits from checked parameter values."""
        self._geometry = params.geometry_from(values)
        self._model = CableModel(self._geometry)
        self._limits = params.limits_from(values)
        self._timeout_ns = int(values['input_timeout'] * 1e9)
        if self._watchdog is not None:
            self.destroy_timer(self._watchdog)
        # Four checks per timeout: a hold leaves at most 1.25 timeouts after the last phase.
        self._watchdog = self.create_timer(values['input_timeout'] / 4, self._check_input)
        self._config_pub.publish(String(data=json.dumps(self.effective_config(values))))
        self.get_logger().info(
            f'{values["preset"]} geometry, {values["orientation"]} orientation; limits '
            f'length [{values["length_min"]}, {values["length_max"]}] m, speed '
            f'{values["speed_max"]} m/s, accel {values["accel_max"]} m/s^2')

    def _holdable(self, values):
        """While moving, new length limits must still contain the last setpoint: a hold
        there (the watchdog's) would break them otherwise."""
        if not self._moving:
            return
        limits = params.limits_from(values)
        for cable, length in enumerate(self._last_sent, start=1):
            if not limits.length_min <= length <= limits.length_max:
                raise params.ParameterError(
                    f'cable_{cable} is at {length:.6f} m, outside length_min/length_max '
                    f'[{limits.length_min}, {limits.length_max}] while moving: a hold there '
                    f'would break them')

    def effective_config(self, values):
        """What a bag needs to recompute every setpoint: parameters plus resolved geometry."""
        return {'node': self.get_fully_qualified_name(), 'parameters': values,
                'geometry': self._geometry.as_dict()}

    def _refuse(self, kind, reason):
        self.counts[kind] += 1
        self.last_refusal = reason
        self.get_logger().warning(f'phase refused ({kind}): {reason}', throttle_duration_sec=1.0)

    def _on_phase(self, msg):
        self.counts['phases'] += 1
        try:
            alpha, alpha_dot, alpha_ddot = phase_of(msg)
        except ValueError as error:
            return self._refuse('shape', str(error))
        if not (math.isfinite(alpha) and math.isfinite(alpha_dot) and math.isfinite(alpha_ddot)):
            return self._refuse('non_finite', f'phase ({alpha}, {alpha_dot}, {alpha_ddot})')
        stamp = stamp_ns(msg.header.stamp)
        if self._last_stamp is not None and stamp < self._last_stamp:
            return self._refuse('stale_stamp', f'stamp {stamp} ns older than the last, '
                                f'{self._last_stamp} ns')
        self._last_stamp = stamp
        try:
            l1, l2, v1, v2, a1, a2 = self._model.sample(alpha, alpha_dot, alpha_ddot)
        except ZeroDivisionError:   # an attachment on its anchor: no cable direction
            return self._refuse('limit', f'a cable has zero length at phase {alpha}')
        within = self._limits.within
        if not (within(l1, v1, a1) and within(l2, v2, a2)):
            return self._refuse('limit', self._limits.violation(1, l1, v1, a1)
                                or self._limits.violation(2, l2, v2, a2))
        self._publish(msg.header.stamp, (l1, l2), (v1, v2), (a1, a2))
        self.counts['setpoints'] += 1
        self._last_phase = alpha
        self._moving = alpha_dot != 0.0 or alpha_ddot != 0.0
        self._last_valid_time = self.get_clock().now().nanoseconds
        if self.stale:
            self.stale = False
            self.get_logger().info('phase input is back')

    def _publish(self, stamp, lengths, speeds, accels):
        # Winch topics first: they are what a driver waits for.
        for i, pub in enumerate(self.winch_publishers):
            pub.publish(trajectory_msg(stamp, [CABLE_JOINTS[i]], [lengths[i]], [speeds[i]],
                                       [accels[i]]))
        self._both_pub.publish(trajectory_msg(stamp, list(CABLE_JOINTS), list(lengths),
                                              list(speeds), list(accels)))
        self._last_sent = lengths

    def _check_input(self):
        if not self._moving or self._last_valid_time is None:
            return
        now = self.get_clock().now()
        if now.nanoseconds - self._last_valid_time <= self._timeout_ns:
            return
        # The platform was moving and its input went quiet: stop the winches where they are.
        self._publish(now.to_msg(), self._last_sent, (0.0, 0.0), (0.0, 0.0))
        self.counts['holds'] += 1
        self._moving = False
        self.stale = True
        self.get_logger().warning(
            f'no valid phase for {self.parameters.values["input_timeout"]} s while moving: '
            f'holding at {self._last_sent[0]:.6f}, {self._last_sent[1]:.6f} m')

    def report(self):
        refused = sum(self.counts[k] for k in REFUSALS)
        # The level says what happens now: refusals in the last RECENT_WINDOW s, not ever.
        recent = self.recent('refused', refused)
        values = {'phase_rate_hz': self.rate('phases', self.counts['phases']),
                  'setpoint_rate_hz': self.rate('setpoints', self.counts['setpoints']),
                  **self.counts, 'refused': refused, f'refused_last_{RECENT_WINDOW:g}s': recent,
                  'input': 'stale' if self.stale else 'ok', 'last_refusal': self.last_refusal}
        if self._last_phase is not None:
            singular = np.linalg.svd(self._model.jacobian(self._last_phase), compute_uv=False)
            values.update(phase=self._last_phase, jacobian_sigma_min=float(singular[-1]),
                          jacobian_condition=float(singular[0] / singular[-1]))
        level = DiagnosticStatus.WARN if self.stale or recent else DiagnosticStatus.OK
        message = ('input stale: holding' if self.stale else
                   f'{recent} phases refused in the last {RECENT_WINDOW:g} s' if recent else
                   'ok')
        self.publish_diagnostics('setpoints', level, message, values)


def main(args=None):
    return main_for(IkNode, args)
