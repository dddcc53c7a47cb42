"""The checks of vcable_validate, one class each with its own carry-over.

A check is fed the stretch of the bag a window brings and keeps what it needs from the
windows before; what it finds goes to the Report as a violation record (violations.py)
that formats itself when printed.  The validator (validator.py) matches setpoints to
phases and hands each check its part.
"""

import bisect
import functools

import numpy as np

from ..stream import Point, step_violation
from .rows import INT64_MAX, INT64_MIN, Rows
from .violations import (
    ExtraSetpoints,
    MalformedSetpoint,
    MalformedState,
    MissingHold,
    MissingSetpoint,
    NoTautTensions,
    OutOfOrder,
    OutsideLimits,
    SecondHold,
    SetpointOfRefusedPhase,
    StreamBreak,
    TrackingError,
    UnexpectedHold,
    ValueMismatch,
    WrongHold,
)

# After a jump in the setpoints (the end of a run of refusals, a hold) the simulated winch
# needs up to ~2 s, accel-limited, to settle on them again; measured on bags/: within
# 1.5 mm after 2 s, 3 cm at 0.5 s.  Tracking is checked only in steady stretches.
SETTLE = 2.0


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


class StreamCheck:
    """Consecutive setpoints, in the order they were sent, keep the stream rules between
    points (vcable_ros.stream.step_violation: speed and implied acceleration between points
    due at stamp + time_from_start; pointwise limits are the limits check).  Carries the
    last two points."""

    def __init__(self, report, topic, columns, limits):
        self.report, self.topic, self.limits = report, topic, limits
        self.cables = tuple(c + 1 for c in columns)
        self.recent = []

    def feed(self, setpoints, rows):
        """`rows`: the well-formed rows of the window's setpoints, in receive order."""
        due = setpoints.stamp_ns[rows] + setpoints.from_start_ns[rows]
        positions, velocities, accelerations = (x[rows] for x in (
            setpoints.positions, setpoints.velocities, setpoints.accelerations))
        for m in range(len(rows)):
            point = Point(int(due[m]), tuple(positions[m]), tuple(velocities[m]),
                          tuple(accelerations[m]))
            why = step_violation(self.limits, self.recent, point, self.cables)
            if why is not None:
                index = setpoints.first + int(rows[m])
                self.report.fail(StreamBreak(self.topic, index, int(due[m]), why), (index,))
            self.recent = [*self.recent[-1:], point]
        self.report.checked('stream', self.topic, len(rows))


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

    def settle(self, rows, columns, start_ns, end_ns, final):
        """The phases leaving the table: `rows` of it, `columns` topic -> its count column."""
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
                    self.report.fail(MissingSetpoint(topic, phase, stamp, rows['alpha'][m]),
                                     (phase,))
                else:
                    self.report.fail(ExtraSetpoints(topic, count, phase, stamp), (phase,))


class HoldWindow:
    """When a watchdog hold may come after accepted phase `phase` (see the validator's doc)."""

    __slots__ = ('phase', 'stamp', 'earliest', 'latest', 'required', 'lengths')

    def __init__(self, phase, stamp, earliest, latest, required, lengths):
        self.phase, self.stamp, self.earliest, self.latest = phase, stamp, earliest, latest
        self.required, self.lengths = required, lengths


