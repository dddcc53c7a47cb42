"""curve_bounds and generator against independent computations: L2 bounds the curve's l″
on a finer grid, the acceleration interval is the set of α̈ within the limits (brute
force), a stop by `braking` from any state `stoppable` admits comes to rest within the
limits through stoppable states, the planning margin keeps l̈ within accel_max inside
steps (sampled finely), and the per-phase stop cap against the whole-cycle one."""

import math

import numpy as np
import pytest

from vcable_ros import params
from vcable_ros.curve_bounds import ACCEL_MARGIN, CurveBounds, planning_limits
from vcable_ros.generator import Command, braking, end_state, within_at_end
from vcable_ros.kinematics import CableModel
from vcable_ros.params import Limits

PRESETS = ('paper_text', 'paper_eq20')
PERIOD = 0.01


def bounds_of(preset, limits=Limits()):
    values = {**params.defaults('ik_node'), 'preset': preset}
    return CurveBounds(CableModel(params.geometry_from(values)), limits, PERIOD)


@pytest.mark.parametrize('preset', PRESETS)
def test_l2_bounds_the_curvature_between_the_grid_phases(preset):
    bounds = bounds_of(preset)
    # Thirty-two times the table's density: a bound fitted to its own samples would fail.
    alpha = np.arange(32 * 2048) * (2 * math.pi / (32 * 2048))
    _, _, d2 = bounds.model.batch(alpha, 1.0, 0.0)
    assert np.abs(d2).max() <= bounds.l2


@pytest.mark.parametrize('preset', PRESETS)
def test_the_acceleration_interval_is_every_alpha_ddot_within_the_limits(preset):
    bounds = bounds_of(preset)
    rng = np.random.default_rng(3)
    bound = bounds.limits.accel_max * bounds.margin
    for alpha, rate in zip(rng.uniform(0, 2 * math.pi, 200), rng.uniform(-0.8, 0.8, 200)):
        derivatives = bounds.derivatives(alpha)
        _, _, d1a, d1b, d2a, d2b = derivatives
        lo, hi = bounds.accel_interval(derivatives, rate)
        grid = np.linspace(-50.0, 50.0, 20001)
        accels = np.abs(np.outer(grid, (d1a, d1b)) + np.array((d2a, d2b)) * rate * rate)
        inside = grid[(accels <= bound).all(axis=1)]
        if lo > hi:
            assert len(inside) == 0
            continue
        # The brute force's extremes lie within one grid step inside [lo, hi].
        assert lo - 1e-12 <= inside.min() <= lo + 5e-3 and hi - 5e-3 <= inside.max() <= hi + 1e-12
        for edge in (lo, hi):
            assert max(abs(d1 * edge + d2 * rate * rate) for d1, d2 in
                       ((d1a, d2a), (d1b, d2b))) == pytest.approx(bound, rel=1e-12)


@pytest.mark.parametrize('preset', PRESETS)
def test_a_stop_from_a_state_said_stoppable_keeps_the_limits_through_stoppable_states(preset):
    """From random states `stoppable` admits, step `braking` every period to rest: every
    point within the length and acceleration limits, each state on the way stoppable."""
    bounds = bounds_of(preset)
    limits = bounds.limits
    rng = np.random.default_rng(7)
    tried = 0
    for alpha, rate in zip(rng.uniform(0, 2 * math.pi, 400), rng.uniform(-2.0, 2.0, 400)):
        if not bounds.stoppable(alpha, rate):
            continue
        tried += 1
        command = Command(0, float(alpha), float(rate), 0.0)
        for _ in range(10_000):
            if command.rate == 0.0:
                break
            accel = braking(bounds, bounds.derivatives, command, PERIOD)
            next_alpha, next_rate = end_state(command, accel, PERIOD)
            if accel == -command.rate / PERIOD:
                next_rate = 0.0
            l1, l2, d1a, d1b, d2a, d2b = bounds.derivatives(next_alpha)
            accels = (d1a * accel + d2a * next_rate ** 2, d1b * accel + d2b * next_rate ** 2)
            assert all(limits.length_min <= length <= limits.length_max for length in (l1, l2))
            assert max(map(abs, accels)) <= limits.accel_max
            assert next_rate * rate >= 0.0 and abs(next_rate) <= abs(command.rate)
            assert bounds.stoppable(next_alpha, next_rate)
            command = Command(0, next_alpha, next_rate, accel)
        assert command.rate == 0.0
    assert tried > 100


