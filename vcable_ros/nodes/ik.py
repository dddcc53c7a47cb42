"""ik_node: ellipse phase in, winch setpoints out: a stream a winch can follow from any state.

The stream logic (approach, tracking, stop, hold, rejoin) is vcable_ros.stream's
SetpointStream; this node adapts messages, the winch states, a timer at the
stream period and the resume service to it.
"""

import json
import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from .. import params
from ..contract import (
    CABLE_SETPOINTS,
    CONFIG,
    PHASE,
    READY,
    RESUME,
    STATES,
    WINCH_SETPOINTS,
    resolve,
)
from ..dynamics import TensionModel
from ..kinematics import CableModel
from ..stream import Refusal, SetpointStream, State, serve_model
from .common import LATCHED_QOS, STREAM_QOS, SchemaParameters, VcableNode, main_for
from .health import RECENT_WINDOW
from .wire import (
    CABLE_SETPOINTS_LAYOUT,
    WINCH_SETPOINT_LAYOUTS,
    WINCH_STATE_LAYOUTS,
    phase_from_bytes,
    subscribe_raw,
    time_parts,
)

# Every reason a phase is not served.  shape, non_finite, stamp_age and stale_stamp concern
# the message alone and are dropped (the watchdog covers input that stops); limit, tension
# (tension_check refuse: no taut pair of cable tensions) and discontinuous mean the
# trajectory itself cannot be served: the node stops and holds.
REFUSALS = ('shape', 'non_finite', 'stamp_age', 'stale_stamp', 'limit', 'tension',
            'discontinuous')


