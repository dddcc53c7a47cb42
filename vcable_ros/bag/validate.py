"""vcable_validate BAG: recompute every setpoint of a recorded run and check the IK node's rules.

From the recorded phases and the bag's configuration (the latched `vcable_config`
message, or `--params-file`) the validator replays the IK node's decisions with
the vectorised model (CableModel.batch): which phases are refused (shape,
non-finite, stale stamp, limits), which are accepted, and where the watchdog must
hold.  Then, on each of winch_1/setpoint, winch_2/setpoint and cable_setpoints:

  shape          one point, the right joint names, l, l̇, l̈ for each
  refusals       no setpoint carries the stamp of a phase the configuration refuses
  one_per_phase  exactly one setpoint per accepted phase
  stamps         setpoints come in phase order, each with its phase's stamp
  values         l, l̇, l̈ equal the model's within --tolerance
  limits         every setpoint (holds too) inside the winch limits
  holds          a hold (last lengths, zero l̇, l̈) exactly where the input stopped for more
                 than input_timeout while moving, at most 1.25 timeouts after the last
                 accepted phase (± --timing-slack); none elsewhere

and, where winch_i/state is recorded, `tracking`: the measured length against the
setpoint (extrapolated to the state's stamp with its l̇) while the setpoints run
steadily, within --state-tolerance.

The bag is streamed, not loaded whole: read in receive-time order in windows of
--window messages (reader.open_bag), each window checked vectorised with what the
checks need carried over from the windows before (`Validator`), so peak memory is
flat in the bag's length and the report is the same for any window size.

Exit 0 when every check passes, 1 on any violation, 2 on an unreadable bag or a
usage error (one line on stderr).
"""

import argparse
import bisect
import collections
import math
import sys
import time

import numpy as np

from .. import params
from ..kinematics import CableModel, Geometry, GeometryError
from .reader import WINDOW, BagError, Window, open_bag
from .topics import JOINT_NAMES, PHASE, SETPOINTS, STATES

EXIT_OK, EXIT_VIOLATION, EXIT_ERROR = 0, 1, 2
TOLERANCE = 1e-9
# Timing slack for the watchdog (s): the recorder's receipt times stand in for the IK
# node's, and a loaded machine delays timers by a few ms.
TIMING_SLACK = 0.05
# Winch tracking (m): the bundled simulator follows a setpoint inside its limits with
# feed-forward speed plus 20/s position feedback, one 10 ms step behind: at ≤ 0.5 m/s
# that is ≤ 5 mm (measured on bags/: ≤ 1.5 mm); a real winch's is its own (--state-tolerance).
STATE_TOLERANCE = 0.005
# After a jump in the setpoints (the end of a run of refusals, a hold) the simulated winch
# needs up to ~2 s, accel-limited, to settle on them again; measured on bags/: within
# 1.5 mm after 2 s, 3 cm at 0.5 s.  Tracking is checked only in steady stretches.
SETTLE = 2.0
SHOW = 5             # violations shown per check and topic
# Streaming: a setpoint is matched against the phases once the bag has been read this far
# (receive time, s) past it, and a phase settled (one_per_phase) as far again after that.
# The recorder receives a setpoint ms after its phase; 5 s leaves room for a loaded machine.
HORIZON = 5.0
# Tracking: the setpoint period is the median step of the first PERIOD_SAMPLE setpoint
# stamps of the topic (all of them in a shorter bag).
PERIOD_SAMPLE = 4096

COLUMNS = {name: (JOINT_NAMES[name], cols) for name, cols in zip(SETPOINTS, ((0,), (1,), (0, 1)))}
CHECKS = ('shape', 'refusals', 'one_per_phase', 'stamps', 'values', 'limits', 'holds',
          'tracking')


class UsageError(Exception):
    """A problem with the arguments or the configuration, not with the recorded run."""


class Config:
    """What the validator needs: model, limits and input timeout, and where they came from."""

    def __init__(self, values, geometry, source):
        self.values = values
        self.geometry = geometry
        self.model = CableModel(geometry)
        self.limits = params.limits_from(values)
        self.timeout = float(values['input_timeout'])
        self.source = source


def load_config(bag, params_file=None):
    if params_file is not None:
        try:
            values = params.load_params_file(params_file, 'ik_node')
        except params.ParameterError as error:
            raise UsageError(str(error)) from None
        return Config(values, params.geometry_from(values), f'params file {params_file}')
    if bag.config is None:
        raise UsageError(f'{bag.path}: no vcable_config message in the bag; give the run\'s '
                         f'configuration with --params-file')
    try:
        values = bag.config['parameters']
        geometry = Geometry.from_dict(bag.config['geometry'])
        return Config(values, geometry, f'vcable_config of {bag.config.get("node", "?")}')
    except (KeyError, TypeError, ValueError, GeometryError, params.ParameterError) as error:
        raise UsageError(f'{bag.path}: the bag\'s vcable_config is unusable ({error}); give '
                         f'--params-file') from None


