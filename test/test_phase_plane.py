"""The phase plane (vcable_ros/phase_plane.py, issue 24) against brute force that shares only the
model with it (test/support/phase_plane_reference.py: exact bounds on a 4x finer grid, no
margins, explicit steps): the stop curve, the time-optimal cycle, the jerk stop curve, and
the taut verdict of the four preset x orientation pairs with and without gravity."""

import math

import numpy as np
import pytest

from support import phase_plane_reference as ref
from vcable_ros.dynamics import Dynamics, TensionModel
from vcable_ros.kinematics import CableModel, Geometry
from vcable_ros.params import Limits
from vcable_ros.phase_plane import GRID, PhasePlane, cycle_times, taut_scale

PAIRS = [('paper_text', 'tangent'), ('paper_text', 'rod'), ('paper_eq20', 'tangent'),
         ('paper_eq20', 'rod')]
FINE = 4 * GRID
SAMPLES = 12


def plane_of(preset, orientation, limits=Limits(), **kwargs):
    geometry = Geometry.from_preset(preset, orientation=orientation)
    return CableModel(geometry), PhasePlane(CableModel(geometry), limits, **kwargs)


def relative_margin(plane):
    """The largest fraction of a bound the tables give up to their margins (module
    docstring): the acceleration rows' δl′|u| + δl″x against accel_max at the stop curve,
    and the speed row's δl′ against |l′|."""
    x = np.fmax(plane.stop_curve(1), plane.stop_curve(-1))
    steepest = np.abs(plane.d1).max(axis=1)
    u = (plane.limits.accel_max + np.abs(plane.d2).max(axis=1) * x) / steepest
    accel = ((plane.delta1 * u[:, None] + plane.delta2 * x[:, None]).max(axis=1)
             / plane.limits.accel_max)
    return float(np.nanmax(np.maximum(accel, plane.delta1.max(axis=1) / steepest)))


@pytest.mark.parametrize('preset, orientation', PAIRS)
def test_every_state_on_the_stop_curve_stops(preset, orientation):
    """The strongest deceleration from states on the stop curve reaches rest within the
    exact bounds and lengths (the tables are conservative); on the tangent orientations the
    brute force fails from just above it (the tables give up no more than their margins).
    The rod orientations pass a double drive singularity at α = 0 (both l′ = 0), where
    bounds checked only at samples let α̈ grow without limit: only soundness is asked."""
    model, plane = plane_of(preset, orientation)
    rng = np.random.default_rng(24)
    margin = relative_margin(plane) if orientation == 'tangent' else None
    assert margin is None or margin < 0.06
    for direction in (1, -1):
        curve = plane.stop_curve(direction)
        k = rng.choice(np.flatnonzero(np.isfinite(curve) & (curve > 0)), SAMPLES, replace=False)
        alpha, x = plane.phases[k], curve[k]
        assert ref.stops(model, plane.limits, alpha, x, direction, FINE).all()
        if margin is not None:
            above = ref.stops(model, plane.limits, alpha, x * (1 + margin) ** 2, direction, FINE)
            assert not above.any(), plane.phases[k][above]


def test_the_stop_curve_falls_to_rest_at_an_arcs_end():
    """paper_eq20/tangent: the lengths forbid arcs near the anchors; travelling towards one,
    the stop curve reaches 0 before it, and the open-ended curve (stop_rate_min) does not."""
    _, plane = plane_of('paper_eq20', 'tangent')
    assert not plane.cell_ok.all()
    curve, open_curve = plane.stop_curve(1), plane.stop_curve(1, open_ends=True)
    last = np.flatnonzero(plane.cell_ok & ~np.roll(plane.cell_ok, -1))   # an arc's last cell
    assert (curve[(last + 1) % GRID] == 0.0).all() and (open_curve[last] > 0.5).all()
    assert np.nanmin(np.sqrt(open_curve[plane.cell_ok])) >= plane.stop_rate_min()


@pytest.mark.parametrize('limits, start, direction, cycles', [
    (Limits(), 0.0, 1, 1), (Limits(), 0.0, -1, 1), (Limits(), 0.0, 1, 2),
    (Limits(speed_max=1.0, accel_max=0.5), 2.5, 1, 1),
])
def test_the_optimal_cycle_against_bobrows_passes_on_a_finer_grid(limits, start, direction,
                                                                  cycles):
    """paper_text/tangent (no drive singularity): the duration within 0.5 % of Bobrow's
    forward and backward integration with exact bounds on a 4x finer grid, and never below
    it (the tables are conservative).  The law keeps every bound at the cells' ends and
    middles, checked with the model itself."""
    model, plane = plane_of('paper_text', 'tangent', limits)
    cycle = plane.optimal_cycle(start, direction, cycles)
    assert cycle.phases[0] == pytest.approx(start, abs=plane.spacing / 2)
    brute = ref.optimal_duration(model, limits, cycle.phases[0], direction, FINE, cycles)
    assert brute <= cycle.duration <= 1.005 * brute
    check_law(model, limits, cycle, direction)


