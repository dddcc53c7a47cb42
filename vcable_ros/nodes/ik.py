"""ik_node: ellipse phase in, winch setpoints out: every point a pose, from where the winches are.

The stream logic (a commanded phase that approaches, tracks, stops and rejoins the
trajectory within the bounds along the curve) is vcable_ros.stream's SetpointStream;
this node adapts messages, the measured winch lengths, a timer at the stream period,
the resume service and the managed-node transitions to it (docs/lifecycle.md):
configure checks the parameters and builds the model, activate checks the measured
lengths and starts a stream from where the cables are, deactivate (and shutdown, and
the end of the process) stops along the curve to rest.
"""

import json
import math
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from .. import params
from ..contract import (
    CABLE_JOINTS,
    CABLE_SETPOINTS,
    CONFIG,
    JOINT_STATES,
    PHASE,
    READY,
    RESUME,
    STATES,
    WINCH_SETPOINTS,
)
from ..curve_bounds import GRID, TWO_PI
from ..dynamics import TensionModel
from ..kinematics import CableModel
from ..stream import (
    Cause,
    Refusal,
    SetpointStream,
    State,
    model_derivatives,
    point_within,
    start_pose,
)
from .common import (
    LATCHED_QOS,
    STATE_QOS,
    STREAM_QOS,
    ManagedVcableNode,
    Refused,
    SchemaParameters,
    main_for,
)
from .health import RECENT_WINDOW
from .wire import (
    CABLE_SETPOINTS_LAYOUT,
    WINCH_SETPOINT_LAYOUTS,
    WINCH_STATE_LAYOUTS,
    phase_from_bytes,
    subscribe_raw,
    time_parts,
)

# A measured length older than this (s) is stale: a driver that stopped publishing,
# reported in /diagnostics and refused by activate.  Drivers publish at 50-1000 Hz.
STATE_STALE_AFTER = 1.0

# Every reason a phase is not served.  shape, non_finite, phase_range (|α| beyond
# stream.PHASE_MAX), stamp_age and stale_stamp concern the message alone and are dropped
# (the watchdog covers input that stops); limit, tension (tension_check refuse: no taut
# pair of cable tensions), jump (beyond catchup_max), no_pose (measured lengths off every
# pose) and discontinuous (a point the guard caught) are faults: the node stops along
# the curve and holds until resume (fault_rejoin).
REFUSALS = ('shape', 'non_finite', 'phase_range', 'stamp_age', 'stale_stamp', 'limit',
            'tension', 'jump', 'no_pose', 'discontinuous')
# The phases configure checks the length limits at: the stream's bounds grid.
CYCLE = np.arange(GRID) * (TWO_PI / GRID)


def _resume_failed(error, request, response):
    """The answer of a resume call whose callback raised: not resumed."""
    response.success, response.message = False, f'internal error: {error!r}'
    return response


def unworkable(model, limits):
    """Why no phase could ever be served with this model and these limits, or None: the
    cables must be able to move, and some pose must have both lengths within the limits."""
    if limits.speed_max <= 0.0 or limits.accel_max <= 0.0:
        return (f'speed_max {limits.speed_max} m/s and accel_max {limits.accel_max} m/s^2 '
                f'must be above 0: no cable could move')
    with np.errstate(all='ignore'):     # a cable of zero length at a phase: NaN there
        lengths, _, _ = model.batch(CYCLE, 1.0, 0.0)
    inside = (limits.length_min <= lengths) & (lengths <= limits.length_max)
    if inside.all(axis=1).any():
        return None
    low, high = np.nanmin(lengths, axis=0), np.nanmax(lengths, axis=0)
    return (f'no pose has both cable lengths within [{limits.length_min}, '
            f'{limits.length_max}] m (over a cycle cable_1 runs {low[0]:.4f}..{high[0]:.4f} m, '
            f'cable_2 {low[1]:.4f}..{high[1]:.4f} m)')


