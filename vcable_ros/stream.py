"""The setpoint stream, ROS-free: the rules a winch may rely on and the machine that keeps them.

interfaces.md, "The setpoint stream" and "Timing for controllers".  A point is due
at `due_ns` (a message's header.stamp + time_from_start); consecutive points of
a topic keep

- pointwise: every l, l̇, l̈ inside the winch limits;
- speed: |l_k − l_{k−1}| ≤ speed_max·Δt + SPEED_SLACK;
- acceleration: the implied acceleration of three consecutive points (their
  second divided difference, 2·[(l_k − l_{k−1})/Δt_k − (l_{k−1} − l_{k−2})/Δt_{k−1}]
  / (Δt_k + Δt_{k−1})) within accel_max + 4·POSITION_ROUNDING/(Δt_k·Δt_{k−1}).

Why that tolerance: the second divided difference of any C¹ curve whose |l̈| is
at most accel_max is itself at most accel_max (it is a weighted mean of l̈), so
points sampled from such a curve keep the rule exactly; what remains is the
rounding of each length, POSITION_ROUNDING, amplified by the divided difference.

`SetpointStream` is the IK node's whole stream logic as a state machine
(waiting, approaching, tracking, stopping, held) over a commanded phase
(generator.py) within the bounds along the curve (curve_bounds.py); the node only
adapts messages and timers to it.
"""

import dataclasses
import enum
import math
from dataclasses import dataclass

from .curve_bounds import TWO_PI, CurveBounds
from .generator import Command, braking, toward
from .params import ParameterError, timing_violation
from .profiles import PHASE_MAX

SPEED_SLACK = 1e-6          # m, interfaces.md
POSITION_ROUNDING = 1e-12   # m: float64 lengths near 1 m are exact to 2e-16; the model to ~1e-14
# m/s^2: a point's l′α̈ + l″α̇² is a sum of two terms of at most ~10 m/s^2, each exact to a few
# ulp (2e-15): a thousandfold margin.
ACCEL_ROUNDING = 1e-12
# Of accel_max: the acceleration a join may cost the step after it, where the command's rate
# and the trajectory's differ (the next point's own rules are checked when it comes).
JOIN_MISMATCH = 0.05


class Refusal(Exception):
    """A phase that is not served: `kind` (a refusal table key) and a one-line reason."""

    def __init__(self, kind, reason):
        super().__init__(reason)
        self.kind, self.reason = kind, reason


@dataclass(frozen=True)
class Point:
    """One setpoint of every cable: due at `due_ns` on the node clock."""

    due_ns: int
    lengths: tuple
    speeds: tuple
    accels: tuple

    @property
    def at_rest(self):
        return not any(self.speeds) and not any(self.accels)


def checked_phase(alpha, alpha_dot, alpha_ddot, ahead):
    """The phase `ahead` seconds after its sample (phase_at), or Refusal: non_finite where
    a value is NaN or infinite, phase_range where |α| at the sample or at its due time is
    beyond PHASE_MAX (so is a huge α̇ or α̈, unless the two cancel over `ahead`: then the
    rate's point overflows, and the limits refuse a non-finite setpoint)."""
    if not (math.isfinite(alpha) and math.isfinite(alpha_dot) and math.isfinite(alpha_ddot)):
        raise Refusal('non_finite', f'phase ({alpha}, {alpha_dot}, {alpha_ddot})')
    target = phase_at(alpha, alpha_dot, alpha_ddot, ahead)
    if not (abs(alpha) <= PHASE_MAX and abs(target[0]) <= PHASE_MAX):
        raise Refusal('phase_range', f'phase ({alpha:.6g}, {alpha_dot:.6g}, {alpha_ddot:.6g}) '
                      f'is {target[0]:.6g} rad at its due time: beyond ±{PHASE_MAX:g} rad, '
                      f'where the stream keeps no float resolution (wrap by whole turns)')
    return target


def phase_at(alpha, alpha_dot, alpha_ddot, ahead):
    """The phase `ahead` seconds after its sample, assuming α̈ stays as sampled (the
    timing contract's extrapolation; exact at constant α̈, an error of α⃛·ahead³/6 else)."""
    return (alpha + (alpha_dot + 0.5 * alpha_ddot * ahead) * ahead,
            alpha_dot + alpha_ddot * ahead, alpha_ddot)


