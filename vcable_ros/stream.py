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
(waiting, approaching, tracking, stopping, held); the node only adapts messages
and timers to it.
"""

import enum
from dataclasses import dataclass

import numpy as np

SPEED_SLACK = 1e-6          # m, interfaces.md
POSITION_ROUNDING = 1e-12   # m: float64 lengths near 1 m are exact to 2e-16; the model to ~1e-14
# The approach is planned to stay within this fraction of the speed and accel limits, leaving
# room for a trajectory that speeds up while the approach runs (the guard still checks).
APPROACH_MARGIN = 0.8
APPROACH_LONGEST = 120.0    # s: a target that needs longer is refused
# Two lengths this close are the same place: no approach needed.
SAME_PLACE = 1e-9           # m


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


def implied_accel(l0, l1, l2, dt0, dt1):
    """The second divided difference (×2) of three lengths dt0 and dt1 apart."""
    return 2.0 * ((l2 - l1) / dt1 - (l1 - l0) / dt0) / (dt0 + dt1)


class StreamChecker:
    """Checks the points of one topic, in order, against the stream rules; keeps the worst
    ratios of step to speed_max·Δt and of implied acceleration to accel_max."""

    def __init__(self, limits, cables=None, first_at=None):
        self.limits, self.cables = limits, cables
        self.first_at = first_at     # measured lengths the first point must start at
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
            if max(gaps) > SPEED_SLACK:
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


@dataclass(frozen=True)
class Brake:
    """A synchronised stop: every cable decelerates at a constant rate from its speed at
    `start_ns` and all are at rest after `duration`, the fastest at accel_max."""

    start_ns: int
    lengths: tuple
    speeds: tuple
    duration: float

    def at(self, due_ns):
        tau = min(max((due_ns - self.start_ns) * 1e-9, 0.0), self.duration)
        if self.duration == 0.0:
            return Point(due_ns, self.lengths, (0.0,) * len(self.lengths),
                         (0.0,) * len(self.lengths))
        left = self.duration - tau
        lengths = tuple(length + v * (tau - 0.5 * tau * tau / self.duration)
                        for length, v in zip(self.lengths, self.speeds))
        speeds = tuple(v * left / self.duration for v in self.speeds)
        accels = tuple(-v / self.duration if left > 0.0 else 0.0 for v in self.speeds)
        return Point(due_ns, lengths, speeds, accels)

    @property
    def rest_lengths(self):
        return tuple(length + 0.5 * v * self.duration
                     for length, v in zip(self.lengths, self.speeds))


def brake_from(recent, limits):
    """The stop from the last of the `recent` points.  Its starting speed is the one the
    stream itself implies (the chord of the last two points advanced half a step at the
    last acceleration), not the point's own l̇: then the three points around the start of
    the stop imply a weighted mean of that acceleration and the braking one, never more."""
    last = recent[-1]
    if len(recent) >= 2:
        dt = (last.due_ns - recent[-2].due_ns) * 1e-9
        speeds = tuple((length - l0) / dt + 0.5 * a * dt for length, l0, a in
                       zip(last.lengths, recent[-2].lengths, last.accels))
    else:
        speeds = last.speeds
    speeds = tuple(max(-limits.speed_max, min(limits.speed_max, v)) for v in speeds)
    fastest = max(abs(v) for v in speeds)
    duration = fastest / limits.accel_max if fastest > 0.0 and limits.accel_max > 0.0 else 0.0
    return Brake(last.due_ns, last.lengths, speeds, duration)


def stop_violation(recent, limits):
    """Why stopping from the last of `recent` would leave the length limits, or None."""
    for i, length in enumerate(brake_from(recent, limits).rest_lengths, start=1):
        if not limits.length_min <= length <= limits.length_max:
            return (f'cable_{i}: a stop from here ends at {length:.6f} m, outside '
                    f'[{limits.length_min}, {limits.length_max}] m')
    return None


def _quintic(u):
    """σ, σ', σ'' of the quintic smoothstep on [0, 1] (σ' = σ'' = 0 at both ends)."""
    u = np.clip(u, 0.0, 1.0)
    return (u ** 3 * (10.0 + u * (-15.0 + 6.0 * u)), 30.0 * u * u * (1.0 - u) ** 2,
            60.0 * u * (1.0 - u) * (1.0 - 2.0 * u))


@dataclass(frozen=True)
class Approach:
    """From rest at `origin` into a moving trajectory m(t):
    c(t) = origin + σ(u)·(m(t) − origin), u = (t − start)/duration, σ the quintic
    smoothstep.  c starts at rest at origin and, as σ' = σ'' = 0 at u = 1, ends on m with
    m's speed and acceleration; lengths stay between origin and m."""

    start_ns: int
    origin: tuple
    duration: float

    def progress(self, due_ns):
        return (due_ns - self.start_ns) * 1e-9 / self.duration

    def blend(self, target):
        s, ds, dds = (float(x) for x in _quintic(self.progress(target.due_ns)))
        ds, dds = ds / self.duration, dds / self.duration ** 2
        gaps = [m - o for m, o in zip(target.lengths, self.origin)]
        return Point(target.due_ns,
                     tuple(o + s * g for o, g in zip(self.origin, gaps)),
                     tuple(ds * g + s * v for g, v in zip(gaps, target.speeds)),
                     tuple(dds * g + 2.0 * ds * v + s * a
                           for g, v, a in zip(gaps, target.speeds, target.accels)))


