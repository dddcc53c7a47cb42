"""Phase profiles: constant and smooth (issue 2)."""

import math
from fractions import Fraction

import numpy as np
import pytest

from support import reference_model as ref
from support.finite_differences import derivatives, stencil_rounding
from support.rounding import UNIT_ROUNDOFF, cable_length, roundings
from vcable_ros.kinematics import CableModel, Geometry
from vcable_ros.profiles import PHASE_MAX, PROFILES, TWO_PI, WRAP_TURNS, PhaseProfile, ProfileError

SMOOTH_CASES = [
    dict(period=20.0, cycles=1, ramp_time=2.0, start_phase=0.0, direction=1),
    dict(period=20.0, cycles=3, ramp_time=5.0, start_phase=1.0, direction=-1),
    dict(period=0.5, cycles=2, ramp_time=1.0, start_phase=-2.5, direction=1),    # ramp = 2 periods
    dict(period=7.0, cycles=1, ramp_time=7.0, start_phase=4.0, direction=-1),    # ramps meet
    dict(period=3.0, cycles=10, ramp_time=0.01, start_phase=0.3, direction=1),   # short ramp
]


# Rounding of one evaluation of α, α̇, α̈, in units of u (the unit roundoff; Higham's model
# fl(x op y) = (x op y)(1 + δ), |δ| ≤ u) times each one's magnitude M: |start| + |rate|·T
# for α (T the duration), the peak for α̇ and α̈.  vcable_ros.profiles' α: the time argument,
# t − ramp or end_time − t (end_time itself two), the sum, ×rate, +start (or end_phase − …,
# end_phase two) are ≤ 8 roundings of quantities ≤ M, and the Horner ramp integral is
# within γ₄·Σ|aᵢ| = 4u·6.5 plus 3u for u⁴, times ramp·|rate| ≤ M: ≤ 37, so 40.  α̇ = rate·s(u),
# α̈ = rate·s'(u)/ramp: Horner s within 4u·31, s' = 30u²(1 − u)² within 210u of its peak
# 1.875, u's own rounding and the products: 130.  The reference sums powers a_k u^k: each
# term (k + 2) roundings of |a_k| (pow, product, u's own) and two additions of ≤ Σ|a_k|:
# ∫s 57 (+ α's 8), s 244, s' 840 of 1.875 (448).
PROFILE_ROUNDINGS, REFERENCE_ROUNDINGS = (40, 130, 130), (65, 244, 448)
PEAK_JERK = 10 / math.sqrt(3)   # max |s''|; max s' = 30/16


def evaluation_error(p, budgets):
    """Bounds on the rounding in α, α̇, α̈ at one time, for an implementation's budgets.

    Besides each budget times its magnitude, the time u = (end_time − t)/ramp is off by up to
    4u·T (the time argument, the difference, end_time's two): α̇ and α̈ move by their slope
    times that (α's is in its budget).
    """
    magnitudes = (abs(p.start_phase) + abs(p.rate) * p.duration, abs(p.rate),
                  1.875 * abs(p.rate) / p.ramp_time)
    slopes = (0.0, magnitudes[2], PEAK_JERK * abs(p.rate) / p.ramp_time ** 2)
    return UNIT_ROUNDOFF * (np.multiply(budgets, magnitudes)
                            + 4 * p.duration * np.array(slopes)), magnitudes


def smooth(case):
    return PhaseProfile(profile='smooth', **case)


def pieces(p):
    r, d = p.ramp_time, p.duration
    return [(0.0, r), (r, d - r), (d - r, d)] if d - 2 * r > 0 else [(0.0, r), (r, d)]