class IkNode(VcableNode):
    NODE_NAME = 'ik_node'

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.winch_publishers = [self.create_publisher(JointTrajectory, topic, STREAM_QOS)
                                 for topic in WINCH_SETPOINTS]
        self._both_pub = self.create_publisher(JointTrajectory, CABLE_SETPOINTS, STREAM_QOS)
        self._config_pub = self.create_publisher(String, CONFIG, LATCHED_QOS)
        self._ready_pub = self.create_publisher(Bool, READY, LATCHED_QOS)
        # phases: received; setpoints: points sent; held: valid phases not served (stopping,
        # held, or waiting for the winch states a driver publishes); holds: stops begun;
        # tension_infeasible: phases with no taut pair of tensions (warn or refuse).
        self.counts = dict.fromkeys(('phases', 'setpoints', 'held', 'holds',
                                     'tension_infeasible', *REFUSALS), 0)
        self.last_refusal = ''
        self.tension_margin = None     # of the last phase checked (N m/rad)
        self._slack = False            # the last phase checked had no taut pair
        self._last_phase = None        # α of the last served phase
        self._measured = [None, None]
        self._timer = None
        self.stream = None
        self._shown = (None, None)     # (state, ready) last logged and published
        self.parameters = SchemaParameters(self, self.NODE_NAME, self._configure,
                                           check=self._holdable)
        # Phases and states arrive as CDR bytes (nodes.wire).
        subscribe_raw(self, JointTrajectory, PHASE, self._on_phase)
        for i, topic in enumerate(STATES, start=1):
            subscribe_raw(self, JointState, topic, lambda data, i=i: self._on_state(i, data))
        self.create_service(Trigger, RESUME, self._on_resume)
        self._show()

    @property
    def stale(self):
        return self.stream.stale

    def _configure(self, values):
        """(Re)build the model, limits and stream settings from checked parameter values."""
        self._geometry = params.geometry_from(values)
        self._model = CableModel(self._geometry)
        self._limits = params.limits_from(values)
        self._tensions = TensionModel(self._geometry, params.dynamics_from(values))
        self._tension_check = values['tension_check']
        settings = dict(lookahead=values['lookahead'], max_age=values['max_phase_age'],
                        timeout=values['input_timeout'], period=1.0 / values['rate_hz'],
                        rejoin=values['rejoin'])
        if self.stream is None:
            self.stream = SetpointStream(self._serve, self._limits, **settings)
        else:
            self.stream.configure(self._limits, **settings)
        if self._timer is not None:
            self.destroy_timer(self._timer)
        # One tick per stream period: the watchdog and the points of a stop.
        self._timer = self.create_timer(1.0 / values['rate_hz'], self._tick)
        self._config_pub.publish(String(data=json.dumps(self.effective_config(values))))
        self.get_logger().info(
            f'{values["preset"]} geometry, {values["orientation"]} orientation; limits '
            f'length [{values["length_min"]}, {values["length_max"]}] m, speed '
            f'{values["speed_max"]} m/s, accel {values["accel_max"]} m/s^2; lookahead '
            f'{values["lookahead"]} s, rejoin {values["rejoin"]}; tension_check '
            f'{values["tension_check"]}')

    def _serve(self, alpha, alpha_dot, alpha_ddot, due_ns):
        """The point of a phase at its due time (SetpointStream's `serve`); the tension
        check on that phase: refuse raises Refusal('tension') (the stream stops and holds,
        as for a limit), warn logs and counts, off does nothing."""
        point = serve_model(self._model, self._limits, alpha, alpha_dot, alpha_ddot, due_ns)
        if self._tension_check == 'off':
            return point
        tensions = self._tensions.sample(alpha, alpha_dot, alpha_ddot)
        self.tension_margin = tensions.margin
        slack, self._slack = self._slack, not tensions.feasible
        if tensions.feasible:
            return point
        self.counts['tension_infeasible'] += 1
        reason = f'{tensions.violation()} at phase {alpha:.6f}'
        if self._tension_check == 'refuse':
            raise Refusal('tension', reason)
        # Once per slack stretch: rclpy inspects the caller's frame on every logger call,
        # throttled or not (measured 2.3 ms a call, against 9.5 us for the tension sample).
        if not slack:
            self.get_logger().warning(f'tension_check warn: {reason}; serving on')
        return point

    def _holdable(self, values):
        """New limits must let the node stop from its last setpoint within them."""
        why = self.stream.admits(params.limits_from(values))
        if why is not None:
            raise params.ParameterError(f'{why}: a stop from there would break the new limits')

    def effective_config(self, values):
        """What a bag needs to recompute every setpoint: parameters plus resolved geometry."""
        return {'node': self.get_fully_qualified_name(), 'parameters': values,
                'geometry': self._geometry.as_dict()}

    def _refuse(self, kind, reason):
        self.counts[kind] += 1
        self.last_refusal = reason
        self.warn_throttled(kind, f'phase refused ({kind}): {reason}')

    def _on_phase(self, data):
        self.counts['phases'] += 1
        now = self.get_clock().now().nanoseconds
        try:
            try:
                stamp_sec, stamp_nanosec, alpha, alpha_dot, alpha_ddot = phase_from_bytes(data)
            except ValueError as error:
                raise Refusal('shape', str(error)) from None
            if not (math.isfinite(alpha) and math.isfinite(alpha_dot)
                    and math.isfinite(alpha_ddot)):
                raise Refusal('non_finite', f'phase ({alpha}, {alpha_dot}, {alpha_ddot})')
            if self.stream.state is State.WAITING and not self.stream.recent:
                namespace = self.get_namespace()
                self.stream.expect_measured = any(
                    self.count_publishers(resolve(topic, namespace)) for topic in STATES)
            points = self.stream.phase(now, stamp_sec * 1_000_000_000 + stamp_nanosec, alpha,
                                       alpha_dot, alpha_ddot)
        except Refusal as refusal:
            self._refuse(refusal.kind, refusal.reason)
        else:
            if points:
                self._last_phase = alpha
            else:
                self.counts['held'] += 1
            self._publish(points)
        self._show()

    def _on_state(self, winch, data):
        fields = WINCH_STATE_LAYOUTS[winch - 1].unpack(data)
        positions = (fields[2] if fields is not None else
                     deserialize_message(data, JointState).position)
        if len(positions) == 1 and math.isfinite(positions[0]):
            self._measured[winch - 1] = positions[0]
            if None not in self._measured:
                self.stream.measured(self._measured)

    def _tick(self):
        self._publish(self.stream.tick(self.get_clock().now().nanoseconds))
        self._show()

    def _on_resume(self, request, response):
        response.success, response.message = self.stream.resume()
        self.get_logger().info(f'resume: {response.message}')
        return response

    def _publish(self, points):
        """Each point as a setpoint: header.stamp = the time its sample belongs to,
        time_from_start = lookahead, so it is due at stamp + lookahead."""
        lookahead = self.stream.lookahead_ns
        from_start = time_parts(lookahead)
        for point in points:
            stamp = time_parts(point.due_ns - lookahead)
            # Winch topics first: they are what a driver waits for.
            for i, pub in enumerate(self.winch_publishers):
                pub.publish(WINCH_SETPOINT_LAYOUTS[i].pack(*stamp, (point.lengths[i],),
                                                           (point.speeds[i],), (point.accels[i],),
                                                           *from_start))
            self._both_pub.publish(CABLE_SETPOINTS_LAYOUT.pack(*stamp, point.lengths,
                                                               point.speeds, point.accels,
                                                               *from_start))
            self.counts['setpoints'] += 1

    def _show(self):
        """Log each change of state; publish ik_ready when it changes."""
        state, ready = self.stream.state, self.stream.ready
        if (state, ready) == self._shown:
            return
        previous = self._shown[0]
        self._shown = (state, ready)
        self.counts['holds'] = self.stream.holds
        self._ready_pub.publish(Bool(data=ready))
        if previous is None:
            return
        log = self.get_logger()
        last = self.stream.recent[-1].lengths if self.stream.recent else None
        if state is State.STOPPING:
            cause = (f'no valid phase for {self.parameters.values["input_timeout"]} s'
                     if self.stream.stale else f'refused: {self.last_refusal}')
            log.warning(f'stopping ({cause}) from {last[0]:.6f}, {last[1]:.6f} m')
        elif state is State.HELD:
            log.warning(f'held at {last[0]:.6f}, {last[1]:.6f} m' +
                        (', call resume to rejoin' if self.stream.rejoin == 'manual' else ''))
        else:
            log.info(f'{state.value}' + (' (ready)' if ready else ''))

    def report(self):
        refused = sum(self.counts[k] for k in REFUSALS)
        # The level says what happens now: refusals (and, under warn, slack phases) in the
        # last RECENT_WINDOW s, not ever.
        recent = self.recent('refused', refused)
        slack = self.recent('tension_infeasible', self.counts['tension_infeasible'])
        state = self.stream.state
        values = {'phase_rate_hz': self.rate('phases', self.counts['phases']),
                  'setpoint_rate_hz': self.rate('setpoints', self.counts['setpoints']),
                  **self.counts, 'refused': refused, f'refused_last_{RECENT_WINDOW:g}s': recent,
                  'state': state.value, 'input': 'stale' if self.stale else 'ok',
                  'last_refusal': self.last_refusal, 'tension_check': self._tension_check}
        if self.tension_margin is not None:
            values['tension_margin'] = self.tension_margin
        if self._last_phase is not None:
            singular = np.linalg.svd(self._model.jacobian(self._last_phase), compute_uv=False)
            values.update(phase=self._last_phase, jacobian_sigma_min=float(singular[-1]),
                          jacobian_condition=float(singular[0] / singular[-1]))
        holding = state in (State.STOPPING, State.HELD)
        level = (DiagnosticStatus.WARN if holding or self.stale or recent or slack
                 else DiagnosticStatus.OK)
        message = ('input stale: holding' if self.stale else f'{state.value}' if holding else
                   f'{recent} phases refused in the last {RECENT_WINDOW:g} s' if recent else
                   f'{slack} phases without taut cable tensions in the last '
                   f'{RECENT_WINDOW:g} s' if slack else 'ok')
        self.publish_diagnostics('setpoints', level, message, values)


def main(args=None):
    return main_for(IkNode, args)
