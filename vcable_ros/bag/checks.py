"""The checks of vcable_validate, one class each with its own carry-over.

A check is fed the stretch of the bag a window brings and keeps what it needs from the
windows before; what it finds goes to the Report as a violation record (violations.py)
that formats itself when printed.  The validator (validator.py) matches setpoints to
phases and hands each check its part.
"""

import functools

import numpy as np

from ..contract import WINCH_SETPOINTS
from ..curve import curve_fit
from ..curve_bounds import TWO_PI, CurveBounds
from ..stream import Point, jerk_violation, step_violation
from .report import WINCH_PAIR
from .rows import INT64_MAX, Rows
from .violations import (
    BadApproach,
    ExtraSetpoints,
    HeldTooLong,
    JerkBreak,
    MalformedSetpoint,
    MalformedState,
    MissingSetpoint,
    MissingStop,
    NoTautTensions,
    OffCurve,
    OutOfOrder,
    OutsideLimits,
    ServedWhileHeld,
    SetpointOfRefusedPhase,
    StopNotDecelerating,
    StreamBreak,
    TrackingError,
    UnexpectedStop,
    ValueMismatch,
)

# After a jump in the setpoints (the end of a run of refusals, a hold) the simulated winch
# needs up to ~2 s, accel-limited, to settle on them again; measured on bags/: within
# 1.5 mm after 2 s, 3 cm at 0.5 s.  Tracking is checked only in steady stretches.
SETTLE = 2.0
# A stop decelerates the fastest cable at exactly accel_max: the rounding of its speeds (m/s).
STOP_SPEED_SLACK = 1e-9
# An approach point against c = o + σ·(m − o) and its derivatives: the node's model and the
# validator's agree to ~1e-12, σ is rounded to ~1e-16 (m, m/s, m/s²; per unit of the
# ratio of a cable's gap to the largest).
BLEND_SLACK = 1e-8
# An approach at the start begins at the winch lengths the node measured; the validator
# has the recorded states before the first point, the node perhaps a later one (m).
STATE_MATCH = 1e-6
# What the validator's match makes of a setpoint (the kinds on_curve reports apart): the
# model of its phase, an approach into it, a stop point (no phase), the stamp of a refused
# phase, a stamp before the first phase recorded.
KINDS = ('tracking', 'approach', 'stop', 'refused', 'before the first phase')
TRACKING, APPROACH, STOP, REFUSED, EARLY = range(len(KINDS))
# A pair of winch setpoints: both kinds (one name when they agree).
PAIR_KINDS = tuple(a if a == b else f'{a}/{b}' for a in KINDS for b in KINDS)


# -- checks of one setpoint topic -------------------------------------------------------

class ShapeCheck:
    """One point, the contract's joint names, l, l̇, l̈ for each joint."""

    def __init__(self, report, topic, names):
        self.report, self.topic, self.names = report, topic, names

    def feed(self, setpoints):
        """The mask of the well-formed rows of a window's setpoints."""
        self.report.checked('shape', self.topic, len(setpoints))
        bad = ~setpoints.well_formed
        if setpoints.names != self.names:
            bad[:] = True
        self.report.fail_all('shape', self.topic, setpoints.first + np.flatnonzero(bad),
                             functools.partial(self._violation, setpoints))
        return ~bad

    def _violation(self, setpoints, index):
        return MalformedSetpoint(self.topic, index, setpoints.problems.get(
            index, f'joint_names {list(setpoints.names)}, expected {list(self.names)}'))


class LimitsCheck:
    """Every setpoint, holds too, inside the winch limits."""

    def __init__(self, report, topic, columns, limits):
        self.report, self.topic, self.columns, self.limits = report, topic, columns, limits

    def feed(self, setpoints, rows):
        """`rows`: the well-formed rows of the window's setpoints."""
        inside = self.limits.within(setpoints.positions[rows], setpoints.velocities[rows],
                                    setpoints.accelerations[rows])
        self.report.checked('limits', self.topic, len(rows))
        self.report.fail_all('limits', self.topic, [
            (setpoints.first + rows[m], c) for m, c in zip(*np.nonzero(~inside))],
            functools.partial(self._violation, setpoints))

    def _violation(self, setpoints, item):
        index, column = item
        row = index - setpoints.first
        return OutsideLimits(self.topic, index, self.limits.violation(
            self.columns[column] + 1, *(float(x[row, column]) for x in (
                setpoints.positions, setpoints.velocities, setpoints.accelerations))))


def points_of(setpoints, rows):
    """The stream Points of a window's setpoint rows `rows`, due at stamp + time_from_start."""
    due = setpoints.stamp_ns[rows] + setpoints.from_start_ns[rows]
    positions, velocities, accelerations = (x[rows] for x in (
        setpoints.positions, setpoints.velocities, setpoints.accelerations))
    return [Point(int(due[m]), tuple(positions[m]), tuple(velocities[m]),
                  tuple(accelerations[m])) for m in range(len(rows))]


