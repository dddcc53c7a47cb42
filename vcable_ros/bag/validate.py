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

Exit 0 when every check passes, 1 on any violation, 2 on an unreadable bag or a
usage error (one line on stderr).
"""

import argparse
import sys
import time

import numpy as np

from .. import params
from ..kinematics import CableModel, Geometry, GeometryError
from .reader import BagError, read_bag
from .topics import PHASE, SETPOINTS, STATES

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

COLUMNS = {'winch_1/setpoint': (('cable_1',), (0,)), 'winch_2/setpoint': (('cable_2',), (1,)),
           'cable_setpoints': (('cable_1', 'cable_2'), (0, 1))}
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
        g = bag.config['geometry']
        geometry = Geometry(m=g['m'], n=g['n'], center=tuple(g['center']),
                            anchors=tuple(map(tuple, g['anchors'])),
                            attachments=tuple(map(tuple, g['attachments'])),
                            orientation=g['orientation'])
        return Config(values, geometry, f'vcable_config of {bag.config.get("node", "?")}')
    except (KeyError, TypeError, ValueError, GeometryError, params.ParameterError) as error:
        raise UsageError(f'{bag.path}: the bag\'s vcable_config is unusable ({error}); give '
                         f'--params-file') from None


class Report:
    def __init__(self):
        self.rows = {}          # (check, topic) -> [checked, violations, worst]
        self.messages = {}      # (check, topic) -> [str]

    def checked(self, check, topic, count, worst=None):
        row = self.rows.setdefault((check, topic), [0, 0, None])
        row[0] += count
        if worst is not None:
            row[2] = worst if row[2] is None else max(row[2], worst)

    def fail(self, check, topic, message):
        self.rows.setdefault((check, topic), [0, 0, None])[1] += 1
        self.messages.setdefault((check, topic), []).append(message)

    @property
    def violations(self):
        return sum(row[1] for row in self.rows.values())


def _fmt_stamp(ns):
    return f'{ns / 1e9:.6f}'


def replay_ik(phases, config):
    """The IK node's decision per recorded phase: accepted mask, refusal reasons, model."""
    n = len(phases)
    alpha, alpha_dot, alpha_ddot = (phases.positions[:, 0], phases.velocities[:, 0],
                                    phases.accelerations[:, 0]) if n else (np.empty(0),) * 3
    shape_ok = phases.well_formed.copy()
    finite = np.isfinite(alpha) & np.isfinite(alpha_dot) & np.isfinite(alpha_ddot)
    well = shape_ok & finite
    stamps = phases.stamp_ns
    # The newest stamp of a well-formed phase before each one (stale ones cannot raise it).
    newest = np.maximum.accumulate(np.where(well, stamps, np.iinfo(np.int64).min))
    before = np.concatenate(([np.iinfo(np.int64).min], newest[:-1])) if n else newest
    stale = well & (stamps < before)
    lengths, speeds, accels = config.model.batch(np.where(well, alpha, 0.0),
                                                 np.where(well, alpha_dot, 0.0),
                                                 np.where(well, alpha_ddot, 0.0))
    within = config.limits.within(lengths, speeds, accels).all(axis=1)
    accepted = well & ~stale & within
    reasons = {}
    for i in np.flatnonzero(~accepted):
        if not shape_ok[i]:
            reasons[i] = f'shape: {phases.problems.get(i, "malformed")}'
        elif not finite[i]:
            reasons[i] = 'non-finite phase'
        elif stale[i]:
            reasons[i] = f'stale stamp {_fmt_stamp(stamps[i])} < {_fmt_stamp(before[i])}'
        else:
            reasons[i] = 'limit: ' + (config.limits.violation(1, *(float(x[i, 0]) for x in (
                lengths, speeds, accels))) or config.limits.violation(2, *(float(x[i, 1]) for x in (
                    lengths, speeds, accels))))
    moving = (alpha_dot != 0.0) | (alpha_ddot != 0.0)
    return accepted, reasons, (lengths, speeds, accels), moving