@pytest.mark.parametrize('case', SMOOTH_CASES)
def test_smooth_duration_and_total_phase(case):
    p = smooth(case)
    assert p.duration == case['cycles'] * case['period'] + case['ramp_time']
    start, end = p.at(0.0)[0], p.at(p.duration)[0]
    assert start == case['start_phase']
    # Exactly 2π·cycles: the end phase is computed from the start, not accumulated.
    total = case['direction'] * 2 * math.pi * case['cycles']
    assert end == case['start_phase'] + total
    assert p.end_phase == case['start_phase'] + total
    alpha, _, _ = p.batch(np.array([0.0, p.duration]))
    assert alpha[1] - alpha[0] == pytest.approx(total, rel=0, abs=4 * np.spacing(abs(end) + 1))


@pytest.mark.parametrize('case', SMOOTH_CASES)
def test_smooth_starts_and_ends_at_rest(case):
    p = smooth(case)
    for t in (0.0, p.duration):
        _, alpha_dot, alpha_ddot = p.at(t)
        assert alpha_dot == 0.0 and alpha_ddot == 0.0
    # ... and stays there outside the motion.
    for t in (-5.0, -1e-9, p.duration + 1e-9, p.duration + 100.0):
        alpha, alpha_dot, alpha_ddot = p.at(t)
        assert alpha_dot == 0.0 and alpha_ddot == 0.0
        assert alpha == (p.start_phase if t < 0 else p.end_phase)
    # Cruise rate in between (when there is a cruise).
    if p.duration > 2 * p.ramp_time:
        mid = p.at(p.duration / 2)
        assert mid[1] == pytest.approx(p.rate, rel=1e-15) and mid[2] == 0.0


@pytest.mark.parametrize('case', SMOOTH_CASES)
def test_smooth_is_continuous_across_ramp_ends(case):
    """α, α̇, α̈ jump by no more than their slope times the step across each boundary."""
    p = smooth(case)
    peak_rate = abs(p.rate)
    peak_accel = 1.875 * peak_rate / p.ramp_time          # max of s' is 30/16
    peak_jerk = 5.78 * peak_rate / p.ramp_time ** 2       # max of s'' is 10/√3
    delta = 1e-9 * p.ramp_time
    for boundary in {0.0, p.ramp_time, p.duration - p.ramp_time, p.duration}:
        before, after = p.at(boundary - delta), p.at(boundary + delta)
        here = p.at(boundary)
        assert abs(after[0] - before[0]) <= 2 * delta * peak_rate * 1.001 + 1e-14
        assert abs(after[1] - before[1]) <= 2 * delta * peak_accel * 1.001 + 1e-15
        assert abs(after[2] - before[2]) <= 2 * delta * peak_jerk * 1.001 + 1e-15
        for side in (before, after):
            assert abs(side[1] - here[1]) <= delta * peak_accel * 1.001 + 1e-15
            assert abs(side[2] - here[2]) <= delta * peak_jerk * 1.001 + 1e-15


@pytest.mark.parametrize('case', SMOOTH_CASES)
def test_smooth_rate_and_acceleration_are_derivatives_of_phase(case):
    p = smooth(case)
    t = np.unique(np.concatenate([np.linspace(0.0, p.duration, 1201),
                                  np.linspace(0.0, p.ramp_time, 201),
                                  np.linspace(p.duration - p.ramp_time, p.duration, 201)]))
    alpha, alpha_dot, alpha_ddot = p.batch(t)
    # On each piece α is a polynomial of degree 6 (α̇ of 5), and a 9-point stencil is exact
    # to degree 8: no truncation error, only rounding.  So the spacing is the widest whose
    # stencil (8h) fits the shortest piece, which divides the rounding least.
    h = min(hi - lo for lo, hi in pieces(p)) / 10
    d1, d2 = derivatives(lambda s: p.batch(s)[0], t, pieces(p), h)
    dd1, _ = derivatives(lambda s: p.batch(s)[1], t, pieces(p), h)
    (error, rate_error, accel_error), (magnitude, peak_rate, _) = evaluation_error(
        p, PROFILE_ROUNDINGS)
    first, second = (stencil_rounding(d, error, magnitude, h) for d in (1, 2))
    assert np.max(np.abs(d1 - alpha_dot)) <= first + rate_error
    assert np.max(np.abs(d2 - alpha_ddot)) <= second + accel_error
    # α̈ is also the derivative of α̇ (no large offset to round: much tighter).
    assert np.max(np.abs(dd1 - alpha_ddot)) <= (stencil_rounding(1, rate_error, peak_rate, h)
                                                + accel_error)