@pytest.mark.parametrize('rate_hz', [1.0, 10.0, 100.0, 1000.0])
@pytest.mark.parametrize('preset', PRESETS)
def test_within_the_planning_limits_every_step_keeps_the_limits_inside(preset, rate_hz):
    """Steps of constant α̈ from states under the stop table, α̈ within the acceleration
    interval at both ends (the planning margin's premise), sampled 64 times along the step:
    every l̈ within accel_max and every mean l̇ within speed_max.  The margin follows from the
    period: 1 at 10 kHz nearly, lower at 10 Hz."""
    limits = Limits()
    values = {**params.defaults('ik_node'), 'preset': preset}
    model = CableModel(params.geometry_from(values))
    bounds = CurveBounds(model, limits, 1.0 / rate_hz)
    dt = 1.0 / rate_hz
    rng = np.random.default_rng(11)
    worst, tried = 0.0, 0
    for alpha in rng.uniform(0, 2 * math.pi, 300):
        direction = rng.choice((-1, 1))
        rate = direction * bounds.stop_rate(alpha, direction) * rng.uniform(0.5, 1.0)
        lo, hi = bounds.accel_interval(bounds.derivatives(alpha), rate)
        if not (lo <= hi and rate):
            continue
        command = Command(0, float(alpha), float(rate), 0.0)
        accel = within_at_end(bounds, bounds.derivatives, command, rng.choice((lo, hi)), dt)
        end = end_state(command, accel, dt)
        end_lo, end_hi = bounds.accel_interval(bounds.derivatives(end[0]), end[1])
        if not (lo <= accel <= hi and end_lo <= accel <= end_hi):
            continue
        tried += 1
        t = np.linspace(0.0, dt, 65)
        phase = alpha + rate * t + 0.5 * accel * t * t
        _, speeds, accels = model.batch(phase, rate + accel * t, np.full_like(t, accel))
        worst = max(worst, np.abs(accels).max())
        assert np.abs(accels).max() <= limits.accel_max * (1 + 1e-9)
        if np.abs(speeds[[0, -1]]).max() <= bounds.plan.speed_max:
            ends = model.batch(phase[[0, -1]], 0.0, 0.0)[0]
            assert np.abs(np.diff(ends, axis=0)).max() <= limits.speed_max * dt
    assert tried > 100 and worst > 0.5 * bounds.plan.accel_max


def test_the_per_phase_stop_cap_is_above_the_whole_cycle_one():
    """paper_eq20: the whole-cycle L2 (8.15 m/rad², phases below length_min included) capped
    |α̇| at sqrt(0.95/L2) = 0.34 rad/s everywhere; per phase, away from the arcs' ends, the
    stop table allows about 1 rad/s at every allowed phase (its accel_max less the
    planning margin and the brake reserve, 0.9 of the limit at 100 Hz)."""
    bounds = bounds_of('paper_eq20')
    old = math.sqrt(ACCEL_MARGIN * bounds.limits.accel_max / 8.146)
    assert old == pytest.approx(0.3415, abs=1e-3)
    assert bounds.plane.stop_rate_min() > 2.5 * old
    # The table is the stop curve's: just above it no stop is sure, just below it one is.
    for alpha in np.linspace(0.0, 2 * math.pi, 41):
        for direction in (1, -1):
            cap = bounds.stop_rate(alpha, direction)
            if cap > 0.0:
                assert bounds.stoppable(alpha, direction * cap * 0.999)
                assert not bounds.stoppable(alpha, direction * cap * 1.001)


@pytest.mark.parametrize('preset', PRESETS)
def test_the_planning_margin_follows_from_the_period(preset):
    values = {**params.defaults('ik_node'), 'preset': preset}
    model = CableModel(params.geometry_from(values))
    margins = [planning_limits(model, Limits(), 1.0 / hz).limits.accel_max
               for hz in (1, 10, 100, 1e4)]
    assert margins == sorted(margins) and margins[-1] > 0.9999 and margins[2] > 0.98
    assert 0.3 < margins[1] < 0.8 and margins[0] <= 0.1


@pytest.mark.parametrize('preset', PRESETS)
def test_the_rate_bound_keeps_each_cable_within_speed_max_over_the_step(preset):
    bounds = bounds_of(preset)
    for alpha in np.linspace(0.0, 2 * math.pi, 97):
        step = 0.05
        rate = bounds.rate_bound(bounds.derivatives(alpha), step)
        _, d1, _ = bounds.model.batch(alpha + np.linspace(-step, step, 201), 1.0, 0.0)
        assert np.abs(d1).max() * rate <= bounds.plan.speed_max * (1 + 1e-12)