class Report:
    """Per (check, topic): messages checked, violations and the worst value; and the first
    SHOW violation messages of each, in the order of the listing of a whole-bag pass
    (each failure comes with a sort key; only the SHOW smallest are kept)."""

    def __init__(self):
        self.rows = {}          # (check, topic) -> [checked, violations, worst]
        self.messages = {}      # (check, topic) -> [(key, str)], sorted, at most SHOW

    def checked(self, check, topic, count, worst=None):
        row = self.rows.setdefault((check, topic), [0, 0, None])
        row[0] += count
        if worst is not None:
            row[2] = worst if row[2] is None else max(row[2], worst)

    def fail(self, check, topic, message, key=()):
        """One violation; `message` may be a callable, called only if the line is kept."""
        self.rows.setdefault((check, topic), [0, 0, None])[1] += 1
        kept = self.messages.setdefault((check, topic), [])
        if len(kept) < SHOW or key < kept[-1][0]:
            bisect.insort(kept, (key, message() if callable(message) else message),
                          key=lambda item: item[0])
            del kept[SHOW:]

    def more(self, check, topic, count):
        """`count` further violations after the SHOW that were given to fail()."""
        if count > 0:
            self.rows.setdefault((check, topic), [0, 0, None])[1] += count

    def fail_all(self, check, topic, items, message, key=None):
        """Violations at `items` (in key order): message(item) for the first SHOW."""
        for item in items[:SHOW]:
            self.fail(check, topic, lambda item=item: message(item),
                      (key or _key)(item))
        self.more(check, topic, len(items) - SHOW)

    @property
    def violations(self):
        return sum(row[1] for row in self.rows.values())

    def ordered_rows(self):
        return sorted(self.rows.items(), key=lambda kv: (CHECKS.index(kv[0][0]),
                                                         _TOPIC_ORDER.get(kv[0][1], 99)))

    def ordered_messages(self):
        """(check, topic), the lines kept, and how many violations there are in all."""
        for key in sorted(self.messages, key=lambda k: (_TOPIC_ORDER.get(k[1], 99),
                                                        CHECKS.index(k[0]))):
            yield key, [line for _, line in self.messages[key]], self.rows[key][1]


_TOPIC_ORDER = {t: i for i, t in enumerate((*SETPOINTS, *STATES))}


def _key(item):
    return tuple(int(x) for x in item) if isinstance(item, tuple) else (int(item),)


def _fmt_stamp(ns):
    return f'{ns / 1e9:.6f}'


_MIN, _MAX = np.iinfo(np.int64).min, np.iinfo(np.int64).max


def replay_ik(phases, config, newest=None):
    """The IK node's decision per recorded phase: accepted mask, refusal reasons (by row),
    model (lengths, speeds, accels: (n, 2) each) and the moving mask.  `newest`: the newest
    stamp of a well-formed phase before these rows (a window's carry-over)."""
    return _replay(phases, config, newest)[:4]


def _replay(phases, config, newest=None):
    n = len(phases)
    alpha, alpha_dot, alpha_ddot = (phases.positions[:, 0], phases.velocities[:, 0],
                                    phases.accelerations[:, 0]) if n else (np.empty(0),) * 3
    shape_ok = phases.well_formed.copy()
    finite = np.isfinite(alpha) & np.isfinite(alpha_dot) & np.isfinite(alpha_ddot)
    well = shape_ok & finite
    stamps = phases.stamp_ns
    carry = _MIN if newest is None else newest
    # The newest stamp of a well-formed phase before each one (stale ones cannot raise it).
    running = np.maximum.accumulate(np.where(well, stamps, _MIN)) if n else stamps
    running = np.maximum(running, carry)
    before = np.concatenate(([carry], running[:-1])) if n else running
    stale = well & (stamps < before)
    lengths, speeds, accels = config.model.batch(np.where(well, alpha, 0.0),
                                                 np.where(well, alpha_dot, 0.0),
                                                 np.where(well, alpha_ddot, 0.0))
    within = config.limits.within(lengths, speeds, accels).all(axis=1)
    accepted = well & ~stale & within
    reasons = {}
    for i in np.flatnonzero(~accepted):
        if not shape_ok[i]:
            reasons[i] = f'shape: {phases.problems.get(phases.first + i, "malformed")}'
        elif not finite[i]:
            reasons[i] = 'non-finite phase'
        elif stale[i]:
            reasons[i] = f'stale stamp {_fmt_stamp(stamps[i])} < {_fmt_stamp(before[i])}'
        else:
            model = (lengths, speeds, accels)
            reasons[i] = 'limit: ' + (
                config.limits.violation(1, *(float(x[i, 0]) for x in model)) or
                config.limits.violation(2, *(float(x[i, 1]) for x in model)))
    moving = (alpha_dot != 0.0) | (alpha_ddot != 0.0)
    newest = int(running[-1]) if n and running[-1] != _MIN else newest
    return accepted, reasons, (lengths, speeds, accels), moving, newest