@pytest.mark.parametrize('case', SMOOTH_CASES)
def test_smooth_matches_the_documented_formulas(case):
    p = smooth(case)
    # Both ramps sampled densely, whatever their length against the whole motion.
    t = np.concatenate([np.linspace(-1.0, p.duration + 1.0, 3001),
                        np.linspace(0.0, p.ramp_time, 201),
                        np.linspace(p.duration - p.ramp_time, p.duration, 201)])
    inside = (t >= 0) & (t <= p.duration)
    got = np.stack(p.batch(t))[:, inside]
    expected = np.stack(ref.smooth_profile(t[inside], case['period'], case['ramp_time'],
                                           case['cycles'], case['start_phase'],
                                           case['direction']))
    # Each side within its own rounding of the exact values.
    bound = evaluation_error(p, PROFILE_ROUNDINGS)[0] + evaluation_error(p, REFERENCE_ROUNDINGS)[0]
    assert np.all(np.max(np.abs(got - expected), axis=1) <= bound)


def test_smooth_until_stopped_has_no_ramp_out():
    p = PhaseProfile(profile='smooth', cycles=0, period=4.0, ramp_time=1.0)
    assert p.duration == math.inf
    alpha, alpha_dot, alpha_ddot = p.at(1000.0)
    assert alpha_dot == pytest.approx(p.rate) and alpha_ddot == 0.0
    # 999.5 s of cruise-equivalent time: three wraps of 64 periods (256 s) done.
    assert alpha == pytest.approx(p.rate * (1000.0 - 0.5 - 3 * 256.0), rel=1e-14)


@pytest.mark.parametrize('cycles, direction, start', [(1, 1, 0.0), (4, -1, 2.0), (2, 1, -1.0)])
def test_constant_profile(cycles, direction, start):
    p = PhaseProfile(profile='constant', period=20.0, cycles=cycles, direction=direction,
                     start_phase=start)
    assert p.duration == cycles * 20.0
    t = np.linspace(0.0, p.duration, 801)
    alpha, alpha_dot, alpha_ddot = p.batch(t)
    assert np.all(alpha_dot == direction * 2 * math.pi / 20.0)
    assert np.all(alpha_ddot == 0.0)
    np.testing.assert_allclose(alpha, start + direction * 2 * math.pi / 20.0 * t, rtol=0,
                               atol=1e-13)
    assert alpha[-1] == pytest.approx(start + direction * 2 * math.pi * cycles, abs=1e-13)


@pytest.mark.parametrize('profile', [
    *(PhaseProfile(profile='smooth', **case) for case in SMOOTH_CASES),
    PhaseProfile(profile='constant', period=3.0, cycles=2, direction=-1, start_phase=0.5),
    PhaseProfile(profile='smooth', period=3.0, cycles=0, ramp_time=0.7),
])
def test_batch_equals_at(profile):
    end = profile.duration if math.isfinite(profile.duration) else 30.0
    t = np.concatenate([np.linspace(-1.0, end + 1.0, 777), [0.0, end, profile.ramp]])
    batch = np.stack(profile.batch(t), -1)
    single = np.array([profile.at(float(s)) for s in t])
    assert np.array_equal(batch, single) or np.max(np.abs(batch - single)) <= 1e-15 * np.max(
        np.abs(batch))
    assert all(isinstance(v, float) for v in profile.at(0.5))
    assert profile.batch(np.zeros((3, 4)))[0].shape == (3, 4)