def expected_holds(phases, accepted, moving, config, end_ns, slack):
    """Per accepted phase k after which the input stopped: (k, earliest, latest, required)."""
    index = np.flatnonzero(accepted)
    # Phase stamps (the trajectory node's clock when it sent them) stand for the IK node's
    # receipt times: the recorder's own receipt times lag when it is short of CPU.
    recv = phases.stamp_ns
    timeout, slack_ns = config.timeout * 1e9, slack * 1e9
    windows = []
    for j, k in enumerate(index):
        if not moving[k]:
            continue
        following = recv[index[j + 1]] if j + 1 < len(index) else None
        gap = (following if following is not None else end_ns) - recv[k]
        if gap <= timeout - slack_ns:
            continue
        earliest = recv[k] + timeout - slack_ns
        latest = recv[k] + 1.25 * timeout + slack_ns
        if following is not None:
            latest = min(latest, following + slack_ns)
        required = gap > 1.25 * timeout + slack_ns
        windows.append((k, int(earliest), int(latest), required))
    return windows


def validate(bag, config, tolerance=TOLERANCE, state_tolerance=STATE_TOLERANCE,
             slack=TIMING_SLACK):
    phases = bag.trajectories.get(PHASE)
    present = [t for t in SETPOINTS if t in bag.trajectories]
    if phases is None or not len(phases) or not present:
        missing = [t for t in (PHASE, *SETPOINTS) if t not in bag.trajectories or
                   not len(bag.trajectories[t])]
        raise BagError(f'{bag.path}: the bag lacks the topics the validator needs: '
                       f'{", ".join(missing)} (namespace /{bag.namespace})')
    report = Report()
    accepted, reasons, (lengths, speeds, accels), moving = replay_ik(phases, config)
    model = (lengths, speeds, accels)
    stamps = phases.stamp_ns
    accepted_index = np.flatnonzero(accepted)
    accepted_stamps = stamps[accepted_index]        # non-decreasing by construction
    refused_by_stamp = {}
    for i, why in reasons.items():
        refused_by_stamp.setdefault(int(stamps[i]), (i, why))
    windows = expected_holds(phases, accepted, moving, config, bag.end_ns, slack)
    first_phase_stamp = stamps.min()
    tail_from = bag.end_ns - slack * 1e9   # phases this close to the end may lack setpoints
    summary = {'phases': len(phases), 'accepted': int(accepted.sum()),
               'refused': len(reasons), 'holds expected': sum(w[3] for w in windows)}

    for topic in SETPOINTS:
        sp = bag.trajectories.get(topic)
        if sp is None:
            report.fail('shape', topic, f'shape: {topic}: not recorded')
            continue
        names, cols = COLUMNS[topic]
        n = len(sp)
        # -- shape ---------------------------------------------------------------
        report.checked('shape', topic, n)
        bad_shape = ~sp.well_formed
        if n and sp.names != names:
            bad_shape[:] = True
        for j in np.flatnonzero(bad_shape):
            report.fail('shape', topic, f'shape: {topic}[{j}]: '
                        f'{sp.problems.get(j, f"joint_names {list(sp.names)}, expected {list(names)}")}')
        ok = ~bad_shape
        # -- classify by stamp ----------------------------------------------------
        pos_in_accepted = np.searchsorted(accepted_stamps, sp.stamp_ns)
        clipped = np.minimum(pos_in_accepted, max(len(accepted_stamps) - 1, 0))
        is_phase = (len(accepted_stamps) > 0) & (accepted_stamps[clipped] == sp.stamp_ns
                                                 if len(accepted_stamps) else False)
        is_phase = np.asarray(is_phase, bool) & ok
        phase_of = np.where(is_phase, accepted_index[clipped] if len(accepted_index) else 0, -1)
        head = ok & ~is_phase & (sp.stamp_ns < first_phase_stamp)
        others = np.flatnonzero(ok & ~is_phase & ~head)
        report.checked('refusals', topic, len(reasons))
        holds = []
        for j in others:
            hit = refused_by_stamp.get(int(sp.stamp_ns[j]))
            if hit is not None:
                i, why = hit
                report.fail('refusals', topic, f'refusals: {topic}[{j}] carries the stamp '
                            f'{_fmt_stamp(sp.stamp_ns[j])} of phase {i}, which the configuration '
                            f'refuses ({why})')
            else:
                holds.append(j)
        # -- one per phase ---------------------------------------------------------
        counts = np.bincount(np.searchsorted(accepted_stamps, sp.stamp_ns[is_phase]),
                             minlength=len(accepted_stamps)) if len(accepted_stamps) else []
        report.checked('one_per_phase', topic, len(accepted_stamps))
        recorded_from = sp.recv_ns[ok].min() if ok.any() else np.iinfo(np.int64).max
        for a, count in enumerate(counts):
            i = accepted_index[a]
            if count == 1:
                continue
            if count == 0:
                late_start = phases.recv_ns[i] < recorded_from and \
                    phases.recv_ns[i] < bag.start_ns + 1e9
                if phases.recv_ns[i] >= tail_from or late_start:
                    continue     # in flight when the recording started or stopped
                report.fail('one_per_phase', topic, f'one_per_phase: {topic}: no setpoint for '
                            f'accepted phase {i} (stamp {_fmt_stamp(stamps[i])}, '
                            f'alpha {phases.positions[i, 0]:.9f})')
            else:
                report.fail('one_per_phase', topic, f'one_per_phase: {topic}: {count} setpoints '
                            f'for phase {i} (stamp {_fmt_stamp(stamps[i])})')
        # -- stamps: setpoints in phase order -----------------------------------------
        matched = np.flatnonzero(is_phase)
        report.checked('stamps', topic, len(matched))
        order = phase_of[matched]
        for m in np.flatnonzero(np.diff(order) <= 0) + 1:
            j, prev = matched[m], matched[m - 1]
            report.fail('stamps', topic, f'stamps: {topic}[{j}] has the stamp '
                        f'{_fmt_stamp(sp.stamp_ns[j])} of phase {order[m]} but comes after '
                        f'{topic}[{prev}] with the stamp of phase {order[m - 1]}: a setpoint '
                        f'stamp is not its phase\'s')
        # -- values ------------------------------------------------------------------
        worst = 0.0
        for label, recorded, expected in (('position', sp.positions, lengths),
                                          ('velocity', sp.velocities, speeds),
                                          ('acceleration', sp.accelerations, accels)):
            if not len(matched):
                continue
            diff = np.abs(recorded[matched] - expected[order][:, cols])
            diff = np.where(np.isnan(diff), np.inf, diff)
            worst = max(worst, float(diff.max()))
            for m, c in zip(*np.nonzero(diff > tolerance)):
                j, i = matched[m], order[m]
                report.fail('values', topic, f'values: {topic}[{j}] (phase {i}, stamp '
                            f'{_fmt_stamp(sp.stamp_ns[j])}): {names[c]} {label} '
                            f'{recorded[j, c]:.12f} != model {expected[i, cols[c]]:.12f} '
                            f'(|diff| {diff[m, c]:.3g} > {tolerance:g})')
        report.checked('values', topic, 3 * len(matched) * len(cols), worst)
        # -- limits (holds too) --------------------------------------------------------
        rows = np.flatnonzero(ok)
        inside = config.limits.within(sp.positions[rows], sp.velocities[rows],
                                      sp.accelerations[rows])
        report.checked('limits', topic, len(rows))
        for m, c in zip(*np.nonzero(~inside)):
            j = rows[m]
            why = config.limits.violation(cols[c] + 1, float(sp.positions[j, c]),
                                          float(sp.velocities[j, c]),
                                          float(sp.accelerations[j, c]))
            report.fail('limits', topic, f'limits: {topic}[{j}]: {why}')
        # -- holds ---------------------------------------------------------------------
        _check_holds(report, topic, sp, holds, windows, phases, lengths, cols, names,
                     tolerance)
    for i, topic in enumerate(STATES):
        _check_tracking(report, topic, bag, i, state_tolerance)
    return report, summary


