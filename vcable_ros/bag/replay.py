"""The IK node's decision on each recorded phase, replayed with the vectorised model."""

from typing import NamedTuple

import numpy as np

from ..stream import PHASE_MAX, phase_at
from .report import format_stamp
from .rows import INT64_MIN


class Replay(NamedTuple):
    accepted: np.ndarray   # per phase row: the IK node sends setpoints for it
    reasons: dict          # row -> why the IK node refuses it
    model: tuple           # (lengths, speeds, accels), (n, 2) each
    newest: int            # the newest stamp of a well-formed phase so far (or None)
    tensions: object       # the Tensions of every row (dynamics.py) when asked for or
                           # tension_check is refuse, else None
    may_stop: np.ndarray   # per row: refused for a kind that stops the stream (limit,
                           # tension under refuse; stream.SetpointStream.phase)
    stopping: np.ndarray   # per row: may_stop and not uncertain: the node stops
    uncertain: np.ndarray  # per row: well-formed, but its stamp age at the recorded receipt
                           # is beyond max_phase_age - slack: the node may have refused it
                           # for its age, before any other rule


def replay_ik(phases, config, newest=None, tensions=False, slack=0.0):
    """The Replay of recorded phases under `config`.  `newest`: the newest stamp of a
    well-formed phase before these rows (a window's carry-over); `tensions`: analyse the
    cable tensions too.  With tension_check refuse, a phase without taut tensions is
    refused like a limit.

    stamp_age: the node compares a phase's stamp with its clock at receipt, which no bag
    records; the recorder's receipt is ms off on a quiet machine and was measured 0.17 s
    late on a loaded one, while the node got the phase in time and served it.  So the
    replay refuses no phase for its age: one whose recorded age is beyond max_phase_age
    less `slack` (s) is accepted but `uncertain`, its setpoint neither required nor
    refused (ik_node's /diagnostics count what it refused)."""
    n = len(phases)
    alpha, alpha_dot, alpha_ddot = (phases.positions[:, 0], phases.velocities[:, 0],
                                    phases.accelerations[:, 0]) if n else (np.empty(0),) * 3
    shape_ok = phases.well_formed.copy()
    finite = np.isfinite(alpha) & np.isfinite(alpha_dot) & np.isfinite(alpha_ddot)
    # |α| within PHASE_MAX at the sample and at the due time (stream.checked_phase).
    with np.errstate(over='ignore', invalid='ignore'):
        due_alpha = phase_at(alpha, alpha_dot, alpha_ddot, config.lookahead)[0]
    in_range = finite & (np.abs(alpha) <= PHASE_MAX) & (np.abs(due_alpha) <= PHASE_MAX)
    well = shape_ok & in_range
    stamps = phases.stamp_ns
    carry = INT64_MIN if newest is None else newest
    # The newest stamp of a well-formed phase before each one (stale ones cannot raise it).
    running = np.maximum.accumulate(np.where(well, stamps, INT64_MIN)) if n else stamps
    running = np.maximum(running, carry)
    before = np.concatenate(([carry], running[:-1])) if n else running
    stale = well & (stamps < before)
    max_age = config.values.get('max_phase_age')
    age = np.abs(phases.recv_ns - stamps) * 1e-9 if n else np.empty(0)
    uncertain = (well & (age > max_age - slack) if max_age is not None   # else a bag
                 else np.zeros(n, bool))                                 # before the rule
    # Each setpoint's phase at its due time: extrapolated by the lookahead
    # (vcable_ros.stream.phase_at, as the IK node does for the model and the tensions).
    phase = phase_at(*(np.where(well, x, 0.0) for x in (alpha, alpha_dot, alpha_ddot)),
                     config.lookahead)
    lengths, speeds, accels = config.model.batch(*phase)
    within = config.limits.within(lengths, speeds, accels).all(axis=1)
    refuse = config.values.get('tension_check') == 'refuse'
    analysis = config.tensions.batch(*phase) if tensions or refuse else None
    taut = analysis.feasible if refuse else True
    accepted = well & ~stale & within & taut
    reasons = {}
    for i in np.flatnonzero(~accepted):
        if not shape_ok[i]:
            reasons[i] = f'shape: {phases.problems.get(phases.first + i, "malformed")}'
        elif not finite[i]:
            reasons[i] = 'non-finite phase'
        elif not in_range[i]:
            reasons[i] = (f'phase_range: {alpha[i]:.6g} rad, {due_alpha[i]:.6g} rad at its '
                          f'due time (beyond ±{PHASE_MAX:g} rad)')
        elif stale[i]:
            reasons[i] = f'stale stamp {format_stamp(stamps[i])} < {format_stamp(before[i])}'
        elif within[i]:
            reasons[i] = 'tension: ' + analysis.row(i).violation()
        else:
            model = (lengths, speeds, accels)
            reasons[i] = 'limit: ' + (
                config.limits.violation(1, *(float(x[i, 0]) for x in model)) or
                config.limits.violation(2, *(float(x[i, 1]) for x in model)))
    newest = int(running[-1]) if n and running[-1] != INT64_MIN else newest
    stopping = well & ~stale & ~(within & taut)
    return Replay(accepted, reasons, (lengths, speeds, accels), newest, analysis,
                  stopping, stopping & ~uncertain, uncertain)
