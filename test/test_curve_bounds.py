"""curve_bounds and generator against independent computations: the constants bound the
curve's derivatives on a finer grid, the acceleration interval is the set of α̈ within the
limits (brute force), and a stop by `braking` from any state `stoppable` admits comes to
rest within the limits and inside its arc."""

import math

import numpy as np
import pytest

from vcable_ros import params
from vcable_ros.curve_bounds import ACCEL_MARGIN, CurveBounds
from vcable_ros.generator import Command, braking, end_state
from vcable_ros.kinematics import CableModel
from vcable_ros.params import Limits

PRESETS = ('paper_text', 'paper_eq20')
PERIOD = 0.01


def bounds_of(preset, limits=Limits()):
    values = {**params.defaults('ik_node'), 'preset': preset}
    return CurveBounds(CableModel(params.geometry_from(values)), limits, PERIOD)


@pytest.mark.parametrize('preset', PRESETS)
def test_l1_and_l2_bound_the_derivatives_between_the_grid_phases(preset):
    bounds = bounds_of(preset)
    # Sixteen times the table's density: a bound fitted to its own samples would fail.
    alpha = np.arange(16 * 4096) * (2 * math.pi / (16 * 4096))
    _, d1, d2 = bounds.model.batch(alpha, 1.0, 0.0)
    assert np.abs(d1).max() <= bounds.l1 and np.abs(d2).max() <= bounds.l2
    # ... widened by no more than the next derivative over half a cell (l″ for L1).
    assert bounds.l1 <= np.abs(d1).max() + np.abs(d2).max() * math.pi / 4096 * 1.01


@pytest.mark.parametrize('preset', PRESETS)
def test_the_acceleration_interval_is_every_alpha_ddot_within_the_limits(preset):
    bounds = bounds_of(preset)
    rng = np.random.default_rng(3)
    bound = bounds.limits.accel_max * ACCEL_MARGIN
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
def test_a_stop_from_a_state_said_stoppable_keeps_the_limits_and_its_arc(preset):
    """From random states `stoppable` admits, step `braking` every period to rest: every
    point within the length and acceleration limits, the phase travelled within
    stop_arc."""
    bounds = bounds_of(preset)
    limits = bounds.limits
    rng = np.random.default_rng(7)
    tried = 0
    for alpha, rate in zip(rng.uniform(0, 2 * math.pi, 400), rng.uniform(-1.0, 1.0, 400)):
        derivatives = bounds.derivatives(alpha)
        if not bounds.stoppable(alpha, rate, derivatives[:2], bounds.derivatives):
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
            command = Command(0, next_alpha, next_rate, accel)
        assert command.rate == 0.0
        assert abs(command.alpha - alpha) <= bounds.stop_arc(abs(rate)) + 1e-12
    assert tried > 100


def test_no_stop_is_sure_above_the_stop_curve():
    bounds = bounds_of('paper_eq20')
    above = math.sqrt(bounds.decel_room / bounds.l2) * 1.001
    assert bounds.brake(above) == 0.0 and bounds.stop_arc(above) == math.inf
    assert not bounds.stoppable(1.0, above, bounds.derivatives(1.0)[:2], bounds.derivatives)


@pytest.mark.parametrize('preset', PRESETS)
def test_the_rate_bound_keeps_each_cable_within_speed_max_over_the_step(preset):
    bounds = bounds_of(preset)
    for alpha in np.linspace(0.0, 2 * math.pi, 97):
        step = 0.05
        rate = bounds.rate_bound(bounds.derivatives(alpha), step)
        _, d1, _ = bounds.model.batch(alpha + np.linspace(-step, step, 201), 1.0, 0.0)
        assert np.abs(d1).max() * rate <= bounds.limits.speed_max * (1 + 1e-12)