class StreamCheck:
    """Consecutive setpoints, in the order they were sent, keep the stream rules between
    points (vcable_ros.stream.step_violation: speed and implied acceleration between points
    due at stamp + time_from_start; pointwise limits are the limits check).  Carries the
    last two points."""

    def __init__(self, report, topic, columns, limits):
        self.report, self.topic, self.limits = report, topic, limits
        self.cables = tuple(c + 1 for c in columns)
        self.recent = []

    def feed(self, points, indices):
        """The Points of the window's well-formed setpoints in receive order, and their
        row indices in the bag."""
        for point, index in zip(points, indices):
            why = step_violation(self.limits, self.recent, point, self.cables)
            if why is not None:
                self.report.fail(StreamBreak(self.topic, int(index), point.due_ns, why),
                                 (int(index),))
            self.recent = [*self.recent[-1:], point]
        self.report.checked('stream', self.topic, len(points))


class JerkCheck:
    """Consecutive setpoints, in the order they were sent, change each cable's acceleration
    by at most jerk_max·Δt (vcable_ros.stream.jerk_violation, the stream's own rule): in
    stops, approaches, catch-ups and joins alike.  The worst figure is the largest
    |Δl̈|/(jerk_max·Δt).  Carries the last point.  Without a finite jerk_max (a bag
    recorded before it) nothing is judged: the row says why (`unchecked`)."""

    def __init__(self, report, topic, columns, limits, unchecked=None):
        self.report, self.topic, self.limits = report, topic, limits
        self.cables = tuple(c + 1 for c in columns)
        self.unchecked = unchecked
        self.last = None

    def feed(self, points, indices):
        """As StreamCheck.feed."""
        if self.unchecked is not None:      # the validator's finish says so in the row
            return
        worst = 0.0
        for point, index in zip(points, indices):
            last, self.last = self.last, point
            if last is None:
                continue
            dt = (point.due_ns - last.due_ns) * 1e-9
            if dt > 0.0:       # a point not later than the last is the stream check's
                worst = max(worst, *(abs(a - a_last) / (self.limits.jerk_max * dt)
                                     for a, a_last in zip(point.accels, last.accels)))
            why = jerk_violation(self.limits, last, point, self.cables)
            if why is not None:
                self.report.fail(JerkBreak(self.topic, int(index), point.due_ns, why),
                                 (int(index),))
        self.report.checked('jerk', self.topic, len(points), worst)


class RefusalsCheck:
    """No setpoint carries the stamp of a phase the configuration refuses."""

    def __init__(self, report, topic):
        self.report, self.topic = report, topic

    def feed(self, index, stamp, refused):
        """A setpoint that matches no accepted phase; `refused`: (phase, reason) of the
        refused phase of its stamp.  False when there is none (a hold candidate)."""
        if refused is None:
            return False
        phase, reason = refused
        self.report.fail(SetpointOfRefusedPhase(self.topic, index, stamp, phase, reason),
                         (index,))
        return True


class StampsCheck:
    """Setpoints come in phase order, each with its phase's stamp; carries the last one."""

    def __init__(self, report, topic):
        self.report, self.topic = report, topic
        self.last = None               # (phase, row) of the last setpoint matched to a phase

    def feed(self, phases, indices, stamps):
        """The matched setpoints: their phases, row indices and stamps, in row order."""
        self.report.checked('stamps', self.topic, len(phases))
        if self.last is not None:
            phases_c = np.concatenate(([self.last[0]], phases))
            indices_c = np.concatenate(([self.last[1]], indices))
        else:
            phases_c, indices_c = phases, indices
        shift = len(phases_c) - len(phases)

        def violation(m):
            return OutOfOrder(self.topic, indices_c[m], stamps[m - shift], phases_c[m],
                              indices_c[m - 1], phases_c[m - 1])

        self.report.fail_all('stamps', self.topic,
                             list(np.flatnonzero(np.diff(phases_c) <= 0) + 1), violation,
                             key=lambda m: (int(indices_c[m]),))
        self.last = (int(phases[-1]), int(indices[-1]))