def check_law(model, limits, cycle, direction, tensions=None, scale=1.0):
    """The law (constant α̈ per cell) at each cell's start, middle and end: lengths, speeds,
    accelerations within the (scaled) limits, and with `tensions` a taut pair."""
    rates = cycle.rates
    step = np.abs(np.diff(cycle.phases))
    accel = (rates[1:] ** 2 - rates[:-1] ** 2) / (2.0 * step)     # d(α̇²)/2 per phase travelled
    for fraction in (0.0, 0.5, 1.0):
        alpha = cycle.phases[:-1] + direction * fraction * step
        rate = np.sqrt(np.maximum(rates[:-1] ** 2 + 2.0 * accel * fraction * step, 0.0))
        lengths, speeds, accels = model.batch(alpha, direction * rate, direction * accel)
        assert (lengths >= limits.length_min - 1e-12).all()
        assert (np.abs(speeds) <= limits.speed_max * scale * (1 + 1e-9)).all()
        assert (np.abs(accels) <= limits.accel_max * scale * (1 + 1e-9)).all()
        if tensions is not None:
            assert tensions.batch(alpha, direction * rate, direction * accel).feasible.all()


@pytest.mark.parametrize('preset, orientation, start_accel', [
    ('paper_text', 'tangent', 0.0), ('paper_eq20', 'tangent', 0.0), ('paper_eq20', 'rod', 0.0),
    ('paper_text', 'tangent', 0.5)])
def test_the_jerk_stop_curve_has_a_jerk_limited_stop(preset, orientation, start_accel):
    """From states on the jerk stop curve (α̈ = start_accel), some stop of the family ramp,
    brake, ramp keeps every cable's speed, acceleration and jerk within the limits, searched
    over the braking D and phase jerk σ and checked on a fine time grid with the model (the
    jerk l′α⃛ + 3l″α̇α̈ + l‴α̇³, l‴ by central differences).  With α̈ = 0.5 rad/s² every state
    of paper_text/tangent at rest is admissible (0.5 max|l′| < 0.95 accel_max), so the
    curve is positive everywhere."""
    jerk = 10.0
    model, plane = plane_of(preset, orientation, jerk_max=jerk)
    rng = np.random.default_rng(3)
    curve = plane.jerk_stop_curve(1, start_accel=start_accel)
    assert (curve <= plane.stop_curve(1) + 1e-12)[np.isfinite(curve)].all()
    if start_accel:
        assert (curve > 0).all()
    k = rng.choice(np.flatnonzero(np.isfinite(curve) & (curve > 0)), 8, replace=False)
    for alpha, rate in zip(plane.phases[k], np.sqrt(curve[k])):
        assert jerk_limited_stop(model, plane.limits, jerk, alpha, rate, start_accel), \
            (alpha, rate)


def jerk_limited_stop(model, limits, jerk, alpha0, rate0, accel0, samples=3000):
    _, _, cable_accel = model.batch(alpha0, rate0, accel0)
    if np.abs(cable_accel).max() > 0.95 * limits.accel_max:
        return True        # not a state the curve speaks for
    for D in np.geomspace(0.02, 5.0, 12):
        for sigma in np.geomspace(0.2, 500.0, 14):
            ramp_in, ramp_out = (accel0 + D) / sigma, D / sigma
            after_ramp = rate0 + accel0 * ramp_in - 0.5 * sigma * ramp_in ** 2
            rest = 0.5 * D * ramp_out
            if after_ramp <= rest:
                continue
            brake = (after_ramp - rest) / D
            t = np.linspace(0.0, ramp_in + brake + ramp_out, samples)
            out = t - ramp_in - brake
            a = np.where(t < ramp_in, accel0 - sigma * t,
                         np.where(out < 0, -D, -D + sigma * out))
            j = np.where(t < ramp_in, -sigma, np.where(out < 0, 0.0, sigma))
            dt = t[1] - t[0]
            v = rate0 + np.concatenate(([0.0], np.cumsum(0.5 * (a[1:] + a[:-1]) * dt)))
            phase = alpha0 + np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt)))
            lengths, speeds, accels = model.batch(phase, v, a)
            _, d1, d2 = model.batch(phase, 1.0, 0.0)
            h = 1e-4
            d3 = (model.batch(phase + h, 1.0, 0.0)[2]
                  - model.batch(phase - h, 1.0, 0.0)[2]) / (2 * h)
            jerks = (d1 * j[:, None] + 3 * d2 * (v * a)[:, None] + d3 * (v ** 3)[:, None])
            if ((lengths >= limits.length_min).all() and (lengths <= limits.length_max).all()
                    and (np.abs(speeds) <= limits.speed_max).all()
                    and (np.abs(accels) <= limits.accel_max).all()
                    and (np.abs(jerks) <= jerk).all()):
                return True
    return False


