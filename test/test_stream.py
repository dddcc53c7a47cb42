"""The ROS-free setpoint stream: rules, the state machine over the commanded phase, the
brittle sources of issue 18, a seeded fuzz.

Every stream the machine emits is checked by `independent_violations`, a vectorised
re-statement of interfaces.md's rules written here, not the module's own guard, and by
benchmarks.stream.curve_residuals: every point a pose (CableModel.phase_from_lengths) in
a motion along the curve.
"""

import math

import numpy as np
import pytest

from benchmarks import stream as stream_bench
from vcable_ros import params
from vcable_ros.kinematics import CableModel, Geometry
from vcable_ros.params import Limits, ParameterError
from vcable_ros.profiles import PhaseProfile
from vcable_ros.stream import (
    PHASE_MAX,
    POSITION_ROUNDING,
    SPEED_SLACK,
    Cause,
    Point,
    Refusal,
    State,
    StreamChecker,
    measured_pose,
    phase_at,
    rule_violation,
)

LIMITS = Limits()
MODEL = CableModel(Geometry())
PERIOD_NS = 10_000_000
T0 = 50_000_000_000
# interfaces.md: every point l(α) of some α within 1e-9 m.  l̇ and l̈ are l′α̇ and
# l′α̈ + l″α̇² of floats near 1: their least-squares remainder is rounding, ~1e-16.
CURVE_TOLERANCE = 1e-9


def machine(limits=LIMITS, measured=None, **overrides):
    """The IK node's stream at 100 Hz (its defaults); the winches at `measured` lengths, or
    at the start pose of the smooth profile."""
    return stream_bench.machine(PERIOD_NS, limits=limits, measured=measured or START_POSE,
                                **overrides)


def independent_violations(points, limits, first_at=None, first_tolerance=SPEED_SLACK):
    """interfaces.md's rules over a whole stream, with numpy: a list of (index, rule)."""
    t = np.array([p.due_ns for p in points], dtype=np.int64)
    length = np.array([p.lengths for p in points])
    v = np.array([p.speeds for p in points])
    a = np.array([p.accels for p in points])
    bad = []
    pointwise = ((length < limits.length_min) | (length > limits.length_max)
                 | (np.abs(v) > limits.speed_max) | (np.abs(a) > limits.accel_max)).any(axis=1)
    bad += [(int(i), 'pointwise') for i in np.flatnonzero(pointwise)]
    dt = np.diff(t) * 1e-9
    bad += [(int(i) + 1, 'order') for i in np.flatnonzero(dt <= 0)]
    step = np.abs(np.diff(length, axis=0)).max(axis=1)
    bad += [(int(i) + 1, 'speed') for i in
            np.flatnonzero(step > limits.speed_max * dt + SPEED_SLACK)]
    chord = np.diff(length, axis=0) / dt[:, None]
    accel = 2 * np.diff(chord, axis=0) / (dt[1:] + dt[:-1])[:, None]
    tolerance = 4 * POSITION_ROUNDING / (dt[1:] * dt[:-1])
    bad += [(int(i) + 2, 'accel') for i in
            np.flatnonzero(np.abs(accel).max(axis=1) > limits.accel_max + tolerance)]
    if first_at is not None and np.abs(length[0] - first_at).max() > first_tolerance:
        bad.append((0, 'first point not at the measured length'))
    residual, speed_left, accel_left = stream_bench.curve_residuals(points)
    bad += [(int(i), 'off the curve') for i in np.flatnonzero(residual > CURVE_TOLERANCE)]
    bad += [(int(i), 'l̇ not along the curve') for i in np.flatnonzero(speed_left > 1e-12)]
    bad += [(int(i), 'l̈ not along the curve') for i in np.flatnonzero(accel_left > 1e-12)]
    return bad


def run(stream, phases, start_ns=T0, latency_ns=2_000_000):
    """Feed (t_ns, α, α̇, α̈) phases (None: no phase this period) with a tick each period;
    returns the points emitted and the refusals."""
    points, refusals = [], []
    for k, phase in enumerate(phases):
        now = start_ns + k * PERIOD_NS
        if phase is not None:
            try:
                points += stream.phase(now + latency_ns, now, *phase)
            except Refusal as refusal:
                refusals.append(refusal.kind)
        points += stream.tick(now + latency_ns + 1)
    return points, refusals


def profile_phases(profile, seconds, offset=0.0):
    return [profile.at(offset + k * PERIOD_NS * 1e-9) for k in range(int(seconds * 100))]


SMOOTH = PhaseProfile(period=20.0, cycles=1, profile='smooth', ramp_time=2.0)
START_POSE = MODEL.sample(0.0, 0.0, 0.0)[:2]


def test_rules_catch_each_kind_of_break():
    p0 = Point(0, (0.5,), (0.0,), (0.0,))
    p1 = Point(10_000_000, (0.5,), (0.0,), (0.0,))
    assert rule_violation(LIMITS, [p0], p1) is None
    # 5 mm in 10 ms is the speed limit; 1 µm more is the slack, 2 µm more breaks it.
    assert rule_violation(LIMITS, [p0], Point(10_000_000, (0.505 + 0.9e-6,), (0.0,),
                                              (0.0,))) is None
    assert 'speed_max' in rule_violation(LIMITS, [p0], Point(10_000_000, (0.505 + 2e-6,),
                                                             (0.0,), (0.0,)))
    # From rest, 0.1 mm in 10 ms implies 2·(0.01 m/s)/(0.02 s) = 1 m/s^2: the limit.
    assert rule_violation(LIMITS, [p0, p1], Point(20_000_000, (0.5 + 0.99e-4,), (0.0,),
                                                  (0.0,))) is None
    assert 'implied acceleration 1.02' in rule_violation(
        LIMITS, [p0, p1], Point(20_000_000, (0.5 + 1.02e-4,), (0.0,), (0.0,)))
    assert 'not later' in rule_violation(LIMITS, [p1], Point(10_000_000, (0.5,), (0.0,),
                                                             (0.0,)))
    assert 'below length_min' in rule_violation(LIMITS, [], Point(0, (0.01,), (0.0,), (0.0,)))