def rule_violation(limits, previous, point, cables=None):
    """Why `point` breaks the stream rules after `previous` (its up to two predecessors,
    oldest first), or None.  `cables` are the cable numbers, for the message (default 1, 2)."""
    cables = cables or range(1, len(point.lengths) + 1)
    for cable, length, v, a in zip(cables, point.lengths, point.speeds, point.accels):
        why = limits.violation(cable, length, v, a)
        if why is not None:
            return why
    return step_violation(limits, previous, point, cables)


def step_violation(limits, previous, point, cables=None):
    """The rules between points alone: why `point` cannot follow `previous`, or None."""
    names = [f'cable_{cable}' for cable in (cables or range(1, len(point.lengths) + 1))]
    if not previous:
        return None
    last = previous[-1]
    dt = (point.due_ns - last.due_ns) * 1e-9
    if dt <= 0.0:
        return f'due {dt * 1e3:.3f} ms after the previous point: not later'
    for name, length, l_last in zip(names, point.lengths, last.lengths):
        if abs(length - l_last) > limits.speed_max * dt + SPEED_SLACK:
            return (f'{name}: {abs(length - l_last):.6f} m in {dt * 1e3:.3f} ms, '
                    f'{abs(length - l_last) / dt:.4f} m/s beyond speed_max {limits.speed_max} m/s')
    if len(previous) < 2:
        return None
    first = previous[-2]
    dt0 = (last.due_ns - first.due_ns) * 1e-9
    tolerance = 4.0 * POSITION_ROUNDING / (dt0 * dt)
    for name, length, l1, l0 in zip(names, point.lengths, last.lengths, first.lengths):
        accel = implied_accel(l0, l1, length, dt0, dt)
        if abs(accel) > limits.accel_max + tolerance:
            return (f'{name}: implied acceleration {accel:.4f} m/s^2 beyond accel_max '
                    f'{limits.accel_max} m/s^2')
    return None


def jerk_violation(limits, last, point, cables=None):
    """Why `point`'s accelerations cannot follow `last`'s within jerk_max, or None: each
    cable's commanded acceleration changes by at most jerk_max·Δt (+ the rounding of both)."""
    dt = (point.due_ns - last.due_ns) * 1e-9
    if math.isinf(limits.jerk_max) or dt <= 0.0:
        return None
    for cable, a, a_last in zip(cables or range(1, len(point.accels) + 1), point.accels,
                                last.accels):
        if abs(a - a_last) > limits.jerk_max * dt + 2.0 * ACCEL_ROUNDING:
            return (f'cable_{cable}: acceleration changes by {a - a_last:+.6f} m/s^2 in '
                    f'{dt * 1e3:.3f} ms, {abs(a - a_last) / dt:.4f} m/s^3 beyond jerk_max '
                    f'{limits.jerk_max} m/s^3')
    return None


def implied_accel(l0, l1, l2, dt0, dt1):
    """The second divided difference (×2) of three lengths dt0 and dt1 apart."""
    return 2.0 * ((l2 - l1) / dt1 - (l1 - l0) / dt0) / (dt0 + dt1)