class _Rows:
    """Columns of rows carried from window to window: appended, and cut off at the front."""

    def __init__(self):
        self.cols = None

    def __len__(self):
        return 0 if self.cols is None else len(next(iter(self.cols.values())))

    def add(self, **cols):
        if self.cols is None or not len(self):
            self.cols = cols
        elif len(next(iter(cols.values()))):
            self.cols = {k: np.concatenate((v, cols[k])) for k, v in self.cols.items()}

    def take(self, n):
        """The first n rows, removed."""
        if self.cols is None:
            return {}
        head = {k: v[:n] for k, v in self.cols.items()}
        self.cols = {k: v[n:] for k, v in self.cols.items()}
        return head

    def until(self, column, limit):
        """How many leading rows have `column` < limit."""
        if not len(self):
            return 0
        later = np.flatnonzero(self.cols[column] >= limit)
        return int(later[0]) if len(later) else len(self)


class _Window:
    """A watchdog hold window after accepted phase k (see expected holds in the module doc)."""

    __slots__ = ('k', 'stamp', 'earliest', 'latest', 'required', 'lengths')

    def __init__(self, k, stamp, earliest, latest, required, lengths):
        self.k, self.stamp, self.earliest, self.latest = k, stamp, earliest, latest
        self.required, self.lengths = required, lengths


class _Topic:
    """Carry-over of one setpoint topic."""

    def __init__(self, name, column):
        self.name, self.column = name, column
        self.names, self.cols = COLUMNS[name]
        self.count = 0                 # messages seen
        self.pending = _Rows()         # well-formed rows not matched against phases yet
        self.recorded_from = None      # receive time of the first well-formed setpoint
        self.last = None               # (phase, row) of the last setpoint matched to a phase
        self.newest = None             # newest stamp matched so far
        self.holds = []                # hold candidates not yet placed in a window
        self.found = {}                # phase k -> row of its hold


class _Tracking:
    """Carry-over of the winch tracking check of one cable."""

    def __init__(self, cable):
        self.cable = cable
        self.topic, self.sp_topic = STATES[cable], SETPOINTS[cable]
        self.names = JOINT_NAMES[self.topic]
        self.states = _Rows()          # states not checked yet
        self.sp = _Rows()              # setpoints kept, in stamp order (stable)
        self.prev = None               # (stamp, position, velocity, segment start) of
        #                                the last setpoint dropped
        self.period = None
        self.checked_to = None         # the latest stamp of a state checked