def test_sampled_model_keeps_the_rules_and_the_checker_measures_it():
    """The model's own cycle at 100 Hz, due at stamp + lookahead: worst implied speed and
    acceleration equal the model's largest |l̇| and |l̈| (finite differences)."""
    t = np.arange(0, 20.0, 0.01)
    alpha, alpha_dot, alpha_ddot = SMOOTH.batch(t)
    lengths, speeds, accels = MODEL.batch(alpha, alpha_dot, alpha_ddot)
    checker = StreamChecker(LIMITS)
    for k in range(len(t)):
        assert checker.push(Point(int(round(t[k] * 1e9)), tuple(lengths[k]), tuple(speeds[k]),
                                  tuple(accels[k]))) is None
    speed, accel = np.abs(speeds).max(), np.abs(accels).max()
    assert checker.worst_speed * LIMITS.speed_max == pytest.approx(speed, rel=1e-3)
    assert checker.worst_accel * LIMITS.accel_max == pytest.approx(accel, rel=2e-2)


def test_phase_at_is_exact_at_constant_acceleration_and_third_order_otherwise():
    assert phase_at(1.0, 0.5, 0.2, 0.2) == pytest.approx((1.0 + 0.1 + 0.004, 0.54, 0.2))
    # On the smooth profile's ramp the error is α⃛·Δ³/6 at most (α⃛ ≤ rate·5.78/ramp²).
    worst = 0.0
    for t in np.arange(0.0, 4.0, 0.01):
        worst = max(worst, abs(phase_at(*SMOOTH.at(t), 0.2)[0] - SMOOTH.at(t + 0.2)[0]))
    bound = SMOOTH.rate * 10 / math.sqrt(3) / 2.0 ** 2 * 0.2 ** 3 / 6
    assert 0.5 * bound < worst <= bound


def test_start_away_from_the_trajectory_approaches_along_the_curve_then_tracks():
    """Parked at the pose of phase 2: the first point is that pose (the measured lengths to
    their residual), every point a pose, then the model at the due time, ready."""
    parked = MODEL.sample(2.0, 0.0, 0.0)[:2]
    stream = machine(measured=parked)
    points, refusals = run(stream, profile_phases(SMOOTH, 8.0))
    assert refusals == [] and stream.holds == 0
    assert stream.first_pose[0] == pytest.approx(2.0, abs=1e-12)
    assert independent_violations(points, LIMITS, first_at=parked) == []
    assert stream.state is State.TRACKING and stream.ready
    due_phase = phase_at(*SMOOTH.at(799 * 0.01), 0.2)
    assert points[-1].lengths == pytest.approx(MODEL.sample(*due_phase)[0:2], abs=1e-15)


def test_an_approach_the_length_limits_cut_off_waits_at_rest_and_says_so():
    """Parked at phase 1.2, the trajectory at rest at phase 0: along the curve between them
    cable 2 passes 0.786 m (phase 0.39), and the other way round 0.88 m; with length_max
    0.77 m both ends are within the limits and no approach is.  The stream stops short of
    the limit and waits there at rest, saying which phases it cannot join (`blocked`), not
    a fault; a target it can reach (phase 1.0) is then approached and tracked."""
    limits = Limits(length_max=0.77)
    parked = MODEL.sample(1.2, 0.0, 0.0)[:2]
    stream = machine(limits=limits, measured=parked)
    points, refusals = run(stream, [(0.0, 0.0, 0.0)] * 300)
    assert refusals == [] and stream.state is State.APPROACHING and not stream.moving
    alpha_c, alpha_t = stream.blocked
    assert alpha_t == 0.0 and 0.39 < alpha_c < 1.2
    more, refusals = run(stream, [(1.0, 0.0, 0.0)] * 300, start_ns=T0 + 3 * 10**9)
    assert refusals == [] and stream.ready and stream.blocked is None
    # A stop ends the approach, and what it said of it.
    stream.state, stream.blocked = State.APPROACHING, (0.5, 0.0)
    stream.stop(T0 + 7 * 10**9)
    assert stream.state is State.STOPPING and stream.blocked is None
    assert independent_violations(points + more, limits, first_at=parked) == []
    assert max(p.lengths[1] for p in points + more) <= limits.length_max


def test_measured_lengths_off_every_pose_send_nothing_and_say_why():
    off = (START_POSE[0] + 0.005, START_POSE[1])
    stream = machine(measured=off)
    points, refusals = run(stream, profile_phases(SMOOTH, 1.0))
    assert points == [] and refusals == ['no_pose']
    assert stream.state is State.HELD and stream.cause is Cause.FAULT
    # A fault: a good measurement alone does not restart it; resume does.
    stream.measured(START_POSE)
    assert run(stream, profile_phases(SMOOTH, 0.5, offset=1.0), start_ns=T0 + 10**9)[0] == []
    assert stream.resume()[0]
    points, refusals = run(stream, profile_phases(SMOOTH, 3.0, offset=2.0),
                           start_ns=T0 + 2 * 10**9)
    assert refusals == [] and points and stream.ready