class ValuesCheck:
    """l, l̇, l̈ equal the model's within the tolerance."""

    QUANTITIES = ('position', 'velocity', 'acceleration')

    def __init__(self, report, topic, names, columns, tolerance):
        self.report, self.topic, self.names = report, topic, names
        self.columns, self.tolerance = columns, tolerance

    def feed(self, recorded, model, phases, indices, stamps):
        """recorded, model: (positions, velocities, accelerations) of the matched
        setpoints and of their phases' model, (m, joints) each; phases, indices, stamps:
        the matched setpoints' phases, row indices and stamps."""
        worst = 0.0
        for quantity_index, quantity in enumerate(self.QUANTITIES):
            diff = np.abs(recorded[quantity_index] - model[quantity_index])
            diff = np.where(np.isnan(diff), np.inf, diff)
            worst = max(worst, float(diff.max()))
            bad = [(quantity_index, int(m), int(c))
                   for m, c in zip(*np.nonzero(diff > self.tolerance))]
            self.report.fail_all(
                'values', self.topic, bad,
                functools.partial(self._violation, recorded, model, diff, phases, indices,
                                  stamps), key=lambda item: (item[0], int(indices[item[1]]),
                                                             item[2]))
        self.report.checked('values', self.topic, 3 * len(phases) * len(self.columns), worst)

    def _violation(self, recorded, model, diff, phases, indices, stamps, item):
        quantity_index, m, c = item
        return ValueMismatch(self.topic, indices[m], phases[m], stamps[m], self.names[c],
                             self.QUANTITIES[quantity_index], recorded[quantity_index][m, c],
                             model[quantity_index][m, c], diff[m, c], self.tolerance)


class OnCurveCheck:
    """Every setpoint is a pose of the mechanism moving along its curve (vcable_ros.curve):
    within the tolerance of l(α) for some α, and l̇, l̈ those of a motion through it within
    the tolerances derived from that one.  Per kind of point the report gets the count, the
    points off the curve and the largest residuals."""

    QUANTITIES = (('length', 'm'), ('speed', 'm/s'), ('accel', 'm/s^2'))

    def __init__(self, report, topic, model, tolerance, kinds=KINDS):
        self.report, self.topic, self.model = report, topic, model
        self.tolerance, self.kinds = tolerance, kinds

    def feed(self, keys, dues, kinds, lengths, speeds, accels, label):
        """Points (N, 2) each; `keys` their sort keys (row indices, increasing), `dues`
        their due times, `kinds` indices into self.kinds; label(m): how the report names
        point m."""
        fit = curve_fit(self.model, lengths, speeds, accels, self.tolerance)
        residuals = (fit.residual_l, fit.residual_v, fit.residual_a)
        off = ~fit.on_curve
        self.report.checked('on_curve', self.topic, len(keys), float(fit.residual_l.max()))
        for kind in np.unique(kinds):
            rows = np.flatnonzero(kinds == kind)
            largest = {}
            for quantity, values in zip(self.QUANTITIES, residuals):
                m = int(rows[np.argmax(values[rows])])     # the first of equal ones (or a NaN)
                largest[quantity] = (float(values[m]), int(keys[m]), label(m))
            self.report.by_kind('on_curve', self.topic, self.kinds[kind], len(rows),
                                int(off[rows].sum()), largest)
        self.report.fail_all('on_curve', self.topic, list(np.flatnonzero(off)), lambda m: (
            OffCurve(self.topic, label(m), int(dues[m]), self.kinds[kinds[m]],
                     float(fit.alpha[m]), tuple(float(r[m]) for r in residuals),
                     (float(fit.tolerance_l[m]), float(fit.tolerance_v[m]),
                      float(fit.tolerance_a[m])))), key=lambda m: (int(keys[m]),))


class WinchPairs:
    """On the winch topics a pose needs both: their setpoints paired by due time (stamp +
    time_from_start) for on_curve.  Carries each topic's matched setpoints whose partner
    has not been matched yet; one a horizon older (receipt) than the newest match has none
    (the recorder receives a pair ms apart)."""

    def __init__(self, report, model, tolerance, horizon_ns):
        self.check = OnCurveCheck(report, WINCH_PAIR, model, tolerance, PAIR_KINDS)
        self.horizon_ns = horizon_ns
        self.waiting = [Rows(), Rows()]

    def add(self, cable, **cols):
        """Matched setpoints of winch `cable` (0, 1): j, recv, due, kind, pos, vel, acc."""
        self.waiting[cable].add(**cols)

    def pair(self, cutoff, final):
        """Check the pairs both of whose setpoints are matched; drop the setpoints received
        a horizon before `cutoff` (all when `final`) that found no partner."""
        first, second = (w.cols if len(w) else None for w in self.waiting)
        if first is not None and second is not None:
            _, a, b = np.intersect1d(first['due'], second['due'], return_indices=True)
            if len(a):
                order = np.argsort(first['j'][a], kind='stable')
                a, b = a[order], b[order]
                j1, j2 = first['j'][a], second['j'][b]
                self.check.feed(
                    j1, first['due'][a], first['kind'][a] * len(KINDS) + second['kind'][b],
                    *(np.stack((first[k][a], second[k][b]), -1) for k in ('pos', 'vel', 'acc')),
                    lambda m: f'{WINCH_SETPOINTS[0]}[{j1[m]}] + {WINCH_SETPOINTS[1]}[{j2[m]}]')
                for rows, paired in ((self.waiting[0], a), (self.waiting[1], b)):
                    rows.cols = {k: np.delete(v, paired) for k, v in rows.cols.items()}
        for rows in self.waiting:
            rows.take(len(rows) if final else rows.until('recv', cutoff - self.horizon_ns))