def test_the_jerk_limited_cycle_lies_between_the_second_order_one_and_a_slow_law():
    """The jerk-limited time is an upper bound of the jerk-limited optimum, so never below the
    second-order optimum, and it falls towards it as jerk_max grows."""
    _, loose = plane_of('paper_text', 'tangent', jerk_max=1000.0)
    _, tight = plane_of('paper_text', 'tangent', jerk_max=10.0)
    second = loose.optimal_cycle()
    fast, slow = loose.jerk_cycle(second).duration, tight.jerk_cycle(second).duration
    assert second.duration < fast < slow
    assert fast < 1.02 * second.duration
    _, free = plane_of('paper_text', 'tangent')
    assert free.jerk_cycle(second).duration == pytest.approx(second.duration, rel=1e-12)


@pytest.mark.parametrize('preset, orientation', PAIRS)
@pytest.mark.parametrize('gravity', [(0.0, 0.0), (0.0, -9.81)])
def test_the_taut_verdict(preset, orientation, gravity):
    """The verdict of a taut rest-to-rest cycle from phase 0, each with its own evidence:
    paper_text/tangent has none at the default limits (brute-force controllable sets with the
    exact tension box empty) and one at the scale found (the law checked taut with the model);
    the rod orientations start at a double drive singularity (J_1 = J_2 = 0 at α = 0), so a
    law that leaves rest needs F = −M α̈ ≠ 0 outside the box [0, 0]; paper_eq20/tangent
    leaves the length limits."""
    geometry = Geometry.from_preset(preset, orientation=orientation)
    model, tensions = CableModel(geometry), TensionModel(geometry, Dynamics(gravity=gravity))
    plane = PhasePlane(model, Limits(), tensions=tensions)
    cycle = plane.optimal_cycle()
    assert cycle.duration is None
    if (preset, orientation) == ('paper_eq20', 'tangent'):
        assert 'length limits' in cycle.reason
        lengths, _, _ = model.batch(np.linspace(0.0, 2 * math.pi, 10001), 0.0, 0.0)
        assert lengths.min() < Limits().length_min
        return
    if orientation == 'rod':
        assert cycle.empty_at == 0.0 and 'at rest' in cycle.reason
        leaving = tensions.sample(0.0, 0.0, 1e-3)
        assert abs(leaving.J1) < 1e-12 and abs(leaving.J2) < 1e-12 and not leaving.feasible
        assert taut_scale(plane, {}) is None
        return
    assert 0.0 <= cycle.empty_at < 2 * math.pi
    assert not ref.controllable(model, Limits(), tensions, 0.0, 1, GRID)
    scale = taut_scale(plane, {})
    assert 1.0 < scale < 100.0
    law = plane.optimal_cycle(scale=scale)
    check_law(model, Limits(), law, 1, tensions, scale)
    below = plane.optimal_cycle(scale=scale / (1 + 2e-3))
    assert below.duration is None


def test_cycle_times_are_those_of_constant_acceleration():
    """A cell of phase Δ at constant α̈ from rate v_0 to v_1 takes 2Δ/(v_0 + v_1)."""
    _, plane = plane_of('paper_text', 'tangent')
    cycle = plane.optimal_cycle()
    times, rates = cycle_times(cycle)
    assert times[-1] == pytest.approx(cycle.duration, rel=1e-12)
    # Uniform acceleration from rest over one cell: Δ = ½ a t², v = a t: t = 2Δ/v.
    assert times[1] == pytest.approx(2 * plane.spacing / rates[1], rel=1e-12)


def test_bad_jerk_is_refused():
    with pytest.raises(ValueError, match='jerk_max'):
        plane_of('paper_text', 'tangent', jerk_max=0.0)