class StreamChecker:
    """Checks the points of one topic, in order, against the stream rules; keeps the worst
    ratios of step to speed_max·Δt and of implied acceleration to accel_max."""

    def __init__(self, limits, cables=None, first_at=None, first_tolerance=SPEED_SLACK):
        self.limits, self.cables = limits, cables
        # Measured lengths the first point must start at, to within `first_tolerance` (the
        # IK node's pose_tolerance: it starts at the pose nearest to them).
        self.first_at, self.first_tolerance = first_at, first_tolerance
        self.recent = []
        self.checked = 0
        self.violations = []
        self.worst_speed = 0.0       # |Δl| / (speed_max·Δt)
        self.worst_accel = 0.0       # |implied l̈| / accel_max

    def push(self, point):
        """Check and record the next point; returns the violation or None."""
        why = rule_violation(self.limits, self.recent, point, self.cables)
        if why is None and not self.recent and self.first_at is not None:
            gaps = [abs(a - b) for a, b in zip(point.lengths, self.first_at)]
            if max(gaps) > self.first_tolerance:
                why = f'first point {max(gaps):.6f} m from the measured length'
        self._measure(point)
        self.checked += 1
        if why is not None:
            self.violations.append(why)
        self.recent = [*self.recent[-1:], point]
        return why

    def _measure(self, point):
        if not self.recent:
            return
        last = self.recent[-1]
        dt = (point.due_ns - last.due_ns) * 1e-9
        if dt <= 0.0:
            return
        step = max(abs(a - b) for a, b in zip(point.lengths, last.lengths))
        if self.limits.speed_max > 0.0:
            self.worst_speed = max(self.worst_speed, step / (self.limits.speed_max * dt))
        if len(self.recent) == 2 and self.limits.accel_max > 0.0:
            first = self.recent[0]
            dt0 = (last.due_ns - first.due_ns) * 1e-9
            if dt0 > 0.0:
                accel = max(abs(implied_accel(l0, l1, l2, dt0, dt)) for l0, l1, l2 in
                            zip(first.lengths, last.lengths, point.lengths))
                self.worst_accel = max(self.worst_accel, accel / self.limits.accel_max)


def point_of(derivatives, due_ns, rate, accel):
    """The setpoint of a commanded phase: l(α), l′ α̇, l′ α̈ + l″ α̇² (a pose, in motion)."""
    l1, l2, d1, d2, dd1, dd2 = derivatives
    centrifugal = rate * rate
    return Point(due_ns, (l1, l2), (d1 * rate, d2 * rate),
                 (d1 * accel + dd1 * centrifugal, d2 * accel + dd2 * centrifugal))


class State(enum.Enum):
    WAITING = 'waiting'          # nothing to follow yet, or at rest after a motion or a stall
    APPROACHING = 'approaching'  # the commanded phase moves toward the trajectory
    TRACKING = 'tracking'        # one point per phase, the model at its due time
    STOPPING = 'stopping'        # a deceleration along the curve, one point per tick
    HELD = 'held'                # at rest after a stop, until a rejoin


class Cause(enum.Enum):
    """Why the stream stopped: what it takes to move again."""

    FAULT = 'fault'              # the trajectory cannot be served: fault_rejoin, or resume
    STALL = 'stall'              # no valid phase for input_timeout: stall_rejoin, or resume
    REQUEST = 'request'          # asked to (shutdown, deactivate): resume


# How the stream rejoins after a stop: by itself at the next valid phase, or after `resume`.
REJOIN = ('manual', 'auto')