def _check_holds(report, topic, sp, holds, windows, phases, lengths, cols, names, tolerance):
    report.checked('holds', topic, sum(w[3] for w in windows))
    found = {}
    by_phase = {k: (earliest, latest, required) for k, earliest, latest, required in windows}
    window_starts = np.array([w[1] for w in windows], np.int64)
    for j in holds:
        stamp = sp.stamp_ns[j]
        w = np.searchsorted(window_starts, stamp, side='right') - 1
        k = windows[w][0] if w >= 0 else None
        if k is None or not stamp <= by_phase[k][1]:
            report.fail('holds', topic, f'holds: {topic}[{j}] (stamp {_fmt_stamp(stamp)}) '
                        f'matches no phase and no watchdog hold: the input did not stop for '
                        f'input_timeout while moving before it')
            continue
        if k in found:
            report.fail('holds', topic, f'holds: {topic}[{j}]: a second hold after phase {k} '
                        f'(first {topic}[{found[k]}])')
            continue
        found[k] = j
        expected = lengths[k][list(cols)]
        error = np.abs(sp.positions[j] - expected)
        if not (error <= tolerance).all() or np.any(sp.velocities[j] != 0.0) or \
                np.any(sp.accelerations[j] != 0.0):
            report.fail('holds', topic, f'holds: {topic}[{j}] after phase {k}: positions '
                        f'{list(sp.positions[j])}, velocities {list(sp.velocities[j])}, '
                        f'accelerations {list(sp.accelerations[j])}; expected the last lengths '
                        f'{list(expected)} at rest')
    for k, earliest, latest, required in windows:
        if required and k not in found:
            report.fail('holds', topic, f'holds: {topic}: no hold after phase {k} (last accepted '
                        f'phase while moving, stamp {_fmt_stamp(phases.stamp_ns[k])}); '
                        f'expected one between {_fmt_stamp(earliest)} and {_fmt_stamp(latest)}')