def approach_duration(origin, target, limits):
    """The shortest approach (on a 10 % ladder) whose speed and acceleration stay within
    APPROACH_MARGIN of the limits for a trajectory that keeps its sampled |l̇| and |l̈|
    (so |m(t) − origin| ≤ gap + |l̇|·t); None if none up to APPROACH_LONGEST; 0 when
    already there at rest.  A trajectory that speeds up beyond the margin is caught by
    the guard, which then stops."""
    gaps = np.abs(np.subtract(target.lengths, origin))
    speeds, accels = np.abs(target.speeds), np.abs(target.accels)
    if gaps.max() <= SAME_PLACE and target.at_rest:
        return 0.0
    s, ds, dds = _quintic(np.linspace(0.0, 1.0, 65))
    duration = 0.02
    while duration <= APPROACH_LONGEST:
        gap = gaps + speeds * np.linspace(0.0, duration, 65)[:, None]   # |m(t) − origin|
        c_speed = ds[:, None] / duration * gap + s[:, None] * speeds
        c_accel = (np.abs(dds)[:, None] / duration ** 2 * gap
                   + 2.0 * ds[:, None] / duration * speeds + s[:, None] * accels)
        if (c_speed.max() <= APPROACH_MARGIN * limits.speed_max
                and c_accel.max() <= APPROACH_MARGIN * limits.accel_max):
            return duration
        duration *= 1.1
    return None


class State(enum.Enum):
    WAITING = 'waiting'          # no motion yet, or at rest after a completed one
    APPROACHING = 'approaching'  # a bounded approach into the trajectory
    TRACKING = 'tracking'        # one point per phase, the model at its due time
    STOPPING = 'stopping'        # a Brake, one point per tick
    HELD = 'held'                # at rest after a fault, until a rejoin


# Rejoin after a hold: automatically by an approach, or only after `resume`.
REJOIN = ('manual', 'auto')


