"""Recompute every setpoint of a recorded run and check the IK node's rules, window by window.

From the recorded phases and the run's configuration (config.py) the validator replays
the IK node's decisions with the vectorised model (replay.py): which phases are refused
(shape, non-finite, stale stamp, stamp age, limits, tensions under refuse) and which
refusals stop the stream.  Then, on each of winch_1/setpoint, winch_2/setpoint and
cable_setpoints, the checks of checks.py:

  shape          one point, the right joint names, l, l̇, l̈ for each
  refusals       no setpoint carries the stamp of a phase the configuration refuses
  one_per_phase  exactly one setpoint per accepted phase
  stamps         setpoints come in phase order, each with its phase's stamp
  values         l, l̇, l̈ equal the model's within the tolerance
  limits         every setpoint (holds too) inside the winch limits
  on_curve       every setpoint is a pose moving along the curve (vcable_ros.curve): l(α)
                 for some α within the tolerance, l̇ = l′α̇ and l̈ = l′α̈ + l″α̇² for some
                 α̇, α̈ within tolerances derived from it; on the winch topics for the
                 pairs of their setpoints due at the same time (winch_1+2/setpoint); the
                 largest residuals per kind of point (tracking, approach, stop, ...)
  stream         between consecutive setpoints (due at stamp + time_from_start) the step
                 within speed_max and the implied acceleration within accel_max
                 (vcable_ros.stream's rules): a winch following them never has to jump
  jerk           between consecutive setpoints each cable's l̈ changes by at most
                 jerk_max·Δt (vcable_ros.stream.jerk_violation), stops and approaches
                 alike; the worst figure is the largest |Δl̈|/(jerk_max·Δt); not checked
                 without a finite jerk_max (a bag recorded before it: give --jerk-max)
  stops          a setpoint matching no phase is a stop point: it has a cause (a
                 refusal that stops or a valid phase left unserved, stamped before the
                 stop, or no valid phase for input_timeout while moving), decelerates
                 (|l̇| shrinks by at most accel_max·Δt, l̈ opposes l̇) and ends at rest;
                 a stopping refusal or a quiet input (1.25·input_timeout + slack) while
                 moving is followed by a stop
  held           after a stop no phase is served until a rejoin by an approach from rest
                 at the held lengths (rejoin auto: the first valid phase after rest)
  approaches     a phase point leaves the model only where the model's point could not
                 follow the last ones (the stream rules, or no stop sure from it: the IK
                 node's curve_bounds); the points until it joins are poses (on_curve)

and, where winch_i/state is recorded, `tracking`: the measured length against the
setpoint (extrapolated to the state's stamp with its l̇) while the setpoints run
steadily, within the state tolerance.  Opt-in (`tensions=True`, vcable_validate
--tensions), on the phases: `tensions`, every phase the IK node sends to the winches has a
pair of taut cable tensions under the run's (or the given) dynamics.

The bag is streamed, not loaded whole: read in receive-time order in windows
(reader.open_bag), each window checked vectorised with what the checks need carried over
from the windows before, so peak memory is flat in the bag's length and the report is the
same for any window size.
"""

import collections

import numpy as np

from ..contract import CABLE_SETPOINTS, JOINT_NAMES, PHASE, SETPOINTS, STATES, WINCH_SETPOINTS
from ..stream import Point
from .checks import (
    APPROACH,
    EARLY,
    REFUSED,
    STOP,
    TRACKING,
    JerkCheck,
    LimitsCheck,
    OnCurveCheck,
    OnePerPhaseCheck,
    PhaseLog,
    RefusalsCheck,
    ShapeCheck,
    StampsCheck,
    StopsCheck,
    StreamCheck,
    TensionsCheck,
    TrackingCheck,
    ValuesCheck,
    WinchPairs,
    points_of,
)
from .config import load_config, with_overrides
from .errors import BagError
from .reader import WINDOW, Window, open_bag
from .replay import replay_ik
from .report import WINCH_PAIR, Report
from .rows import INT64_MAX, INT64_MIN, Rows
from .violations import NotRecorded