class Validator:
    """The checks of the module doc over a bag fed window by window (`feed`, then `finish`).

    What a check needs from outside its window is carried over: the newest well-formed
    phase stamp (stale phases), the recent phases with their model values and per-topic
    setpoint counts (one_per_phase, stamps, values, refusals), the last accepted phase and
    the hold windows (holds), the recent setpoints in stamp order (tracking), per-check
    counts, worst values and the first violations.  A setpoint is matched once the bag has
    been read `horizon` seconds (receive time) past it, and a phase is settled `horizon`
    after that: a setpoint recorded more than `horizon` away from its phase would be
    missed (the recorder's receipts are ms apart).  Holds are placed exactly: once a later
    accepted phase is known (phases are accepted in stamp order) or at the end.  Memory is
    bounded by the window plus `horizon` seconds of messages, whatever the bag's length.
    """

    def __init__(self, config, tolerance=TOLERANCE, state_tolerance=STATE_TOLERANCE,
                 slack=TIMING_SLACK, horizon=HORIZON, period_sample=PERIOD_SAMPLE,
                 topics=None):
        self.config, self.tolerance = config, tolerance
        self.period_sample = period_sample
        self.state_tolerance, self.slack = state_tolerance, slack
        self.horizon_ns = int(max(horizon, 2 * slack) * 1e9)
        self.timeout_ns, self.slack_ns = config.timeout * 1e9, slack * 1e9
        self.report = Report()
        self.topics = None if topics is None else self._setup(topics)
        self.n_phases = self.n_accepted = self.n_refused = self.n_required = 0
        self.newest = None
        self.first_phase_stamp = None
        self.table = _Rows()           # recent phases
        self.refused = {}              # stamp -> (phase, why), recent refused phases
        self.refused_order = collections.deque()
        self.last_acc = None           # (k, stamp, moving, lengths) of the last accepted phase
        self.windows, self.window_starts = [], []
        self.start_ns = self.end_ns = None

    def _setup(self, names):
        """names: the contract names of the JointTrajectory/JointState topics of the bag."""
        topics = {t: _Topic(t, c) for c, t in enumerate(SETPOINTS) if t in names}
        self.tracking = [_Tracking(c) for c in (0, 1)
                         if STATES[c] in names and SETPOINTS[c] in names]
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
        for topic in self.topics.values():
            sp = window.trajectories.get(topic.name)
            if sp is not None and len(sp):
                self._setpoints(topic, sp)
        for tracking in self.tracking:
            states = window.states.get(tracking.topic)
            if states is not None and len(states):
                # Rows with other joint names hold NaN, which tracking skips.
                topic, names, problems = tracking.topic, tracking.names, states.problems
                self.report.fail_all('tracking', topic, sorted(problems), lambda j: (
                    f'tracking: {topic}[{j}]: {problems[j]}, expected {list(names)}'))
                tracking.states.add(j=states.first + np.arange(len(states)),
                                    stamp=states.stamp_ns, pos=states.positions[:, 0],
                                    recv=states.recv_ns)
        self._settle(window.recv_max - self.horizon_ns)

    def _phases(self, phases):
        n = len(phases)
        accepted, reasons, (lengths, speeds, accels), moving, self.newest = _replay(
            phases, self.config, self.newest)
        first = phases.first
        stamps = phases.stamp_ns
        self.n_phases += n
        self.n_accepted += int(accepted.sum())
        self.n_refused += len(reasons)
        low = int(stamps.min())
        self.first_phase_stamp = low if self.first_phase_stamp is None else min(
            self.first_phase_stamp, low)
        for i, why in reasons.items():
            stamp = int(stamps[i])
            if stamp not in self.refused:
                self.refused[stamp] = (first + int(i), why)
                self.refused_order.append((first + int(i), stamp))
        self.table.add(index=first + np.arange(n), stamp=stamps, recv=phases.recv_ns,
                       accepted=accepted, alpha=phases.positions[:, 0], lengths=lengths,
                       speeds=speeds, accels=accels,
                       counts=np.zeros((n, len(SETPOINTS)), np.int64))
        self._hold_windows(first + np.flatnonzero(accepted), stamps[accepted],
                           moving[accepted], lengths[accepted])

    def _hold_windows(self, ks, stamps, moving, lengths, end_ns=None):
        """Hold windows of the accepted phases before each of these (and of the last one,
        given the end of the bag)."""
        if self.last_acc is not None:
            k0, s0, m0, l0 = self.last_acc
            ks, stamps = np.concatenate(([k0], ks)), np.concatenate(([s0], stamps))
            moving, lengths = np.concatenate(([m0], moving)), np.concatenate(([l0], lengths))
        if not len(ks):
            return
        timeout, slack = self.timeout_ns, self.slack_ns
        gaps = np.diff(stamps)
        hits = list(np.flatnonzero(moving[:-1] & (gaps > timeout - slack)))
        if end_ns is not None and moving[-1] and end_ns - stamps[-1] > timeout - slack:
            hits.append(len(ks) - 1)
        for h in hits:
            following = stamps[h + 1] if h + 1 < len(ks) else None
            gap = (following if following is not None else end_ns) - stamps[h]
            earliest = stamps[h] + timeout - slack
            latest = stamps[h] + 1.25 * timeout + slack
            if following is not None:
                latest = min(latest, following + slack)
            required = bool(gap > 1.25 * timeout + slack)
            self.windows.append(_Window(int(ks[h]), int(stamps[h]), int(earliest), int(latest),
                                        required, lengths[h]))
            self.window_starts.append(int(earliest))
            self.n_required += required
        self.last_acc = (ks[-1], stamps[-1], moving[-1], lengths[-1])

    def _setpoints(self, topic, sp):
        report, name, limits = self.report, topic.name, self.config.limits
        n, first = len(sp), sp.first
        topic.count += n
        report.checked('shape', name, n)
        bad = ~sp.well_formed
        if sp.names != topic.names:
            bad[:] = True
        report.fail_all('shape', name, first + np.flatnonzero(bad), lambda j: (
            f'shape: {name}[{j}]: ' + sp.problems.get(
                j, f'joint_names {list(sp.names)}, expected {list(topic.names)}')))
        for tracking in self.tracking:
            if tracking.sp_topic == name:
                ok = sp.well_formed
                tracking.sp.add(stamp=sp.stamp_ns[ok], pos=sp.positions[ok, 0],
                                vel=sp.velocities[ok, 0], recv=sp.recv_ns[ok])
                order = np.argsort(tracking.sp.cols['stamp'], kind='stable')
                tracking.sp.cols = {k: v[order] for k, v in tracking.sp.cols.items()}
        rows = np.flatnonzero(~bad)
        if not len(rows):
            return
        pos, vel, acc = sp.positions[rows], sp.velocities[rows], sp.accelerations[rows]
        inside = limits.within(pos, vel, acc)
        report.checked('limits', name, len(rows))
        report.fail_all('limits', name, [(first + rows[m], c) for m, c in zip(*np.nonzero(
            ~inside))], lambda item: f'limits: {name}[{item[0]}]: ' + limits.violation(
                topic.cols[item[1]] + 1, *(float(x[item[0] - first, item[1]]) for x in (
                    sp.positions, sp.velocities, sp.accelerations))))
        recv = sp.recv_ns[rows]
        low = int(recv.min())
        topic.recorded_from = low if topic.recorded_from is None else min(
            topic.recorded_from, low)
        topic.pending.add(j=first + rows, recv=recv, stamp=sp.stamp_ns[rows], pos=pos,
                          vel=vel, acc=acc)

    # -- settling ------------------------------------------------------------------------

    def _settle(self, cutoff, final=False):
        """Match the setpoints received before `cutoff`, settle the phases received a
        horizon before that, place the holds that can be placed, check tracking."""
        accepted = self._accepted_phases()
        for topic in self.topics.values():
            self._match(topic, topic.pending.take(topic.pending.until('recv', cutoff)),
                        accepted)
        for topic in self.topics.values():
            self._place_holds(topic, final)
        self._settle_phases(_MAX if final else cutoff - self.horizon_ns, final)
        self._prune_windows(final)
        for tracking in self.tracking:
            self._track(tracking, cutoff, final)

    def _accepted_phases(self):
        """Table rows of the accepted phases and their stamps (the same for every topic)."""
        table = self.table.cols
        if table is None or not len(self.table):
            return np.empty(0, np.int64), np.empty(0, np.int64)
        rows = np.flatnonzero(table['accepted'])
        return rows, table['stamp'][rows]

    def _match(self, topic, rows, accepted):
        if not rows or not len(rows['j']):
            return
        report, name, cols, names = self.report, topic.name, topic.cols, topic.names
        table = self.table.cols
        stamps, js = rows['stamp'], rows['j']
        newest = int(stamps.max())
        topic.newest = newest if topic.newest is None else max(topic.newest, newest)
        acc_rows, acc_stamps = accepted
        pos = np.searchsorted(acc_stamps, stamps)
        clipped = np.minimum(pos, max(len(acc_stamps) - 1, 0))
        if len(acc_stamps):
            is_phase = acc_stamps[clipped] == stamps
            table_row = acc_rows[clipped]
            phase_of = np.where(is_phase, table['index'][table_row], -1)
        else:
            is_phase = np.zeros(len(stamps), bool)
            table_row = phase_of = np.full(len(stamps), -1)
        first_phase = _MAX if self.first_phase_stamp is None else self.first_phase_stamp
        head = ~is_phase & (stamps < first_phase)
        for m in np.flatnonzero(~is_phase & ~head):
            j, stamp = int(js[m]), int(stamps[m])
            hit = self.refused.get(stamp)
            if hit is not None:
                i, why = hit
                report.fail('refusals', name, lambda j=j, stamp=stamp, i=i, why=why: (
                    f'refusals: {name}[{j}] carries the stamp {_fmt_stamp(stamp)} of phase {i}, '
                    f'which the configuration refuses ({why})'), (j,))
            else:
                topic.holds.append((j, stamp, rows['pos'][m], rows['vel'][m], rows['acc'][m]))
        matched = np.flatnonzero(is_phase)
        if not len(matched):
            return
        np.add.at(table['counts'][:, topic.column], table_row[matched], 1)
        # -- stamps: setpoints in phase order ---------------------------------------------
        order, where = phase_of[matched], js[matched]
        report.checked('stamps', name, len(matched))
        if topic.last is not None:
            order_c = np.concatenate(([topic.last[0]], order))
            where_c = np.concatenate(([topic.last[1]], where))
        else:
            order_c, where_c = order, where
        shift = len(order_c) - len(order)
        report.fail_all('stamps', name, list(np.flatnonzero(np.diff(order_c) <= 0) + 1),
                        lambda m: (
            f'stamps: {name}[{where_c[m]}] has the stamp '
            f'{_fmt_stamp(stamps[matched[m - shift]])} of phase {order_c[m]} but comes after '
            f'{name}[{where_c[m - 1]}] with the stamp of phase {order_c[m - 1]}: a setpoint '
            f'stamp is not its phase\'s'), key=lambda m: (int(where_c[m]),))
        topic.last = (int(order[-1]), int(where[-1]))
        # -- values -----------------------------------------------------------------------
        worst = 0.0
        trow = table_row[matched]
        for label_index, (label, recorded, expected) in enumerate((
                ('position', rows['pos'], table['lengths']),
                ('velocity', rows['vel'], table['speeds']),
                ('acceleration', rows['acc'], table['accels']))):
            model = expected[trow][:, cols]
            diff = np.abs(recorded[matched] - model)
            diff = np.where(np.isnan(diff), np.inf, diff)
            worst = max(worst, float(diff.max()))
            bad = [(label_index, int(m), int(c)) for m, c in zip(*np.nonzero(
                diff > self.tolerance))]
            report.fail_all('values', name, bad, key=lambda item: (
                item[0], int(where[item[1]]), item[2]), message=lambda item, label=label,
                recorded=recorded, model=model, diff=diff: (
                f'values: {name}[{where[item[1]]}] (phase {order[item[1]]}, stamp '
                f'{_fmt_stamp(stamps[matched[item[1]]])}): {names[item[2]]} {label} '
                f'{recorded[matched[item[1]], item[2]]:.12f} != model '
                f'{model[item[1], item[2]]:.12f} (|diff| {diff[item[1], item[2]]:.3g} > '
                f'{self.tolerance:g})'))
        report.checked('values', name, 3 * len(matched) * len(cols), worst)

    def _place_holds(self, topic, final):
        """Hold candidates in row order, as far as the hold windows before them are known."""
        if not topic.holds:
            return
        known = _MAX if final else (self.last_acc[1] if self.last_acc is not None else _MIN)
        report, name, cols = self.report, topic.name, list(topic.cols)
        placed = 0
        for j, stamp, pos, vel, acc in topic.holds:
            if stamp >= known:
                break
            placed += 1
            w = bisect.bisect_right(self.window_starts, stamp) - 1
            window = self.windows[w] if w >= 0 else None
            if window is None or not stamp <= window.latest:
                report.fail('holds', name, lambda j=j, stamp=stamp: (
                    f'holds: {name}[{j}] (stamp {_fmt_stamp(stamp)}) matches no phase and no '
                    f'watchdog hold: the input did not stop for input_timeout while moving '
                    f'before it'), (0, j))
                continue
            k = window.k
            if k in topic.found:
                report.fail('holds', name, lambda j=j, k=k: (
                    f'holds: {name}[{j}]: a second hold after phase {k} (first '
                    f'{name}[{topic.found[k]}])'), (0, j))
                continue
            topic.found[k] = j
            expected = window.lengths[cols]
            error = np.abs(pos - expected)
            if not (error <= self.tolerance).all() or np.any(vel != 0.0) or \
                    np.any(acc != 0.0):
                report.fail('holds', name, lambda j=j, k=k, pos=pos, vel=vel, acc=acc,
                            expected=expected: (
                    f'holds: {name}[{j}] after phase {k}: positions {list(pos)}, velocities '
                    f'{list(vel)}, accelerations {list(acc)}; expected the last lengths '
                    f'{list(expected)} at rest'), (0, j))
        del topic.holds[:placed]

    def _settle_phases(self, before, final):
        """one_per_phase of the phases received before `before`, which leave the table."""
        rows = self.table.take(self.table.until('recv', before))
        if rows and len(rows['index']):
            accepted, counts = rows['accepted'], rows['counts']
            tail_from = self.end_ns - self.slack * 1e9 if final else None
            start = (self.start_ns or 0) + 1e9
            for topic in self.topics.values():
                name = topic.name
                c = counts[:, topic.column]
                recorded_from = _MAX if topic.recorded_from is None else topic.recorded_from
                for m in np.flatnonzero(accepted & (c != 1)):
                    i, count, recv = int(rows['index'][m]), int(c[m]), rows['recv'][m]
                    stamp = rows['stamp'][m]
                    if count == 0:
                        late_start = recv < recorded_from and recv < start
                        if (tail_from is not None and recv >= tail_from) or late_start:
                            continue     # in flight when the recording started or stopped
                        alpha = rows['alpha'][m]
                        self.report.fail('one_per_phase', name, lambda i=i, stamp=stamp,
                                         alpha=alpha: (
                            f'one_per_phase: {name}: no setpoint for accepted phase {i} '
                            f'(stamp {_fmt_stamp(stamp)}, alpha {alpha:.9f})'), (i,))
                    else:
                        self.report.fail('one_per_phase', name, lambda i=i, stamp=stamp,
                                         count=count: (
                            f'one_per_phase: {name}: {count} setpoints for phase {i} '
                            f'(stamp {_fmt_stamp(stamp)})'), (i,))
        oldest = self.table.cols['index'][0] if len(self.table) else _MAX
        while self.refused_order and (final or self.refused_order[0][0] < oldest):
            i, stamp = self.refused_order.popleft()
            if self.refused.get(stamp, (None,))[0] == i:
                del self.refused[stamp]

    def _prune_windows(self, final):
        """Settle the hold windows no hold can come for any more: `required` ones without."""
        if not self.windows or (not final and any(t.holds for t in self.topics.values())):
            return
        if final:
            horizon = _MAX
        else:
            newest = [t.newest for t in self.topics.values()]
            if not newest or None in newest:
                return
            horizon = min(newest) - self.horizon_ns
        drop = 0
        for window in self.windows:
            if not window.latest < horizon:
                break
            drop += 1
            for topic in self.topics.values():
                if window.required and window.k not in topic.found:
                    name = topic.name
                    self.report.fail('holds', name, lambda w=window, name=name: (
                        f'holds: {name}: no hold after phase {w.k} (last accepted phase while '
                        f'moving, stamp {_fmt_stamp(w.stamp)}); expected one between '
                        f'{_fmt_stamp(w.earliest)} and {_fmt_stamp(w.latest)}'), (1, window.k))
                topic.found.pop(window.k, None)
        del self.windows[:drop], self.window_starts[:drop]

    def _track(self, tr, cutoff, final):
        sp = tr.sp
        if tr.period is None:
            stamps = sp.cols['stamp'] if len(sp) else np.empty(0, np.int64)
            if len(stamps) > self.period_sample:
                tr.period = float(np.median(np.diff(stamps[:self.period_sample + 1])))
            elif final and len(stamps) >= 3:
                tr.period = float(np.median(np.diff(stamps)))
            else:
                return
        period = tr.period
        states = tr.states.take(len(tr.states) if final else tr.states.until('recv', cutoff))
        s_stamp, s_pos, s_vel = (sp.cols[k] if len(sp) else np.empty(0) for k in
                                 ('stamp', 'pos', 'vel'))
        if tr.prev is not None:
            s_stamp = np.concatenate(([tr.prev[0]], s_stamp)).astype(np.int64)
            s_pos = np.concatenate(([tr.prev[1]], s_pos))
            s_vel = np.concatenate(([tr.prev[2]], s_vel))
        n = len(s_stamp)
        if not n:
            return
        # Steady stretches: setpoints at most two periods apart and in motion (a hold or a
        # gap restarts the settling time).
        breaks = np.concatenate(([True], np.diff(s_stamp) > 2 * period)) | \
            np.concatenate(([False], (s_vel[1:] == 0) & (s_vel[:-1] != 0)))
        start_index = np.maximum.accumulate(np.where(breaks, np.arange(n), 0))
        segment_start = s_stamp[start_index]
        if tr.prev is not None:
            segment_start[start_index == 0] = tr.prev[3]
        if states and len(states['j']):
            t, measured = states['stamp'], states['pos']
            last = np.searchsorted(s_stamp, t, side='right') - 1
            valid = last >= 0
            last = np.maximum(last, 0)
            dt = (t - s_stamp[last]) * 1e-9
            steady = valid & (dt <= 2 * period * 1e-9) & \
                ((t - segment_start[last]) * 1e-9 >= SETTLE) & np.isfinite(measured)
            target = s_pos[last] + s_vel[last] * dt
            error = np.abs(measured - target)
            rows = np.flatnonzero(steady)
            self.report.checked('tracking', tr.topic, len(rows),
                                float(error[rows].max()) if len(rows) else None)
            js, topic, tol = states['j'], tr.topic, self.state_tolerance
            self.report.fail_all('tracking', topic, list(rows[error[rows] > tol]), lambda r: (
                f'tracking: {topic}[{js[r]}] (stamp {_fmt_stamp(t[r])}): measured '
                f'{measured[r]:.6f} m, setpoint {target[r]:.6f} m (|error| {error[r]:.4f} > '
                f'{tol} m)'), key=lambda r: (int(js[r]),))
            tr.checked_to = int(t.max()) if tr.checked_to is None else max(tr.checked_to,
                                                                         int(t.max()))
        if final:
            return
        # Drop the setpoints before the one each state still to come needs.
        if len(tr.states):
            ref = int(tr.states.cols['stamp'].min())
        else:
            ref = tr.checked_to
        offset = 1 if tr.prev is not None else 0
        # p: the setpoint (index in s_*) that becomes prev; those before it are dropped.
        p = offset + sp.until('recv', cutoff - self.horizon_ns) - 1   # a horizon old
        if ref is not None:
            p = max(p, int(np.searchsorted(s_stamp, ref, side='right')) - 1)
        drop = p + 1 - offset
        if drop > 0:
            tr.prev = (int(s_stamp[p]), float(s_pos[p]), float(s_vel[p]), int(segment_start[p]))
            sp.take(drop)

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
        if self.last_acc is not None:
            k, s, m, l_ = self.last_acc
            self.last_acc = None
            self._hold_windows(np.array([k]), np.array([s]), np.array([m]), np.array([l_]),
                               end_ns=self.end_ns)
        self._settle(_MAX, final=True)
        report = self.report
        for name in SETPOINTS:
            if name not in topics:
                report.fail('shape', name, f'shape: {name}: not recorded', ())
                continue
            report.checked('shape', name, 0)
            report.checked('refusals', name, self.n_refused)
            report.checked('one_per_phase', name, self.n_accepted)
            report.checked('stamps', name, 0)
            report.checked('values', name, 0, 0.0)
            report.checked('limits', name, 0)
            report.checked('holds', name, self.n_required)
        summary = {'phases': self.n_phases, 'accepted': self.n_accepted,
                   'refused': self.n_refused, 'holds expected': self.n_required}
        return report, summary