class SetpointStream:
    """The IK node's stream, ROS-free: a commanded phase that follows the trajectory.

    `phase(received_ns, stamp_ns, alpha, alpha_dot, alpha_ddot)` returns the points to
    publish for one phase of any floats (a well-formed message's) or raises Refusal, and
    nothing else; `tick(now_ns)` (every stream period) returns the points of a stop;
    `measured(lengths)` reports where the winches are; `resume()` asks for a rejoin;
    `stop(now_ns)` begins a stop on request; `fault()` stops for a fault of the node's.
    `serve(alpha, alpha_dot, alpha_ddot, due_ns)` (the node's) turns a phase at its due
    time into a Point within the pointwise limits or raises Refusal.

    Where the trajectory's point can follow the last one within the stream rules, it is
    sent as it is; otherwise the commanded phase steps toward it (generator.toward) and
    joins it.  Every point is l(α_c) of the command, keeps the stream rules (the guard is
    `rule_violation` itself) and leaves a stop along the curve possible.
    """

    def __init__(self, serve, model, limits, **settings):
        self._serve = serve
        self.model = model
        self.state = State.WAITING
        self.recent = []             # the last two published points
        self.command = None          # the commanded phase of the last point
        self._derivatives = []       # (α, bounds.derivatives(α)) of the last phases asked
        self._measured = None
        self._last_stamp = None
        self._previous_target = None  # (due, α) of the last trajectory point followed
        self._last_valid_ns = None   # node-clock receipt of the last valid phase
        self._resume = False
        self._bound = 0.0            # |α_c − α| beyond which the trajectory has jumped
        self.cause = None            # of the last stop
        self.holds = 0
        self.first_pose = None       # (phase, residual) the first point started from
        self.blocked = None          # (α_c, α): an approach the length limits cut off
        self.configure(model, limits, **settings)

    def configure(self, model, limits, *, lookahead, max_age, timeout, period, catchup_max,
                  pose_tolerance, require_measured, fault_rejoin, stall_rejoin):
        """Raises params.ParameterError, changing nothing, for timing that cannot keep the
        points ahead (params.timing_violation)."""
        why = timing_violation(lookahead, max_age, timeout, period)
        if why is not None:
            raise ParameterError(why)
        moved = model.geometry != self.model.geometry
        if (moved or not hasattr(self, 'bounds') or limits != self.limits
                or period != self.bounds.step):
            self.bounds = CurveBounds(model, limits, period)
            self._derivatives = []
        if moved and self.command is not None:
            # A new geometry at rest (the node refuses one while moving): the same lengths
            # are another phase of it (admits_model checked they are a pose).
            alpha, _ = measured_pose(model, self.recent[-1].lengths, pose_tolerance)
            self.command = Command(self.command.due_ns, alpha, 0.0, 0.0)
        self.model, self.limits = model, limits
        self.lookahead_ns = int(round(lookahead * 1e9))
        self.max_age_ns = int(round(max_age * 1e9))
        self.timeout_ns = int(round(timeout * 1e9))
        self.period_ns = int(round(period * 1e9))
        self.catchup_max = catchup_max
        self.pose_tolerance = pose_tolerance
        self.require_measured = require_measured
        self.rejoin = {Cause.FAULT: fault_rejoin, Cause.STALL: stall_rejoin,
                       Cause.REQUEST: 'manual'}

    # -- what the node asks ----------------------------------------------------------

    @property
    def ready(self):
        """Following the phases: a trajectory may start moving."""
        return self.state is State.TRACKING

    @property
    def moving(self):
        """The last point is not at rest (l̇ or l̈ not zero)."""
        return bool(self.recent) and not self.recent[-1].at_rest

    @property
    def stale(self):
        """Stopped, or stopping, for lack of input."""
        return self.cause is Cause.STALL and self.state in (State.STOPPING, State.HELD)

    @property
    def waits_for_measured(self):
        """Nothing sent yet, and the winch lengths are required but not known."""
        return self.command is None and self._measured is None and self.require_measured

    def admits(self, limits):
        """Why the command could not go on within `limits`, or None: new limits must contain
        the last point and let the stream stop from there."""
        if not self.recent:
            return None
        for i, (length, v, a) in enumerate(zip(*(getattr(self.recent[-1], f) for f in
                                                 ('lengths', 'speeds', 'accels'))), start=1):
            why = limits.violation(i, length, v, a)
            if why is not None:
                return f'{why} (the last setpoint)'
        bounds = CurveBounds(self.model, limits, self.bounds.step)
        if not bounds.stoppable(self.command.alpha, self.command.rate):
            return (f'no stop within them from phase {self.command.alpha:.6f} rad at '
                    f'{self.command.rate:.6f} rad/s')
        return None

    def admits_model(self, model, pose_tolerance):
        """Why a new geometry cannot take over, or None: the cables must be at one of its
        poses, where they are now (the last point, else the measured lengths)."""
        lengths = self.recent[-1].lengths if self.recent else self._measured
        if lengths is None:
            return None
        try:
            measured_pose(model, lengths, pose_tolerance, what='in the new geometry the cables at')
        except Refusal as refusal:
            return refusal.reason
        return None

    def measured(self, lengths):
        self._measured = tuple(lengths)

    def resume(self):
        """A rejoin after a stop: (accepted, message)."""
        if self.state is not State.HELD:
            return False, f'not held (state {self.state.value})'
        self._resume = True
        return True, 'rejoining the trajectory at the next valid phase'

    def stop(self, now_ns):
        """Stop along the curve on request (shutdown, deactivate); True while points follow."""
        if self.state in (State.APPROACHING, State.TRACKING):
            self._stop(Cause.REQUEST)
        elif self.state is State.WAITING and self.command is not None:
            self.state, self.cause = State.HELD, Cause.REQUEST
        return self.state is State.STOPPING

    def fault(self):
        """A fault from outside the phases (the node caught a bug): a stop along the curve
        as for a refused phase; at rest, held; either way it rejoins as fault_rejoin says."""
        if self.state in (State.APPROACHING, State.TRACKING):
            self._stop(Cause.FAULT)
            return
        self.cause = Cause.FAULT
        if self.state is State.WAITING:
            self.state = State.HELD

    # -- phases ------------------------------------------------------------------------

    def phase(self, received_ns, stamp_ns, alpha, alpha_dot, alpha_ddot):
        target_phase = checked_phase(alpha, alpha_dot, alpha_ddot, self.lookahead_ns * 1e-9)
        age = received_ns - stamp_ns
        if abs(age) > self.max_age_ns:
            raise Refusal('stamp_age', f'phase stamped {age * 1e-9:+.3f} s from now '
                          f'(max_phase_age {self.max_age_ns * 1e-9} s): '
                          f'{"too old" if age > 0 else "in the future"}')
        if self._last_stamp is not None and stamp_ns <= self._last_stamp:
            raise Refusal('stale_stamp', f'stamp {stamp_ns} ns not after the last, '
                          f'{self._last_stamp} ns')
        self._last_stamp = stamp_ns
        # A phase after a gap the watchdog would have stopped for (this process stalled, so
        # its tick did not run): the stall comes first, as the tick would have seen it.
        self._watch(received_ns)
        due = stamp_ns + self.lookahead_ns
        try:
            target = self._serve(*target_phase, due)
        except Refusal:
            self._fault()
            raise
        self._last_valid_ns = received_ns
        if self.state is State.STOPPING or self.waits_for_measured:
            return []
        if self.state is State.HELD:
            if not (self._resume or self.rejoin[self.cause] == 'auto'):
                return []
            self._resume = False
        if self.command is not None and due <= self.command.due_ns:
            return []       # a rejoin before the stop's last point is due
        if self.state in (State.WAITING, State.HELD):
            first = self._begin(target_phase, due)
            if first:
                return first
        return self._follow(target, target_phase)

    def _begin(self, target_phase, due):
        """Start toward the trajectory from rest: from the last point, or from the pose of
        the measured lengths, which is then the first point (or at the target, when they
        are not required and unknown); returns the points sent."""
        if self.command is None and self._measured is not None:
            try:
                origin, residual = start_pose(self.model, self.limits, self._measured,
                                              self.pose_tolerance)
            except Refusal:
                self.state, self.cause = State.HELD, Cause.FAULT
                raise
            self.first_pose = (origin, residual)
            start = self._unwrapped(Command(due, float(origin), 0.0, 0.0), target_phase[0])
            self._bound = self.catchup_max + abs(start.alpha - target_phase[0])
            return self._send(point_of(self._derivatives_at(start.alpha), due, 0.0, 0.0),
                              start, State.APPROACHING)
        self.state = State.APPROACHING
        if self.command is not None:
            # At rest, the command holds at any time: it starts one period before the first
            # point, so the first step is a step, not a chord over the time spent at rest.
            self.command = self._unwrapped(
                Command(max(self.command.due_ns, due - self.period_ns), self.command.alpha,
                        0.0, 0.0), target_phase[0])
            self._bound = self.catchup_max + abs(self.command.alpha - target_phase[0])

    @staticmethod
    def _unwrapped(command, alpha):
        """The same pose with α_c within π of α: lengths repeat every cycle."""
        turns = round((command.alpha - alpha) / TWO_PI)
        if turns == 0:
            return command
        return Command(command.due_ns, command.alpha - turns * TWO_PI, command.rate,
                       command.accel)

    def _follow(self, target, target_phase):
        alpha_t, rate_t, accel_t = target_phase
        if self.command is None:    # no lengths to start from: the first point is the model
            self._bound = self.catchup_max
            if (self.bounds.stoppable(alpha_t, rate_t)
                    and abs(accel_t) <= self.bounds.phase_accel_cap):
                return self._send(target, Command(target.due_ns, alpha_t, rate_t, accel_t),
                                  State.TRACKING)
            # Moving faster than a sure stop allows: its pose at rest, then an approach.
            return self._send(point_of(self._derivatives_at(alpha_t), target.due_ns, 0.0, 0.0),
                              Command(target.due_ns, alpha_t, 0.0, 0.0), State.APPROACHING)
        followed = (alpha_t, self._trajectory_rate(target.due_ns, *target_phase), accel_t)
        self.command = self._unwrapped(self.command, alpha_t)
        error = abs(self.command.alpha - alpha_t)
        if error > self._bound:
            self._fault()
            raise Refusal('jump', f'the trajectory is {error:.6f} rad from the commanded phase, '
                          f'beyond the catch-up bound {self._bound:.6f} rad (catchup_max)')
        if self._joins(target, followed, rate_t):
            self._bound = self.catchup_max
            self.blocked = None
            return self._send(target, self.command.after(target.due_ns, alpha_t, accel_t),
                              State.TRACKING)
        dt = (target.due_ns - self.command.due_ns) * 1e-9
        accel = toward(self.bounds, self._derivatives_at, self.command, followed, dt)
        # At rest with no step that keeps a stop within the length limits: the curve from
        # here to the target leaves them.  Not a fault (at rest nothing is to stop): the
        # approach waits, at rest, for a target it can reach (the trajectory moves on, and
        # beyond π ahead it is approached the other way round); the node reports it.
        blocked = accel == 0.0 and self.command.rate == 0.0 and self.command.alpha != alpha_t
        self.blocked = (self.command.alpha, alpha_t) if blocked else None
        return self._step(target.due_ns, accel, State.APPROACHING)

    def _trajectory_rate(self, due_ns, alpha, rate, accel):
        """The trajectory's rate as its own points imply it (their chord advanced half a
        step at its α̈), which is what its next point will follow on from: the lookahead's
        extrapolation reports α̇ + α̈Δ while its points move at α̇ + α̈Δ + ½α⃛Δ², 0.03 rad/s
        apart on the smooth profile's ramps.  The reported rate after a gap or a jump.  A
        chord of whole turns (a source that wraps its α) is no jump: the chord is taken
        less those turns, as the command is unwrapped to the target; beyond a quarter turn
        what is left is a jump, no rate."""
        previous, self._previous_target = self._previous_target, (due_ns, alpha)
        if previous is None:
            return rate
        dt = (due_ns - previous[0]) * 1e-9
        chord = alpha - previous[1]
        chord -= TWO_PI * round(chord / TWO_PI)
        if not 0.0 < dt <= self.timeout_ns * 1e-9 or abs(chord) > 0.5 * math.pi:
            return rate
        return chord / dt + 0.5 * accel * dt

    def _joins(self, target, followed, reported_rate):
        """The trajectory's own point can come next: it keeps the stream rules after the
        last points, in lengths and as a motion of the phase, and can be stopped from."""
        dt = (target.due_ns - self.command.due_ns) * 1e-9
        alpha_t, rate_t, accel_t = followed
        implied = 2.0 * (alpha_t - self.command.alpha - self.command.rate * dt) / dt ** 2
        # And the rate the stream then implies is the trajectory's own (as its points
        # imply it) so closely that its next point can follow too: the mismatch costs that
        # step about l′·Δα̇/Δt, within JOIN_MISMATCH; and within
        # the speed limit (the point's l̇ scaled to it).  A chord over a gap is no rate.
        # A stop is sure from the implied rate: the command keeps it, whatever rate the
        # trajectory reports, at rest or not (a source coming to rest on a length limit at
        # a rate the chord does not have would leave the command moving into the limit).
        implied_rate = (alpha_t - self.command.alpha) / dt + 0.5 * accel_t * dt
        scale = abs(implied_rate / reported_rate) if reported_rate else 1.0
        return (abs(implied) <= self.bounds.phase_accel_max
                and abs(implied_rate - rate_t) * self.bounds.slope_max(alpha_t)
                <= JOIN_MISMATCH * self.limits.accel_max * dt
                and all(abs(v) * scale <= self.limits.speed_max for v in target.speeds)
                and rule_violation(self.limits, self.recent, target) is None
                and self.bounds.stoppable(alpha_t, implied_rate))

    def _derivatives_at(self, alpha):
        """bounds.derivatives, kept for the last two phases asked: a step asks at the
        command and at its end, which the next step starts from."""
        for known, values in self._derivatives:
            if known == alpha:
                return values
        values = self.bounds.derivatives(alpha)
        self._derivatives = [*self._derivatives[-1:], (alpha, values)]
        return values

    def _step(self, due_ns, accel, state):
        """Advance the command to `due_ns` at constant `accel` and send its point."""
        return self._send(*self._advanced(self.command, due_ns, accel, state), state)

    def _advanced(self, command, due_ns, accel, state):
        """(point, command) of `command` advanced to `due_ns` at constant `accel`."""
        dt = (due_ns - command.due_ns) * 1e-9
        rate = command.rate + accel * dt
        if state is State.STOPPING and accel == -command.rate / dt:
            rate = 0.0      # braking's stop at this step's end (exactly, not to rounding)
        alpha = command.alpha + (command.rate + 0.5 * accel * dt) * dt
        if state is State.STOPPING and rate == 0.0:
            accel = 0.0     # at rest: the last point of a stop
        point = point_of(self._derivatives_at(alpha), due_ns, rate, accel)
        return point, Command(due_ns, alpha, rate, accel)

    def _send(self, point, command, state):
        why = rule_violation(self.limits, self.recent, point)
        if why is not None:     # a bug, not an input: never sent
            self._fault()
            raise Refusal('discontinuous', f'internal: {why}')
        self.recent = [*self.recent[-1:], point]
        self.command = command
        self.state = state
        if state is State.STOPPING and not self.moving:
            self.state = State.HELD
        return [point]

    # -- stops -------------------------------------------------------------------------

    def _fault(self):
        if self.state in (State.APPROACHING, State.TRACKING):
            self._stop(Cause.FAULT)

    def _stop(self, cause):
        """Stop from the last point: to rest along the curve, or at rest one point where
        the cables are (the tick sends it), so every stop has a point."""
        self.holds += 1
        self.cause, self.blocked = cause, None    # blocked says why an approach waits
        self.state = State.STOPPING if self.recent else State.HELD

    def _watch(self, now_ns):
        """The watchdog: while following, no valid phase for input_timeout stops the stream
        (at rest it only waits: not a fault), and so does, while moving, the last point
        due within a stream period: the last valid phase may have come up to max_phase_age
        after its stamp, so input_timeout after it can be past its point's due time (stamp
        + lookahead), and a stop begun then would leave the winch holding a moving point; a
        tick within a period of the due time still sends the stop's first point ahead of
        its due time, one period after it."""
        if (self.state in (State.APPROACHING, State.TRACKING)
                and (now_ns - self._last_valid_ns > self.timeout_ns
                     or self.moving and self.recent[-1].due_ns - now_ns < self.period_ns)):
            if not self.moving:
                self.state = State.WAITING
            else:
                self._stop(Cause.STALL)

    def tick(self, now_ns):
        self._watch(now_ns)
        if self.state is not State.STOPPING:
            return []
        # One stream period after the last point.  A tick that comes late (that point is
        # due already: the process stalled) brakes as the ticks it missed would have, a
        # period at a time, and sends the first point of that stop due more than a period
        # after now, so it is still ahead when it arrives: the points sent are samples of
        # one stop each of whose steps keeps the limits, so any two or three of them keep
        # the stream rules (a divided difference is a mean of l̈ along the steps between).
        # At rest before then, the rest point is due one period after now (at rest the
        # command holds at any time), so the phases that come next can follow it.
        command = self.command
        ahead = now_ns if command.due_ns + self.period_ns > now_ns else now_ns + self.period_ns
        while True:
            due = command.due_ns + self.period_ns
            accel = braking(self.bounds, self._derivatives_at, command, self.period_ns * 1e-9)
            point, command = self._advanced(command, due, accel, State.STOPPING)
            if due > ahead:
                break
            if point.at_rest:
                due = max(due, now_ns + self.period_ns)
                point = dataclasses.replace(point, due_ns=due)
                command = Command(due, command.alpha, 0.0, 0.0)
                break
        try:
            return self._send(point, command, State.STOPPING)
        except Refusal:
            # The guard caught a stop point (a bug, never seen in the fuzz): nothing more
            # is sent, the winches hold the last point.
            self.state = State.HELD
            return []