TOLERANCE = 1e-9
# Timing slack for the watchdog (s): the recorder's receipt times stand in for the IK
# node's, and a loaded machine delays timers by a few ms.
TIMING_SLACK = 0.05
# Winch tracking (m): the bundled simulator follows a setpoint inside its limits with
# feed-forward speed plus 20/s position feedback, one 10 ms step behind: at ≤ 0.5 m/s
# that is ≤ 5 mm (measured on bags/: ≤ 1.5 mm); a real winch's is its own (--state-tolerance).
STATE_TOLERANCE = 0.005
# Streaming: a setpoint is matched against the phases once the bag has been read this far
# (receive time, s) past it, and a phase settled (one_per_phase) as far again after that.
# The recorder receives a setpoint ms after its phase; 5 s leaves room for a loaded machine.
HORIZON = 5.0
# Tracking: the setpoint period is the median step of the first PERIOD_SAMPLE setpoint
# stamps of the topic (all of them in a shorter bag).
PERIOD_SAMPLE = 4096

# Per setpoint topic: the model columns (cables) it carries.
COLUMNS = {name: cols for name, cols in zip(SETPOINTS, ((0,), (1,), (0, 1)))}


class SetpointTopic:
    """One setpoint topic: what it has brought so far, and its checks."""

    def __init__(self, report, name, column, config, tolerance, phase_log, slack, requests):
        self.name, self.column = name, column
        self.names, self.cols = JOINT_NAMES[name], COLUMNS[name]
        self.count = 0                 # messages seen
        self.pending = Rows()          # well-formed rows not matched against phases yet
        self.newest = None             # newest stamp matched so far
        self.shape = ShapeCheck(report, name, self.names)
        self.limits = LimitsCheck(report, name, self.cols, config.limits)
        self.refusals = RefusalsCheck(report, name)
        self.stamps = StampsCheck(report, name)
        self.values = ValuesCheck(report, name, self.names, self.cols, tolerance)
        self.stream = StreamCheck(report, name, self.cols, config.limits)
        self.jerk = JerkCheck(report, name, self.cols, config.limits, config.jerk_unchecked)
        # The winch topics' setpoints are checked on the curve in pairs (WinchPairs).
        self.on_curve = (OnCurveCheck(report, name, config.model, tolerance)
                         if name == CABLE_SETPOINTS else None)
        self.stops = StopsCheck(report, name, config.limits, phase_log,
                                timeout_ns=int(config.timeout * 1e9), slack_ns=int(slack * 1e9),
                                rejoin=config.rejoin, tolerance=tolerance,
                                model=config.model, period=config.period,
                                pose_tolerance=config.pose_tolerance, requests=requests)


