"""StopsCheck on streams the IK node's own state machine (vcable_ros.stream.SetpointStream)
makes, ROS-free: a stall and a rejoin under both rejoin modes, and an approach at the
start from measured winch lengths, the cases the committed bags do not hold."""

import numpy as np

from vcable_ros import params
from vcable_ros.bag.checks import PhaseLog, StopsCheck
from vcable_ros.bag.report import Report
from vcable_ros.kinematics import CableModel, Geometry
from vcable_ros.stream import SetpointStream, phase_at, serve_model

LOOKAHEAD, TIMEOUT, PERIOD = 0.2, 0.1, 0.01
RATE = 0.6       # rad/s: cable speeds up to 0.37 m/s, so a stop takes several ticks
MS = 1_000_000
TOPIC = 'cable_setpoints'


def run(rejoin, stall=(1.0, 1.5), resume_at=None, measured=None):
    """Phases α = 0.5 + RATE·t every 10 ms for 6 s, none during `stall`, received 1 ms after
    their stamp; a tick 5 ms after each.  Returns the phases (index, recv, stamp, model
    Point) and the points sent, in order, each with its phase index or None (a tick's)."""
    values = params.defaults('ik_node')
    limits = params.limits_from(values)
    model = CableModel(Geometry())

    def serve(alpha, alpha_dot, alpha_ddot, due_ns):
        return serve_model(model, limits, alpha, alpha_dot, alpha_ddot, due_ns)

    settings = params.stream_settings({**values, 'lookahead': LOOKAHEAD, 'input_timeout': TIMEOUT,
                                       'rate_hz': 1 / PERIOD, 'stall_rejoin': rejoin,
                                       'require_measured': measured is not None})
    stream = SetpointStream(serve, model, limits, **settings)
    if measured is not None:
        stream.measured(measured)
    phases, sent = [], []
    for k in range(600):
        t = k * PERIOD
        stamp = 10 * k * MS + 1_000 * MS
        if not stall[0] <= t < stall[1]:
            alpha = (0.5 + RATE * t, RATE, 0.0)
            due = stamp + int(LOOKAHEAD * 1e9)
            target = serve(*phase_at(*alpha, LOOKAHEAD), due)
            phases.append((k, stamp + MS, stamp, target))
            sent += [(p, k, target, stamp) for p in stream.phase(stamp + MS, stamp, *alpha)]
        if resume_at is not None and abs(t - resume_at) < 1e-9:
            assert stream.resume()[0]
        sent += [(p, None, None, stamp + 5 * MS) for p in stream.tick(stamp + 5 * MS)]
    return limits, phases, sent


def check(limits, phases, sent, rejoin, first_at=None):
    log = PhaseLog()
    index, recv, stamp, _ = (np.array(x) for x in zip(*phases))
    none = np.zeros(len(phases), bool)
    log.add(index, recv, stamp, ~none, none, none)
    report = Report()
    stops = StopsCheck(report, TOPIC, limits, log, timeout_ns=int(TIMEOUT * 1e9),
                       slack_ns=50 * MS, rejoin={'fault': 'manual', 'stall': rejoin},
                       tolerance=1e-9, model=CableModel(Geometry()), period=PERIOD,
                       first_at=first_at,
                       pose_tolerance=1e-3)
    receipt = {k: r for k, r, _, _ in phases}
    approach = [stops.feed(j, point, phase, model, receipt.get(phase, point.due_ns), stamp)
                for j, (point, phase, model, stamp) in enumerate(sent)]
    stops.end(phases[-1][1])     # the bag ends with the last phase
    failed = {check: row[1] for (check, _), row in report.rows.items() if row[1]}
    return stops, approach, failed, report


def test_stall_and_auto_rejoin_pass():
    limits, phases, sent = run('auto')
    stops, approach, failed, _ = check(limits, phases, sent, 'auto')
    assert failed == {}
    assert stops.stops == 1 and stops.approaches == 1
    # The stop's points decelerate to rest; the phases while held are exempt, not missing.
    stop = [p for p, phase, _, _ in sent if phase is None]
    assert len(stop) > 1 and stop[-1].at_rest and not stop[0].at_rest
    held_phase = next(k for k, *_ in phases if k * PERIOD >= 1.5)
    # Approach points are the commanded phase's poses, then the model: values resume at
    # the join.
    first = approach.index(True)
    assert sent[first][1] == held_phase and not any(approach[approach.index(False, first):])


def test_manual_rejoin_passes_manual_and_is_held_too_long_for_auto():
    limits, phases, sent = run('manual', resume_at=2.0)
    stops, _, failed, _ = check(limits, phases, sent, 'manual')
    assert failed == {} and stops.approaches == 1
    # The valid phases from 1.5 s to 2.0 s were not served: held, exempt.
    assert all(stops.exempt(k) for k in range(151, 200))
    _, _, failed, report = check(limits, phases, sent, 'auto')
    assert failed == {'held': 1}
    ((_, (violation,), _),) = [item for item in report.ordered_violations()
                              if item[0][0] == 'held']
    assert 'rejoin auto, but valid phase 150' in str(violation)


def test_approach_at_the_start_from_the_measured_lengths():
    measured = CableModel(Geometry()).sample(2.0, 0.0, 0.0)[:2]    # a pose 1.5 rad away
    limits, phases, sent = run('manual', stall=(9.0, 9.0), measured=measured)
    stops, approach, failed, _ = check(limits, phases, sent, 'manual', first_at=measured)
    assert failed == {} and stops.approaches == 1 and stops.stops == 0
    assert approach[0] and sent[0][0].at_rest
    assert np.allclose(sent[0][0].lengths, measured, atol=1e-12, rtol=0)
    # Without the measured lengths the first point is no approach: values judge it.
    _, approach, _, _ = check(limits, phases, sent, 'manual')
    assert not approach[0]
