"""The optimal profile (vcable_ros/optimal.py, issue 24 item 4): its duration against brute
force (test/support/phase_plane_reference.py, shares only the model), the jerk-limited law
against every winch limit by finite differences on a fine time grid, time_scale, cycles
without a rest, the due-time samples, and the refusals."""

import math
import re
from dataclasses import replace

import numpy as np
import pytest

from support import phase_plane_reference as ref
from vcable_ros import optimal as optimal_module
from vcable_ros import params
from vcable_ros.curve_bounds import planning_plane
from vcable_ros.kinematics import CableModel, Geometry
from vcable_ros.optimal import OptimalProfile, due_time_sample
from vcable_ros.params import Limits
from vcable_ros.phase_plane import GRID, PhasePlane
from vcable_ros.stream import phase_at

LOOKAHEAD = 0.2
PERIOD = 0.01


def optimal(limits=Limits(), geometry=Geometry(), **kwargs):
    return OptimalProfile(geometry, limits, PERIOD, LOOKAHEAD, **kwargs)


def trajectory_values(**values):
    return {**params.defaults('trajectory_node'), 'profile': 'optimal', **values}


@pytest.mark.parametrize('start_phase, direction', [(0.0, 1), (2.5, -1)])
def test_without_a_jerk_limit_the_duration_is_the_second_order_optimum(start_phase, direction):
    """Within 0.5 % of Bobrow's passes with exact bounds on a 4x finer grid, never below, at
    the limits the stream plans within (the law must keep a sure stop at every point, so it
    leaves the stream's brake reserve: docs/phase_plane.md); and no faster than the optimum
    at the winch limits themselves."""
    limits = Limits(jerk_max=math.inf)
    model = CableModel(Geometry())
    profile = optimal(limits, start_phase=start_phase, direction=direction)
    start = profile.start_rest[0]
    assert start == pytest.approx(start_phase, abs=math.pi / GRID)
    plan = planning_plane(model, limits, PERIOD).limits
    brute = ref.optimal_duration(model, plan, start, direction, 4 * GRID)
    # (the law's times are a running sum of the cells' times: rounding apart)
    assert profile.duration == pytest.approx(profile.second_order, rel=1e-12)
    assert brute <= profile.duration <= 1.005 * brute
    assert ref.optimal_duration(model, limits, start, direction, 4 * GRID) < brute


def test_the_jerk_limited_law_keeps_every_limit_and_does_not_rest_between_cycles():
    """Two cycles backwards from 1 rad at the default limits and jerk_max 5 m/s^3: on a time grid
    40 times finer than the law's own check, α̇ and α̈ are the derivatives of α and α̇ (to the
    trapezoid's error), the lengths stay within their limits, the speeds and accelerations
    (the model's, from α̇ and α̈) and the jerk (the change of the cable acceleration over each
    step: its mean, so never above its largest value) within the winch limits; α̇ never
    vanishes between the start and the end, and the phase covers exactly two turns."""
    limits = Limits(jerk_max=5.0)
    profile = optimal(limits, cycles=2, start_phase=1.0, direction=-1)
    law = profile.law
    assert profile.duration > profile.second_order
    t = np.linspace(0.0, law.duration, 1_600_001)
    dt = t[1] - t[0]
    alpha, rate, accel = law.batch(t)
    assert np.abs(np.diff(alpha) / dt - 0.5 * (rate[1:] + rate[:-1])).max() < 1e-6
    assert np.abs(np.diff(rate) / dt - 0.5 * (accel[1:] + accel[:-1])).max() < 1e-4
    lengths, speeds, cable_accels = CableModel(Geometry()).batch(alpha, rate, accel)
    assert limits.length_min <= lengths.min() and lengths.max() <= limits.length_max
    assert np.abs(speeds).max() <= limits.speed_max
    assert np.abs(cable_accels).max() <= limits.accel_max
    assert np.abs(np.diff(cable_accels, axis=0) / dt).max() <= limits.jerk_max
    assert (rate[1:-1] < 0.0).all()
    assert alpha[-1] - alpha[0] == pytest.approx(-4 * math.pi, abs=1e-12)
    assert law.at(-1.0) == (alpha[0], 0.0, 0.0) == profile.start_rest
    assert law.at(law.duration + 1.0) == (alpha[-1], 0.0, 0.0)


def test_time_scale_slows_the_law_uniformly():
    """time_scale k: the duration exactly k times, α(t) of the slowed law α(t/k) of the
    fastest, α̇ 1/k and α̈ 1/k² of it."""
    fast, slow = optimal(), optimal(time_scale=1.5)
    assert slow.duration == 1.5 * fast.duration and slow.fastest == fast.fastest
    for t in np.linspace(0.0, fast.duration, 37):
        a, v, acc = fast.at(t)
        assert slow.at(1.5 * t) == pytest.approx((a, v / 1.5, acc / 1.5 ** 2), rel=1e-12,
                                                 abs=1e-12)