def test_measured_lengths_at_the_curves_crossing_send_nothing_and_name_both_poses():
    """Where the default curve crosses itself (lengths 0.45196, 0.78515 m) two poses,
    3.6 rad apart, have the measured lengths: the stream does not guess one."""
    crossing = (0.45196174, 0.78514957)
    stream = machine(measured=crossing)
    points, refusals = run(stream, profile_phases(SMOOTH, 1.0))
    assert points == [] and refusals == ['no_pose']
    assert stream.state is State.HELD and stream.cause is Cause.FAULT
    with pytest.raises(Refusal, match=r'within pose_tolerance 1 mm of 2 poses, at 0\.56'):
        measured_pose(MODEL, crossing, 1e-3)


@pytest.mark.filterwarnings('error')
@pytest.mark.parametrize('lengths', [(1e308, 0.5), (-1e308, -1e308), (math.nan, 0.5),
                                     (math.inf, -math.inf), (5e-324, 5e-324)])
def test_garbage_measured_lengths_are_no_pose_and_send_nothing(lengths):
    """Issue 25: winch lengths no cable has are refused (no_pose, a fault) with a short
    reason, without an exception or a numpy warning; good lengths and resume then start."""
    stream = machine(measured=lengths)
    points, refusals = run(stream, profile_phases(SMOOTH, 0.5))
    assert points == [] and refusals == ['no_pose']
    assert stream.state is State.HELD and stream.cause is Cause.FAULT
    with pytest.raises(Refusal, match='no cable lengths|from every pose') as refusal:
        measured_pose(MODEL, lengths, 1e-3)
    assert len(refusal.value.reason) < 200
    stream.measured(START_POSE)
    assert stream.resume()[0]
    points, refusals = run(stream, profile_phases(SMOOTH, 3.0, offset=1.0),
                           start_ns=T0 + 10**9)
    assert refusals == [] and stream.ready


def test_measured_lengths_outside_the_length_limits_arriving_late_are_refused_once_and_held():
    """Issue 25: winches parked below length_min, their lengths known only after the
    stream began (require_measured): the start refuses them as a fault (no_pose, held)
    with the reason, rather than its guard catching each first point as 'discontinuous';
    lengths within the limits and resume then start the approach."""
    limits = Limits(length_min=0.45)
    stream = stream_bench.machine(PERIOD_NS, limits=limits, measured=None)
    parked = MODEL.sample(1.05, 0.0, 0.0)[:2]          # cable_1 at 0.398 m
    assert parked[0] < limits.length_min
    assert run(stream, profile_phases(SMOOTH, 0.2)) == ([], [])
    assert stream.waits_for_measured
    stream.measured(parked)
    with pytest.raises(Refusal, match=r'^the pose of the measured lengths 0\.39.* is outside '
                       r'the length limits: cable_1: length 0\.39\d+ m below length_min '
                       r'0\.45 m; move the winches within \[0\.45, 1\.5\] m$') as refusal:
        stream.phase(T0 + 3 * 10**8, T0 + 3 * 10**8, *SMOOTH.at(0.0))
    assert refusal.value.kind == 'no_pose'
    assert stream.state is State.HELD and stream.cause is Cause.FAULT
    points, refusals = run(stream, profile_phases(SMOOTH, 1.0), start_ns=T0 + 4 * 10**8)
    assert points == [] and refusals == [] and stream.recent == []
    # Within the limits (and apart from the trajectory, at rest at phase 0): an approach.
    within = MODEL.sample(0.3, 0.0, 0.0)[:2]
    stream.measured(within)
    assert stream.resume()[0]
    points, refusals = run(stream, [(0.0, 0.0, 0.0)] * 300, start_ns=T0 + 14 * 10**8)
    assert refusals == [] and stream.ready and stream.first_pose[0] == pytest.approx(0.3)
    assert len(points) > 2 and points[0].lengths == pytest.approx(within, abs=1e-9)
    assert independent_violations(points, limits, first_at=within) == []


def test_no_measured_lengths_send_nothing_unless_not_required():
    waiting = machine()
    waiting._measured = None
    points, _ = run(waiting, profile_phases(SMOOTH, 1.0))
    assert points == [] and waiting.waits_for_measured
    unrequired = machine(require_measured=False)
    unrequired._measured = None
    points, _ = run(unrequired, profile_phases(SMOOTH, 1.0))
    assert len(points) == 100
    assert points[0].lengths == MODEL.sample(*phase_at(*SMOOTH.at(0.0), 0.2))[:2]


@pytest.mark.parametrize('name', list(stream_bench.SCENARIOS))
def test_brittle_sources_are_followed_without_a_hold(name, record_property):
    """Issue 18's sources: every point a pose within the rules, no fault, and once caught up
    at least 99 % of the phases give the model at the due time (within the source's own
    wobble where its stamps are jittered)."""
    r = stream_bench.run_scenario(stream_bench.SCENARIOS[name])
    record_property('catch_up_s', r['catch_up_s'])
    assert r['violations'] == [] and r['refusals'] == {}
    assert r['curve_residual'] <= CURVE_TOLERANCE
    assert r['speed_residual'] <= 1e-12 and r['accel_residual'] <= 1e-12
    stalls = 1 if name.startswith('stall') and 'mid' in name else 0
    assert r['holds'] == stalls            # a stall stops (and rejoins), nothing else does
    assert r['state'] in ('tracking', 'approaching')
    assert r['on_model_after_catch_up'] >= 0.99


