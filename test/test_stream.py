"""The ROS-free setpoint stream: rules, stop, approach, the state machine, a seeded fuzz.

Every stream the machine emits is checked by `independent_violations`, a vectorised
re-statement of interfaces.md's rules written here, not the module's own guard.
"""

import math

import numpy as np
import pytest

from benchmarks import stream as stream_bench
from vcable_ros.kinematics import CableModel, Geometry
from vcable_ros.params import Limits
from vcable_ros.profiles import PhaseProfile
from vcable_ros.stream import (
    POSITION_ROUNDING,
    SPEED_SLACK,
    Approach,
    Point,
    Refusal,
    SetpointStream,
    State,
    StreamChecker,
    approach_duration,
    brake_from,
    phase_at,
    rule_violation,
    serve_model,
)

LIMITS = Limits()
MODEL = CableModel(Geometry())
PERIOD_NS = 10_000_000
T0 = 50_000_000_000


def machine(rejoin='auto', limits=LIMITS, lookahead=0.2, max_age=0.1, timeout=0.1):
    state = {'limits': limits}
    stream = SetpointStream(lambda *phase: serve_model(MODEL, state['limits'], *phase), limits,
                            lookahead=lookahead, max_age=max_age, timeout=timeout,
                            period=PERIOD_NS * 1e-9, rejoin=rejoin)
    return stream


def independent_violations(points, limits, first_at=None):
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
    if first_at is not None and np.abs(length[0] - first_at).max() > SPEED_SLACK:
        bad.append((0, 'first point not at the measured length'))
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


def test_stop_is_a_deceleration_within_the_limits_from_the_streams_own_speed():
    points = [Point(k * PERIOD_NS, (0.5 + 0.002 * k, 0.7 - 0.001 * k), (0.2, -0.1), (0.0, 0.0))
              for k in range(3)]
    brake = brake_from(points, LIMITS)
    assert brake.speeds == pytest.approx((0.2, -0.1))
    assert brake.duration == pytest.approx(0.2)         # 0.2 m/s at 1 m/s^2
    assert brake.rest_lengths == pytest.approx((0.504 + 0.02, 0.698 - 0.01))
    stream = points + [brake.at(points[-1].due_ns + k * PERIOD_NS) for k in range(1, 40)]
    assert independent_violations(stream, LIMITS) == []
    assert stream[-1].at_rest and stream[-1].lengths == pytest.approx(brake.rest_lengths)


def test_approach_from_rest_ends_on_the_moving_trajectory_with_its_speed():
    origin = (0.6, 0.6)
    target = serve_model(MODEL, LIMITS, 1.0, 0.3, 0.0, 0)
    duration = approach_duration(origin, target, LIMITS)
    approach = Approach(0, origin, duration)
    points = []
    for k in range(int(duration * 100) + 5):
        due = k * PERIOD_NS
        t = due * 1e-9
        points.append(approach.blend(serve_model(MODEL, LIMITS, 1.0 + 0.3 * t, 0.3, 0.0, due)))
    assert points[0].lengths == origin and points[0].at_rest
    assert independent_violations(points, LIMITS) == []
    last = serve_model(MODEL, LIMITS, 1.0 + 0.3 * points[-1].due_ns * 1e-9, 0.3, 0.0, 0)
    assert points[-1].lengths == pytest.approx(last.lengths, abs=1e-15)
    assert points[-1].speeds == pytest.approx(last.speeds, abs=1e-15)
    # The blend's l̇ is its derivative: central differences of the lengths.
    length = np.array([p.lengths for p in points])
    fd = (length[2:] - length[:-2]) / 0.02
    assert np.array([p.speeds for p in points[1:-1]]) == pytest.approx(fd, abs=2e-4)


def test_start_away_from_the_trajectory_approaches_then_tracks_then_is_ready():
    stream = machine()
    stream.measured((0.62, 0.55))
    points, refusals = run(stream, profile_phases(SMOOTH, 6.0))
    assert refusals == []
    assert points[0].lengths == (0.62, 0.55)
    assert independent_violations(points, LIMITS, first_at=(0.62, 0.55)) == []
    assert stream.state is State.TRACKING and stream.ready
    # Tracking: the model at the phase extrapolated to the due time.
    due_phase = phase_at(*SMOOTH.at(599 * 0.01), 0.2)
    assert points[-1].lengths == pytest.approx(MODEL.sample(*due_phase)[0:2], abs=1e-15)


def test_stall_stops_then_manual_rejoin_only_after_resume():
    stream = machine(rejoin='manual')
    phases = profile_phases(SMOOTH, 5.0)
    stalled = phases[:300] + [None] * 100 + profile_phases(SMOOTH, 3.0, offset=8.0)
    points, refusals = run(stream, stalled)
    assert refusals == [] and stream.state is State.HELD and stream.holds == 1
    assert independent_violations(points, LIMITS) == []
    assert points[-1].at_rest
    served = len(points)
    accepted, _ = stream.resume()
    assert accepted
    more, refusals = run(stream, profile_phases(SMOOTH, 6.0, offset=11.0), start_ns=T0 + 10**10)
    assert refusals == [] and stream.state is State.TRACKING
    assert independent_violations(points[:served] + more, LIMITS) == []


def test_a_jump_to_the_far_side_is_refused_and_the_node_stops():
    stream = machine(rejoin='manual')
    phases = profile_phases(SMOOTH, 4.0)
    alpha, alpha_dot, alpha_ddot = phases[300]
    phases[300] = (alpha + math.pi, alpha_dot, alpha_ddot)
    points, refusals = run(stream, phases)
    assert refusals == ['discontinuous']
    assert stream.state is State.HELD and points[-1].at_rest
    assert independent_violations(points, LIMITS) == []


@pytest.mark.parametrize('age_ns, kind', [(150_000_000, 'stamp_age'),
                                          (-150_000_000, 'stamp_age'), (None, 'stale_stamp')])
def test_old_future_and_repeated_stamps_are_refused_without_a_hold(age_ns, kind):
    stream = machine()
    points, _ = run(stream, profile_phases(SMOOTH, 3.0))
    now = T0 + 300 * PERIOD_NS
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


def test_fuzz_ten_thousand_mixed_phases_keep_the_stream_and_end_serving():
    """benchmarks.stream's seeded fuzz (sequential phases mixed with random ones, jumps,
    stalls, stale stamps) at 10^4: every emitted point keeps the rules, checked by the
    independent numpy restatement; then a clean run is rejoined and tracked."""
    points, refusals, stream = stream_bench.fuzz(10_000)
    assert independent_violations(points, LIMITS, first_at=stream_bench.MEASURED) == []
    assert len(points) > 3000 and set(refusals) >= {'stamp_age', 'discontinuous', 'limit'}
    assert stream.holds > 100
    tail, state = stream_bench.clean_tail(stream)
    assert state is State.TRACKING and len(tail) == 800
    assert independent_violations(points + tail, LIMITS) == []