def measured_pose(model, lengths, pose_tolerance, what='measured lengths'):
    """(phase, residual) of the one pose measured winch lengths are, or Refusal('no_pose')
    with the reason: further than pose_tolerance from every pose (a slack cable or a wrong
    calibration), or within it of two (where the curve passes near itself the lengths do
    not tell which pose the mechanism is in, and an approach along the wrong one would
    slacken or stretch a cable)."""
    # Lengths no cable has (a driver's garbage: no cable is 1000 km long) are off every
    # pose, said shortly, before the pose search squares them.
    where = f'{what} ' + ', '.join(f'{x:.6f}' if abs(x) < 1e6 else f'{x:.6g}'
                                    for x in lengths) + ' m'
    if not all(abs(x) < 1e6 for x in lengths):
        raise Refusal('no_pose', f'{where} are no cable lengths (beyond ±1e6 m, or NaN)')
    poses = model.poses_within(lengths, pose_tolerance)
    limit = f'pose_tolerance {pose_tolerance * 1e3:g} mm'
    if not poses:
        _, (residual,) = model.phase_from_lengths(lengths)
        raise Refusal('no_pose', f'{where} are {residual * 1e3:.3f} mm from every pose '
                      f'({limit}): a slack cable or a wrong calibration')
    if len(poses) > 1:
        raise Refusal('no_pose', f'{where} are within {limit} of {len(poses)} poses, at '
                      + ' and '.join(f'{a:.6f} rad ({r * 1e3:.3f} mm)' for a, r in poses)
                      + ': the curve passes near itself there and the lengths do not tell '
                      'which; move the winches off the crossing')
    return poses[0]