def test_a_stall_stops_along_the_curve_from_one_period_after_the_last_point():
    stream = machine()
    points, _ = run(stream, profile_phases(SMOOTH, 5.0))
    last = points[-1]
    more, refusals = run(stream, [None] * 60, start_ns=T0 + 500 * PERIOD_NS)
    assert refusals == [] and stream.state is State.HELD and stream.cause is Cause.STALL
    assert more[0].due_ns == last.due_ns + PERIOD_NS
    assert more[-1].at_rest and not more[-2].at_rest
    assert independent_violations(points + more, LIMITS) == []


@pytest.mark.parametrize('latency_ns', [0, 140_000_000])
def test_a_stall_after_late_phases_still_stops_from_one_period_after_the_last_point(latency_ns):
    """Phases that came late but valid (140 ms, within max_phase_age 0.15 s, the JTC
    stand-in's) leave input_timeout (0.1 s) after the last of them past its point's due time
    (stamp + lookahead 0.2 s): the stop begins once the last point is due within a period,
    so its first point is still due one period after the last point, and sent before that
    (it had been due a period after the late tick: the winch held a moving point)."""
    stream = machine(max_phase_age=0.15)
    points, _ = run(stream, profile_phases(SMOOTH, 5.0), latency_ns=latency_ns)
    last = points[-1]
    start_ns = T0 + 500 * PERIOD_NS
    stop = []
    for k in range(1, 60):
        now = start_ns + k * PERIOD_NS + latency_ns
        stop += [(now, point) for point in stream.tick(now)]
    assert stream.state is State.HELD and stream.cause is Cause.STALL
    assert stop[0][1].due_ns == last.due_ns + PERIOD_NS and stop[0][0] < stop[0][1].due_ns
    assert all(b.due_ns - a.due_ns == PERIOD_NS for (_, a), (_, b) in zip(stop, stop[1:]))
    assert stop[-1][1].at_rest
    assert independent_violations(points + [p for _, p in stop], LIMITS) == []


def test_a_stall_rejoins_by_itself_and_manual_stall_rejoin_waits_for_resume():
    phases = profile_phases(SMOOTH, 5.0)
    # The source stalls for 1 s while its trajectory goes on.
    stalled = phases[:300] + [None] * 100 + profile_phases(SMOOTH, 3.0, offset=4.0)
    auto = machine()
    points, refusals = run(auto, stalled)
    assert refusals == [] and auto.ready and auto.holds == 1
    assert independent_violations(points, LIMITS) == []
    manual = machine(stall_rejoin='manual')
    points, refusals = run(manual, stalled)
    assert refusals == [] and manual.state is State.HELD and points[-1].at_rest
    assert manual.resume()[0]
    more, refusals = run(manual, profile_phases(SMOOTH, 8.0, offset=8.0), start_ns=T0 + 8 * 10**9)
    assert refusals == [] and manual.ready
    assert independent_violations(points + more, LIMITS) == []


def test_a_jump_beyond_the_catch_up_bound_is_a_fault_that_holds_until_resume():
    stream = machine()
    phases = profile_phases(SMOOTH, 4.0)
    for k in range(300, 400):
        alpha, alpha_dot, alpha_ddot = phases[k]
        phases[k] = (alpha + 2.0, alpha_dot, alpha_ddot)      # catchup_max is pi/2
    points, refusals = run(stream, phases)
    assert refusals[0] == 'jump' and set(refusals) == {'jump'} and len(refusals) == 1
    assert stream.state is State.HELD and stream.cause is Cause.FAULT and points[-1].at_rest
    assert independent_violations(points, LIMITS) == []


def test_a_full_turn_is_the_same_pose_not_a_jump():
    stream = machine()
    phases = [(a + (2 * math.pi if k >= 300 else 0.0), r, acc)
              for k, (a, r, acc) in enumerate(profile_phases(SMOOTH, 5.0))]
    points, refusals = run(stream, phases)
    assert refusals == [] and stream.holds == 0 and stream.ready
    assert independent_violations(points, LIMITS) == []


# Endless motions that wrap (profiles.WRAP_TURNS): the default, and the fastest the
# default limits allow on a ramp in long enough to wrap within it.
WRAPPING = [PhaseProfile(period=20.0, cycles=0, profile='smooth', ramp_time=2.0),
            PhaseProfile(period=8.0, cycles=0, profile='smooth', ramp_time=1100.0,
                         start_phase=-3.0, direction=-1)]