@pytest.mark.parametrize('kwargs, words', [
    (dict(period=0.0), ('period', 'positive')),
    (dict(period=-1.0), ('period',)),
    (dict(period=float('nan')), ('period',)),
    (dict(period=float('inf')), ('period',)),
    (dict(cycles=-1), ('cycles',)),
    (dict(cycles=1.5), ('cycles', 'whole')),
    (dict(profile='bogus'), ('profile', 'bogus')),
    (dict(direction=0), ('direction',)),
    (dict(direction=2), ('direction',)),
    (dict(start_phase=float('inf')), ('start_phase', 'finite')),
    (dict(profile='smooth', ramp_time=0.0), ('ramp_time', 'positive')),
    (dict(profile='smooth', ramp_time=float('nan')), ('ramp_time',)),
    (dict(profile='smooth', period=1.0, cycles=2, ramp_time=2.5), ('ramp_time', 'overlap')),
])
def test_invalid_profiles_say_why(kwargs, words):
    with pytest.raises(ProfileError) as info:
        PhaseProfile(**kwargs)
    assert all(w in str(info.value) for w in words), str(info.value)


def test_constant_ignores_ramp_time():
    assert PhaseProfile(profile='constant', ramp_time=0.0).duration == 20.0
    assert set(PROFILES) == {'constant', 'smooth', 'optimal'}


# Endless profiles at the extremes the parameters allow (start_phase ±100 rad, period
# 0.01 s: the fastest rate) and at the defaults.
ENDLESS = [dict(profile='smooth', period=20.0, ramp_time=2.0, start_phase=0.0, direction=1),
           dict(profile='smooth', period=0.01, ramp_time=3.0, start_phase=-100.0, direction=1),
           dict(profile='constant', period=0.37, start_phase=100.0, direction=-1)]


def exact_phase(p, t, wrapped=True):
    """α at a time t (a Fraction: exact), in rationals from the profile's floats: start +
    rate·τ, τ = t − ramp/2 past the ramp in, less whole wraps (when `wrapped`)."""
    tau = t - Fraction(p.ramp) / 2
    if wrapped:
        tau %= Fraction(p.wrap)
    return Fraction(p.start_phase) + Fraction(p.rate) * tau


def max_slope(model):
    """A bound on |l′| over the curve: its maximum on a grid plus |l″|·h/2 between."""
    grid = np.linspace(0.0, 2 * math.pi, 4097)
    _, d1, d2 = model.batch(grid, 1.0, 0.0)
    return float(np.abs(d1).max() + np.abs(d2).max() * (grid[1] - grid[0]) / 2)