class Validator:
    """The checks of the module doc over a bag fed window by window (`feed`, then `finish`).

    The validator carries the newest well-formed phase stamp (stale phases) and the recent
    phases with their model values and per-topic setpoint counts; each check carries its
    own (checks.py).  A setpoint is matched once the bag has been read `horizon` seconds
    (receive time) past it, and a phase is settled `horizon` after that: a setpoint
    recorded more than `horizon` away from its phase would be missed (the recorder's
    receipts are ms apart).  Holds are placed exactly: once a later accepted phase is
    known (phases are accepted in stamp order) or at the end.  Memory is bounded by the
    window plus `horizon` seconds of messages, whatever the bag's length.
    """

    def __init__(self, config, tolerance=TOLERANCE, state_tolerance=STATE_TOLERANCE,
                 slack=TIMING_SLACK, horizon=HORIZON, period_sample=PERIOD_SAMPLE,
                 topics=None, tensions=False, requests=()):
        self.config, self.tolerance = config, tolerance
        self.requests = requests       # receipts of the IK node's transitions out of active
        self.period_sample = period_sample
        self.state_tolerance, self.slack = state_tolerance, slack
        self.horizon_ns = int(max(horizon, 2 * slack) * 1e9)
        self.report = Report()
        self.phase_log = PhaseLog()
        self.measured = [None, None]   # the last winch states received before any setpoint
        self.uncertain = set()         # accepted phases the node may have refused (stamp_age)
        self.tensions = TensionsCheck(self.report, PHASE) if tensions else None
        self.pairs = None              # WinchPairs, once both winch topics are known
        self.topics = None if topics is None else self._setup(topics)
        self.n_phases = self.n_accepted = self.n_refused = 0
        self.newest = None
        self.first_phase_stamp = None
        self.table = Rows()            # recent phases
        self.refused = {}              # stamp -> (phase, why), recent refused phases
        self.refused_order = collections.deque()
        self.start_ns = self.end_ns = None

    def _setup(self, names):
        """names: the contract names of the JointTrajectory/JointState topics of the bag."""
        topics = {t: SetpointTopic(self.report, t, c, self.config, self.tolerance,
                                   self.phase_log, self.slack, self.requests)
                  for c, t in enumerate(SETPOINTS) if t in names}
        self.pairs = (WinchPairs(self.report, self.config.model, self.tolerance,
                                 self.horizon_ns)
                      if all(t in topics for t in WINCH_SETPOINTS) else None)
        self.one_per_phase = OnePerPhaseCheck(self.report, topics, self.slack)
        self.tracking = [TrackingCheck(self.report, STATES[c], SETPOINTS[c],
                                       JOINT_NAMES[STATES[c]], self.state_tolerance,
                                       self.period_sample,
                                       # a state meets the setpoint due at its stamp, sent
                                       # (and received) a lookahead earlier
                                       self.horizon_ns + int(self.config.lookahead * 1e9))
                         for c in (0, 1) if STATES[c] in names and SETPOINTS[c] in names]
        return topics

    # -- feeding -------------------------------------------------------------------------

    def feed(self, window, start_ns=None):
        if self.topics is None:
            self.topics = self._setup({**window.trajectories, **window.states})
        if start_ns is not None and self.start_ns is None:
            self.start_ns = start_ns
        phases = window.trajectories.get(PHASE)
        if phases is not None and len(phases):
            self._phases(phases)
        self._measure(window)
        for topic in self.topics.values():
            setpoints = window.trajectories.get(topic.name)
            if setpoints is not None and len(setpoints):
                self._setpoints(topic, setpoints)
        for tracking in self.tracking:
            states = window.states.get(tracking.topic)
            if states is not None and len(states):
                tracking.add_states(states)
        self._settle(window.recv_max - self.horizon_ns)

    def _phases(self, phases):
        n = len(phases)
        replay = replay_ik(phases, self.config, self.newest, self.tensions is not None,
                           self.slack)
        if self.tensions is not None:
            self.tensions.feed(phases, replay.accepted, replay.tensions)
        self.newest = replay.newest
        accepted, (lengths, speeds, accels) = replay.accepted, replay.model
        first = phases.first
        stamps = phases.stamp_ns
        self.n_phases += n
        self.n_accepted += int(accepted.sum())
        self.n_refused += len(replay.reasons)
        low = int(stamps.min())
        self.first_phase_stamp = low if self.first_phase_stamp is None else min(
            self.first_phase_stamp, low)
        for i, why in replay.reasons.items():
            stamp = int(stamps[i])
            if stamp not in self.refused:
                self.refused[stamp] = (first + int(i), why)
                self.refused_order.append((first + int(i), stamp))
        self.table.add(index=first + np.arange(n), stamp=stamps, recv=phases.recv_ns,
                       accepted=accepted, alpha=phases.positions[:, 0], lengths=lengths,
                       speeds=speeds, accels=accels,
                       counts=np.zeros((n, len(SETPOINTS)), np.int64))
        self.phase_log.add(first + np.arange(n), phases.recv_ns, stamps, accepted,
                           replay.stopping, replay.may_stop)
        self.uncertain.update(int(i) for i in first + np.flatnonzero(replay.uncertain
                                                                     & accepted))

    def _measure(self, window):
        """The winch lengths recorded before the first setpoint (where an approach at the
        start must begin)."""
        if any(t.count for t in self.topics.values()):
            return
        firsts = [int(s.recv_ns.min()) for name, s in window.trajectories.items()
                  if name in self.topics and len(s)]
        before = min(firsts) if firsts else INT64_MAX
        for c, name in enumerate(STATES):
            states = window.states.get(name)
            if states is None or not len(states):
                continue
            rows = np.flatnonzero((states.recv_ns < before) & np.isfinite(states.positions[:, 0]))
            if len(rows):
                self.measured[c] = float(states.positions[rows[-1], 0])
        if None not in self.measured:
            for topic in self.topics.values():
                topic.stops.first_at = tuple(self.measured[c] for c in topic.cols)

    def _setpoints(self, topic, setpoints):
        topic.count += len(setpoints)
        well_formed = topic.shape.feed(setpoints)
        for tracking in self.tracking:
            if tracking.setpoint_topic == topic.name:
                tracking.add_setpoints(setpoints)
        rows = np.flatnonzero(well_formed)
        if not len(rows):
            return
        topic.limits.feed(setpoints, rows)
        points = points_of(setpoints, rows)
        topic.stream.feed(points, setpoints.first + rows)
        topic.jerk.feed(points, setpoints.first + rows)
        recv = setpoints.recv_ns[rows]
        self.one_per_phase.recorded(topic.name, recv)
        topic.pending.add(j=setpoints.first + rows, recv=recv, stamp=setpoints.stamp_ns[rows],
                          due=setpoints.stamp_ns[rows] + setpoints.from_start_ns[rows],
                          pos=setpoints.positions[rows], vel=setpoints.velocities[rows],
                          acc=setpoints.accelerations[rows])

    # -- settling ------------------------------------------------------------------------

    def _settle(self, cutoff, final=False):
        """Match the setpoints received before `cutoff`, settle the phases received a
        horizon before that, place the holds that can be placed, check tracking."""
        accepted = self._accepted_phases()
        for topic in self.topics.values():
            self._match(topic, topic.pending.take(topic.pending.until('recv', cutoff)),
                        accepted)
        if self.pairs is not None:
            self.pairs.pair(cutoff, final)
        if final:
            for topic in self.topics.values():
                topic.stops.end(self.end_ns)
        self._settle_phases(INT64_MAX if final else cutoff - self.horizon_ns, final)
        for tracking in self.tracking:
            tracking.check(cutoff, final)

    def _accepted_phases(self):
        """Table rows of the accepted phases and their stamps (the same for every topic)."""
        table = self.table.cols
        if table is None or not len(self.table):
            return np.empty(0, np.int64), np.empty(0, np.int64)
        rows = np.flatnonzero(table['accepted'])
        return rows, table['stamp'][rows]

    def _match(self, topic, rows, accepted):
        """Each setpoint to the accepted phase of its stamp: refusals for those with a
        refused phase's stamp; every other one, in the order received, to the stops check
        (stop points: no phase); stamps for the phase points, values for those that are
        not approach points; on_curve for every one, with the kind of point it is."""
        if not rows or not len(rows['j']):
            return
        table = self.table.cols
        stamps, js = rows['stamp'], rows['j']
        newest = int(stamps.max())
        topic.newest = newest if topic.newest is None else max(topic.newest, newest)
        accepted_rows, accepted_stamps = accepted
        pos = np.searchsorted(accepted_stamps, stamps)
        clipped = np.minimum(pos, max(len(accepted_stamps) - 1, 0))
        if len(accepted_stamps):
            is_phase = accepted_stamps[clipped] == stamps
            table_row = accepted_rows[clipped]
            phase_of = np.where(is_phase, table['index'][table_row], -1)
        else:
            is_phase = np.zeros(len(stamps), bool)
            table_row = phase_of = np.full(len(stamps), -1)
        first_phase = INT64_MAX if self.first_phase_stamp is None else self.first_phase_stamp
        head = ~is_phase & (stamps < first_phase)
        approach = np.zeros(len(stamps), bool)
        due = rows['due'].tolist()
        # Python lists, read once: the stops check goes point by point.
        recorded = [rows[k].tolist() for k in ('pos', 'vel', 'acc')]
        model = ([table[k][table_row][:, list(topic.cols)].tolist()
                  for k in ('lengths', 'speeds', 'accels')] if len(accepted_stamps) else None)
        recv, phase_list, js_list = rows['recv'].tolist(), phase_of.tolist(), js.tolist()
        kinds = np.where(is_phase, TRACKING, STOP)
        kinds[head] = EARLY
        for m in range(len(stamps)):
            point = Point(due[m], *(tuple(x[m]) for x in recorded))
            if head[m]:
                # Sent before the bag's first phase (the recorder's phase reader matched
                # later): no phase to judge it by, but what follows steps from it.
                topic.stops.preceding(point)
                continue
            j = js_list[m]
            if not is_phase[m] and topic.refusals.feed(j, int(stamps[m]),
                                                       self.refused.get(int(stamps[m]))):
                kinds[m] = REFUSED
                continue
            target = Point(due[m], *(tuple(x[m]) for x in model)) if is_phase[m] else None
            approach[m] = topic.stops.feed(j, point, phase_list[m] if is_phase[m] else None,
                                           target, recv[m], int(stamps[m]))
        kinds[approach] = APPROACH
        self._on_curve(topic, rows, kinds)
        matched = np.flatnonzero(is_phase)
        if not len(matched):
            return
        np.add.at(table['counts'][:, topic.column], table_row[matched], 1)
        phases, indices, matched_stamps = phase_of[matched], js[matched], stamps[matched]
        topic.stamps.feed(phases, indices, matched_stamps)
        matched = matched[~approach[matched]]
        if not len(matched):
            return
        phases, indices, matched_stamps = phase_of[matched], js[matched], stamps[matched]
        phase_rows, cols = table_row[matched], topic.cols
        topic.values.feed(
            tuple(rows[k][matched] for k in ('pos', 'vel', 'acc')),
            tuple(table[k][phase_rows][:, cols] for k in ('lengths', 'speeds', 'accels')),
            phases, indices, matched_stamps)

    def _on_curve(self, topic, rows, kinds):
        """The matched setpoints to on_curve: cable_setpoints' as they are, a winch topic's
        to the pairing."""
        if topic.on_curve is not None:
            js = rows['j']
            topic.on_curve.feed(js, rows['due'], kinds, rows['pos'], rows['vel'], rows['acc'],
                                lambda m: f'{topic.name}[{js[m]}]')
        elif self.pairs is not None:
            self.pairs.add(topic.column, j=rows['j'], recv=rows['recv'], due=rows['due'],
                           kind=kinds, **{k: rows[k][:, 0] for k in ('pos', 'vel', 'acc')})

    def _settle_phases(self, before, final):
        """one_per_phase of the phases received before `before`, which leave the table."""
        rows = self.table.take(self.table.until('recv', before))
        self.one_per_phase.settle(rows, {t.name: t.column for t in self.topics.values()},
                                  self.start_ns, self.end_ns, final, self._exempt)
        if len(rows) if rows else 0:
            self.uncertain.difference_update(int(i) for i in rows['index'])
        # A topic moving since its last phase point may have to measure the quiet input
        # from there (StopsCheck._quiet): its rows stay, whatever the horizon.
        quiet_since = min((t.stops.served[1] for t in self.topics.values()
                           if t.stops.moving_since_served), default=INT64_MAX)
        self.phase_log.drop_before(min(before - self.horizon_ns, quiet_since) if not final
                                   else INT64_MIN)
        oldest = self.table.cols['index'][0] if len(self.table) else INT64_MAX
        while self.refused_order and (final or self.refused_order[0][0] < oldest):
            i, stamp = self.refused_order.popleft()
            if self.refused.get(stamp, (None,))[0] == i:
                del self.refused[stamp]

    def _exempt(self, topic, phase):
        """Accepted phase `phase` may go without a setpoint on `topic`: it came while the
        stream stopped or was held, or the node may have found it too old."""
        return phase in self.uncertain or self.topics[topic].stops.exempt(phase)

    # -- the end -------------------------------------------------------------------------

    def finish(self, bag):
        """The Report and summary once every window is fed; `bag` gives the path, the
        namespace and the bag's first and last receive times."""
        topics = self.topics or {}
        names = set(topics)
        missing = [t for t in (PHASE, *SETPOINTS)
                   if (t == PHASE and not self.n_phases) or
                   (t != PHASE and (t not in names or not topics[t].count))]
        if not self.n_phases or not names:
            raise BagError(f'{bag.path}: the bag lacks the topics the validator needs: '
                           f'{", ".join(missing)} (namespace /{bag.namespace})')
        self.start_ns, self.end_ns = bag.start_ns, bag.end_ns
        self._settle(INT64_MAX, final=True)
        report = self.report
        for name in SETPOINTS:
            if name not in topics:
                report.fail(NotRecorded(name), ())
                continue
            report.checked('shape', name, 0)
            report.checked('refusals', name, self.n_refused)
            report.checked('one_per_phase', name, self.n_accepted)
            report.checked('stamps', name, 0)
            report.checked('values', name, 0, 0.0)
            report.checked('limits', name, 0)
            if topics[name].on_curve is not None:
                report.checked('on_curve', name, 0)
            report.checked('stream', name, 0)
            if self.config.jerk_unchecked is None:
                report.checked('jerk', name, 0)
            else:
                report.not_checked('jerk', name, self.config.jerk_unchecked)
            stops = topics[name].stops
            report.checked('stops', name, stops.stops)
            report.checked('held', name, len(stops.held))
            report.checked('approaches', name, stops.approaches)
        if self.pairs is not None:
            report.checked('on_curve', WINCH_PAIR, 0)
        if self.tensions is not None:
            report.checked('tensions', PHASE, 0)
        summary = {'phases': self.n_phases, 'accepted': self.n_accepted,
                   'refused': self.n_refused,
                   'stops': max((t.stops.stops for t in topics.values()), default=0),
                   'approaches': max((t.stops.approaches for t in topics.values()),
                                     default=0)}
        return report, summary