def validate(bag, config, tolerance=TOLERANCE, state_tolerance=STATE_TOLERANCE,
             slack=TIMING_SLACK, **options):
    """Report and summary of a whole Bag in memory (read_bag): one window.  `options`:
    those of Validator (horizon, period_sample)."""
    validator = Validator(config, tolerance, state_tolerance, slack,
                          topics={**bag.trajectories, **bag.states}, **options)
    validator.feed(Window(bag.trajectories, bag.states, bag.end_ns), bag.start_ns)
    return validator.finish(bag)


def validate_stream(stream, config, tolerance=TOLERANCE, state_tolerance=STATE_TOLERANCE,
                    slack=TIMING_SLACK, window=WINDOW, **options):
    """Report and summary of an open BagStream, read `window` messages at a time."""
    validator = Validator(config, tolerance, state_tolerance, slack, topics=stream.names(),
                          **options)
    for part in stream.windows(window):
        validator.feed(part, stream.start_ns)
    return validator.finish(stream)


def check_bag(path, params_file=None, namespace=None, tolerance=TOLERANCE,
              state_tolerance=STATE_TOLERANCE, slack=TIMING_SLACK, window=WINDOW, **options):
    """What `vcable_validate BAG` does, without printing: (stream, config, report, summary).
    Raises BagError or UsageError."""
    with open_bag(path, namespace=namespace) as stream:
        config = load_config(stream, params_file)
        report, summary = validate_stream(stream, config, tolerance, state_tolerance, slack,
                                          window, **options)
    return stream, config, report, summary