@pytest.mark.parametrize('case', ENDLESS)
def test_endless_phase_wraps_by_whole_turns_and_keeps_its_rate_and_pose(case):
    """Issue 25: an endless motion's α stays within WRAP_TURNS turns of its start, far
    below stream.PHASE_MAX, after any time (here 10^7 s, 116 days, evaluated directly);
    across a wrap α̇ and α̈ go on as before and α jumps back by the wrap's whole turns;
    and the pose is the unwrapped motion's."""
    p = PhaseProfile(cycles=0, **case)
    model = CableModel(Geometry())
    bound = abs(p.start_phase) + 2 * math.pi * WRAP_TURNS
    assert bound < PHASE_MAX / 8
    for t in (1e7, 1e7 + 0.123, 3.3e6):
        alpha, alpha_dot, alpha_ddot = p.at(t)
        assert abs(alpha - p.start_phase) < 2 * math.pi * WRAP_TURNS
        assert (alpha_dot, alpha_ddot) == (p.rate, 0.0)
        unwrapped = float(exact_phase(p, Fraction(t), wrapped=False))
        # The pose: the unwrapped α's evaluation in floats (t − ramp/2, ×rate, +start: 4u
        # of it) and the wrapped one's (τ's two roundings, of |rate|·t in α, +start and
        # ×rate of ≤ bound), and rate·wrap against 2π·64 (rate's rounding and 2π's: 2u of
        # α) make α's error; through |l′|, plus each model length's own rounding.
        alpha_u = p.start_phase + p.rate * (t - p.ramp / 2)
        error = roundings(8, abs(unwrapped)) + roundings(4, bound)
        gap = np.abs(np.subtract(model.sample(alpha, 0.0, 0.0)[:2],
                                 model.sample(alpha_u, 0.0, 0.0)[:2]))
        assert gap.max() <= max_slope(model) * error + 2 * cable_length(model.geometry)[0]
    # Across the k-th wrap: a step before and after it.
    k, step = 123457, 1e-3
    edge = Fraction(p.ramp) / 2 + k * Fraction(p.wrap)      # τ = k wraps
    t_before, t_after = (float(edge + d) for d in (-Fraction(step), Fraction(step)))
    before, after = p.at(t_before), p.at(t_after)
    assert before[1:] == after[1:] == (p.rate, 0.0)
    # α went on by rate·Δt less the wrap, rate·wrap: 2π·WRAP_TURNS to rounding (τ's of
    # |rate|·t, the sums and products of ≤ bound).
    wrap = before[0] - after[0] + p.rate * (t_after - t_before)
    rounding = roundings(8, bound) + roundings(4, abs(p.rate) * float(edge))
    assert abs(wrap - p.rate * p.wrap) <= rounding
    assert abs(wrap - p.direction * 2 * math.pi * WRAP_TURNS) <= rounding + roundings(4, bound)


@pytest.mark.parametrize('case', ENDLESS)
def test_at_ns_is_as_precise_after_years_as_in_the_first_wrap(case):
    """The endless phase from integer nanoseconds: the time reduced by whole wraps in
    rationals, α within a few roundings of its exact value at any elapsed time (in floats,
    t = 10^12 s would be off by 2^-13 s of its rounding alone)."""
    p = PhaseProfile(cycles=0, **case)
    bound = abs(p.start_phase) + 2 * math.pi * WRAP_TURNS
    for elapsed_ns in (5 * 10**9 + 7, 10**16 + 123456789, 10**21 + 987654321):
        alpha, alpha_dot, _ = p.at_ns(elapsed_ns)
        exact = exact_phase(p, Fraction(elapsed_ns, 10**9))
        # The reduced time's rounding (of ≤ ramp + wrap, in α ≤ bound), the profile's own
        # (τ, ×rate, +start), and exact_phase's edge: at τ within rounding of a wrap the
        # two sides may lie either side of it, a whole wrap apart.
        miss = abs(float(exact) - alpha)
        miss = min(miss, abs(miss - abs(p.rate) * p.wrap))
        assert miss <= roundings(6, bound) and alpha_dot == p.rate
    # Within the first wrap it is at() of the time in seconds.
    elapsed_ns = int((p.ramp + 0.3 * p.wrap) * 1e9) + 1
    assert p.at_ns(elapsed_ns) == p.at(elapsed_ns / 1e9)


def test_a_finite_motion_that_would_end_beyond_the_phase_bound_is_refused():
    """Issue 25: a finite motion does not wrap, so one ending beyond PHASE_MAX (less the turn
    kept for the lookahead) is refused with the reason; the longest one within it is not."""
    longest = math.floor((PHASE_MAX - TWO_PI) / TWO_PI)
    assert abs(PhaseProfile(cycles=longest).end_phase) <= PHASE_MAX - TWO_PI
    for kwargs in (dict(cycles=longest + 1), dict(cycles=longest, start_phase=2 * TWO_PI),
                   dict(cycles=longest + 1, direction=-1, profile='constant')):
        with pytest.raises(ProfileError, match='run a motion this long endless'):
            PhaseProfile(**kwargs)
    PhaseProfile(cycles=0, start_phase=100.0).at(1e7)   # endless: no bound on the time