class IkNode(ManagedVcableNode):
    NODE_NAME = 'ik_node'

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        # Lifecycle publishers: outside active they drop every message, a net behind
        # `active` (docs/lifecycle.md).
        self.winch_publishers = [self.create_lifecycle_publisher(JointTrajectory, topic,
                                                                 STREAM_QOS)
                                 for topic in WINCH_SETPOINTS]
        self._both_pub = self.create_lifecycle_publisher(JointTrajectory, CABLE_SETPOINTS,
                                                         STREAM_QOS)
        self._config_pub = self.create_publisher(String, CONFIG, LATCHED_QOS)
        self._ready_pub = self.create_publisher(Bool, READY, LATCHED_QOS)
        # phases: received; inactive: of those, received while not active (not served);
        # setpoints: points sent; held: valid phases not served (stopping, held, or waiting
        # for measured lengths); holds: stops begun; tension_infeasible: phases with no
        # taut pair of tensions (warn or refuse).
        self.counts = dict.fromkeys(('phases', 'inactive', 'setpoints', 'held', 'holds',
                                     'tension_infeasible', *REFUSALS), 0)
        self.last_refusal = ''
        self.tension_margin = None     # of the last phase checked (N m/rad)
        self._slack = False            # the last phase checked had no taut pair
        self._last_phase = None        # α of the last served phase
        self._measured = [None, None]
        self._measured_at = [None, None]   # time.monotonic() of each winch's last length
        self.incompatible_qos = {}     # state topic: the policy a driver offers that we can't
        self.misnamed = {}             # winch: (states without its joint, the last's names)
        self._timer = None
        self.stream = None             # from configure to release
        self._settings = None          # the stream's, from the parameters
        self._past_holds = 0           # stops begun by the streams before this one
        self._geometry = self._model = None
        self._shown = (None, None, True)   # (state, ready, not blocked) last shown
        # Declared now, checked and applied in configure (load).
        self.parameters = SchemaParameters(self, self.NODE_NAME, self._configure,
                                           check=self._admissible, load=False)
        # Phases and states arrive as CDR bytes (nodes.wire).  Every callback is guarded
        # (VcableNode.guarded): an exception in one is a fault, never the node's end.
        subscribe_raw(self, JointTrajectory, PHASE, self.guarded(self._on_phase))
        for i, topic in enumerate(STATES):
            subscribe_raw(self, JointState, topic, self.guarded(
                lambda data, i=i: self._on_state(data, WINCH_STATE_LAYOUTS[i], i),
                f'_on_state ({topic})'), qos=STATE_QOS, event_callbacks=self._qos_events(topic))
        subscribe_raw(self, JointState, JOINT_STATES,
                      self.guarded(lambda data: self._on_state(data),
                                   f'_on_state ({JOINT_STATES})'),
                      qos=STATE_QOS, event_callbacks=self._qos_events(JOINT_STATES))
        self.create_service(Trigger, RESUME, self.guarded(self._on_resume,
                                                          answer=_resume_failed))
        self._show()

    def _qos_events(self, topic):
        def incompatible(event):
            self.incompatible_qos[topic] = str(event.last_policy_kind)
            self.get_logger().error(f'{topic}: a publisher offers an incompatible QoS '
                                    f'({event.last_policy_kind}): its lengths are not received')
        return SubscriptionEventCallbacks(
            incompatible_qos=self.guarded(incompatible, f'incompatible QoS ({topic})'))

    def on_internal_error(self):
        """A bug a guarded callback met: a fault, as a refused phase is: the stream stops
        along the curve from its last point, or is held at rest (fault_rejoin), and
        /diagnostics reports ERROR with the exception."""
        self.last_refusal = f'internal error in {self.last_internal_error}'
        if self.stream is not None:
            self.stream.fault()
        self._show()

    @property
    def stale(self):
        return self.stream.stale

    # -- the managed-node transitions (ManagedVcableNode's hooks) -------------------------

    def configure(self):
        """The parameters checked as a whole, the model and the stream built, vcable_config
        published; a geometry or limits that cannot work refused with the reason."""
        try:
            self.parameters.load()
        except params.ParameterError as error:
            raise Refused(error) from None

    def activate(self):
        """A fresh stream from where the cables are (the operator's go: a hold before needs
        no resume): their measured lengths, refused (at ERROR: the winches need an
        operator) when stale, no pose, or a pose outside the length limits; else the last
        point sent, or, with none and require_measured off, the model's first point.  With
        require_measured and no lengths yet, the stream waits for them (and its first
        point checks them)."""
        lengths = None if None in self._measured else tuple(self._measured)
        if lengths is not None:
            why = self._unstartable(lengths)
            if why is not None:
                raise Refused(why, DiagnosticStatus.ERROR)
        elif self.stream.recent:
            lengths = self.stream.recent[-1].lengths
        self._new_stream()
        if lengths is not None:
            self.stream.measured(lengths)
        self._show()

    def _unstartable(self, lengths):
        """Why a stream cannot start from these measured lengths, or None: each must be
        fresh, they must be one pose, and that pose (the first point, at rest) within the
        length limits."""
        now = time.monotonic()
        stale = [f'{CABLE_JOINTS[i]} length {now - at:.1f} s old' for i, at in
                 enumerate(self._measured_at) if now - at > STATE_STALE_AFTER]
        if stale:
            return (f'measured lengths stale ({", ".join(stale)}; older than '
                    f'{STATE_STALE_AFTER:g} s is stale): a winch driver stopped publishing')
        try:
            start_pose(self._model, self._limits, lengths, self._settings['pose_tolerance'])
        except Refusal as refusal:
            return refusal.reason
        return None

    def deactivate(self):
        """A stop along the curve to rest, one point per stream period streamed from here
        (paced: the executor waits on the transition), returning once the last point is
        due (the cables at rest), then nothing is sent.  Takes over a stop already under
        way (rest() in ErrorProcessing runs it again)."""
        stream = self.stream
        if stream is None:      # rest() after a release that failed: nothing left to stop
            return
        stream.stop(self.get_clock().now().nanoseconds)
        self._show()       # ik_ready false (the stream no longer tracks), the stop begun
        limits = self._limits
        # The last point is due a lookahead after the stop began and at most the longest
        # stop, speed_max/accel_max, later: that twice over, and a second to spare.
        for now_ns in self.paced(stream.period_ns * 1e-9, stream.lookahead_ns * 1e-9
                                 + 2.0 * limits.speed_max / limits.accel_max + 1.0):
            if stream.state is State.STOPPING:
                self._publish(stream.tick(now_ns), now_ns)
            if stream.state is not State.STOPPING and (
                    not stream.recent or now_ns >= stream.recent[-1].due_ns):
                break
        self._show()

    def release(self):
        """cleanup, shutdown, ErrorProcessing (and a refused configure): the stream, its
        timer and the model dropped; the parameters unloaded, for the next configure."""
        if self._timer is not None:
            self.destroy_timer(self._timer)
            self._timer = None
        if self.stream is not None:
            self._past_holds += self.stream.holds
        self.stream = self._settings = None
        self._geometry = self._model = None
        self._last_phase = self.tension_margin = None
        self.parameters.unload()
        self._show()

    def _new_stream(self):
        if self.stream is not None:
            self._past_holds += self.stream.holds
        self.stream = SetpointStream(self._point, self._model, self._limits, **self._settings)

    # -- parameters --------------------------------------------------------------------

    def _configure(self, values):
        """(Re)build the model, limits and stream settings from checked parameter values
        (configure's load, and every accepted change)."""
        geometry = params.geometry_from(values)
        model = self._model if geometry == self._geometry else CableModel(geometry)
        limits = params.limits_from(values)
        # A change was judged by _admissible already; configure's load is judged here.
        why = unworkable(model, limits)
        if why is not None:
            raise params.ParameterError(why)
        # The same geometry keeps its model (and the stream its phase).
        self._geometry, self._model, self._limits = geometry, model, limits
        self._tensions = TensionModel(self._geometry, params.dynamics_from(values))
        self._tension_check = values['tension_check']
        self._settings = params.stream_settings(values)
        if self.stream is None:
            self._new_stream()
            if None not in self._measured:
                self.stream.measured(self._measured)
        else:
            self.stream.configure(self._model, self._limits, **self._settings)
        if self._timer is not None:
            self.destroy_timer(self._timer)
        # One tick per stream period: the watchdog and the points of a stop.
        self._timer = self.create_timer(1.0 / values['rate_hz'], self.guarded(self._tick))
        self._config_pub.publish(String(data=json.dumps(self.effective_config(values))))
        self.get_logger().info(
            f'{values["preset"]} geometry, {values["orientation"]} orientation; limits '
            f'length [{values["length_min"]}, {values["length_max"]}] m, speed '
            f'{values["speed_max"]} m/s, accel {values["accel_max"]} m/s^2; lookahead '
            f'{values["lookahead"]} s; catchup_max {values["catchup_max"]:.4g} rad; rejoin '
            f'after a fault {values["fault_rejoin"]}, after a stall {values["stall_rejoin"]}; '
            f'tension_check {values["tension_check"]}')

    def _point(self, alpha, alpha_dot, alpha_ddot, due_ns):
        """The point of a phase at its due time (SetpointStream's `serve`); the tension
        check on that phase from the same model evaluation: refuse raises
        Refusal('tension') (a fault, as a limit), warn logs and counts, off does nothing."""
        derivatives = model_derivatives(self._model, alpha)
        point = point_within(self._limits, derivatives, due_ns, alpha_dot, alpha_ddot)
        if self._tension_check == 'off':
            return point
        tensions = self._tensions.sample(alpha, alpha_dot, alpha_ddot, derivatives)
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

    def _admissible(self, values):
        """A change must keep every point a pose and a stop possible: the geometry and the
        lookahead change only at rest, new limits must let the stream stop within them."""
        changed = [name for name in params.AT_REST
                   if values[name] != self.parameters.values[name]]
        if changed and self.stream.moving:
            raise params.ParameterError(
                f'{", ".join(changed)} change only at rest (state {self.stream.state.value}): '
                f'each moves every pose or due time; stop the motion first')
        model, limits = self._model, params.limits_from(values)
        if set(changed) & set(params.GEOMETRY):
            model = CableModel(params.geometry_from(values))
            why = self.stream.admits_model(model, values['pose_tolerance'])
            if why is not None:
                raise params.ParameterError(why)
        why = unworkable(model, limits)
        if why is not None:
            raise params.ParameterError(why)
        why = self.stream.admits(limits)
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
        if not self.active:     # counted, not served
            self.counts['inactive'] += 1
            return
        now = self.get_clock().now().nanoseconds
        try:
            try:
                stamp_sec, stamp_nanosec, alpha, alpha_dot, alpha_ddot = phase_from_bytes(data)
            except ValueError as error:
                raise Refusal('shape', str(error)) from None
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

    def _on_state(self, data, layout=None, winch=None):
        """A measured length, picked by its joint name: winch_i/state must carry cable_i (a
        state without it is ignored and reported: crossed topics would start the stream
        from the mirror pose), joint_states cable_1 and cable_2 among whatever joints the
        broadcaster holds."""
        fields = layout.unpack(data) if layout is not None else None
        if fields is not None:      # the layout is cable_i's: its name matched
            found = {winch: fields[2][0]}
        else:
            msg = deserialize_message(data, JointState)
            names = list(msg.name)
            joints = (enumerate(CABLE_JOINTS) if winch is None
                      else [(winch, CABLE_JOINTS[winch])])
            found = {i: msg.position[names.index(joint)] for i, joint in joints
                     if joint in names and names.index(joint) < len(msg.position)}
            if winch is not None and CABLE_JOINTS[winch] not in names:
                self._misnamed(winch, names)
        now = time.monotonic()
        for i, length in found.items():
            if math.isfinite(length):
                self._measured[i], self._measured_at[i] = length, now
        if None not in self._measured and self.stream is not None:
            self.stream.measured(self._measured)

    def _misnamed(self, winch, names):
        count, _ = self.misnamed.get(winch, (0, None))
        self.misnamed[winch] = (count + 1, names)
        self.warn_throttled(f'misnamed {winch}', f'{STATES[winch]}: a state of joints {names},'
                            f' not {CABLE_JOINTS[winch]}: ignored')

    def _tick(self):
        now = self.get_clock().now().nanoseconds
        self._publish(self.stream.tick(now), now)
        self._show()

    def _on_resume(self, request, response):
        if self.active:
            response.success, response.message = self.stream.resume()
        else:       # activate starts a fresh stream: nothing to resume before it
            response.success = False
            response.message = f'{self.lifecycle_state}: activate the node to start'
        self.get_logger().info(f'resume: {response.message}')
        return response

    def _publish(self, points, sent_ns=None):
        """Each point as a setpoint due at header.stamp + time_from_start: a phase's with
        the stamp of its sample and time_from_start = lookahead; a stop point's (a tick's,
        `sent_ns`) with the node-clock time it is sent and the rest of the way to its due
        time, one stream period after the point before it."""
        lookahead = self.stream.lookahead_ns
        for point in points:
            sent = point.due_ns - lookahead if sent_ns is None else sent_ns
            stamp, from_start = time_parts(sent), time_parts(point.due_ns - sent)
            # Winch topics first: they are what a driver waits for.
            for i, pub in enumerate(self.winch_publishers):
                pub.publish(WINCH_SETPOINT_LAYOUTS[i].pack(*stamp, (point.lengths[i],),
                                                           (point.speeds[i],), (point.accels[i],),
                                                           *from_start))
            self._both_pub.publish(CABLE_SETPOINTS_LAYOUT.pack(*stamp, point.lengths,
                                                               point.speeds, point.accels,
                                                               *from_start))
            self.counts['setpoints'] += 1

    def _blocked_text(self, blocked):
        limits = self.stream.limits
        return (f'approach blocked at phase {blocked[0]:.6f} rad: the curve to the '
                f'trajectory at {blocked[1]:.6f} rad leaves the length limits '
                f'[{limits.length_min}, {limits.length_max}] m; waiting at rest for a '
                f'phase it can reach')

    def _needs_resume(self):
        stream = self.stream
        return (self.active and stream.state is State.HELD
                and stream.rejoin[stream.cause] == 'manual')

    def _show(self):
        """Log each change of state; publish ik_ready (only ever true while active) when it
        changes."""
        state = None if self.stream is None else self.stream.state
        ready = self.active and self.stream.ready
        blocked = None if self.stream is None else self.stream.blocked
        if (state, ready, blocked is None) == self._shown:
            return
        previous = self._shown[0]
        self._shown = (state, ready, blocked is None)
        self._ready_pub.publish(Bool(data=ready))
        if state is None:
            return
        self.counts['holds'] = self._past_holds + self.stream.holds
        if previous is None:
            return
        log = self.get_logger()
        last = self.stream.recent[-1].lengths if self.stream.recent else None
        where = f' from {last[0]:.6f}, {last[1]:.6f} m' if last else ''
        if blocked is not None:
            log.warning(self._blocked_text(blocked))
        elif state is State.STOPPING:
            cause = {Cause.STALL: f'no valid phase for {self.parameters.values["input_timeout"]}'
                                  f' s', Cause.REQUEST: 'on request',
                     Cause.FAULT: f'refused: {self.last_refusal}'}[self.stream.cause]
            log.warning(f'stopping along the curve ({cause}){where}')
        elif state is State.HELD:
            message = f'held{where.replace(" from", " at")} ({self.stream.cause.value})'
            # Not `active`: that stays true until deactivate has ended (ManagedVcableNode).
            if self.lifecycle_state != 'active':
                log.info(f'{message}: inactive, sending nothing until activate')
            elif self._needs_resume():
                log.error(f'{message}: call {self.resolve_service_name(RESUME)} to rejoin')
            else:
                log.warning(f'{message}: rejoins at the next valid phase')
        else:
            log.info(f'{state.value}' + (' (ready)' if ready else ''))

    def _state_health(self):
        """(problems, values) of the measured lengths: stale drivers, incompatible QoS,
        winch states of another joint (in the last RECENT_WINDOW s)."""
        now = time.monotonic()
        values, problems = {}, []
        for i, at in enumerate(self._measured_at):
            name = f'{CABLE_JOINTS[i]}_measured_age_s'
            if at is None:
                continue
            values[name] = now - at
            if now - at > STATE_STALE_AFTER:
                problems.append(f'{CABLE_JOINTS[i]} length stale ({now - at:.1f} s old)')
        for topic, policy in self.incompatible_qos.items():
            problems.append(f'{topic}: incompatible QoS ({policy})')
        for winch, (count, names) in self.misnamed.items():
            values[f'{STATES[winch]}_misnamed'] = count
            recent = self.recent(f'misnamed {winch}', count)
            if recent:
                problems.append(f'{STATES[winch]}: {recent} states of joints {names}, not '
                                f'{CABLE_JOINTS[winch]}, in the last {RECENT_WINDOW:g} s: '
                                f'ignored')
        return problems, values

    def report(self):
        refused = sum(self.counts[k] for k in REFUSALS)
        # The level says what happens now: refusals (and, under warn, slack phases) in the
        # last RECENT_WINDOW s, not ever.
        recent = self.recent('refused', refused)
        slack = self.recent('tension_infeasible', self.counts['tension_infeasible'])
        bugs = self.recent('internal_errors', self.internal_errors)
        stream = self.stream
        state = stream.state
        problems, state_values = self._state_health()
        values = {'phase_rate_hz': self.rate('phases', self.counts['phases']),
                  'setpoint_rate_hz': self.rate('setpoints', self.counts['setpoints']),
                  **self.counts, 'refused': refused, f'refused_last_{RECENT_WINDOW:g}s': recent,
                  # What trajectory_node reads: the stream's, or why none is served.
                  'state': state.value if self.active else self.lifecycle_state,
                  'input': 'stale' if self.stale else 'ok',
                  'last_refusal': self.last_refusal, 'tension_check': self._tension_check,
                  'internal_errors': self.internal_errors, **state_values}
        if self.internal_errors:
            values['last_internal_error'] = self.last_internal_error
        if stream.cause is not None:
            values['stop_cause'] = stream.cause.value
        if stream.first_pose is not None:
            values['start_phase'], values['start_pose_residual_m'] = stream.first_pose
        if self.tension_margin is not None:
            values['tension_margin'] = self.tension_margin
        if self._last_phase is not None:
            singular = np.linalg.svd(self._model.jacobian(self._last_phase), compute_uv=False)
            values.update(phase=self._last_phase, jacobian_sigma_min=float(singular[-1]),
                          jacobian_condition=float(singular[0] / singular[-1]))
        waiting = stream.waits_for_measured and self.counts['held'] > 0
        if bugs:
            # A bug met in the last RECENT_WINDOW s (a fault: the stream stopped for it).
            level = DiagnosticStatus.ERROR
            message = (f'{bugs} unexpected exception(s) in the last {RECENT_WINDOW:g} s, the '
                       f'last in {self.last_internal_error}' +
                       ('; held, call resume' if self._needs_resume() else ''))
        elif not self.active:
            level = DiagnosticStatus.OK
            message = f'{self.lifecycle_state}: phases counted, not served; activate to start'
        elif self._needs_resume():
            level = DiagnosticStatus.ERROR
            message = f'held ({stream.cause.value}): {self.last_refusal or "stopped"}; call resume'
        elif state in (State.STOPPING, State.HELD) or self.stale:
            level = DiagnosticStatus.WARN
            message = ('input stale: stopped, rejoins when phases return' if self.stale
                       else f'{state.value} ({stream.cause.value})')
        elif problems or waiting or recent or slack or stream.blocked:
            level = DiagnosticStatus.WARN
            message = ('; '.join(problems) if problems else
                       self._blocked_text(stream.blocked) if stream.blocked else
                       'waiting for measured winch lengths (require_measured)' if waiting else
                       f'{recent} phases refused in the last {RECENT_WINDOW:g} s' if recent else
                       f'{slack} phases without taut cable tensions in the last '
                       f'{RECENT_WINDOW:g} s')
        else:
            level, message = DiagnosticStatus.OK, 'ok'
        self.publish_diagnostics('setpoints', level, message, values)


def main(args=None):
    return main_for(IkNode, args)