def print_report(report, summary, bag, config, elapsed, out=None):
    out = out or sys.stdout
    messages = sum(bag.counts.values())
    print(f'bag {bag.path} ({bag.storage}, namespace /{bag.namespace}): {messages} messages, '
          f'read and checked in {elapsed:.2f} s ({messages / max(elapsed, 1e-9):,.0f} msg/s)',
          file=out)
    print(f'configuration: {config.source}: {config.values.get("preset", "?")} geometry, '
          f'{config.geometry.orientation}; limits length [{config.limits.length_min}, '
          f'{config.limits.length_max}] m, speed {config.limits.speed_max} m/s, accel '
          f'{config.limits.accel_max} m/s^2, input_timeout {config.timeout} s', file=out)
    print('phases: ' + ', '.join(f'{k} {v}' for k, v in summary.items()), file=out)
    print(f'{"check":14} {"topic":18} {"checked":>8} {"violations":>10}  {"worst":>10}  result',
          file=out)
    for (check, topic), (checked, violations, worst) in report.ordered_rows():
        worst_text = '' if worst is None else f'{worst:.3g}'
        print(f'{check:14} {topic:18} {checked:8d} {violations:10d}  {worst_text:>10}  '
              f'{"FAIL" if violations else "ok"}', file=out)
    for key, lines, total in report.ordered_messages():
        for line in lines[:SHOW]:
            print('FAIL ' + line, file=out)
        if total > SHOW:
            print(f'FAIL {key[0]}: {key[1]}: ... and {total - SHOW} more', file=out)
    print(f'{"FAIL" if report.violations else "OK"}: {report.violations} violation(s)', file=out)