# -- checks over the phases and every setpoint topic -----------------------------------

class OnePerPhaseCheck:
    """Exactly one setpoint per accepted phase on each topic, settled a horizon after the
    phase; carries per topic when its first well-formed setpoint was received."""

    def __init__(self, report, topics, slack):
        self.report, self.slack = report, slack
        self.recorded_from = {topic: None for topic in topics}

    def recorded(self, topic, receive_times):
        low = int(receive_times.min())
        previous = self.recorded_from[topic]
        self.recorded_from[topic] = low if previous is None else min(previous, low)

    def settle(self, rows, columns, start_ns, end_ns, final, exempt):
        """The phases leaving the table: `rows` of it, `columns` topic -> its count column;
        `exempt(topic, phase)`: an accepted phase the node rightly left unserved."""
        if not rows or not len(rows['index']):
            return
        accepted, counts = rows['accepted'], rows['counts']
        tail_from = end_ns - self.slack * 1e9 if final else None
        start = (start_ns or 0) + 1e9
        for topic, column in columns.items():
            c = counts[:, column]
            recorded_from = (INT64_MAX if self.recorded_from[topic] is None
                             else self.recorded_from[topic])
            for m in np.flatnonzero(accepted & (c != 1)):
                phase, count, recv = int(rows['index'][m]), int(c[m]), rows['recv'][m]
                stamp = rows['stamp'][m]
                if count == 0:
                    late_start = recv < recorded_from and recv < start
                    if (tail_from is not None and recv >= tail_from) or late_start:
                        continue     # in flight when the recording started or stopped
                    if exempt(topic, phase):
                        continue     # stopping or held
                    self.report.fail(MissingSetpoint(topic, phase, stamp, rows['alpha'][m]),
                                     (phase,))
                else:
                    self.report.fail(ExtraSetpoints(topic, count, phase, stamp), (phase,))


class PhaseLog:
    """The recent phases as the stop rules need them: receipt, stamp, accepted by the
    replay, refused for a kind that stops (limit, tension under refuse), and refused for
    a kind that may stop (those, and the ones the node may have refused for their age
    first).  Rows in phase order; the validator drops those a horizon old."""

    def __init__(self):
        self.index = np.empty(0, np.int64)
        self.recv = np.empty(0, np.int64)
        self.stamp = np.empty(0, np.int64)
        self.accepted = np.empty(0, bool)
        self.stopping = np.empty(0, bool)
        self.may_stop = np.empty(0, bool)

    def add(self, index, recv, stamp, accepted, stopping, may_stop):
        self.index = np.concatenate((self.index, index))
        self.recv = np.concatenate((self.recv, recv))
        self.stamp = np.concatenate((self.stamp, stamp))
        self.accepted = np.concatenate((self.accepted, accepted))
        self.stopping = np.concatenate((self.stopping, stopping))
        self.may_stop = np.concatenate((self.may_stop, may_stop))

    def drop_before(self, recv_ns):
        keep = self.recv >= recv_ns
        self.index, self.recv, self.stamp = self.index[keep], self.recv[keep], self.stamp[keep]
        self.accepted, self.stopping = self.accepted[keep], self.stopping[keep]
        self.may_stop = self.may_stop[keep]

    def _after(self, phase, upto_phase=None, received_by=None, stamped_by=None):
        rows = self.index > phase
        if upto_phase is not None:
            rows &= self.index < upto_phase
        if received_by is not None:
            rows &= self.recv <= received_by
        if stamped_by is not None:
            rows &= self.stamp <= stamped_by
        return rows

    def stopping_after(self, phase, upto_phase=None, received_by=None, stamped_by=None,
                       may=False):
        """The first phase after `phase` (before `upto_phase`, received or stamped by the
        given times) refused for a kind that stops (`may`: that may stop), or None."""
        hits = np.flatnonzero(self._after(phase, upto_phase, received_by, stamped_by)
                              & (self.may_stop if may else self.stopping))
        return int(self.index[hits[0]]) if len(hits) else None

    def accepted_after(self, phase, upto_phase=None, received_by=None, received_after=None,
                       stamped_by=None):
        """The first phase the replay accepts after `phase` (and the other bounds), or None."""
        rows = self._after(phase, upto_phase, received_by, stamped_by) & self.accepted
        if received_after is not None:
            rows &= self.recv > received_after
        hits = np.flatnonzero(rows)
        return int(self.index[hits[0]]) if len(hits) else None

    def received(self, phase):
        return int(self.recv[np.searchsorted(self.index, phase)])

    def longest_gap(self, from_ns, to_ns):
        """The longest stretch of [from_ns, to_ns] (receipt) without an accepted phase."""
        recv = self.recv[self.accepted & (self.recv > from_ns) & (self.recv < to_ns)]
        return int(np.diff(np.concatenate(([from_ns], recv, [to_ns]))).max())