def start_pose(model, limits, lengths, pose_tolerance):
    """(phase, residual) of the pose measured lengths are, where a stream can start from
    rest, or Refusal('no_pose'): not one pose (measured_pose), or one whose lengths (the
    first point, at rest) are outside [length_min, length_max].  Either way the winches
    are where no stream can start: an operator moves them (a `limit` refusal would blame
    the trajectory, and at rest nothing is to stop)."""
    alpha, residual = measured_pose(model, lengths, pose_tolerance)
    try:
        point_within(limits, model_derivatives(model, alpha), 0, 0.0, 0.0)
    except Refusal as refusal:
        raise Refusal('no_pose', f'the pose of the measured lengths {lengths[0]:.6f}, '
                      f'{lengths[1]:.6f} m (phase {alpha:.6f} rad) is outside the length '
                      f'limits: {refusal.reason}; move the winches within '
                      f'[{limits.length_min}, {limits.length_max}] m') from None
    return alpha, residual


def model_derivatives(model, alpha):
    """(l1, l2, l1′, l2′, l1″, l2″) at α, or Refusal('limit') where a cable has no length."""
    try:
        return model.sample(alpha, 1.0, 0.0)
    except ZeroDivisionError:   # an attachment on its anchor: no cable direction
        raise Refusal('limit', f'a cable has zero length at phase {alpha}') from None


def point_within(limits, derivatives, due_ns, alpha_dot, alpha_ddot):
    """The point of a phase with these derivatives, or Refusal('limit') with the reason."""
    point = point_of(derivatives, due_ns, alpha_dot, alpha_ddot)
    for cable, length, v, a in zip((1, 2), point.lengths, point.speeds, point.accels):
        why = limits.violation(cable, length, v, a)
        if why is not None:
            raise Refusal('limit', why)
    return point


def serve_model(model, limits, alpha, alpha_dot, alpha_ddot, due_ns):
    """The model's point for a phase (at its due time), or Refusal('limit') with the reason."""
    return point_within(limits, model_derivatives(model, alpha), due_ns, alpha_dot, alpha_ddot)