def validate(bag, config, tolerance=TOLERANCE, state_tolerance=STATE_TOLERANCE,
             slack=TIMING_SLACK, **options):
    """Report and summary of a whole Bag in memory (read_bag): one window.  `options`:
    those of Validator (horizon, period_sample)."""
    validator = Validator(config, tolerance, state_tolerance, slack,
                          topics={**bag.trajectories, **bag.states}, requests=bag.requests,
                          **options)
    validator.feed(Window(bag.trajectories, bag.states, bag.end_ns), bag.start_ns)
    return validator.finish(bag)


def validate_stream(stream, config, tolerance=TOLERANCE, state_tolerance=STATE_TOLERANCE,
                    slack=TIMING_SLACK, window=WINDOW, **options):
    """Report and summary of an open BagStream, read `window` messages at a time."""
    validator = Validator(config, tolerance, state_tolerance, slack, topics=stream.names(),
                          requests=stream.requests, **options)
    for part in stream.windows(window):
        validator.feed(part, stream.start_ns)
    return validator.finish(stream)


def check_bag(path, params_file=None, namespace=None, tolerance=TOLERANCE,
              state_tolerance=STATE_TOLERANCE, slack=TIMING_SLACK, window=WINDOW,
              overrides=None, **options):
    """What `vcable_validate BAG` does, without printing: (stream, config, report, summary).
    `overrides`: ik_node values that replace the run's (the tension options).  Raises
    BagError or UsageError."""
    with open_bag(path, namespace=namespace) as stream:
        config = with_overrides(load_config(stream, params_file), overrides or {})
        report, summary = validate_stream(stream, config, tolerance, state_tolerance, slack,
                                          window, **options)
    return stream, config, report, summary