def _equal(point, other, tolerance):
    return all(abs(a - b) <= tolerance for x, y in (
        (point.lengths, other.lengths), (point.speeds, other.speeds),
        (point.accels, other.accels)) for a, b in zip(x, y))


class StopsCheck:
    """The stream's stops, holds and approaches on one topic, point by point in the order
    sent (vcable_ros.stream.SetpointStream; the validator's doc says what is checked).
    Carries the topic's mode (run, stopping, held), its last point, the last served phase,
    the approach under way and the held stretches of phases (for one_per_phase)."""

    def __init__(self, report, topic, limits, phases, *, timeout_ns, slack_ns, rejoin,
                 tolerance, model, period, first_at=None, pose_tolerance=STATE_MATCH,
                 requests=()):
        self.report, self.topic, self.limits, self.phases = report, topic, limits, phases
        # Receipts of the IK node's transitions out of active (deactivate, shutdown), the
        # first of them not yet the cause of a stop.
        self.requests, self._next_request = requests, 0
        # rejoin: {'fault': fault_rejoin, 'stall': stall_rejoin} (manual or auto).
        self.timeout_ns, self.slack_ns, self.rejoin = timeout_ns, slack_ns, rejoin
        self.tolerance, self.pose_tolerance = tolerance, pose_tolerance
        self.cables, self.bounds = model, CurveBounds(model, limits, period)
        self.cause = None              # of the stop under way or held: 'fault' or 'stall'
        self.first_at = first_at       # where the winches were measured before the first point
        self.mode = 'run'
        self.last = None               # the last Point
        self.before_last = None        # the Point before it
        self.served = None             # (phase, receipt) of the last phase point
        self.origin = None             # lengths the approach under way started from
        self.rest_ns = None            # stamp of the stop's point at rest (held)
        self.held = []                 # (after phase, rejoin phase or None): held phases
        self.stops = self.approaches = 0

    def exempt(self, phase):
        """Phase `phase` may go unserved: it came while stopping or held."""
        return any(after < phase and (until is None or phase < until)
                   for after, until in self.held)

    def feed(self, index, point, phase, model, recv, stamp):
        """One setpoint: its row index, Point, its accepted phase (or None: a stop point)
        and that phase's model Point, its receipt and stamp (a stop point's: the node-clock
        time of the tick that sent it).  True when it is an approach point (not the model;
        the values check skips it)."""
        approach = False
        if phase is None:
            self._stop_point(index, point, stamp)
        else:
            approach = self._phase_point(index, point, phase, model, recv)
        self.before_last, self.last = self.last, point
        return approach

    def preceding(self, point):
        """A point sent before the bag's first phase: unjudged, the last point of what
        follows (a bag that begins inside an approach continues it)."""
        self.before_last, self.last = self.last, point

    # -- stops -------------------------------------------------------------------------

    def _stop_point(self, index, point, stamp):
        if self.mode == 'held' or self.last is None:
            why = ('the stop before it had come to rest' if self.last is not None
                   else 'no point before it to stop from')
            self.report.fail(UnexpectedStop(self.topic, index, stamp, why), (index,))
            return
        if self.mode == 'run':
            cause = self._cause(stamp)
            if cause is None:
                self.report.fail(UnexpectedStop(self.topic, index, stamp, (
                    f'no refusal that stops after phase {self.served[0]}, no deactivate or '
                    f'shutdown, and the input was not quiet for input_timeout '
                    f'({self.timeout_ns * 1e-9:g} s) while moving')), (index,))
                return
            self.mode, self.origin = 'stopping', None
            self.cause = {'watchdog': 'stall', 'request': 'request'}.get(cause, 'fault')
            if cause == 'request':
                self._next_request += 1
            self.stops += 1
            self.held.append((self.served[0] if self.served else -1, None))
        why = self._deceleration(self.last, point)
        if why is not None:
            self.report.fail(StopNotDecelerating(self.topic, index, stamp, why), (index,))
        if point.at_rest:
            self.mode, self.rest_ns = 'held', stamp

    def _cause(self, tick_ns):
        """Why a stop may begin at the node-clock time `tick_ns`, or None.  A refused
        phase that causes it was received (by the node) before the tick, and its stamp is
        earlier still: exact on one clock, where the recorder's receipt is ms late."""
        phase, recv = self.served if self.served else (-1, None)
        # A request before the last phase served stopped nothing (it came at rest).
        while (recv is not None and self._next_request < len(self.requests)
               and self.requests[self._next_request] < recv - self.slack_ns):
            self._next_request += 1
        if (self._next_request < len(self.requests)
                and self.requests[self._next_request] <= tick_ns + self.slack_ns):
            return 'request'
        by = dict(received_by=tick_ns + self.slack_ns, stamped_by=tick_ns)
        if self.phases.stopping_after(phase, may=True, **by) is not None:
            return 'refusal'
        # A valid phase after the last served one and not served itself: refused as
        # discontinuous (or stamp_age, which the receipt times cannot tell apart).
        if self.phases.accepted_after(phase, **by) is not None:
            return 'discontinuous'
        if recv is not None and not self.last.at_rest and \
                tick_ns - recv >= self.timeout_ns - self.slack_ns:
            return 'watchdog'
        return None

    def _deceleration(self, last, point):
        """Why `point` is not the next point of a stop along the curve from `last`, or None:
        both are poses, and the phase rate α̇ (common to both cables: l̇ = l′α̇) keeps its
        sign and shrinks, by at most what the phase can lose in Δt, while α̈ opposes it.
        Cable speeds alone may grow in a stop: l′ changes along the curve.  A one-cable
        topic has no phase to read: cable_setpoints carries the check."""
        if len(point.lengths) != 2:
            return None
        (_, rate0, _), (_, rate1, accel1) = (
            curve_fit(self.cables, p.lengths, p.speeds, p.accels)[:3] for p in (last, point))
        if abs(rate1) > abs(rate0) + STOP_SPEED_SLACK or rate0 * rate1 < -STOP_SPEED_SLACK ** 2:
            return f'phase rate {rate0:.6f} -> {rate1:.6f} rad/s does not slow down'
        if accel1 * rate1 > STOP_SPEED_SLACK ** 2:
            return f'phase acceleration {accel1:.6f} rad/s^2 speeds it up'
        return None

    # -- phase points ------------------------------------------------------------------

    def _phase_point(self, index, point, phase, model, recv):
        joins = _equal(point, model, self.tolerance)
        starts = not joins and self._at_start(point)
        running = self.mode == 'run'
        if self.mode == 'stopping':
            self.report.fail(ServedWhileHeld(self.topic, index, phase,
                                             'before its stop came to rest'), (index,))
            self.mode = 'run'
        elif self.mode == 'held':
            at_held = self.last is not None and _same_place(point, self.last, self.tolerance)
            if not (starts or (joins and point.at_rest and at_held)):
                self.report.fail(ServedWhileHeld(self.topic, index, phase, (
                    'while held, not by an approach from rest at the held lengths')),
                    (index,))
            elif self.rejoin[self.cause] == 'auto':
                after = self.held[-1][0]
                missed = self.phases.accepted_after(after, upto_phase=phase,
                                                    received_after=self.rest_ns + self.slack_ns)
                if missed is not None:
                    self.report.fail(HeldTooLong(self.topic, missed, phase), (1, missed))
            self.held[-1] = (self.held[-1][0], phase)
            self.mode = 'run'
        elif self.served is not None and self.origin is None:
            self._missing_stop(phase, recv)
        if running and self.origin is None and not (joins or starts) and self.last is not None:
            # Leaving the model while tracking: only where its point cannot come next.
            if self._followable(model) is None:
                self.report.fail(BadApproach(self.topic, index, phase), (index,))
            starts = True
        self.served = (phase, recv)
        if self.origin is None and starts:
            self.origin = point.lengths
            self.approaches += 1
        if self.origin is None:
            return False
        # An approach point is the commanded phase's pose: the on_curve check judges it,
        # the stream check its steps.
        if joins:
            self.origin = None
        return not joins

    def _followable(self, model):
        """Why the model's point could not follow the last points (the stream then moves
        toward it instead), or None: it breaks the rules after them, or no stop along the
        curve is sure from the rate the stream would then imply (the chord from the last
        point advanced half a step at its α̈; curve_bounds: the IK node's own bound; a
        point at rest needs none).  A one-cable topic has no phase, and the stream leaves
        the model for either cable's sake: cable_setpoints carries the check."""
        if len(model.lengths) != 2:
            return 'one cable of two: judged on cable_setpoints'
        previous = [p for p in (self.before_last, self.last) if p is not None]
        why = step_violation(self.limits, previous, model)
        if why is not None or model.at_rest:
            return why
        (alpha, _, accel), (alpha_last, _, _) = (
            curve_fit(self.cables, p.lengths, p.speeds, p.accels)[:3] for p in (model, self.last))
        alpha_last += TWO_PI * round((alpha - alpha_last) / TWO_PI)
        dt = (model.due_ns - self.last.due_ns) * 1e-9
        rate = (alpha - alpha_last) / dt + 0.5 * accel * dt
        return None if self.bounds.stoppable(alpha, rate) else 'no stop sure from it'

    def _at_start(self, point):
        """An approach may start here: at rest at the pose of the winch lengths measured
        before the first point (to pose_tolerance), or one step of at most accel_max from
        rest at the last point: the stream starts from rest one stream period before its
        first point, however long it was at rest."""
        if self.last is None:
            return point.at_rest and self.first_at is not None and all(
                abs(a - b) <= self.pose_tolerance for a, b in zip(point.lengths, self.first_at))
        dt = min((point.due_ns - self.last.due_ns) * 1e-9, self.bounds.step)
        reach = 0.5 * self.limits.accel_max * dt * dt + self.tolerance
        return self.last.at_rest and all(
            abs(a - b) <= reach for a, b in zip(point.lengths, self.last.lengths))

    @property
    def moving_since_served(self):
        """Running, not at rest after the last phase point: a quiet input from there is a
        missing stop (the phase log must keep the phases since)."""
        return (self.mode == 'run' and self.served is not None and self.last is not None
                and not self.last.at_rest)

    def _missing_stop(self, phase, recv):
        """Between two phase points of a run, no refusal that stops and no quiet input while
        moving longer than the watchdog's latest (1.25·input_timeout + slack)."""
        served, served_recv = self.served
        if phase == served + 1:     # the common case, without a look at the phase log
            if not self.last.at_rest and recv - served_recv > 1.25 * self.timeout_ns + \
                    self.slack_ns:
                self._quiet(served_recv, recv)
            return
        refused = self.phases.stopping_after(served, upto_phase=phase)
        if refused is not None and not self._waiting(refused):
            self.report.fail(MissingStop(self.topic, served, (
                f'phase {refused} is refused for a kind that stops, yet phase {phase} is '
                f'served next')), (0, served))
        elif not self.last.at_rest:
            self._quiet(served_recv, recv)

    def _waiting(self, refused):
        """At rest with the input quiet for input_timeout before phase `refused`: the node
        was waiting, not tracking, and a refusal then stops nothing."""
        return self.last.at_rest and self.phases.longest_gap(
            self.served[1], self.phases.received(refused)) > self.timeout_ns + self.slack_ns

    def _quiet(self, from_ns, to_ns):
        gap = self.phases.longest_gap(from_ns, to_ns)
        if gap > 1.25 * self.timeout_ns + self.slack_ns:
            self.report.fail(MissingStop(self.topic, self.served[0], (
                f'no valid phase for {gap * 1e-9:.3f} s while moving, beyond 1.25 x '
                f'input_timeout ({self.timeout_ns * 1e-9:g} s) + slack')), (0, self.served[0]))

    def end(self, end_ns):
        """The bag ends: a run that was moving must have stopped if the input went quiet,
        and a refusal that stops must have been followed by a stop."""
        if self.mode != 'run' or self.served is None:
            return
        served, recv = self.served
        refused = self.phases.stopping_after(served, received_by=end_ns - self.slack_ns)
        if refused is not None and not self._waiting(refused):
            self.report.fail(MissingStop(self.topic, served, (
                f'phase {refused} is refused for a kind that stops and no stop follows')),
                (0, served))
        elif not self.last.at_rest:
            self._quiet(recv, end_ns)