@pytest.mark.parametrize('period_ns', [10_000_000, 1_000_000], ids=['100Hz', '1kHz'])
@pytest.mark.parametrize('profile', WRAPPING, ids=['default', 'on_the_ramp'])
def test_an_endless_motion_is_tracked_across_its_wrap(profile, period_ns):
    """Issue 25: the trajectory's α jumps back by 64 turns at a wrap; the stream takes that
    as the same pose: no refusal, no hold, and every point the model at its due time
    (both sides of the wrap), within the rules and on the curve."""
    # The first wrap: where α jumps, on a 1 ms grid.
    t = np.arange(0.0, profile.ramp + profile.wrap, 1e-3)
    wrap_ns = int(t[np.argmax(np.abs(np.diff(profile.batch(t)[0]))) + 1] * 1e9)
    before, after = profile.at_ns(wrap_ns - period_ns), profile.at_ns(wrap_ns)
    assert abs(before[0] - after[0]) > 400.0     # the wrap lies in the stretch fed
    start_ns = wrap_ns - 20 * 10**9
    phases = [profile.at_ns(start_ns + k * period_ns) for k in range(23 * 10**9 // period_ns)]
    stream = stream_bench.machine(period_ns, measured=MODEL.sample(phases[0][0], 0.0, 0.0)[:2])
    lookahead = stream.lookahead_ns * 1e-9
    checker = StreamChecker(LIMITS)
    points, refusals, tracked = [], [], []
    for k, phase in enumerate(phases):
        now = T0 + k * period_ns
        try:
            new = stream.phase(now + period_ns // 5, now, *phase)
        except Refusal as refusal:
            refusals.append(refusal.kind)
            new = []
        if stream.ready and new:
            model = MODEL.sample(*phase_at(*phase, lookahead))
            tracked.append(max(abs(a - b) for a, b in
                               zip(new[0].lengths + new[0].speeds + new[0].accels, model)))
        points += new + stream.tick(now + period_ns // 2)
        for point in points[len(points) - len(new):]:
            checker.push(point)
    assert refusals == [] and stream.holds == 0 and stream.ready
    # Tracking from 5 s before the wrap to the end: one point per phase, the model's.
    wrap_k = (wrap_ns - start_ns) // period_ns
    assert len(tracked) > len(phases) - wrap_k + 5 * 10**9 // period_ns
    assert max(tracked) <= CURVE_TOLERANCE
    assert checker.violations == [] and independent_violations(points, LIMITS) == []


def test_a_source_that_wraps_every_few_phases_on_its_ramp_is_tracked_as_the_model():
    """A turn between two phases is the same pose, and no chord for the trajectory's rate
    either: phases of the smooth profile's ramp in (where the reported α̇ + α̈Δ and the
    rate its points move at are 0.03 rad/s apart), a turn added or taken back every 13
    phases, are each served as the model at their due time, as without the turns."""
    phases = profile_phases(SMOOTH, 4.0)
    turned = [(a + 2 * math.pi * ((k // 13) % 2), r, acc) for k, (a, r, acc) in
              enumerate(phases)]
    lookahead = machine().lookahead_ns * 1e-9
    points, refusals = run(machine(), turned)
    assert refusals == [] and len(points) == len(phases)
    for point, phase in zip(points, phases):
        model = MODEL.sample(*phase_at(*phase, lookahead))
        assert max(abs(a - b) for a, b in zip(point.lengths + point.speeds + point.accels,
                                              model)) <= CURVE_TOLERANCE
    assert independent_violations(points, LIMITS) == []


def test_a_stop_on_request_is_a_deceleration_to_rest_within_the_longest_stop():
    stream = machine()
    points, _ = run(stream, profile_phases(SMOOTH, 5.0))
    now = T0 + 500 * PERIOD_NS
    assert stream.stop(now)
    more = []
    for k in range(200):
        more += stream.tick(now + k * PERIOD_NS)
        if stream.state is not State.STOPPING:
            break
    assert stream.state is State.HELD and stream.cause is Cause.REQUEST and more[-1].at_rest
    assert (more[-1].due_ns - points[-1].due_ns) * 1e-9 <= LIMITS.speed_max / LIMITS.accel_max
    assert independent_violations(points + more, LIMITS) == []
    assert not stream.resume()[0] or stream.state is State.HELD


@pytest.mark.parametrize('age_ns, kind', [(150_000_000, 'stamp_age'),
                                          (-150_000_000, 'stamp_age'), (None, 'stale_stamp')])
def test_old_future_and_repeated_stamps_are_refused_without_a_hold(age_ns, kind):
    stream = machine()
    points, _ = run(stream, profile_phases(SMOOTH, 3.0))
    now = T0 + 299 * PERIOD_NS
    stamp = points[-1].due_ns - stream.lookahead_ns if age_ns is None else now - age_ns
    with pytest.raises(Refusal) as refusal:
        stream.phase(now, stamp, 0.5, 0.0, 0.0)
    assert refusal.value.kind == kind
    assert stream.state is State.TRACKING and stream.holds == 0


def test_lower_limits_mid_motion_are_admitted_only_if_a_stop_is_possible():
    stream = machine()
    points, _ = run(stream, profile_phases(SMOOTH, 5.0))
    speed = max(abs(v) for v in points[-1].speeds)
    assert 'beyond speed_max' in stream.admits(Limits(speed_max=0.9 * speed))
    assert stream.admits(Limits(speed_max=1.1 * speed, accel_max=0.5)) is None
    # Per phase, a stop needs less accel_max than the whole-cycle bound's 0.11 m/s^2
    # (α̇²·L2/0.95): 0.05 lets it stop.
    assert stream.admits(Limits(accel_max=0.05)) is None
    # At 6.5 s the longer cable lengthens: a length_max that holds the last point but
    # leaves it 0.1 mm, less than a stop at accel_max from its speed needs (v²/2a > 2 mm).
    points, _ = run(stream, profile_phases(SMOOTH, 1.5, offset=5.0), start_ns=T0 + 5 * 10**9)
    longer = max(range(2), key=lambda i: points[-1].lengths[i])
    assert points[-1].speeds[longer] ** 2 / 2 > 2e-3
    assert 'no stop within them' in stream.admits(
        Limits(length_max=points[-1].lengths[longer] + 1e-4))


def test_fuzz_ten_thousand_mixed_phases_keep_the_stream_on_the_curve_and_end_serving():
    """benchmarks.stream's seeded fuzz (sequential phases mixed with random ones, jumps,
    stalls, stale stamps; faults rejoin by themselves) at 10^4: every emitted point keeps
    the rules and is a pose, checked by the independent restatement; then a clean run is
    rejoined and tracked."""
    points, refusals, stream = stream_bench.fuzz(10_000)
    assert independent_violations(points, LIMITS, first_at=stream_bench.MEASURED,
                                  first_tolerance=1e-3) == []
    assert len(points) > 3000 and set(refusals) >= {'stamp_age', 'jump', 'limit'}
    assert 'discontinuous' not in refusals       # the guard never caught a point
    assert stream.holds > 100
    tail, state = stream_bench.clean_tail(stream)
    assert state is State.TRACKING and len(tail) == 800
    assert independent_violations(points + tail, LIMITS) == []


# Issue 25's garbage: every float class in every field.  A huge value has the sign of the
# phase's index, so consecutive ones alternate (what overflowed the unwrapping).
HUGE = (1e308, 1.7976931348623157e308, 1e200, 2 * PHASE_MAX, PHASE_MAX * (1 + 2**-52))
TINY = (5e-324, 2.2250738585072014e-308 / 3, 1e-300)
NON_FINITE = (math.nan, math.inf, -math.inf)
GARBAGE_PERIOD_NS = 2_500_000      # 400 Hz, the rate of the fuzz


def garbage_phases(rng, n):
    """n (received_ns, stamp_ns, α, α̇, α̈, expected kind or None) at 400 Hz: the trajectory
    (half of them), else each field kept, NaN/±inf, huge (alternating signs), subnormal,
    or a random finite value; the kind the message alone must be refused with, where it
    says (non_finite before phase_range).  The draws are made up front (numpy)."""
    stamps = stream_bench.START_NS + GARBAGE_PERIOD_NS * np.arange(1, n + 1)
    trajectory = np.stack(stream_bench.PROFILE.batch(np.arange(n) * GARBAGE_PERIOD_NS * 1e-9),
                          axis=1).tolist()
    garbled = (rng.random(n) < 0.5).tolist()
    choices, picks = rng.random((n, 3)).tolist(), rng.integers(0, 2**20, (n, 3)).tolist()
    uniform = rng.uniform(-10, 10, (n, 3)).tolist()
    received = (stamps + rng.integers(0, 1_000_000, n)).tolist()
    for k, stamp in enumerate(stamps.tolist()):
        phase, kind = trajectory[k], None
        if garbled[k]:
            sign = 1 - 2 * (k % 2)
            for field, (choice, pick) in enumerate(zip(choices[k], picks[k])):
                if choice < 0.2:
                    phase[field] = NON_FINITE[pick % len(NON_FINITE)]
                elif choice < 0.45:
                    phase[field] = sign * HUGE[pick % len(HUGE)]
                elif choice < 0.6:
                    phase[field] = sign * TINY[pick % len(TINY)]
                elif choice < 0.75:
                    phase[field] = uniform[k][field]
            if not all(map(math.isfinite, phase)):
                kind = 'non_finite'
            elif abs(phase[0]) > PHASE_MAX or max(map(abs, phase[1:])) >= 1e200:
                kind = 'phase_range'    # the latter beyond it at the due time
        yield received[k], stamp, *phase, kind


@pytest.mark.parametrize('fault_rejoin', ['manual', 'auto'])
def test_fuzz_of_garbage_phases_raises_only_refusals_and_ends_serving(fault_rejoin):
    """10^5 phases at 400 Hz, half of them garbage in some field (issue 25: ik_node died
    of an OverflowError in the unwrapping): the stream raises nothing but Refusal, with
    the message's kind where the message alone decides it; every point it sends keeps the
    rules (its own checker and the independent restatement), is l(α_c) of its command
    exactly and a motion along the curve; after the garbage it serves a clean trajectory."""
    stream = stream_bench.machine(GARBAGE_PERIOD_NS, fault_rejoin=fault_rejoin)
    checker = StreamChecker(LIMITS, first_at=stream_bench.MEASURED, first_tolerance=1e-3)
    points, refusals, off_pose = [], {}, 0

    def sent(new):
        nonlocal off_pose
        for point in new:      # at most one: the command's
            off_pose += point.lengths != MODEL.sample(stream.command.alpha, 0.0, 0.0)[:2]
            checker.push(point)
            points.append(point)

    for received, stamp, *phase, kind in garbage_phases(np.random.default_rng(25), 100_000):
        try:
            sent(stream.phase(received, stamp, *phase))
        except Refusal as refusal:
            refusals[refusal.kind] = refusals.get(refusal.kind, 0) + 1
            assert kind in (None, refusal.kind), (phase, refusal.kind)
        else:
            assert kind is None, (phase, kind)
        sent(stream.tick(received + GARBAGE_PERIOD_NS // 2))
        if received % 100 < 2:      # `resume` at 2 % of the phases (the receipt's jitter)
            stream.resume()
    assert off_pose == 0 and checker.violations == []
    assert len(points) > 10_000 and stream.holds > 100
    assert refusals['non_finite'] > 10_000 and refusals['phase_range'] > 10_000
    assert 'discontinuous' not in refusals          # the guard never caught a point
    now = received
    while stream.state is State.STOPPING:      # a stop under way ends first
        now += GARBAGE_PERIOD_NS
        sent(stream.tick(now))
    if stream.state is State.HELD:
        assert stream.resume()[0]
    tail, state = stream_bench.clean_tail(stream)
    assert state is State.TRACKING and len(tail) == 800
    assert independent_violations(points + tail, LIMITS, first_at=stream_bench.MEASURED,
                                  first_tolerance=1e-3) == []


def test_a_fault_of_the_node_stops_along_the_curve_and_holds_until_resume():
    """SetpointStream.fault (the node caught a bug in a callback): tracking, a stop along
    the curve to rest, held (fault_rejoin manual), resume rejoins; at rest, held."""
    stream = machine()
    points, _ = run(stream, profile_phases(SMOOTH, 5.0))
    assert stream.ready and stream.moving
    stream.fault()
    assert stream.state is State.STOPPING and stream.cause is Cause.FAULT
    more, refusals = run(stream, profile_phases(SMOOTH, 1.0, offset=5.0),
                         start_ns=T0 + 500 * PERIOD_NS)
    assert refusals == [] and stream.state is State.HELD and more[-1].at_rest
    assert independent_violations(points + more, LIMITS) == []
    assert stream.resume()[0]
    again, refusals = run(stream, profile_phases(SMOOTH, 8.0, offset=6.0),
                          start_ns=T0 + 600 * PERIOD_NS)
    assert refusals == [] and stream.ready
    assert independent_violations(points + more + again, LIMITS) == []
    waiting = machine()
    waiting.fault()
    assert waiting.state is State.HELD and waiting.cause is Cause.FAULT
    assert run(waiting, profile_phases(SMOOTH, 0.5))[0] == []


# -- issue 24, item 2: the sure stop's holes ------------------------------------------------

def run_at(stream, phases, period_ns, start_ns=T0, stall_at=None, late_ns=0):
    """Feed phases (α, α̇, α̈) one per period with a tick each period; from index
    `stall_at` on no phase comes, and the ticks are `late_ns` late (the first one late by
    that much, the others each a period after it).
    Returns the points and the refusals."""
    points, refusals = [], []
    for k, phase in enumerate(phases):
        now = start_ns + k * period_ns
        if stall_at is not None and k >= stall_at:
            points += stream.tick(now + late_ns + 1)
            continue
        try:
            points += stream.phase(now + min(period_ns // 5, 2_000_000), now, *phase)
        except Refusal as refusal:
            refusals.append(refusal.kind)
        points += stream.tick(now + period_ns // 2)
    return points, refusals


def quintic_phases(alpha0, alpha1, seconds, period_ns, rest=1.0):
    """A rest-to-rest quintic from α0 to α1 over `seconds`, then `rest` s at α1."""
    out = []
    for k in range(int((seconds + rest) * 1e9 / period_ns)):
        u = min(k * period_ns * 1e-9 / seconds, 1.0)
        s = u ** 3 * (10 - 15 * u + 6 * u * u)
        ds = 30 * u * u * (1 - u) ** 2 / seconds
        dds = 60 * u * (1 - u) * (1 - 2 * u) / seconds ** 2
        out.append((alpha0 + (alpha1 - alpha0) * s, (alpha1 - alpha0) * ds,
                    (alpha1 - alpha0) * dds))
    return out


# Cable 2 lengthens over phases 2.5 .. 3.5, to 0.8768 m at 3.5: the longest on the way.
ON_LIMIT = (2.5, 3.5)
LIMIT_AT_END = Limits(length_max=float(MODEL.sample(ON_LIMIT[1], 0.0, 0.0)[1]))


def test_a_source_coming_to_rest_on_length_max_is_followed_to_rest_by_it():
    """A 1 kHz quintic rest-to-rest source that ends exactly on length_max: the join
    requires a sure stop from the rate the command keeps, so the stream follows it while
    one is, then rides the stop curve to rest next to the limit, no refusal and no hold
    (it joined from the source's reported rate and then held: 'discontinuous', an implied
    −7.8 m/s²).  Motion ends up to three cells of the stop table (2π/2048 each) before
    the arc's end: the cell the limit lies in, one for a stop's last discrete step, and
    the cell before it, whose far end allows only rest (about 1 mm of cable here)."""
    lengths = MODEL.batch(np.linspace(*ON_LIMIT, 200), 0.0, 0.0)[0]
    assert lengths.max() == pytest.approx(LIMIT_AT_END.length_max, abs=1e-15)
    period_ns = 1_000_000
    phases = quintic_phases(*ON_LIMIT, 3.0, period_ns, rest=0.5)
    stream = stream_bench.machine(period_ns, limits=LIMIT_AT_END,
                                  measured=MODEL.sample(ON_LIMIT[0], 0.0, 0.0)[:2])
    points, refusals = run_at(stream, phases, period_ns)
    assert refusals == [] and stream.holds == 0
    assert independent_violations(points, LIMIT_AT_END) == []
    assert points[-1].at_rest and stream.blocked is not None
    assert 0.0 <= LIMIT_AT_END.length_max - points[-1].lengths[1] < 2e-3
    assert abs(stream.command.alpha - ON_LIMIT[1]) < 3 * 2 * math.pi / 2048


def test_a_late_first_stop_tick_brakes_within_the_length_limits():
    """Stalls at each instant of the last second of that approach to length_max (100 Hz),
    the first stop tick 0.27 s late: every stop keeps every rule and the length limits and
    ends at rest, held, or waits at rest where the stream was at rest already (the late
    tick braked over the whole late interval at one α̈: near the limit the guard caught
    the point and the winch held a moving one, at 2.98 s and 2.99 s)."""
    phases = quintic_phases(*ON_LIMIT, 3.0, PERIOD_NS, rest=0.0)
    start = MODEL.sample(ON_LIMIT[0], 0.0, 0.0)[:2]
    stopped = 0
    for stall_at in range(200, 300):
        stream = stream_bench.machine(PERIOD_NS, limits=LIMIT_AT_END, measured=start)
        points, refusals = run_at(stream, phases + [None] * 40, PERIOD_NS,
                                  stall_at=stall_at, late_ns=270_000_000)
        assert refusals == [] and independent_violations(points, LIMIT_AT_END) == [], stall_at
        assert points[-1].at_rest and (stream.state is State.HELD
                                       and stream.cause is Cause.STALL
                                       or stream.state is State.WAITING), stall_at
        stopped += stream.state is State.HELD
    assert stopped > 50


@pytest.mark.parametrize('rate_hz, cycle, start', [(10, 8.5, 2.0), (5, 12.0, 3.0),
                                                   (5, 20.0, 4.0), (1, 20.0, 1.0)])
def test_a_constant_cycle_at_a_low_rate_keeps_the_rules_without_an_internal_fault(
        rate_hz, cycle, start):
    """The planning margin follows from the period: at 10 Hz the approach to a constant
    8.5 s cycle from phase 2 (and at 5 Hz others) broke the stream's own guard
    ('discontinuous': an internal acceleration beyond accel_max) with a fixed 0.95 of
    accel_max.  Now every point keeps the rules (a source it cannot follow at 1 Hz runs
    away from it: a jump, stopped within the rules), and at 10 Hz it tracks."""
    period_ns = 10**9 // rate_hz
    profile = PhaseProfile(period=cycle, cycles=1, profile='constant')
    phases = [profile.at(k * period_ns * 1e-9) for k in range(int((cycle + 10) * rate_hz))]
    stream = stream_bench.machine(period_ns, input_timeout=2 * period_ns * 1e-9,
                                  lookahead=0.1 + 3.5 * period_ns * 1e-9,
                                  measured=MODEL.sample(start, 0.0, 0.0)[:2])
    points, refusals = run_at(stream, phases, period_ns)
    assert 'discontinuous' not in refusals and set(refusals) <= {'jump'}
    assert independent_violations(points, LIMITS) == []
    if rate_hz == 10:
        assert refusals == [] and stream.state is State.TRACKING and points[-1].at_rest


@pytest.mark.parametrize('timing, why', [
    ({'input_timeout': 0.5}, r'input_timeout \+ stream period \(0\.5 \+ 0\.01 s\) must be '
                             r'below lookahead \(0\.2 s\)'),
    ({'input_timeout': 0.19}, r'input_timeout \+ stream period'),
    ({'max_phase_age': 0.2}, r'max_phase_age \(0\.2\) must be below lookahead')])
def test_timing_that_cannot_keep_the_points_ahead_is_refused_at_configure(timing, why):
    """input_timeout at or above lookahead was accepted, also while moving: the stop's only
    point then went out already at rest, 0.31 s after the previous due time."""
    with pytest.raises(ParameterError, match=why):
        stream_bench.machine(PERIOD_NS, **timing)
    with pytest.raises(ParameterError, match=why):
        params.validate('ik_node', {**params.defaults('ik_node'), **timing})
    stream = machine()
    run(stream, profile_phases(SMOOTH, 3.0))
    settings = params.stream_settings({**params.defaults('ik_node'), **timing})
    with pytest.raises(ParameterError, match=why):
        stream.configure(MODEL, LIMITS, **settings)
    assert stream.timeout_ns == 100_000_000 and stream.max_age_ns == 100_000_000
    # The defaults keep both rules.
    params.validate('ik_node', params.defaults('ik_node'))


def test_an_approach_at_the_stop_curve_rides_it_without_chatter():
    """paper_eq20, default limits, fault_rejoin auto: the smooth cycle's refusals at
    length_min stop the stream, and each rejoin approaches a trajectory faster than the
    stream may go there.  The approach rides the sure-stop boundary: the cable
    accelerations do not flip between full acceleration and full braking (bags/paper_eq20
    had 466 flips of ±0.95 m/s² in 478 points)."""
    model = CableModel(Geometry.from_preset('paper_eq20'))
    stream = stream_bench.machine(PERIOD_NS, model=model, measured=model.sample(0.0, 0, 0)[:2],
                                  fault_rejoin='auto')
    points, refusals = run(stream, profile_phases(SMOOTH, 20.0))
    assert 'limit' in refusals and stream.holds >= 1
    checker = StreamChecker(LIMITS)
    assert [checker.push(p) for p in points if checker.push(p)] == []
    accels = np.array([p.accels for p in points])
    big = np.abs(accels) > 0.5
    flips = (big[1:] & big[:-1] & (np.sign(accels[1:]) != np.sign(accels[:-1]))).sum()
    assert flips <= 4