class SetpointStream:
    """The IK node's stream, ROS-free.

    `phase(received_ns, stamp_ns, alpha, alpha_dot, alpha_ddot)` returns the points to
    publish for one well-formed phase or raises Refusal; `tick(now_ns)` (every stream
    period) returns the points of a stop; `measured(lengths)` reports where the winches
    are; `resume()` asks for a manual rejoin.  `serve(alpha, alpha_dot, alpha_ddot, due_ns)`
    (the node's) turns a phase at its due time into a Point within the pointwise limits or
    raises Refusal.  Every point it returns keeps the stream rules after the previous one
    (the guard is `rule_violation` itself) and can be stopped from within the length limits.
    """

    def __init__(self, serve, limits, *, lookahead, max_age, timeout, period, rejoin='manual'):
        self._serve = serve
        self.state = State.WAITING
        self.recent = []             # the last two published points
        self._measured = None
        # Set by the adapter: a winch state is on its way (a driver publishes one), so the
        # first point waits for it rather than start wherever the phase is.
        self.expect_measured = False
        self._last_stamp = None
        self._last_valid_ns = None   # node-clock receipt of the last valid phase
        self._brake = None
        self._approach = None
        self._resume = False
        self.holds = 0
        self.stale = False           # a hold for lack of input is on
        self.configure(limits, lookahead=lookahead, max_age=max_age, timeout=timeout,
                       period=period, rejoin=rejoin)

    def configure(self, limits, *, lookahead, max_age, timeout, period, rejoin):
        self.limits = limits
        self.lookahead_ns = int(round(lookahead * 1e9))
        self.max_age_ns = int(round(max_age * 1e9))
        self.timeout_ns = int(round(timeout * 1e9))
        self.period_ns = int(round(period * 1e9))
        self.rejoin = rejoin
        if self.state is State.STOPPING:
            # Re-plan the stop within the new limits from where it is now.
            self._brake = brake_from(self.recent, limits)

    def admits(self, limits):
        """Why the last point could not be held within `limits`, or None: new limits must
        contain where the cables are and let them stop from there."""
        if not self.recent:
            return None
        last = self.recent[-1]
        for i, (length, v, a) in enumerate(zip(last.lengths, last.speeds, last.accels), start=1):
            why = limits.violation(i, length, v, a)
            if why is not None:
                return f'{why} (the last setpoint)'
        return stop_violation(self.recent, limits)

    @property
    def ready(self):
        """Following the phases: a trajectory may start moving."""
        return self.state is State.TRACKING

    @property
    def waits_for_measured(self):
        """Nothing sent yet, and the winch lengths are expected but not known."""
        return (self.state is State.WAITING and not self.recent and self._measured is None
                and self.expect_measured)

    def measured(self, lengths):
        self._measured = tuple(lengths)

    def resume(self):
        """A manual rejoin: (accepted, message)."""
        if self.state is not State.HELD:
            return False, f'not held (state {self.state.value})'
        self._resume = True
        return True, 'rejoining the trajectory at the next valid phase'

    def phase(self, received_ns, stamp_ns, alpha, alpha_dot, alpha_ddot):
        age = received_ns - stamp_ns
        if abs(age) > self.max_age_ns:
            raise Refusal('stamp_age', f'phase stamped {age * 1e-9:+.3f} s from now '
                          f'(max_phase_age {self.max_age_ns * 1e-9} s): '
                          f'{"too old" if age > 0 else "in the future"}')
        if self._last_stamp is not None and stamp_ns <= self._last_stamp:
            raise Refusal('stale_stamp', f'stamp {stamp_ns} ns not after the last, '
                          f'{self._last_stamp} ns')
        self._last_stamp = stamp_ns
        due = stamp_ns + self.lookahead_ns
        try:
            target = self._serve(*phase_at(alpha, alpha_dot, alpha_ddot,
                                           self.lookahead_ns * 1e-9), due)
        except Refusal:
            self._hold()
            raise
        self._last_valid_ns = received_ns
        self.stale = False
        if self.state is State.STOPPING or (self.state is State.HELD and not (
                self._resume or self.rejoin == 'auto')) or self.waits_for_measured:
            return []
        if self.state in (State.WAITING, State.HELD):
            origin = (self.recent[-1].lengths if self.recent else self._measured)
            if origin is None:
                self.state = State.TRACKING
            else:
                self._begin_approach(origin, target)
        point = target
        if self.state is State.APPROACHING:
            point = self._approach.blend(target)
            if self._approach.progress(due) >= 1.0:
                self.state = State.TRACKING
        why = rule_violation(self.limits, self.recent, point) or stop_violation(
            [*self.recent[-1:], point], self.limits)
        if why is not None:
            self._hold()
            raise Refusal('discontinuous', why)
        self.recent = [*self.recent[-1:], point]
        return [point]

    def _begin_approach(self, origin, target):
        duration = approach_duration(origin, target, self.limits)
        if duration is None:
            raise Refusal('discontinuous', f'the trajectory moves too fast to be joined within '
                          f'{APPROACH_MARGIN:.0%} of the limits')
        self._resume = False
        if duration == 0.0:
            self.state = State.TRACKING
            return
        self._approach = Approach(target.due_ns, tuple(origin), duration)
        self.state = State.APPROACHING

    def _hold(self):
        """Stop from the last point, if moving towards or along the trajectory."""
        if self.state not in (State.APPROACHING, State.TRACKING):
            return
        self.holds += 1
        if not self.recent:
            self.state = State.HELD
            return
        self._brake = brake_from(self.recent, self.limits)
        self.state = State.STOPPING

    def tick(self, now_ns):
        if (self.state in (State.APPROACHING, State.TRACKING)
                and now_ns - self._last_valid_ns > self.timeout_ns):
            if self.state is State.TRACKING and self.recent[-1].at_rest:
                self.state = State.WAITING     # input quiet at rest: not a fault
                return []
            self.stale = True
            self._hold()
        if self.state is not State.STOPPING:
            return []
        due = max(now_ns + self.lookahead_ns, self.recent[-1].due_ns + 1)
        point = self._brake.at(due)
        self.recent = [*self.recent[-1:], point]
        if point.at_rest:
            self.state = State.HELD
        return [point]


def serve_model(model, limits, alpha, alpha_dot, alpha_ddot, due_ns):
    """The model's point for a phase (at its due time), or Refusal('limit') with the reason."""
    try:
        l1, l2, v1, v2, a1, a2 = model.sample(alpha, alpha_dot, alpha_ddot)
    except ZeroDivisionError:   # an attachment on its anchor: no cable direction
        raise Refusal('limit', f'a cable has zero length at phase {alpha}') from None
    why = limits.violation(1, l1, v1, a1) or limits.violation(2, l2, v2, a2)
    if why is not None:
        raise Refusal('limit', why)
    return Point(due_ns, (l1, l2), (v1, v2), (a1, a2))