class HoldsCheck:
    """A hold (last lengths, zero l̇, l̈) exactly where the input stopped for more than
    input_timeout while moving, at most 1.25 timeouts after the last accepted phase (±
    slack); none elsewhere.  Carries the hold windows not settled yet, the last accepted
    phase, and per topic the hold candidates not yet placed and the holds found."""

    def __init__(self, report, topics, timeout_ns, slack_ns, tolerance):
        self.report, self.tolerance = report, tolerance
        self.timeout_ns, self.slack_ns = timeout_ns, slack_ns
        self.windows, self.window_starts = [], []
        self.last_accepted = None      # (phase, stamp, moving, lengths)
        self.required = 0              # hold windows that must hold a hold
        self.candidates = {topic: [] for topic in topics}   # (row, stamp, pos, vel, acc)
        self.found = {topic: {} for topic in topics}        # phase -> row of its hold

    def accepted(self, phases, stamps, moving, lengths, end_ns=None):
        """Hold windows of the accepted phases before each of these (and of the last one,
        given the end of the bag)."""
        if self.last_accepted is not None:
            phase0, stamp0, moving0, lengths0 = self.last_accepted
            phases, stamps = np.concatenate(([phase0], phases)), np.concatenate(([stamp0],
                                                                                 stamps))
            moving = np.concatenate(([moving0], moving))
            lengths = np.concatenate(([lengths0], lengths))
        if not len(phases):
            return
        timeout, slack = self.timeout_ns, self.slack_ns
        gaps = np.diff(stamps)
        hits = list(np.flatnonzero(moving[:-1] & (gaps > timeout - slack)))
        if end_ns is not None and moving[-1] and end_ns - stamps[-1] > timeout - slack:
            hits.append(len(phases) - 1)
        for h in hits:
            following = stamps[h + 1] if h + 1 < len(phases) else None
            gap = (following if following is not None else end_ns) - stamps[h]
            earliest = stamps[h] + timeout - slack
            latest = stamps[h] + 1.25 * timeout + slack
            if following is not None:
                latest = min(latest, following + slack)
            required = bool(gap > 1.25 * timeout + slack)
            self.windows.append(HoldWindow(int(phases[h]), int(stamps[h]), int(earliest),
                                           int(latest), required, lengths[h]))
            self.window_starts.append(int(earliest))
            self.required += required
        self.last_accepted = (phases[-1], stamps[-1], moving[-1], lengths[-1])

    def end(self, end_ns):
        """The hold window of the last accepted phase, now that the bag's end is known."""
        if self.last_accepted is not None:
            phase, stamp, moving, lengths = self.last_accepted
            self.last_accepted = None
            self.accepted(np.array([phase]), np.array([stamp]), np.array([moving]),
                          np.array([lengths]), end_ns=end_ns)

    def candidate(self, topic, index, stamp, positions, velocities, accelerations):
        """A setpoint that matches no phase: a hold, or a violation."""
        self.candidates[topic].append((index, stamp, positions, velocities, accelerations))

    def place(self, topic, columns, final):
        """Hold candidates in row order, as far as the hold windows before them are known."""
        candidates = self.candidates[topic]
        if not candidates:
            return
        known = INT64_MAX if final else (self.last_accepted[1] if self.last_accepted is not None
                                         else INT64_MIN)
        found, columns = self.found[topic], list(columns)
        placed = 0
        for index, stamp, positions, velocities, accelerations in candidates:
            if stamp >= known:
                break
            placed += 1
            w = bisect.bisect_right(self.window_starts, stamp) - 1
            window = self.windows[w] if w >= 0 else None
            if window is None or not stamp <= window.latest:
                self.report.fail(UnexpectedHold(topic, index, stamp), (0, index))
                continue
            phase = window.phase
            if phase in found:
                self.report.fail(SecondHold(topic, index, phase, found[phase]), (0, index))
                continue
            found[phase] = index
            expected = window.lengths[columns]
            error = np.abs(positions - expected)
            if not (error <= self.tolerance).all() or np.any(velocities != 0.0) or \
                    np.any(accelerations != 0.0):
                self.report.fail(WrongHold(topic, index, phase, positions, velocities,
                                           accelerations, expected), (0, index))
        del candidates[:placed]

    def prune(self, horizon, final):
        """Settle the hold windows no hold can come for any more (those before `horizon`):
        `required` ones without a hold are violations."""
        if not self.windows or (not final and any(self.candidates.values())):
            return
        if final:
            horizon = INT64_MAX
        elif horizon is None:
            return
        drop = 0
        for window in self.windows:
            if not window.latest < horizon:
                break
            drop += 1
            for topic, found in self.found.items():
                if window.required and window.phase not in found:
                    self.report.fail(MissingHold(topic, window), (1, window.phase))
                found.pop(window.phase, None)
        del self.windows[:drop], self.window_starts[:drop]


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