@pytest.mark.parametrize('jerk_max', [Limits().jerk_max, math.inf])
def test_the_samples_extrapolate_to_the_law_at_their_due_time(jerk_max):
    """ik_node's own extrapolation (stream.phase_at) of each sample over lookahead is the law
    at the sample's due time, to 1e-12, on instants just after the law's knots (where α̈
    changes fastest, or, without a jerk limit, jumps) and elsewhere; at rest before and
    after, the sample is the rest."""
    profile = optimal(replace(Limits(), jerk_max=jerk_max))
    knots = profile.law.times
    t = np.concatenate((np.linspace(0.0, profile.duration, 501), knots[::40] + 1e-6))
    for elapsed in t:
        elapsed_ns = int(round(elapsed * 1e9))
        due = phase_at(*profile.sample_ns(elapsed_ns), LOOKAHEAD)
        assert due == pytest.approx(profile.at_ns(elapsed_ns), abs=1e-12)
    assert profile.sample_ns(-10 ** 9) == profile.start_rest
    end = profile.sample_ns(int(profile.duration * 1e9) + 10 ** 9)
    assert end == (profile.law.phases[-1], 0.0, 0.0)
    # A moving sample is not the law at its own stamp: the expansion is there.
    middle = int(profile.duration * 0.5e9)
    assert due_time_sample(profile.at_ns(middle), LOOKAHEAD) != profile.at_ns(middle)


def test_a_cycle_off_the_length_limits_is_refused_naming_the_phases():
    with pytest.raises(params.ParameterError,
                       match=r'length limits .* at phases 0\.000\.\.0\.368, 2\.773\.\.3\.142 rad'):
        params.validate('trajectory_node', trajectory_values(preset='paper_eq20'))


def test_a_taut_cycle_that_does_not_exist_is_refused_with_the_phase_and_the_scale():
    """paper_text/tangent: the controllable set empties near 5.51 rad, and the winch limits
    x1.63 admit a taut law at the winch limits themselves (test_phase_plane's verdict); the
    law played keeps the stream's plan, whose accel_max is a fraction f of the winch's, so
    the scale it needs lies between 1.63 and 1.63/f (the bisection's 1e-3 apart); the search
    says what it tries."""
    heard = []
    optimal_module._CACHE.clear()   # the search runs (and says so) only for a law not cached
    with pytest.raises(params.ParameterError) as refusal:
        params.validate('trajectory_node', trajectory_values(taut=True), heard.append)
    reason = str(refusal.value)
    assert 'empties at phase 5.51' in reason, reason
    scale = float(re.search(r'x([0-9.]+) would admit', reason).group(1))
    limits = Limits()
    fraction = planning_plane(CableModel(Geometry()), limits, PERIOD).limits.accel_max
    assert 1.63 < scale <= 1.63 / (fraction / limits.accel_max) * 1.002, reason
    assert heard and all(m.startswith('taut: trying the winch limits x') for m in heard)


def test_optimal_needs_a_rest_to_rest_motion():
    with pytest.raises(params.ParameterError, match='cycles must be at least 1'):
        params.validate('trajectory_node', trajectory_values(cycles=0))
    with pytest.raises(params.ParameterError, match='time_scale'):
        params.validate('trajectory_node', trajectory_values(time_scale=0.5))


def test_the_node_values_give_the_profile_of_their_limits():
    """profile_from reads the geometry, the limits, lookahead and rate_hz of the values."""
    values = params.validate('trajectory_node', trajectory_values(speed_max=0.3,
                                                                  lookahead=0.3))
    profile = params.profile_from(values)
    assert profile == OptimalProfile(Geometry(), replace(Limits(), speed_max=0.3), PERIOD, 0.3)
    assert profile.duration > optimal().duration


def test_the_rod_orientation_has_an_optimal_cycle():
    """paper_text/rod starts at α = 0, where both l′ vanish: the plan caps |α̈| there
    (curve_bounds.Plan), and the law is finite, slower than the optimum at the winch limits
    (which knows no such cap), and keeps the cap."""
    limits = Limits(jerk_max=math.inf)
    geometry = Geometry.from_preset('paper_text', orientation='rod')
    profile = optimal(limits, geometry)
    plan = planning_plane(CableModel(geometry), limits, PERIOD)
    assert math.isfinite(plan.phase_accel_max)
    full = PhasePlane(CableModel(geometry), limits, math.inf, PERIOD).optimal_cycle().duration
    assert full < profile.duration < math.inf
    t = np.linspace(0.0, profile.duration, 20001)
    assert np.abs(profile.law.batch(t)[2]).max() <= plan.phase_accel_max * (1 + 1e-12)