def _same_place(point, other, tolerance):
    return all(abs(a - b) <= tolerance for a, b in zip(point.lengths, other.lengths))


class TrackingCheck:
    """The measured length of one winch against its setpoint (extrapolated to the state's
    stamp with its l̇) while the setpoints run steadily.  Carries the states not checked
    yet, the setpoints they may need (in stamp order), and the last setpoint dropped."""

    def __init__(self, report, topic, setpoint_topic, names, tolerance, period_sample,
                 horizon_ns):
        self.report, self.topic, self.setpoint_topic = report, topic, setpoint_topic
        self.names, self.tolerance = names, tolerance
        self.period_sample, self.horizon_ns = period_sample, horizon_ns
        self.states = Rows()           # states not checked yet
        self.setpoints = Rows()        # setpoints kept, in stamp order (stable)
        self.previous = None           # (stamp, position, velocity, segment start) of the
        #                                last setpoint dropped
        self.period = None
        self.checked_to = None         # the latest stamp of a state checked

    def add_states(self, states):
        # Rows with other joint names hold NaN, which tracking skips.
        problems = states.problems
        self.report.fail_all('tracking', self.topic, sorted(problems), lambda j: (
            MalformedState(self.topic, j, problems[j], self.names)))
        self.states.add(j=states.first + np.arange(len(states)), stamp=states.stamp_ns,
                        pos=states.positions[:, 0], recv=states.recv_ns)

    def add_setpoints(self, setpoints):
        ok = setpoints.well_formed
        # A winch follows a setpoint at its due time, stamp + time_from_start.
        due = setpoints.stamp_ns[ok] + setpoints.from_start_ns[ok]
        self.setpoints.add(stamp=due, pos=setpoints.positions[ok, 0],
                           vel=setpoints.velocities[ok, 0], recv=setpoints.recv_ns[ok])
        order = np.argsort(self.setpoints.cols['stamp'], kind='stable')
        self.setpoints.cols = {k: v[order] for k, v in self.setpoints.cols.items()}

    def check(self, cutoff, final):
        """Check the states received before `cutoff` (all of them when `final`)."""
        kept = self.setpoints
        if self.period is None:
            stamps = kept.cols['stamp'] if len(kept) else np.empty(0, np.int64)
            if len(stamps) > self.period_sample:
                self.period = float(np.median(np.diff(stamps[:self.period_sample + 1])))
            elif final and len(stamps) >= 3:
                self.period = float(np.median(np.diff(stamps)))
            else:
                return
        period = self.period
        states = self.states.take(len(self.states) if final
                                  else self.states.until('recv', cutoff))
        setpoint_stamps, setpoint_positions, setpoint_velocities = (
            kept.cols[k] if len(kept) else np.empty(0) for k in ('stamp', 'pos', 'vel'))
        if self.previous is not None:
            setpoint_stamps = np.concatenate(([self.previous[0]], setpoint_stamps)).astype(
                np.int64)
            setpoint_positions = np.concatenate(([self.previous[1]], setpoint_positions))
            setpoint_velocities = np.concatenate(([self.previous[2]], setpoint_velocities))
        n = len(setpoint_stamps)
        if not n:
            return
        # Steady stretches: setpoints at most two periods apart and in motion (a hold or a
        # gap restarts the settling time).
        breaks = np.concatenate(([True], np.diff(setpoint_stamps) > 2 * period)) | \
            np.concatenate(([False], (setpoint_velocities[1:] == 0)
                            & (setpoint_velocities[:-1] != 0)))
        start_index = np.maximum.accumulate(np.where(breaks, np.arange(n), 0))
        segment_start = setpoint_stamps[start_index]
        if self.previous is not None:
            segment_start[start_index == 0] = self.previous[3]
        if states and len(states['j']):
            self._check_states(states, setpoint_stamps, setpoint_positions,
                               setpoint_velocities, segment_start, period)
        if final:
            return
        # Drop the setpoints before the one each state still to come needs.
        if len(self.states):
            needed_from = int(self.states.cols['stamp'].min())
        else:
            needed_from = self.checked_to
        offset = 1 if self.previous is not None else 0
        # p: the setpoint (index in setpoint_*) that becomes `previous`; those before it
        # are dropped.
        p = offset + kept.until('recv', cutoff - self.horizon_ns) - 1   # a horizon old
        if needed_from is not None:
            p = max(p, int(np.searchsorted(setpoint_stamps, needed_from, side='right')) - 1)
        drop = p + 1 - offset
        if drop > 0:
            self.previous = (int(setpoint_stamps[p]), float(setpoint_positions[p]),
                             float(setpoint_velocities[p]), int(segment_start[p]))
            kept.take(drop)

    def _check_states(self, states, setpoint_stamps, setpoint_positions, setpoint_velocities,
                      segment_start, period):
        t, measured, indices = states['stamp'], states['pos'], states['j']
        last = np.searchsorted(setpoint_stamps, t, side='right') - 1
        valid = last >= 0
        last = np.maximum(last, 0)
        dt = (t - setpoint_stamps[last]) * 1e-9
        steady = valid & (dt <= 2 * period * 1e-9) & \
            ((t - segment_start[last]) * 1e-9 >= SETTLE) & np.isfinite(measured)
        target = setpoint_positions[last] + setpoint_velocities[last] * dt
        error = np.abs(measured - target)
        rows = np.flatnonzero(steady)
        self.report.checked('tracking', self.topic, len(rows),
                            float(error[rows].max()) if len(rows) else None)
        self.report.fail_all(
            'tracking', self.topic, list(rows[error[rows] > self.tolerance]), lambda r: (
                TrackingError(self.topic, indices[r], t[r], measured[r], target[r], error[r],
                              self.tolerance)), key=lambda r: (int(indices[r]),))
        self.checked_to = int(t.max()) if self.checked_to is None else max(self.checked_to,
                                                                           int(t.max()))


# -- the phases ------------------------------------------------------------------------

class TensionsCheck:
    """Opt-in (vcable_validate --tensions): every phase the IK node sends to the winches
    has a pair of taut cable tensions (docs/model.md section 6)."""

    def __init__(self, report, topic):
        self.report, self.topic = report, topic

    def feed(self, phases, accepted, tensions):
        """A window's phases, the accepted mask and the Tensions of every row."""
        rows = np.flatnonzero(accepted)
        deficit = -tensions.margin[rows]
        self.report.checked('tensions', self.topic, len(rows),
                            float(deficit.max()) if len(rows) else None)
        self.report.fail_all(
            'tensions', self.topic, list(rows[~tensions.feasible[rows]]),
            lambda r: NoTautTensions(self.topic, phases.first + int(r), int(phases.stamp_ns[r]),
                                     float(phases.positions[r, 0]),
                                     tensions.row(r).violation()),
            key=lambda r: (phases.first + int(r),))