def build_parser():
    parser = argparse.ArgumentParser(
        prog='vcable_validate',
        description='Check a recorded vcable run: recompute every setpoint from the recorded '
                    'phases and the run\'s configuration, and check limits, stamps, refusals, '
                    'watchdog holds and winch tracking. Exit 0 if all pass, 1 on a violation, '
                    '2 on an unreadable bag or a usage error.')
    parser.add_argument('bag', help='bag directory (rosbag2, mcap or sqlite3)')
    parser.add_argument('--params-file', help='the run\'s ROS 2 params file (ik_node section), '
                        'instead of the vcable_config recorded in the bag')
    parser.add_argument('--namespace', help='namespace of the topics (default: found from '
                        'the bag)')
    parser.add_argument('--tolerance', type=float, default=TOLERANCE,
                        help='setpoint against model (m, m/s, m/s^2; default %(default)g)')
    parser.add_argument('--state-tolerance', type=float, default=STATE_TOLERANCE,
                        help='winch state against setpoint (m; default %(default)g)')
    parser.add_argument('--timing-slack', type=float, default=TIMING_SLACK,
                        help='slack on the watchdog timing (s; default %(default)g)')
    parser.add_argument('--window', type=int, default=WINDOW,
                        help='messages read and checked at a time (bounds the memory; '
                             'default %(default)d)')
    return parser


def run(argv=None):
    args = build_parser().parse_args(argv)
    started = time.perf_counter()
    try:
        if args.window < 1:
            raise UsageError(f'--window {args.window}: give at least 1 message')
        for option in ('tolerance', 'state_tolerance', 'timing_slack'):
            value = getattr(args, option)
            if not (math.isfinite(value) and value >= 0):   # NaN would pass every check
                raise UsageError(f'--{option.replace("_", "-")} {value}: give a finite '
                                 f'number >= 0')
        bag, config, report, summary = check_bag(
            args.bag, args.params_file, args.namespace, args.tolerance, args.state_tolerance,
            args.timing_slack, args.window)
    except (BagError, UsageError) as error:
        print(f'vcable_validate: error: {error}', file=sys.stderr)
        return EXIT_ERROR
    print_report(report, summary, bag, config, time.perf_counter() - started)
    return EXIT_VIOLATION if report.violations else EXIT_OK


def main(argv=None):
    try:
        code = run(argv)
        sys.stdout.flush()
    except BrokenPipeError:          # `vcable_validate BAG | head`
        import os
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        code = EXIT_VIOLATION
    sys.exit(code)