def _check_tracking(report, topic, bag, cable, state_tolerance):
    states = bag.states.get(topic)
    sp = bag.trajectories.get(SETPOINTS[cable])
    if states is None or not len(states) or sp is None or not len(sp):
        return
    names = (f'cable_{cable + 1}',)
    if states.names != names:
        report.fail('tracking', topic, f'tracking: {topic}: joint names {list(states.names)}, '
                    f'expected {list(names)}')
        return
    ok = sp.well_formed
    s_stamp, s_pos, s_vel = sp.stamp_ns[ok], sp.positions[ok, 0], sp.velocities[ok, 0]
    order = np.argsort(s_stamp, kind='stable')
    s_stamp, s_pos, s_vel = s_stamp[order], s_pos[order], s_vel[order]
    if len(s_stamp) < 3:
        return
    period = float(np.median(np.diff(s_stamp)))
    # Steady stretches: setpoints at most two periods apart and in motion (a hold or a
    # gap restarts the settling time).
    breaks = np.concatenate(([True], np.diff(s_stamp) > 2 * period)) | \
        np.concatenate(([False], (s_vel[1:] == 0) & (s_vel[:-1] != 0)))
    segment_start = s_stamp[np.maximum.accumulate(np.where(breaks, np.arange(len(s_stamp)), 0))]
    t = states.stamp_ns
    last = np.searchsorted(s_stamp, t, side='right') - 1
    valid = last >= 0
    last = np.maximum(last, 0)
    dt = (t - s_stamp[last]) * 1e-9
    steady = valid & (dt <= 2 * period * 1e-9) & \
        ((t - segment_start[last]) * 1e-9 >= SETTLE) & np.isfinite(states.positions[:, 0])
    target = s_pos[last] + s_vel[last] * dt
    error = np.abs(states.positions[:, 0] - target)
    rows = np.flatnonzero(steady)
    report.checked('tracking', topic, len(rows), float(error[rows].max()) if len(rows) else None)
    for j in rows[error[rows] > state_tolerance]:
        report.fail('tracking', topic, f'tracking: {topic}[{j}] (stamp {_fmt_stamp(t[j])}): '
                    f'measured {states.positions[j, 0]:.6f} m, setpoint {target[j]:.6f} m '
                    f'(|error| {error[j]:.4f} > {state_tolerance} m)')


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
    for check in CHECKS:
        for (c, topic), (checked, violations, worst) in report.rows.items():
            if c != check:
                continue
            worst_text = '' if worst is None else f'{worst:.3g}'
            print(f'{check:14} {topic:18} {checked:8d} {violations:10d}  {worst_text:>10}  '
                  f'{"FAIL" if violations else "ok"}', file=out)
    for key, lines in report.messages.items():
        for line in lines[:SHOW]:
            print('FAIL ' + line, file=out)
        if len(lines) > SHOW:
            print(f'FAIL {key[0]}: {key[1]}: ... and {len(lines) - SHOW} more', file=out)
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
    return parser


def run(argv=None):
    args = build_parser().parse_args(argv)
    started = time.perf_counter()
    try:
        bag = read_bag(args.bag, namespace=args.namespace)
        config = load_config(bag, args.params_file)
        report, summary = validate(bag, config, args.tolerance, args.state_tolerance,
                                   args.timing_slack)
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
